//! Reading and writing OpenVDB files through the C++ shim in `wrapper/`.
//!
//! This module holds the only `unsafe` code of fumee: the bindgen bindings of
//! `wrapper/fumee_vdb.h` and the safe API over them. Nothing outside it knows
//! that OpenVDB exists. Every error names the file, and the grid when there is one.
//!
//! Grids are handed over sparsely, as OpenVDB stores them: 8³ leaf nodes
//! ("bricks", 512 values each plus an active mask) and active constant tiles.

mod ffi;

use std::ffi::{CStr, CString};
use std::fmt;
use std::path::{Path, PathBuf};
use std::ptr::NonNull;

/// Why reading or writing a VDB file failed. Each message names the file.
#[derive(Debug, thiserror::Error)]
pub enum VdbError {
    /// Missing, unreadable, not a VDB, truncated or corrupt.
    #[error("{path}: {message}")]
    Io { path: String, message: String },
    /// No grid of that name; lists the names that are there.
    #[error("{path}: no grid named '{name}' (grids in the file: {available})")]
    GridNotFound {
        path: String,
        name: String,
        available: String,
    },
    /// The grid exists but holds another value type than requested.
    #[error("{path}: grid '{grid}' holds {found} values, but {expected} was requested")]
    WrongType {
        path: String,
        grid: String,
        found: String,
        expected: String,
    },
    /// The grid exists but cannot be used as asked (non-affine transform, ...).
    #[error("{path}: grid '{grid}': {message}")]
    Grid {
        path: String,
        grid: String,
        message: String,
    },
}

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

/// An open `.vdb` file with the descriptors of all its grids.
pub struct VdbFile {
    path: PathBuf,
    handle: NonNull<ffi::FvFile>,
    format_version: u32,
    library_version: (u32, u32),
    grids: Vec<GridDescriptor>,
}

// SAFETY: the shim's file object is only read after opening; grid reads are
// serialised by a mutex inside the shim (io::File is not thread safe).
unsafe impl Send for VdbFile {}
unsafe impl Sync for VdbFile {}

impl Drop for VdbFile {
    fn drop(&mut self) {
        // SAFETY: the handle came from fv_file_open and is freed once.
        unsafe { ffi::fv_file_free(self.handle.as_ptr()) }
    }
}

fn message_of(err: &ffi::FvError) -> String {
    // SAFETY: the shim always writes a NUL-terminated string (snprintf); a zeroed buffer is "".
    let raw = unsafe { CStr::from_ptr(err.message.as_ptr()) };
    raw.to_string_lossy().into_owned()
}

fn text_of(buf: &[std::os::raw::c_char]) -> String {
    let bytes: Vec<u8> = buf
        .iter()
        .take_while(|&&c| c != 0)
        .map(|&c| c as u8)
        .collect();
    String::from_utf8_lossy(&bytes).into_owned()
}

fn path_string(path: &Path) -> String {
    path.display().to_string()
}

fn new_error() -> ffi::FvError {
    ffi::FvError {
        message: [0; ffi::FV_MESSAGE_LEN as usize],
    }
}

