//! Writing float grids to a VDB file.

use super::ffi;
use super::file::{message_of, new_error, path_string};
use super::{FloatGridSpec, GridClass, VdbError};
use std::ffi::CString;
use std::path::Path;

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
