/*
 * fumee_vdb.h: the plain C API of fumee's shim over the system OpenVDB library.
 *
 * Every function returns an FvStatus: FV_OK (0) on success, otherwise an error
 * code, with a human-readable message written into the caller's FvError. No C++
 * exception ever leaves the shim. Objects are opaque handles freed by their
 * matching *_free function (free functions accept NULL).
 *
 * Matrices are 4x4, row-major, in OpenVDB's row-vector convention:
 * world = [i j k 1] * M, so the translation is in the last row.
 */
#ifndef FUMEE_VDB_H
#define FUMEE_VDB_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef enum FvStatus {
    FV_OK = 0,
    FV_ERR_IO = 1,          /* missing, unreadable, not a VDB, truncated or corrupt */
    FV_ERR_NOT_FOUND = 2,   /* grid index out of range */
    FV_ERR_WRONG_TYPE = 3,  /* grid value type does not match the request */
    FV_ERR_INVALID = 4,     /* invalid arguments (NULL, bad sizes) */
    FV_ERR_INTERNAL = 5     /* any other exception inside OpenVDB */
} FvStatus;

#define FV_MESSAGE_LEN 1024
#define FV_NAME_LEN 256

typedef struct FvError {
    char message[FV_MESSAGE_LEN];
} FvError;

typedef enum FvValueType {
    FV_TYPE_FLOAT = 0,
    FV_TYPE_DOUBLE = 1,
    FV_TYPE_INT32 = 2,
    FV_TYPE_INT64 = 3,
    FV_TYPE_VEC3F = 4,
    FV_TYPE_VEC3D = 5,
    FV_TYPE_VEC3I = 6,
    FV_TYPE_BOOL = 7,
    FV_TYPE_MASK = 8,
    FV_TYPE_POINTS = 9,
    FV_TYPE_OTHER = 10
} FvValueType;

typedef enum FvGridClass {
    FV_CLASS_UNKNOWN = 0,
    FV_CLASS_FOG_VOLUME = 1,
    FV_CLASS_LEVEL_SET = 2,
    FV_CLASS_STAGGERED = 3
} FvGridClass;

/* Vector grids: how the vector transforms (OpenVDB's VecType). */
typedef enum FvVecType {
    FV_VEC_INVARIANT = 0,
    FV_VEC_COVARIANT = 1,
    FV_VEC_COVARIANT_NORMALIZE = 2,
    FV_VEC_CONTRAVARIANT_RELATIVE = 3,
    FV_VEC_CONTRAVARIANT_ABSOLUTE = 4
} FvVecType;

/* What one grid of a file is, read from its descriptor and metadata only. */
typedef struct FvGridInfo {
    char name[FV_NAME_LEN];        /* the grid's name as stored (may repeat in a file) */
    char tree_type[FV_NAME_LEN];   /* e.g. "Tree_float_5_4_3" */
    FvValueType value_type;
    FvGridClass grid_class;
    FvVecType vec_type;
    int saved_as_half;             /* 1 if values are stored as IEEE half on disk */
    uint64_t active_voxels;        /* from file_voxel_count metadata, -1 if absent */
    int has_bbox;                  /* 0 for an empty grid */
    int32_t bbox_min[3];           /* inclusive active index bounding box */
    int32_t bbox_max[3];
    int transform_is_affine;       /* 0 e.g. for a frustum transform */
    char transform_type[64];       /* OpenVDB map type name */
    double index_to_world[16];     /* valid when transform_is_affine */
    double voxel_size[3];          /* world length of the index axes at the origin */
    size_t metadata_count;
    size_t leaf_count;             /* leaves (8^3 bricks) the open's structural check found in
                                      the grid's tree; 0 for a tree fumee does not walk */
} FvGridInfo;

/* One metadata entry, rendered as text. */
typedef struct FvMetadata {
    char key[FV_NAME_LEN];
    char type_name[64];
    char value[FV_MESSAGE_LEN];
} FvMetadata;

typedef struct FvFile FvFile;
typedef struct FvScalarGrid FvScalarGrid;
typedef struct FvVec3Grid FvVec3Grid;

/* ---- files ---- */

/* Opens a .vdb file and reads the descriptors and metadata of all its grids. */
FvStatus fv_file_open(const char *path, FvFile **out, FvError *err);
void fv_file_free(FvFile *file);
/* The file format version (e.g. 224) and the library version that wrote it. */
FvStatus fv_file_version(const FvFile *file, uint32_t *format_version,
                         uint32_t *library_major, uint32_t *library_minor, FvError *err);
size_t fv_file_grid_count(const FvFile *file);
FvStatus fv_file_grid_info(const FvFile *file, size_t index, FvGridInfo *out, FvError *err);
FvStatus fv_file_grid_metadata(const FvFile *file, size_t grid_index, size_t meta_index,
                               FvMetadata *out, FvError *err);

