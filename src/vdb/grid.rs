//! What a VDB file says about its grids (value type, class, transform, metadata), the
//! sparse voxels of a grid read, and a float grid to write.

use std::fmt;

/// The value type of a grid, as OpenVDB names it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ValueType {
    Float,
    Double,
    Int32,
    Int64,
    Vec3f,
    Vec3d,
    Vec3i,
    Bool,
    Mask,
    Points,
    Other,
}

impl ValueType {
    /// True for the types `read_scalar_grid` accepts.
    pub fn is_scalar(self) -> bool {
        matches!(self, ValueType::Float | ValueType::Double)
    }
    /// True for the types `read_vec3_grid` accepts.
    pub fn is_vec3(self) -> bool {
        matches!(self, ValueType::Vec3f | ValueType::Vec3d)
    }
}

impl fmt::Display for ValueType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            ValueType::Float => "float",
            ValueType::Double => "double",
            ValueType::Int32 => "int32",
            ValueType::Int64 => "int64",
            ValueType::Vec3f => "vec3s",
            ValueType::Vec3d => "vec3d",
            ValueType::Vec3i => "vec3i",
            ValueType::Bool => "bool",
            ValueType::Mask => "mask",
            ValueType::Points => "points",
            ValueType::Other => "other",
        })
    }
}

/// OpenVDB's grid class.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum GridClass {
    Unknown,
    FogVolume,
    LevelSet,
    /// A MAC grid: vector component c lives on the face at -½ along axis c.
    Staggered,
}

impl fmt::Display for GridClass {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            GridClass::Unknown => "unknown",
            GridClass::FogVolume => "fog volume",
            GridClass::LevelSet => "level set",
            GridClass::Staggered => "staggered",
        })
    }
}

/// The index-to-world map of a grid.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub enum GridTransform {
    /// `world = [i j k 1] · M` (OpenVDB's row-vector convention: `M[3]` is the translation).
    Affine { index_to_world: [[f64; 4]; 4] },
    /// A map that is not affine (e.g. a frustum); fumee cannot render it.
    NonAffine { map_type: String },
}

/// One metadata entry of a grid, rendered as text.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Metadata {
    pub key: String,
    pub type_name: String,
    pub value: String,
}

/// What a grid is, read from the file's descriptors without reading its voxels.
#[derive(Clone, Debug, serde::Serialize)]
pub struct GridDescriptor {
    /// Position in the file's grid list (OpenVDB's name order).
    pub index: usize,
    /// The stored name; several grids of a file may share it.
    pub name: String,
    /// A name unique in the file: `name`, or `name[k]` for the k-th repeat.
    pub unique_name: String,
    pub tree_type: String,
    pub value_type: ValueType,
    pub grid_class: GridClass,
    pub saved_as_half: bool,
    /// From the file's `file_voxel_count` metadata (absent in old files).
    pub active_voxels: Option<u64>,
    /// Leaves (8³ bricks) the open's structural check found in the grid's tree; `None`
    /// when it has none or fumee does not walk its tree (not a standard 5-4-3 tree).
    pub leaf_count: Option<u64>,
    /// Inclusive active index bounds from the file's metadata; `None` when empty or absent.
    pub bbox_index: Option<([i32; 3], [i32; 3])>,
    pub transform: GridTransform,
    /// World length of one step along each index axis.
    pub voxel_size: [f64; 3],
    pub metadata: Vec<Metadata>,
}

/// A sparse grid as OpenVDB holds it: leaf bricks and active constant tiles.
#[derive(Clone, Debug)]
pub struct SparseData<T> {
    pub background: T,
    /// Index coordinate of each leaf's (0,0,0) voxel; multiples of 8.
    pub leaf_origins: Vec<[i32; 3]>,
    /// 512 values per leaf, voxel (x,y,z) of the leaf at `(x*8 + y)*8 + z`.
    pub leaf_values: Vec<T>,
    /// Active mask per leaf: bit `n` of the 512 is word `n/64`, bit `n%64`.
    pub leaf_masks: Vec<[u64; 8]>,
    /// Active constant tiles: (min corner, edge length in voxels, value).
    pub tiles: Vec<([i32; 3], i32, T)>,
}

/// A float grid to write, for tests and for generating `volumes/`.
#[derive(Clone, Debug)]
pub struct FloatGridSpec {
    pub name: String,
    pub grid_class: GridClass,
    pub background: f32,
    /// Row-vector convention, as in [`GridTransform::Affine`].
    pub index_to_world: [[f64; 4]; 4],
    pub save_as_half: bool,
    /// Active voxels set one by one.
    pub voxels: Vec<([i32; 3], f32)>,
    /// Active constant boxes (inclusive min, inclusive max, value), stored as tiles where aligned.
    pub boxes: Vec<([i32; 3], [i32; 3], f32)>,
}

impl FloatGridSpec {
    /// An empty fog-volume grid with a uniform voxel size and a translation.
    pub fn fog(name: &str, voxel_size: f64, translation: [f64; 3]) -> Self {
        Self {
            name: name.to_string(),
            grid_class: GridClass::FogVolume,
            background: 0.0,
            index_to_world: [
                [voxel_size, 0.0, 0.0, 0.0],
                [0.0, voxel_size, 0.0, 0.0],
                [0.0, 0.0, voxel_size, 0.0],
                [translation[0], translation[1], translation[2], 1.0],
            ],
            save_as_half: false,
            voxels: Vec::new(),
            boxes: Vec::new(),
        }
    }
}
