/*
 * fumee_vdb_check.h: structural check of an OpenVDB file, done before OpenVDB reads it.
 *
 * OpenVDB's reader trusts the file: it allocates whatever a length or count field
 * claims, loops over claimed counts after the stream has failed, and leaves values
 * uninitialised on short reads. This check walks the same byte layout OpenVDB
 * reads (format versions 222 to 224: header, file metadata, grid descriptors, each
 * grid's metadata, transform, tree topology and leaf buffers) with every length,
 * count and offset bounded by the bytes left in the file, and every compressed
 * block decompressed to the exact size its node needs. A file that passes is
 * consumed exactly to its last byte.
 *
 * Internal to the shim (C++), also used by the sanitizer test driver.
 */
#ifndef FUMEE_VDB_CHECK_H
#define FUMEE_VDB_CHECK_H

#include <cstdint>
#include <string>

namespace fumee_check {

/* What the check found out about a file that passed. */
struct Summary {
    uint32_t format_version = 0;
    uint32_t library_major = 0;
    uint32_t library_minor = 0;
    uint32_t grid_count = 0;
};

/* Checks the open file descriptor fd of a regular file of `size` bytes.
 * Returns "" when the file is consistent (and fills summary), otherwise a message
 * naming the problem, its byte offset and the grid (when inside one).
 * Never throws; reads with pread and does not move fd's offset. */
std::string check_vdb(int fd, uint64_t size, Summary &summary);

/* Opens path read-only without blocking, refuses anything but a non-empty regular
 * file, and runs check_vdb. Returns "" when the file passes. Never throws. */
std::string check_vdb_path(const char *path, Summary &summary);

}  // namespace fumee_check

#endif