/* ---- sparse scalar grids (float, double converted to float, half read as float) ----
 * A grid is handed over as its leaf nodes (8^3 bricks: origin, an active mask of 512 bits
 * as 8 words, and 512 values in OpenVDB's x-major order offset = (x*8 + y)*8 + z), plus its
 * active tiles (origin, edge length in voxels, value).
 *
 * fv_read_scalar_grid walks the grid's topology in the file (checked when it was opened)
 * and decodes its tiles; the leaf values are decoded from the file on request by
 * fv_scalar_grid_decode_leaves, as OpenVDB's reader would (inactive values restored, half
 * and double converted to float), for any range of leaves. Decoding reads the file with
 * pread only: several threads may decode disjoint ranges of one grid at the same time.
 */
FvStatus fv_read_scalar_grid(const FvFile *file, size_t index, FvScalarGrid **out, FvError *err);
void fv_scalar_grid_free(FvScalarGrid *grid);
float fv_scalar_grid_background(const FvScalarGrid *grid);
size_t fv_scalar_grid_leaf_count(const FvScalarGrid *grid);
size_t fv_scalar_grid_tile_count(const FvScalarGrid *grid);
/* origins: 3*leaf_count, masks: 8*leaf_count. */
FvStatus fv_scalar_grid_copy_leaves(const FvScalarGrid *grid, int32_t *origins, uint64_t *masks,
                                    FvError *err);
/* values: 512*count, the values of leaves first .. first+count-1. Fails (FV_ERR_IO, with the
 * leaf and its file offset) on a block that does not decompress to the size its leaf needs. */
FvStatus fv_scalar_grid_decode_leaves(const FvScalarGrid *grid, size_t first, size_t count,
                                      float *values, FvError *err);
/* origins: 3*tile_count, sizes: tile_count, values: tile_count. */
FvStatus fv_scalar_grid_copy_tiles(const FvScalarGrid *grid, int32_t *origins, int32_t *sizes,
                                   float *values, FvError *err);

/* ---- sparse vec3 grids (vec3s, vec3d converted to float), as the scalar grids ---- */
FvStatus fv_read_vec3_grid(const FvFile *file, size_t index, FvVec3Grid **out, FvError *err);
void fv_vec3_grid_free(FvVec3Grid *grid);
size_t fv_vec3_grid_leaf_count(const FvVec3Grid *grid);
size_t fv_vec3_grid_tile_count(const FvVec3Grid *grid);
void fv_vec3_grid_background(const FvVec3Grid *grid, float *xyz);
/* origins: 3*n, masks: 8*n. */
FvStatus fv_vec3_grid_copy_leaves(const FvVec3Grid *grid, int32_t *origins, uint64_t *masks,
                                  FvError *err);
/* values: 3*512*count (xyz interleaved per voxel). */
FvStatus fv_vec3_grid_decode_leaves(const FvVec3Grid *grid, size_t first, size_t count,
                                    float *values, FvError *err);
/* origins: 3*n, sizes: n, values: 3*n. */
FvStatus fv_vec3_grid_copy_tiles(const FvVec3Grid *grid, int32_t *origins, int32_t *sizes,
                                 float *values, FvError *err);

/* ---- OpenVDB's own reader, for comparison ---- */
typedef struct FvReferenceGrid FvReferenceGrid;
typedef struct FvReferenceInfo {
    uint32_t comps;       /* 1 for float and double grids, 3 for vec3s and vec3d */
    size_t leaf_count;
    size_t tile_count;
    uint64_t mem_usage;   /* the grid's memUsage() in OpenVDB, bytes */
    float background[3];
} FvReferenceInfo;
/* Reads grid `index` with OpenVDB's io::File::readGrid and copies it out as above. */
FvStatus fv_reference_read(const FvFile *file, size_t index, FvReferenceGrid **out, FvError *err);
void fv_reference_free(FvReferenceGrid *grid);
void fv_reference_info(const FvReferenceGrid *grid, FvReferenceInfo *out);
/* origins 3*n, values comps*512*n, masks 8*n, tile_origins 3*t, tile_sizes t, tile_values comps*t. */
FvStatus fv_reference_copy(const FvReferenceGrid *grid, int32_t *origins, float *values,
                           uint64_t *masks, int32_t *tile_origins, int32_t *tile_sizes,
                           float *tile_values, FvError *err);
/* A plain OpenVDB read of a whole file (io::File open, getGrids, close; none of fumee's
 * checks): the grids' total memUsage() and active voxel count. For timing. */
FvStatus fv_openvdb_plain_read(const char *path, uint64_t *mem_usage, uint64_t *active_voxels,
                               FvError *err);

/* ---- writing float grids ---- */
typedef struct FvFloatGridDesc {
    const char *name;
    FvGridClass grid_class;
    float background;
    double index_to_world[16];   /* must be affine: last column (0,0,0,1) */
    int save_as_half;
    size_t voxel_count;          /* active voxels set individually */
    const int32_t *voxel_ijk;    /* 3*voxel_count */
    const float *voxel_values;   /* voxel_count */
    size_t tile_count;           /* active constant boxes filled as sparse tiles */
    const int32_t *tile_min;     /* 3*tile_count, inclusive */
    const int32_t *tile_max;     /* 3*tile_count, inclusive */
    const float *tile_values;    /* tile_count */
} FvFloatGridDesc;

/* Writes the grids to path (overwriting it), Blosc-compressed if available. */
FvStatus fv_write_float_grids(const char *path, const FvFloatGridDesc *grids, size_t count,
                              FvError *err);

#ifdef __cplusplus
}
#endif

#endif
