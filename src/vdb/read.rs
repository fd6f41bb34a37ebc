//! Reading a grid's voxels (leaf bricks and tiles) from an open VDB file.

use super::ffi;
use super::file::{message_of, new_error};
use super::{SparseData, VdbError, VdbFile};

impl VdbFile {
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
