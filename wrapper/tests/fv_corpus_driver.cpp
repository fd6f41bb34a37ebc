// fv_corpus_driver.cpp: reads every file named on the command line through the
// shim's C API (open, version, every grid's descriptor and metadata, the voxels
// of every scalar and vec3 grid), the way fumee info does, and, for a file whose every
// grid was read, each grid once more through OpenVDB's own reader (the reference fumee's
// decoder is tested against; OpenVDB itself leaks nodes when it throws on a damaged block).
//
// Built by scripts/shim_sanitize.sh with AddressSanitizer and UBSan over the
// shim's sources, so any out-of-bounds access, use of freed memory, invalid
// bool or enum load, or other undefined behaviour inside the shim aborts the
// run. Prints one line per file: "ok <grids>" or "refused <message>".
// Exit status: 0 when every file was either read or refused with a message.

#include "fumee_vdb.h"

#include <cstdio>
#include <cstring>
#include <vector>

namespace {

// Reads one file; returns 0 on a clean read or a refusal with a message, 1 otherwise.
int read_one(const char *path) {
    FvError err;
    std::memset(&err, 0, sizeof(err));
    FvFile *file = nullptr;
    if (fv_file_open(path, &file, &err) != FV_OK) {
        std::printf("%s: refused %s\n", path, err.message);
        if (file != nullptr || err.message[0] == '\0') return 1;
        return 0;
    }
    uint32_t format = 0, major = 0, minor = 0;
    fv_file_version(file, &format, &major, &minor, &err);
    const size_t grids = fv_file_grid_count(file);
    int rc = 0;
    bool all_read = true;
    for (size_t g = 0; g < grids; ++g) {
        FvGridInfo info;
        if (fv_file_grid_info(file, g, &info, &err) != FV_OK) {
            std::printf("%s: grid %zu refused %s\n", path, g, err.message);
            continue;
        }
        for (size_t m = 0; m < info.metadata_count; ++m) {
            FvMetadata meta;
            fv_file_grid_metadata(file, g, m, &meta, &err);
        }
        if (info.value_type == FV_TYPE_FLOAT || info.value_type == FV_TYPE_DOUBLE) {
            FvScalarGrid *grid = nullptr;
            if (fv_read_scalar_grid(file, g, &grid, &err) != FV_OK) {
                std::printf("%s: grid %zu voxels refused %s\n", path, g, err.message);
                if (err.message[0] == '\0') rc = 1;
                all_read = false;
                continue;
            }
            const size_t n = fv_scalar_grid_leaf_count(grid), t = fv_scalar_grid_tile_count(grid);
            std::vector<int32_t> o(3 * n + 1), to(3 * t + 1), ts(t + 1);
            std::vector<float> v(512 * n + 1), tv(t + 1);
            std::vector<uint64_t> mk(8 * n + 1);
            fv_scalar_grid_copy_leaves(grid, o.data(), mk.data(), &err);
            if (fv_scalar_grid_decode_leaves(grid, 0, n, v.data(), &err) != FV_OK) {
                std::printf("%s: grid %zu voxels refused %s\n", path, g, err.message);
                if (err.message[0] == '\0') rc = 1;
                all_read = false;
                fv_scalar_grid_free(grid);
                continue;
            }
            fv_scalar_grid_copy_tiles(grid, to.data(), ts.data(), tv.data(), &err);
            double sum = 0;
            for (float x : v) sum += x;  // touch every value
            std::printf("%s: grid %zu scalar %zu leaves %zu tiles sum %g\n", path, g, n, t, sum);
            fv_scalar_grid_free(grid);
        } else if (info.value_type == FV_TYPE_VEC3F || info.value_type == FV_TYPE_VEC3D) {
            FvVec3Grid *grid = nullptr;
            if (fv_read_vec3_grid(file, g, &grid, &err) != FV_OK) {
                std::printf("%s: grid %zu voxels refused %s\n", path, g, err.message);
                if (err.message[0] == '\0') rc = 1;
                all_read = false;
                continue;
            }
            const size_t n = fv_vec3_grid_leaf_count(grid), t = fv_vec3_grid_tile_count(grid);
            std::vector<int32_t> o(3 * n + 1), to(3 * t + 1), ts(t + 1);
            std::vector<float> v(3 * 512 * n + 1), tv(3 * t + 1);
            std::vector<uint64_t> mk(8 * n + 1);
            fv_vec3_grid_copy_leaves(grid, o.data(), mk.data(), &err);
            if (fv_vec3_grid_decode_leaves(grid, 0, n, v.data(), &err) != FV_OK) {
                std::printf("%s: grid %zu voxels refused %s\n", path, g, err.message);
                if (err.message[0] == '\0') rc = 1;
                all_read = false;
                fv_vec3_grid_free(grid);
                continue;
            }
            fv_vec3_grid_copy_tiles(grid, to.data(), ts.data(), tv.data(), &err);
            double sum = 0;
            for (float x : v) sum += x;
            std::printf("%s: grid %zu vec3 %zu leaves %zu tiles sum %g\n", path, g, n, t, sum);
            fv_vec3_grid_free(grid);
        }
    }
    for (size_t g = 0; all_read && g < grids; ++g) {
        FvReferenceGrid *ref = nullptr;
        if (fv_reference_read(file, g, &ref, &err) != FV_OK) continue;
        FvReferenceInfo ri;
        std::memset(&ri, 0, sizeof(ri));
        fv_reference_info(ref, &ri);
        std::vector<int32_t> o(3 * ri.leaf_count + 1), to(3 * ri.tile_count + 1), ts(ri.tile_count + 1);
        std::vector<float> v(ri.comps * 512 * ri.leaf_count + 1), tv(ri.comps * ri.tile_count + 1);
        std::vector<uint64_t> mk(8 * ri.leaf_count + 1);
        fv_reference_copy(ref, o.data(), v.data(), mk.data(), to.data(), ts.data(), tv.data(), &err);
        fv_reference_free(ref);
    }
    std::printf("%s: ok %zu grids, format %u, library %u.%u\n", path, grids, format, major, minor);
    fv_file_free(file);
    return rc;
}

}  // namespace

int main(int argc, char **argv) {
    int rc = 0;
    for (int i = 1; i < argc; ++i) rc |= read_one(argv[i]);
    return rc;
}