impl VdbFile {
    /// Opens a VDB file and reads every grid's descriptor and metadata (not its voxels).
    ///
    /// Refuses anything but a non-empty regular file, and any file whose layout is
    /// not consistent from its header to its last byte (the shim checks every
    /// length, count, offset and compressed block against the file's size before
    /// OpenVDB reads it).
    pub fn open(path: impl AsRef<Path>) -> Result<Self, VdbError> {
        let path = path.as_ref().to_path_buf();
        let p = path_string(&path);
        let io = |message: String| VdbError::Io {
            path: p.clone(),
            message,
        };
        // Only a regular file can be read to its end: opening a FIFO would block.
        let meta = std::fs::metadata(&path).map_err(|e| {
            io(if e.kind() == std::io::ErrorKind::NotFound {
                "no such file".into()
            } else {
                format!("cannot open: {e}")
            })
        })?;
        if meta.is_dir() {
            return Err(io("is a directory, not a .vdb file".into()));
        }
        if !meta.is_file() {
            return Err(io("not a regular file (a FIFO, socket or device)".into()));
        }
        if meta.len() == 0 {
            return Err(io("empty file (0 bytes)".into()));
        }
        let c_path = CString::new(path.as_os_str().as_encoded_bytes())
            .map_err(|_| io("path contains a NUL byte".into()))?;
        let mut err = new_error();
        let mut raw: *mut ffi::FvFile = std::ptr::null_mut();
        // SAFETY: valid C string, valid out pointers.
        let status = unsafe { ffi::fv_file_open(c_path.as_ptr(), &mut raw, &mut err) };
        if status != ffi::FvStatus::FV_OK {
            let size = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
            return Err(io(format!(
                "cannot read as OpenVDB ({size} bytes; truncated or corrupt?): {}",
                message_of(&err)
            )));
        }
        let handle = NonNull::new(raw).ok_or_else(|| io("shim returned no file".into()))?;
        let mut file = VdbFile {
            path,
            handle,
            format_version: 0,
            library_version: (0, 0),
            grids: Vec::new(),
        };
        let (mut fv, mut maj, mut min) = (0u32, 0u32, 0u32);
        // SAFETY: handle is valid; out pointers are valid.
        unsafe {
            ffi::fv_file_version(file.handle.as_ptr(), &mut fv, &mut maj, &mut min, &mut err)
        };
        file.format_version = fv;
        file.library_version = (maj, min);
        // SAFETY: handle is valid.
        let count = unsafe { ffi::fv_file_grid_count(file.handle.as_ptr()) };
        let mut seen: Vec<String> = Vec::new();
        for index in 0..count {
            let d = file.read_descriptor(index, &seen)?;
            seen.push(d.name.clone());
            file.grids.push(d);
        }
        Ok(file)
    }

    fn read_descriptor(&self, index: usize, seen: &[String]) -> Result<GridDescriptor, VdbError> {
        let mut err = new_error();
        let mut info: ffi::FvGridInfo = ffi::FvGridInfo::default();
        // SAFETY: handle valid, index < count, info is a valid out struct.
        let status =
            unsafe { ffi::fv_file_grid_info(self.handle.as_ptr(), index, &mut info, &mut err) };
        if status != ffi::FvStatus::FV_OK {
            return Err(VdbError::Io {
                path: self.path_string(),
                message: format!("grid #{index}: {}", message_of(&err)),
            });
        }
        let name = text_of(&info.name);
        let repeats = seen.iter().filter(|n| **n == name).count();
        let unique_name = if repeats == 0 {
            name.clone()
        } else {
            format!("{name}[{repeats}]")
        };
        let mut metadata = Vec::with_capacity(info.metadata_count);
        for m in 0..info.metadata_count {
            let mut meta = ffi::FvMetadata::default();
            // SAFETY: valid handle and indices; meta is a valid out struct.
            let s = unsafe {
                ffi::fv_file_grid_metadata(self.handle.as_ptr(), index, m, &mut meta, &mut err)
            };
            if s == ffi::FvStatus::FV_OK {
                metadata.push(Metadata {
                    key: text_of(&meta.key),
                    type_name: text_of(&meta.type_name),
                    value: text_of(&meta.value),
                });
            }
        }
        use ffi::FvValueType as V;
        let value_type = match info.value_type {
            V::FV_TYPE_FLOAT => ValueType::Float,
            V::FV_TYPE_DOUBLE => ValueType::Double,
            V::FV_TYPE_INT32 => ValueType::Int32,
            V::FV_TYPE_INT64 => ValueType::Int64,
            V::FV_TYPE_VEC3F => ValueType::Vec3f,
            V::FV_TYPE_VEC3D => ValueType::Vec3d,
            V::FV_TYPE_VEC3I => ValueType::Vec3i,
            V::FV_TYPE_BOOL => ValueType::Bool,
            V::FV_TYPE_MASK => ValueType::Mask,
            V::FV_TYPE_POINTS => ValueType::Points,
            V::FV_TYPE_OTHER => ValueType::Other,
        };
        use ffi::FvGridClass as C;
        let grid_class = match info.grid_class {
            C::FV_CLASS_FOG_VOLUME => GridClass::FogVolume,
            C::FV_CLASS_LEVEL_SET => GridClass::LevelSet,
            C::FV_CLASS_STAGGERED => GridClass::Staggered,
            C::FV_CLASS_UNKNOWN => GridClass::Unknown,
        };
        let transform = if info.transform_is_affine != 0 {
            let m = info.index_to_world;
            let mut rows = [[0.0; 4]; 4];
            for (r, row) in rows.iter_mut().enumerate() {
                row.copy_from_slice(&m[4 * r..4 * r + 4]);
            }
            GridTransform::Affine {
                index_to_world: rows,
            }
        } else {
            GridTransform::NonAffine {
                map_type: text_of(&info.transform_type),
            }
        };
        Ok(GridDescriptor {
            index,
            name,
            unique_name,
            tree_type: text_of(&info.tree_type),
            value_type,
            grid_class,
            saved_as_half: info.saved_as_half != 0,
            active_voxels: (info.active_voxels != u64::MAX).then_some(info.active_voxels),
            bbox_index: (info.has_bbox != 0).then_some((info.bbox_min, info.bbox_max)),
            transform,
            voxel_size: info.voxel_size,
            metadata,
        })
    }

