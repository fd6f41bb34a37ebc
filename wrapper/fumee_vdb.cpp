// fumee_vdb.cpp: implementation of the C API in fumee_vdb.h over the system OpenVDB.
//
// Every exported function catches every exception (OpenVDB's, the standard
// library's and unknown ones) and turns it into a status code and a message.

#include "fumee_vdb.h"
#include "fumee_vdb_check.h"

#include <openvdb/openvdb.h>
#include <openvdb/io/File.h>
#include <openvdb/io/GridDescriptor.h>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

namespace {

std::once_flag g_init_flag;

void ensure_initialized() {
    std::call_once(g_init_flag, []() { openvdb::initialize(); });
}

void set_message(FvError *err, const std::string &message) {
    if (!err) return;
    std::snprintf(err->message, FV_MESSAGE_LEN, "%s", message.c_str());
}

// Copies a vector's elements to dst (memcpy must not see the null data() of an empty vector).
template <typename T>
void copy_out(T *dst, const std::vector<T> &src) {
    if (!src.empty()) std::memcpy(dst, src.data(), src.size() * sizeof(T));
}

void copy_string(char *dst, size_t len, const std::string &src) {
    std::snprintf(dst, len, "%s", src.c_str());
}

// Runs body, converting exceptions into statuses. body returns an FvStatus.
template <typename F>
FvStatus guarded(FvError *err, F &&body) {
    try {
        return body();
    } catch (const openvdb::IoError &e) {
        set_message(err, e.what());
        return FV_ERR_IO;
    } catch (const openvdb::KeyError &e) {
        set_message(err, e.what());
        return FV_ERR_NOT_FOUND;
    } catch (const openvdb::TypeError &e) {
        set_message(err, e.what());
        return FV_ERR_WRONG_TYPE;
    } catch (const openvdb::Exception &e) {
        set_message(err, e.what());
        return FV_ERR_IO;
    } catch (const std::bad_alloc &) {
        set_message(err, "out of memory (the file may be corrupt)");
        return FV_ERR_IO;
    } catch (const std::exception &e) {
        set_message(err, e.what());
        return FV_ERR_INTERNAL;
    } catch (...) {
        set_message(err, "unknown C++ exception inside OpenVDB");
        return FV_ERR_INTERNAL;
    }
}

FvValueType value_type_of(const openvdb::GridBase &grid) {
    const std::string t = grid.valueType();
    const std::string tree = grid.type();
    if (tree.rfind("ptdataidx", 0) == 0 || tree.find("ptdataidx") != std::string::npos ||
        tree.find("ptidx") != std::string::npos)
        return FV_TYPE_POINTS;
    if (t == "float") return FV_TYPE_FLOAT;
    if (t == "double") return FV_TYPE_DOUBLE;
    if (t == "int32") return FV_TYPE_INT32;
    if (t == "int64") return FV_TYPE_INT64;
    if (t == "vec3s") return FV_TYPE_VEC3F;
    if (t == "vec3d") return FV_TYPE_VEC3D;
    if (t == "vec3i") return FV_TYPE_VEC3I;
    if (t == "bool") return FV_TYPE_BOOL;
    if (t == "mask") return FV_TYPE_MASK;
    return FV_TYPE_OTHER;
}

FvGridClass class_of(const openvdb::GridBase &grid) {
    switch (grid.getGridClass()) {
    case openvdb::GRID_FOG_VOLUME: return FV_CLASS_FOG_VOLUME;
    case openvdb::GRID_LEVEL_SET: return FV_CLASS_LEVEL_SET;
    case openvdb::GRID_STAGGERED: return FV_CLASS_STAGGERED;
    default: return FV_CLASS_UNKNOWN;
    }
}

}  // namespace

struct FvFile {
    std::string path;
    uint32_t format_version = 0;
    uint32_t library_major = 0;
    uint32_t library_minor = 0;
    std::vector<std::string> unique_names;        // names usable with readGrid
    std::vector<openvdb::GridBase::Ptr> meta;     // metadata-only grids
    mutable std::mutex read_mutex;                // io::File is not thread safe
    std::unique_ptr<openvdb::io::File> file;
    fumee_check::Summary summary;                 // layout of every grid, from the check
    uint64_t size = 0;                            // the file's size when it was checked
};

