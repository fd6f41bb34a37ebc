/*
 * fumee_vdb_check.h: structural check of an OpenVDB file, done before OpenVDB reads it,
 * and fumee's own reader of float and vector leaf buffers.
 *
 * OpenVDB's reader trusts the file: it allocates whatever a length or count field
 * claims, loops over claimed counts after the stream has failed, and leaves values
 * uninitialised on short reads. This check walks the same byte layout OpenVDB
 * reads (format versions 222 to 224: header, file metadata, grid descriptors, each
 * grid's metadata, transform and tree topology) with every length, count and offset
 * bounded by the bytes left in the file, every compressed block of the topology
 * decompressed to the exact size its node needs, and the grids' offsets covering the
 * file exactly to its last byte. OpenVDB then reads only descriptors and metadata.
 *
 * A grid's leaf buffers are walked when its voxels are read (read_tree_layout, every
 * leaf's mask, tag and block sizes bounded) and decoded by decode_leaves, in parallel,
 * straight into the caller's arrays, each block decompressed to exactly the size its
 * leaf needs; OpenVDB's own reader is used only as the reference in tests and timings.
 *
 * Internal to the shim (C++), also used by the sanitizer test driver.
 */
#ifndef FUMEE_VDB_CHECK_H
#define FUMEE_VDB_CHECK_H

#include <cstdint>
#include <string>
#include <vector>

namespace fumee_check {

/* Where one grid of a file that passed lies, and how its values are stored. */
struct GridLayout {
    std::string unique_name;  /* as stored (a repeated name carries a 0x1e suffix) */
    std::string parent;       /* instance parent, "" for a grid with its own tree */
    bool walkable = false;    /* a standard 5-4-3 tree of its own, topology checked */
    uint32_t compression = 0; /* the grid's compression flags */
    uint32_t full = 0;        /* bytes of one value in memory (tiles, backgrounds) */
    uint32_t disk = 0;        /* bytes of one value in node and leaf value blocks */
    bool half = false;        /* real values stored as IEEE half */
    uint32_t comps = 1;       /* components of one value */
    bool real = false;        /* float or double components */
    uint64_t topology_pos = 0, block_pos = 0, end_pos = 0;
    uint64_t leaf_count = 0;  /* leaves found by the topology walk (walkable grids) */
};

/* What the check found out about a file that passed. */
struct Summary {
    uint32_t format_version = 0;
    uint32_t library_major = 0;
    uint32_t library_minor = 0;
    uint32_t grid_count = 0;
    uint64_t file_size = 0;
    std::vector<GridLayout> grids; /* in file order */
};

/* A float or vector tree as read from the file: its leaves (origin, active mask and the
 * offset of its buffer in the file; leaf_pos has one more entry, the end of the last one),
 * its active tiles (origin, edge in voxels, comps floats each) and its background, the
 * values converted to float. Leaves and tiles are in OpenVDB's buffer order. */
struct TreeLayout {
    uint32_t compression = 0, full = 0, disk = 0, comps = 1;
    bool half = false;
    float background[3] = {0, 0, 0};
    std::vector<int32_t> leaf_origins;  /* 3 per leaf */
    std::vector<uint64_t> leaf_masks;   /* 8 per leaf */
    std::vector<uint64_t> leaf_pos;     /* leaves + 1 */
    std::vector<int32_t> tile_origins;  /* 3 per tile */
    std::vector<int32_t> tile_sizes;
    std::vector<float> tile_values;     /* comps per tile */
};

/* Checks the open file descriptor fd of a regular file of `size` bytes.
 * Returns "" when the file is consistent (and fills summary), otherwise a message
 * naming the problem, its byte offset and the grid (when inside one).
 * Never throws; reads with pread and does not move fd's offset. */
std::string check_vdb(int fd, uint64_t size, Summary &summary);

/* Opens path read-only without blocking, refuses anything but a non-empty regular
 * file, and runs check_vdb. Returns "" when the file passes. Never throws. */
std::string check_vdb_path(const char *path, Summary &summary);

/* Walks the topology and leaf buffers of a walkable float, double or vector grid of a file
 * that passed check_vdb (fd, size as then), decoding its tiles and background and recording
 * where each leaf's buffer lies. Returns "" on success, else the problem. Never throws. */
std::string read_tree_layout(int fd, uint64_t size, const GridLayout &grid, TreeLayout &out);

/* Decodes leaves [first, first + count) of a tree as OpenVDB's readCompressedValues does
 * (stored values, inactive values restored, half and double converted to float) into out,
 * 512 * comps floats per leaf in OpenVDB's (x*8 + y)*8 + z order, checking that every block
 * decompresses to exactly the size its leaf needs. Reads with pread only, so several threads
 * may decode disjoint ranges of the same tree at once. Returns "" or the problem; never throws. */
std::string decode_leaves(int fd, uint64_t size, const TreeLayout &tree, size_t first, size_t count,
                          float *out);

}  // namespace fumee_check

#endif