    fn path_string(&self) -> String {
        path_string(&self.path)
    }

    /// The file's path as given to [`VdbFile::open`].
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The file format version (e.g. 224) and the library version (major, minor) that wrote it.
    pub fn version(&self) -> (u32, (u32, u32)) {
        (self.format_version, self.library_version)
    }

    /// Descriptors of every grid in the file.
    pub fn grids(&self) -> &[GridDescriptor] {
        &self.grids
    }

    /// The grid with this name (`name[k]` selects the k-th repeat of a duplicated name).
    pub fn find_grid(&self, name: &str) -> Result<&GridDescriptor, VdbError> {
        self.grids
            .iter()
            .find(|g| g.unique_name == name)
            .or_else(|| self.grids.iter().find(|g| g.name == name))
            .ok_or_else(|| VdbError::GridNotFound {
                path: self.path_string(),
                name: name.to_string(),
                available: if self.grids.is_empty() {
                    "none, the file has no grids".to_string()
                } else {
                    self.grids
                        .iter()
                        .map(|g| format!("{} ({})", g.unique_name, g.value_type))
                        .collect::<Vec<_>>()
                        .join(", ")
                },
            })
    }

    fn wrong_type(&self, d: &GridDescriptor, expected: &str) -> VdbError {
        VdbError::WrongType {
            path: self.path_string(),
            grid: d.unique_name.clone(),
            found: d.value_type.to_string(),
            expected: expected.to_string(),
        }
    }

    /// An error reading a grid's voxels: names the file size, since the usual cause is truncation.
    fn read_error(&self, d: &GridDescriptor, err: &ffi::FvError) -> VdbError {
        let size = std::fs::metadata(&self.path).map(|m| m.len()).unwrap_or(0);
        self.grid_error(
            d,
            format!(
                "cannot read voxels (file of {size} bytes truncated or corrupt?): {}",
                message_of(err)
            ),
        )
    }

    fn grid_error(&self, d: &GridDescriptor, message: String) -> VdbError {
        VdbError::Grid {
            path: self.path_string(),
            grid: d.unique_name.clone(),
            message,
        }
    }

