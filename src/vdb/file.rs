//! An open VDB file: opening it through the shim, its grids' descriptors, and the
//! errors naming the file and grid.

use super::ffi;
use super::{GridClass, GridDescriptor, GridTransform, Metadata, ValueType, VdbError};
use std::ffi::{CStr, CString};
use std::path::{Path, PathBuf};
use std::ptr::NonNull;

/// An open `.vdb` file with the descriptors of all its grids.
pub struct VdbFile {
    path: PathBuf,
    pub(super) handle: NonNull<ffi::FvFile>,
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

pub(super) fn message_of(err: &ffi::FvError) -> String {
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

pub(super) fn path_string(path: &Path) -> String {
    path.display().to_string()
}

pub(super) fn new_error() -> ffi::FvError {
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
            leaf_count: (info.leaf_count != 0).then_some(info.leaf_count as u64),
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

    pub(super) fn wrong_type(&self, d: &GridDescriptor, expected: &str) -> VdbError {
        VdbError::WrongType {
            path: self.path_string(),
            grid: d.unique_name.clone(),
            found: d.value_type.to_string(),
            expected: expected.to_string(),
        }
    }

    /// An error reading a grid's voxels: names the file size, since the usual cause is truncation.
    pub(super) fn read_error(&self, d: &GridDescriptor, err: &ffi::FvError) -> VdbError {
        let size = std::fs::metadata(&self.path).map(|m| m.len()).unwrap_or(0);
        self.grid_error(
            d,
            format!(
                "cannot read voxels (file of {size} bytes truncated or corrupt?): {}",
                message_of(err)
            ),
        )
    }

    pub(super) fn grid_error(&self, d: &GridDescriptor, message: String) -> VdbError {
        VdbError::Grid {
            path: self.path_string(),
            grid: d.unique_name.clone(),
            message,
        }
    }
}