template <typename V>
struct SparseCopy {
    V background{};
    std::vector<int32_t> leaf_origins;
    std::vector<V> leaf_values;
    std::vector<uint64_t> leaf_masks;
    std::vector<int32_t> tile_origins;
    std::vector<int32_t> tile_sizes;
    std::vector<V> tile_values;
};

// A grid's tree as laid out in its file, decoded leaf by leaf on request (fumee's reader).
struct FvTree {
    fumee_check::TreeLayout tree;
    int fd = -1;
    uint64_t size = 0;
    ~FvTree() {
        if (fd >= 0) ::close(fd);
    }
};
struct FvScalarGrid {
    FvTree t;
};
struct FvVec3Grid {
    FvTree t;
};
// A grid read by OpenVDB itself and copied out (the reference reader).
struct FvReferenceGrid {
    SparseCopy<openvdb::Vec3f> data;  // scalars in component 0
    uint32_t comps = 1;
    uint64_t mem_usage = 0;
};

namespace {

// Copies the leaves and active tiles of a tree, converting values with conv.
template <typename TreeT, typename V, typename Conv>
void copy_sparse(const TreeT &tree, SparseCopy<V> &out, Conv conv) {
    out.background = conv(tree.background());
    const size_t leaves = tree.leafCount();
    out.leaf_origins.reserve(3 * leaves);
    out.leaf_values.reserve(512 * leaves);
    out.leaf_masks.reserve(8 * leaves);
    for (auto leaf = tree.cbeginLeaf(); leaf; ++leaf) {
        const openvdb::Coord o = leaf->origin();
        out.leaf_origins.push_back(o.x());
        out.leaf_origins.push_back(o.y());
        out.leaf_origins.push_back(o.z());
        for (openvdb::Index n = 0; n < TreeT::LeafNodeType::SIZE; ++n)
            out.leaf_values.push_back(conv(leaf->getValue(n)));
        const auto &mask = leaf->getValueMask();
        for (openvdb::Index w = 0; w < 8; ++w) out.leaf_masks.push_back(mask.template getWord<uint64_t>(w));
    }
    auto it = tree.cbeginValueOn();
    it.setMaxDepth(TreeT::ValueOnCIter::LEAF_DEPTH - 1);
    for (; it; ++it) {
        if (!it.isTileValue()) continue;
        openvdb::CoordBBox bb;
        it.getBoundingBox(bb);
        out.tile_origins.push_back(bb.min().x());
        out.tile_origins.push_back(bb.min().y());
        out.tile_origins.push_back(bb.min().z());
        out.tile_sizes.push_back(bb.dim().x());
        out.tile_values.push_back(conv(*it));
    }
}

FvStatus check_file(const FvFile *file, FvError *err) {
    if (!file) {
        set_message(err, "null file handle");
        return FV_ERR_INVALID;
    }
    return FV_OK;
}

FvStatus check_index(const FvFile *file, size_t index, FvError *err) {
    if (index >= file->meta.size()) {
        set_message(err, "grid index " + std::to_string(index) + " out of range (the file has " +
                             std::to_string(file->meta.size()) + " grids)");
        return FV_ERR_NOT_FOUND;
    }
    return FV_OK;
}

openvdb::GridBase::Ptr read_grid(const FvFile *file, size_t index) {
    std::lock_guard<std::mutex> lock(file->read_mutex);
    return file->file->readGrid(file->unique_names[index]);
}

// The layout of grid `index` (following an instance to the grid whose tree it shares).
const fumee_check::GridLayout *layout_of(const FvFile *file, size_t index) {
    const std::string &name = file->unique_names[index];
    const fumee_check::GridLayout *found = nullptr;
    for (const auto &g : file->summary.grids)
        if (openvdb::io::GridDescriptor::nameAsString(g.unique_name) == name ||
            g.unique_name == name)
            found = &g;
    for (int hops = 0; found && !found->parent.empty() && hops < 16; ++hops) {
        const fumee_check::GridLayout *parent = nullptr;
        for (const auto &g : file->summary.grids)
            if (g.unique_name == found->parent) parent = &g;
        found = parent;
    }
    return found;
}

// Opens grid `index`'s tree for fumee's reader: its layout walked, the file open for pread.
FvStatus open_tree(const FvFile *file, size_t index, uint32_t comps, FvTree &t, FvError *err) {
    const fumee_check::GridLayout *g = layout_of(file, index);
    if (!g || !g->walkable || !g->real || g->comps != comps) {
        set_message(err, "grid '" + file->unique_names[index] + "' has tree type '" +
                             file->meta[index]->type() + "', which fumee does not read");
        return FV_ERR_WRONG_TYPE;
    }
    t.fd = ::open(file->path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
    struct stat st;
    if (t.fd < 0 || ::fstat(t.fd, &st) != 0 || !S_ISREG(st.st_mode) ||
        static_cast<uint64_t>(st.st_size) != file->size) {
        set_message(err, "the file changed or vanished while it was being read");
        return FV_ERR_IO;
    }
    t.size = file->size;
    const std::string problem = fumee_check::read_tree_layout(t.fd, t.size, *g, t.tree);
    if (!problem.empty()) {
        set_message(err, problem);
        return FV_ERR_IO;
    }
    return FV_OK;
}

size_t leaf_count(const FvTree &t) { return t.tree.leaf_origins.size() / 3; }

FvStatus copy_leaves(const FvTree &t, int32_t *origins, uint64_t *masks, FvError *err) {
    if (leaf_count(t) == 0) return FV_OK;
    if (!origins || !masks) {
        set_message(err, "null argument");
        return FV_ERR_INVALID;
    }
    copy_out(origins, t.tree.leaf_origins);
    copy_out(masks, t.tree.leaf_masks);
    return FV_OK;
}

FvStatus decode(const FvTree &t, size_t first, size_t count, float *values, FvError *err) {
    if (count == 0) return FV_OK;
    if (!values) {
        set_message(err, "null argument");
        return FV_ERR_INVALID;
    }
    const std::string problem = fumee_check::decode_leaves(t.fd, t.size, t.tree, first, count, values);
    if (!problem.empty()) {
        set_message(err, problem);
        return FV_ERR_IO;
    }
    return FV_OK;
}

FvStatus copy_tiles(const FvTree &t, int32_t *origins, int32_t *sizes, float *values, FvError *err) {
    if (t.tree.tile_sizes.empty()) return FV_OK;
    if (!origins || !sizes || !values) {
        set_message(err, "null argument");
        return FV_ERR_INVALID;
    }
    copy_out(origins, t.tree.tile_origins);
    copy_out(sizes, t.tree.tile_sizes);
    copy_out(values, t.tree.tile_values);
    return FV_OK;
}

}  // namespace

extern "C" {

FvStatus fv_file_open(const char *path, FvFile **out, FvError *err) {
    if (!path || !out) {
        set_message(err, "null argument");
        return FV_ERR_INVALID;
    }
    *out = nullptr;
    return guarded(err, [&]() -> FvStatus {
        ensure_initialized();
        // OpenVDB's reader trusts every length and count in the file; check the whole
        // layout first so that only consistent files reach it.
        fumee_check::Summary summary;
        const std::string problem = fumee_check::check_vdb_path(path, summary);
        if (!problem.empty()) {
            set_message(err, problem);
            return FV_ERR_IO;
        }
        auto f = std::make_unique<FvFile>();
        f->path = path;
        f->file = std::make_unique<openvdb::io::File>(path);
        f->file->open(/*delayLoad=*/false);
        f->format_version = f->file->fileVersion();
        const openvdb::VersionId lib = f->file->libraryVersion();
        f->library_major = lib.first;
        f->library_minor = lib.second;
        for (auto it = f->file->beginName(); it != f->file->endName(); ++it) {
            const std::string unique = it.gridName();
            f->unique_names.push_back(unique);
            f->meta.push_back(f->file->readGridMetadata(unique));
        }
        if (f->format_version != summary.format_version ||
            f->library_major != summary.library_major || f->library_minor != summary.library_minor ||
            f->meta.size() != summary.grid_count) {
            set_message(err, "the file changed while it was being read");
            return FV_ERR_IO;
        }
        f->size = summary.file_size;
        f->summary = std::move(summary);
        *out = f.release();
        return FV_OK;
    });
}

void fv_file_free(FvFile *file) {
    if (!file) return;
    try {
        if (file->file && file->file->isOpen()) file->file->close();
    } catch (...) {
    }
    delete file;
}

FvStatus fv_file_version(const FvFile *file, uint32_t *format_version, uint32_t *library_major,
                         uint32_t *library_minor, FvError *err) {
    if (FvStatus s = check_file(file, err)) return s;
    if (format_version) *format_version = file->format_version;
    if (library_major) *library_major = file->library_major;
    if (library_minor) *library_minor = file->library_minor;
    return FV_OK;
}

size_t fv_file_grid_count(const FvFile *file) { return file ? file->meta.size() : 0; }

FvStatus fv_file_grid_info(const FvFile *file, size_t index, FvGridInfo *out, FvError *err) {
    if (FvStatus s = check_file(file, err)) return s;
    if (FvStatus s = check_index(file, index, err)) return s;
    if (!out) {
        set_message(err, "null output");
        return FV_ERR_INVALID;
    }
    return guarded(err, [&]() -> FvStatus {
        const openvdb::GridBase &g = *file->meta[index];
        std::memset(out, 0, sizeof(*out));
        copy_string(out->name, FV_NAME_LEN, g.getName());
        copy_string(out->tree_type, FV_NAME_LEN, g.type());
        out->value_type = value_type_of(g);
        out->grid_class = class_of(g);
        out->vec_type = static_cast<FvVecType>(static_cast<int>(g.getVectorType()));
        out->saved_as_half = g.saveFloatAsHalf() ? 1 : 0;
        out->active_voxels = std::numeric_limits<uint64_t>::max();
        if (auto m = g.getMetadata<openvdb::Int64Metadata>(openvdb::GridBase::META_FILE_VOXEL_COUNT))
            out->active_voxels = static_cast<uint64_t>(m->value());
        auto bmin = g.getMetadata<openvdb::Vec3IMetadata>(openvdb::GridBase::META_FILE_BBOX_MIN);
        auto bmax = g.getMetadata<openvdb::Vec3IMetadata>(openvdb::GridBase::META_FILE_BBOX_MAX);
        out->has_bbox = 0;
        if (bmin && bmax) {
            const auto a = bmin->value();
            const auto b = bmax->value();
            if (a.x() <= b.x() && a.y() <= b.y() && a.z() <= b.z()) {
                out->has_bbox = 1;
                for (int i = 0; i < 3; ++i) {
                    out->bbox_min[i] = a[i];
                    out->bbox_max[i] = b[i];
                }
            }
        }
        const openvdb::math::Transform &xf = g.transform();
        copy_string(out->transform_type, sizeof(out->transform_type), xf.mapType());
        out->transform_is_affine = xf.isLinear() ? 1 : 0;
        const openvdb::Vec3d vs = xf.voxelSize();
        for (int i = 0; i < 3; ++i) out->voxel_size[i] = vs[i];
        if (xf.isLinear()) {
            const openvdb::math::Mat4d m = xf.baseMap()->getAffineMap()->getMat4();
            for (int r = 0; r < 4; ++r)
                for (int c = 0; c < 4; ++c) out->index_to_world[4 * r + c] = m(r, c);
        }
        size_t count = 0;
        for (auto it = g.beginMeta(); it != g.endMeta(); ++it) ++count;
        out->metadata_count = count;
        if (const fumee_check::GridLayout *l = layout_of(file, index); l && l->walkable)
            out->leaf_count = static_cast<size_t>(l->leaf_count);
        return FV_OK;
    });
}

FvStatus fv_file_grid_metadata(const FvFile *file, size_t grid_index, size_t meta_index,
                               FvMetadata *out, FvError *err) {
    if (FvStatus s = check_file(file, err)) return s;
    if (FvStatus s = check_index(file, grid_index, err)) return s;
    return guarded(err, [&]() -> FvStatus {
        const openvdb::GridBase &g = *file->meta[grid_index];
        size_t n = 0;
        for (auto it = g.beginMeta(); it != g.endMeta(); ++it, ++n) {
            if (n != meta_index) continue;
            std::memset(out, 0, sizeof(*out));
            copy_string(out->key, FV_NAME_LEN, it->first);
            copy_string(out->type_name, sizeof(out->type_name), it->second->typeName());
            copy_string(out->value, FV_MESSAGE_LEN, it->second->str());
            return FV_OK;
        }
        set_message(err, "metadata index out of range");
        return FV_ERR_NOT_FOUND;
    });
}

FvStatus fv_read_scalar_grid(const FvFile *file, size_t index, FvScalarGrid **out, FvError *err) {
    if (FvStatus s = check_file(file, err)) return s;
    if (FvStatus s = check_index(file, index, err)) return s;
    if (!out) {
        set_message(err, "null output");
        return FV_ERR_INVALID;
    }
    *out = nullptr;
    return guarded(err, [&]() -> FvStatus {
        const FvValueType t = value_type_of(*file->meta[index]);
        if (t != FV_TYPE_FLOAT && t != FV_TYPE_DOUBLE) {
            set_message(err, "grid has value type '" + file->meta[index]->valueType() +
                                 "', not a scalar float or double grid");
            return FV_ERR_WRONG_TYPE;
        }
        auto result = std::make_unique<FvScalarGrid>();
        if (FvStatus s = open_tree(file, index, 1, result->t, err)) return s;
        *out = result.release();
        return FV_OK;
    });
}

void fv_scalar_grid_free(FvScalarGrid *grid) { delete grid; }
float fv_scalar_grid_background(const FvScalarGrid *grid) {
    return grid ? grid->t.tree.background[0] : 0.f;
}
size_t fv_scalar_grid_leaf_count(const FvScalarGrid *grid) { return grid ? leaf_count(grid->t) : 0; }
size_t fv_scalar_grid_tile_count(const FvScalarGrid *grid) {
    return grid ? grid->t.tree.tile_sizes.size() : 0;
}

FvStatus fv_scalar_grid_copy_leaves(const FvScalarGrid *grid, int32_t *origins, uint64_t *masks,
                                    FvError *err) {
    if (!grid) {
        set_message(err, "null argument");
        return FV_ERR_INVALID;
    }
    return copy_leaves(grid->t, origins, masks, err);
}

FvStatus fv_scalar_grid_decode_leaves(const FvScalarGrid *grid, size_t first, size_t count,
                                      float *values, FvError *err) {
    if (!grid) {
        set_message(err, "null argument");
        return FV_ERR_INVALID;
    }
    return decode(grid->t, first, count, values, err);
}

FvStatus fv_scalar_grid_copy_tiles(const FvScalarGrid *grid, int32_t *origins, int32_t *sizes,
                                   float *values, FvError *err) {
    if (!grid) {
        set_message(err, "null argument");
        return FV_ERR_INVALID;
    }
    return copy_tiles(grid->t, origins, sizes, values, err);
}

FvStatus fv_read_vec3_grid(const FvFile *file, size_t index, FvVec3Grid **out, FvError *err) {
    if (FvStatus s = check_file(file, err)) return s;
    if (FvStatus s = check_index(file, index, err)) return s;
    if (!out) {
        set_message(err, "null output");
        return FV_ERR_INVALID;
    }
    *out = nullptr;
    return guarded(err, [&]() -> FvStatus {
        const FvValueType t = value_type_of(*file->meta[index]);
        if (t != FV_TYPE_VEC3F && t != FV_TYPE_VEC3D) {
            set_message(err, "grid has value type '" + file->meta[index]->valueType() +
                                 "', not a vec3s or vec3d grid");
            return FV_ERR_WRONG_TYPE;
        }
        auto result = std::make_unique<FvVec3Grid>();
        if (FvStatus s = open_tree(file, index, 3, result->t, err)) return s;
        *out = result.release();
        return FV_OK;
    });
}

void fv_vec3_grid_free(FvVec3Grid *grid) { delete grid; }
size_t fv_vec3_grid_leaf_count(const FvVec3Grid *grid) { return grid ? leaf_count(grid->t) : 0; }
size_t fv_vec3_grid_tile_count(const FvVec3Grid *grid) {
    return grid ? grid->t.tree.tile_sizes.size() : 0;
}
void fv_vec3_grid_background(const FvVec3Grid *grid, float *xyz) {
    if (!grid || !xyz) return;
    for (int i = 0; i < 3; ++i) xyz[i] = grid->t.tree.background[i];
}

FvStatus fv_vec3_grid_copy_leaves(const FvVec3Grid *grid, int32_t *origins, uint64_t *masks,
                                  FvError *err) {
    if (!grid) {
        set_message(err, "null argument");
        return FV_ERR_INVALID;
    }
    return copy_leaves(grid->t, origins, masks, err);
}

FvStatus fv_vec3_grid_decode_leaves(const FvVec3Grid *grid, size_t first, size_t count, float *values,
                                    FvError *err) {
    if (!grid) {
        set_message(err, "null argument");
        return FV_ERR_INVALID;
    }
    return decode(grid->t, first, count, values, err);
}

FvStatus fv_vec3_grid_copy_tiles(const FvVec3Grid *grid, int32_t *origins, int32_t *sizes, float *values,
                                 FvError *err) {
    if (!grid) {
        set_message(err, "null argument");
        return FV_ERR_INVALID;
    }
    return copy_tiles(grid->t, origins, sizes, values, err);
}

FvStatus fv_reference_read(const FvFile *file, size_t index, FvReferenceGrid **out, FvError *err) {
    if (FvStatus s = check_file(file, err)) return s;
    if (FvStatus s = check_index(file, index, err)) return s;
    if (!out) {
        set_message(err, "null output");
        return FV_ERR_INVALID;
    }
    *out = nullptr;
    return guarded(err, [&]() -> FvStatus {
        // OpenVDB trusts the leaf buffers: walk them first, as fumee's reader does.
        FvTree checked;
        const FvValueType t = value_type_of(*file->meta[index]);
        const uint32_t comps = (t == FV_TYPE_VEC3F || t == FV_TYPE_VEC3D) ? 3 : 1;
        if (FvStatus s = open_tree(file, index, comps, checked, err)) return s;
        openvdb::GridBase::Ptr base = read_grid(file, index);
        auto result = std::make_unique<FvReferenceGrid>();
        result->mem_usage = base->memUsage();
        using V = openvdb::Vec3f;
        if (auto g = openvdb::gridPtrCast<openvdb::FloatGrid>(base)) {
            copy_sparse(g->tree(), result->data, [](float v) { return V(v, 0, 0); });
        } else if (auto g = openvdb::gridPtrCast<openvdb::DoubleGrid>(base)) {
            copy_sparse(g->tree(), result->data,
                        [](double v) { return V(static_cast<float>(v), 0, 0); });
        } else if (auto g = openvdb::gridPtrCast<openvdb::Vec3SGrid>(base)) {
            result->comps = 3;
            copy_sparse(g->tree(), result->data, [](const V &v) { return v; });
        } else if (auto g = openvdb::gridPtrCast<openvdb::Vec3DGrid>(base)) {
            result->comps = 3;
            copy_sparse(g->tree(), result->data, [](const openvdb::Vec3d &v) { return V(v); });
        } else {
            set_message(err, "grid has value type '" + base->valueType() +
                                 "', not a float, double, vec3s or vec3d grid");
            return FV_ERR_WRONG_TYPE;
        }
        *out = result.release();
        return FV_OK;
    });
}

void fv_reference_free(FvReferenceGrid *grid) { delete grid; }

void fv_reference_info(const FvReferenceGrid *grid, FvReferenceInfo *out) {
    if (!grid || !out) return;
    out->comps = grid->comps;
    out->leaf_count = grid->data.leaf_origins.size() / 3;
    out->tile_count = grid->data.tile_sizes.size();
    out->mem_usage = grid->mem_usage;
    for (int i = 0; i < 3; ++i) out->background[i] = grid->data.background[i];
}

FvStatus fv_reference_copy(const FvReferenceGrid *grid, int32_t *origins, float *values,
                           uint64_t *masks, int32_t *tile_origins, int32_t *tile_sizes,
                           float *tile_values, FvError *err) {
    if (!grid) {
        set_message(err, "null argument");
        return FV_ERR_INVALID;
    }
    const auto &d = grid->data;
    const size_t n = d.leaf_origins.size() / 3, t = d.tile_sizes.size();
    if ((n && (!origins || !values || !masks)) || (t && (!tile_origins || !tile_sizes || !tile_values))) {
        set_message(err, "null argument");
        return FV_ERR_INVALID;
    }
    const uint32_t c = grid->comps;
    copy_out(origins, d.leaf_origins);
    copy_out(masks, d.leaf_masks);
    for (size_t i = 0; i < d.leaf_values.size(); ++i)
        for (uint32_t k = 0; k < c; ++k) values[c * i + k] = d.leaf_values[i][k];
    copy_out(tile_origins, d.tile_origins);
    copy_out(tile_sizes, d.tile_sizes);
    for (size_t i = 0; i < t; ++i)
        for (uint32_t k = 0; k < c; ++k) tile_values[c * i + k] = d.tile_values[i][k];
    return FV_OK;
}

FvStatus fv_openvdb_plain_read(const char *path, uint64_t *mem_usage, uint64_t *active_voxels,
                               FvError *err) {
    if (!path) {
        set_message(err, "null argument");
        return FV_ERR_INVALID;
    }
    return guarded(err, [&]() -> FvStatus {
        ensure_initialized();
        openvdb::io::File file(path);
        file.open(/*delayLoad=*/false);
        openvdb::GridPtrVecPtr grids = file.getGrids();
        file.close();
        uint64_t mem = 0, active = 0;
        for (const auto &g : *grids) {
            mem += g->memUsage();
            active += g->activeVoxelCount();
        }
        if (mem_usage) *mem_usage = mem;
        if (active_voxels) *active_voxels = active;
        return FV_OK;
    });
}

FvStatus fv_write_float_grids(const char *path, const FvFloatGridDesc *grids, size_t count,
                              FvError *err) {
    if (!path || (!grids && count > 0)) {
        set_message(err, "null argument");
        return FV_ERR_INVALID;
    }
    return guarded(err, [&]() -> FvStatus {
        ensure_initialized();
        openvdb::GridPtrVec out;
        for (size_t g = 0; g < count; ++g) {
            const FvFloatGridDesc &d = grids[g];
            const double *m = d.index_to_world;
            if (m[3] != 0.0 || m[7] != 0.0 || m[11] != 0.0 || m[15] != 1.0) {
                set_message(err, std::string("grid '") + (d.name ? d.name : "") +
                                     "': index_to_world is not affine (last column must be 0,0,0,1)");
                return FV_ERR_INVALID;
            }
            openvdb::math::Mat4d mat(m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7], m[8], m[9], m[10],
                                     m[11], m[12], m[13], m[14], m[15]);
            auto grid = openvdb::FloatGrid::create(d.background);
            grid->setName(d.name ? d.name : "density");
            switch (d.grid_class) {
            case FV_CLASS_FOG_VOLUME: grid->setGridClass(openvdb::GRID_FOG_VOLUME); break;
            case FV_CLASS_LEVEL_SET: grid->setGridClass(openvdb::GRID_LEVEL_SET); break;
            case FV_CLASS_STAGGERED: grid->setGridClass(openvdb::GRID_STAGGERED); break;
            default: grid->setGridClass(openvdb::GRID_UNKNOWN); break;
            }
            grid->setTransform(openvdb::math::Transform::createLinearTransform(mat));
            grid->setSaveFloatAsHalf(d.save_as_half != 0);
            for (size_t t = 0; t < d.tile_count; ++t) {
                const int32_t *a = d.tile_min + 3 * t;
                const int32_t *b = d.tile_max + 3 * t;
                grid->tree().sparseFill(openvdb::CoordBBox(openvdb::Coord(a[0], a[1], a[2]),
                                                           openvdb::Coord(b[0], b[1], b[2])),
                                        d.tile_values[t], true);
            }
            auto acc = grid->getAccessor();
            for (size_t v = 0; v < d.voxel_count; ++v) {
                const int32_t *c = d.voxel_ijk + 3 * v;
                acc.setValue(openvdb::Coord(c[0], c[1], c[2]), d.voxel_values[v]);
            }
            out.push_back(grid);
        }
        openvdb::io::File file(path);
        uint32_t compression = openvdb::io::COMPRESS_ACTIVE_MASK;
        if (openvdb::io::Archive::hasBloscCompression()) compression |= openvdb::io::COMPRESS_BLOSC;
        else compression |= openvdb::io::COMPRESS_ZIP;
        file.setCompression(compression);
        file.write(out);
        file.close();
        return FV_OK;
    });
}

}  // extern "C"