    /// Reads a float or double grid (half on disk arrives as float) as leaves and tiles.
    pub fn read_scalar_grid(&self, name: &str) -> Result<SparseData<f32>, VdbError> {
        let d = self.find_grid(name)?;
        if !d.value_type.is_scalar() {
            return Err(self.wrong_type(d, "scalar (float or double)"));
        }
        let mut err = new_error();
        let mut raw: *mut ffi::FvScalarGrid = std::ptr::null_mut();
        // SAFETY: valid handle and index; raw is a valid out pointer.
        let status =
            unsafe { ffi::fv_read_scalar_grid(self.handle.as_ptr(), d.index, &mut raw, &mut err) };
        if status != ffi::FvStatus::FV_OK || raw.is_null() {
            return Err(self.read_error(d, &err));
        }
        struct Guard(*mut ffi::FvScalarGrid);
        impl Drop for Guard {
            fn drop(&mut self) {
                // SAFETY: pointer from fv_read_scalar_grid, freed once.
                unsafe { ffi::fv_scalar_grid_free(self.0) }
            }
        }
        let guard = Guard(raw);
        // SAFETY: guard.0 is a valid grid until the guard drops.
        let (n, t, background) = unsafe {
            (
                ffi::fv_scalar_grid_leaf_count(guard.0),
                ffi::fv_scalar_grid_tile_count(guard.0),
                ffi::fv_scalar_grid_background(guard.0),
            )
        };
        let mut origins = vec![0i32; 3 * n];
        let mut values = vec![0f32; 512 * n];
        let mut masks = vec![0u64; 8 * n];
        let mut tile_origins = vec![0i32; 3 * t];
        let mut tile_sizes = vec![0i32; t];
        let mut tile_values = vec![0f32; t];
        // SAFETY: buffers have the sizes the header documents.
        let ok = unsafe {
            ffi::fv_scalar_grid_copy_leaves(
                guard.0,
                origins.as_mut_ptr(),
                values.as_mut_ptr(),
                masks.as_mut_ptr(),
                &mut err,
            ) == ffi::FvStatus::FV_OK
                && ffi::fv_scalar_grid_copy_tiles(
                    guard.0,
                    tile_origins.as_mut_ptr(),
                    tile_sizes.as_mut_ptr(),
                    tile_values.as_mut_ptr(),
                    &mut err,
                ) == ffi::FvStatus::FV_OK
        };
        if !ok {
            return Err(self.grid_error(d, format!("cannot copy voxels: {}", message_of(&err))));
        }
        Ok(SparseData {
            background,
            leaf_origins: origins
                .chunks_exact(3)
                .map(|c| [c[0], c[1], c[2]])
                .collect(),
            leaf_values: values,
            leaf_masks: masks
                .chunks_exact(8)
                .map(|c| c.try_into().expect("8 words"))
                .collect(),
            tiles: (0..t)
                .map(|i| {
                    (
                        [
                            tile_origins[3 * i],
                            tile_origins[3 * i + 1],
                            tile_origins[3 * i + 2],
                        ],
                        tile_sizes[i],
                        tile_values[i],
                    )
                })
                .collect(),
        })
    }

    /// Reads a vec3s or vec3d grid (e.g. velocity) as leaves and tiles of `[x, y, z]`.
    pub fn read_vec3_grid(&self, name: &str) -> Result<SparseData<[f32; 3]>, VdbError> {
        let d = self.find_grid(name)?;
        if !d.value_type.is_vec3() {
            return Err(self.wrong_type(d, "vec3 (vec3s or vec3d)"));
        }
        let mut err = new_error();
        let mut raw: *mut ffi::FvVec3Grid = std::ptr::null_mut();
        // SAFETY: valid handle and index; raw is a valid out pointer.
        let status =
            unsafe { ffi::fv_read_vec3_grid(self.handle.as_ptr(), d.index, &mut raw, &mut err) };
        if status != ffi::FvStatus::FV_OK || raw.is_null() {
            return Err(self.read_error(d, &err));
        }
        struct Guard(*mut ffi::FvVec3Grid);
        impl Drop for Guard {
            fn drop(&mut self) {
                // SAFETY: pointer from fv_read_vec3_grid, freed once.
                unsafe { ffi::fv_vec3_grid_free(self.0) }
            }
        }
        let guard = Guard(raw);
        let mut background = [0f32; 3];
        // SAFETY: guard.0 is valid; background has 3 floats.
        let (n, t) = unsafe {
            ffi::fv_vec3_grid_background(guard.0, background.as_mut_ptr());
            (
                ffi::fv_vec3_grid_leaf_count(guard.0),
                ffi::fv_vec3_grid_tile_count(guard.0),
            )
        };
        let mut origins = vec![0i32; 3 * n];
        let mut values = vec![0f32; 3 * 512 * n];
        let mut masks = vec![0u64; 8 * n];
        let mut tile_origins = vec![0i32; 3 * t];
        let mut tile_sizes = vec![0i32; t];
        let mut tile_values = vec![0f32; 3 * t];
        // SAFETY: buffers have the sizes the header documents.
        let ok = unsafe {
            ffi::fv_vec3_grid_copy_leaves(
                guard.0,
                origins.as_mut_ptr(),
                values.as_mut_ptr(),
                masks.as_mut_ptr(),
                &mut err,
            ) == ffi::FvStatus::FV_OK
                && ffi::fv_vec3_grid_copy_tiles(
                    guard.0,
                    tile_origins.as_mut_ptr(),
                    tile_sizes.as_mut_ptr(),
                    tile_values.as_mut_ptr(),
                    &mut err,
                ) == ffi::FvStatus::FV_OK
        };
        if !ok {
            return Err(self.grid_error(d, format!("cannot copy voxels: {}", message_of(&err))));
        }
        Ok(SparseData {
            background,
            leaf_origins: origins
                .chunks_exact(3)
                .map(|c| [c[0], c[1], c[2]])
                .collect(),
            leaf_values: values.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
            leaf_masks: masks
                .chunks_exact(8)
                .map(|c| c.try_into().expect("8 words"))
                .collect(),
            tiles: (0..t)
                .map(|i| {
                    (
                        [
                            tile_origins[3 * i],
                            tile_origins[3 * i + 1],
                            tile_origins[3 * i + 2],
                        ],
                        tile_sizes[i],
                        [
                            tile_values[3 * i],
                            tile_values[3 * i + 1],
                            tile_values[3 * i + 2],
                        ],
                    )
                })
                .collect(),
        })
    }
}

/// Writes float grids to `path` atomically (a temporary file in the same folder, then a rename).
pub fn write_float_grids(path: impl AsRef<Path>, grids: &[FloatGridSpec]) -> Result<(), VdbError> {
    let path = path.as_ref();
    let p = path_string(path);
    let io = |message: String| VdbError::Io {
        path: p.clone(),
        message,
    };
    let file_name = path
        .file_name()
        .ok_or_else(|| io("not a file path".into()))?
        .to_string_lossy()
        .into_owned();
    let tmp = path.with_file_name(format!(".{file_name}.tmp{}", std::process::id()));
    let c_tmp = CString::new(tmp.as_os_str().as_encoded_bytes())
        .map_err(|_| io("path contains a NUL byte".into()))?;
    let names: Vec<CString> = grids
        .iter()
        .map(|g| {
            CString::new(g.name.as_bytes())
                .map_err(|_| io(format!("grid name '{}' contains a NUL byte", g.name)))
        })
        .collect::<Result<_, _>>()?;
    struct Flat {
        ijk: Vec<i32>,
        values: Vec<f32>,
        tmin: Vec<i32>,
        tmax: Vec<i32>,
        tval: Vec<f32>,
    }
    let flats: Vec<Flat> = grids
        .iter()
        .map(|g| Flat {
            ijk: g.voxels.iter().flat_map(|(c, _)| *c).collect(),
            values: g.voxels.iter().map(|(_, v)| *v).collect(),
            tmin: g.boxes.iter().flat_map(|(a, _, _)| *a).collect(),
            tmax: g.boxes.iter().flat_map(|(_, b, _)| *b).collect(),
            tval: g.boxes.iter().map(|(_, _, v)| *v).collect(),
        })
        .collect();
    let descs: Vec<ffi::FvFloatGridDesc> = grids
        .iter()
        .zip(&names)
        .zip(&flats)
        .map(|((g, name), f)| {
            let mut m = [0.0f64; 16];
            for r in 0..4 {
                m[4 * r..4 * r + 4].copy_from_slice(&g.index_to_world[r]);
            }
            ffi::FvFloatGridDesc {
                name: name.as_ptr(),
                grid_class: match g.grid_class {
                    GridClass::FogVolume => ffi::FvGridClass::FV_CLASS_FOG_VOLUME,
                    GridClass::LevelSet => ffi::FvGridClass::FV_CLASS_LEVEL_SET,
                    GridClass::Staggered => ffi::FvGridClass::FV_CLASS_STAGGERED,
                    GridClass::Unknown => ffi::FvGridClass::FV_CLASS_UNKNOWN,
                },
                background: g.background,
                index_to_world: m,
                save_as_half: g.save_as_half as i32,
                voxel_count: g.voxels.len(),
                voxel_ijk: f.ijk.as_ptr(),
                voxel_values: f.values.as_ptr(),
                tile_count: g.boxes.len(),
                tile_min: f.tmin.as_ptr(),
                tile_max: f.tmax.as_ptr(),
                tile_values: f.tval.as_ptr(),
            }
        })
        .collect();
    let mut err = new_error();
    // SAFETY: every pointer in descs points into names/flats, alive for this call.
    let status =
        unsafe { ffi::fv_write_float_grids(c_tmp.as_ptr(), descs.as_ptr(), descs.len(), &mut err) };
    if status != ffi::FvStatus::FV_OK {
        let _ = std::fs::remove_file(&tmp);
        return Err(io(format!("cannot write: {}", message_of(&err))));
    }
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        io(format!("cannot move the written file into place: {e}"))
    })
}
