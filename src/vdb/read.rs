//! Reading a grid's voxels (leaf bricks and tiles) from an open VDB file.
//!
//! The shim walks the grid's tree in the file and hands over its leaf origins, masks
//! and tiles; the leaf values are then decoded from the file in parallel (rayon),
//! chunk by chunk, straight into the final value array: no intermediate copy of the
//! grid exists at any time, and OpenVDB's own tree is never built.

use super::ffi;
use super::file::{message_of, new_error, path_string};
use super::{SparseData, VdbError, VdbFile};
use rayon::prelude::*;
use std::ffi::CString;
use std::path::Path;

/// Leaves decoded per parallel task (64 leaves: 128 KiB of float values).
const LEAVES_PER_TASK: usize = 64;

/// Asks the kernel to back the whole 2 MiB pages inside `buf` with transparent huge
/// pages (Linux `madvise(MADV_HUGEPAGE)`), before any of them is touched: a render's
/// random lookups into a grid of hundreds of MB then need one TLB entry per 2 MiB
/// instead of per 4 KiB. A hint only: where the kernel declines, nothing changes but
/// speed.
#[cfg(target_os = "linux")]
fn advise_huge_pages<V>(buf: &mut [V]) {
    unsafe extern "C" {
        fn madvise(addr: *mut std::ffi::c_void, len: usize, advice: i32) -> i32;
    }
    const MADV_HUGEPAGE: i32 = 14;
    const HUGE: usize = 2 << 20;
    let start = buf.as_mut_ptr() as usize;
    let end = start + std::mem::size_of_val(buf);
    let (a, b) = (start.next_multiple_of(HUGE), end / HUGE * HUGE);
    if b > a {
        // SAFETY: [a, b) lies inside `buf`'s allocation and is page-aligned; the advice
        // changes no content and no mapping's extent.
        unsafe {
            madvise(a as *mut std::ffi::c_void, b - a, MADV_HUGEPAGE);
        }
    }
}

#[cfg(not(target_os = "linux"))]
fn advise_huge_pages<V>(_: &mut [V]) {}

/// Zeroed space for the values of `leaves` leaves (512 each), on huge pages where the
/// kernel offers them ([`advise_huge_pages`]), and what `walk` returns.
///
/// The kernel zeroes a fresh page when it is first written, which on a large grid costs
/// as much as decoding it. `walk` (the serial walk of the tree's layout) runs on this
/// thread while a helper thread writes the space page by page, alternating between its
/// two halves (where the two first decoding tasks start), and stops when `walk` returns:
/// the zeroing then overlaps the serial walk instead of the parallel decoding.
fn prefaulted<V: Copy + Default + Send, R>(leaves: usize, walk: impl FnOnce() -> R) -> (Vec<V>, R) {
    let mut values = vec![V::default(); 512 * leaves];
    advise_huge_pages(&mut values);
    if values.len() * std::mem::size_of::<V>() < (8 << 20) {
        return (values, walk());
    }
    let done = std::sync::atomic::AtomicBool::new(false);
    let page = (4096 / std::mem::size_of::<V>()).max(1);
    let result = std::thread::scope(|s| {
        let half = values.len() / 2;
        let (a, b) = values.split_at_mut(half);
        let done = &done;
        s.spawn(move || {
            let (mut ia, mut ib) = (a.chunks_mut(page), b.chunks_mut(page));
            while !done.load(std::sync::atomic::Ordering::Relaxed) {
                let (pa, pb) = (ia.next(), ib.next());
                if pa.is_none() && pb.is_none() {
                    break;
                }
                for p in [pa, pb].into_iter().flatten() {
                    p[0] = V::default();
                }
            }
        });
        let r = walk();
        done.store(true, std::sync::atomic::Ordering::Relaxed);
        r
    });
    (values, result)
}

/// The handle of a grid opened by the shim's reader; decoding only reads it.
struct Grid<G> {
    raw: *mut G,
    free: unsafe extern "C" fn(*mut G),
}

// SAFETY: the shim documents that disjoint leaf ranges of one grid may be decoded
// from several threads at once (pread only, the layout is read-only after opening).
unsafe impl<G> Sync for Grid<G> {}

impl<G> Drop for Grid<G> {
    fn drop(&mut self) {
        // SAFETY: raw came from the matching fv_read_*_grid and is freed once.
        unsafe { (self.free)(self.raw) }
    }
}

/// The shim's accessors of one grid kind (scalar or vec3).
struct Api<G> {
    comps: usize,
    leaf_count: unsafe extern "C" fn(*const G) -> usize,
    tile_count: unsafe extern "C" fn(*const G) -> usize,
    copy_leaves:
        unsafe extern "C" fn(*const G, *mut i32, *mut u64, *mut ffi::FvError) -> ffi::FvStatus,
    decode:
        unsafe extern "C" fn(*const G, usize, usize, *mut f32, *mut ffi::FvError) -> ffi::FvStatus,
    copy_tiles: unsafe extern "C" fn(
        *const G,
        *mut i32,
        *mut i32,
        *mut f32,
        *mut ffi::FvError,
    ) -> ffi::FvStatus,
}

/// Leaves and tiles of an opened grid; `V` is `f32` or `[f32; 3]` (`Api::comps` floats).
/// `S` is what the caller's function made of each leaf as it was decoded.
struct Raw<V, S> {
    leaf_origins: Vec<[i32; 3]>,
    leaf_masks: Vec<[u64; 8]>,
    /// 512 values per leaf.
    values: Vec<V>,
    tiles: Vec<([i32; 3], i32)>,
    tile_values: Vec<V>,
    per_leaf: Vec<S>,
}

impl<V, S> Raw<V, S> {
    /// The grid's leaves and tiles as [`SparseData`] with `background`, and the per-leaf results.
    fn into_sparse(self, background: V) -> (SparseData<V>, Vec<S>) {
        let data = SparseData {
            background,
            leaf_origins: self.leaf_origins,
            leaf_values: self.values,
            leaf_masks: self.leaf_masks,
            tiles: (self.tiles.into_iter())
                .zip(self.tile_values)
                .map(|((o, s), v)| (o, s, v))
                .collect(),
        };
        (data, self.per_leaf)
    }
}

impl VdbFile {
    /// Copies topology and tiles, then decodes every leaf in parallel into `values` (zeroed,
    /// 512 per leaf; replaced by a fresh array when its length is not that),
    /// calling `per_leaf(origin, mask, values)` on each leaf right after its task decoded
    /// it (its values still in cache); the results come back in leaf order.
    fn read_raw<G, V: Copy + Default + Send + Sync, S: Default + Send>(
        &self,
        d: &super::GridDescriptor,
        grid: &Grid<G>,
        api: &Api<G>,
        per_leaf: &(impl Fn([i32; 3], &[u64; 8], &[V]) -> S + Sync),
        mut values: Vec<V>,
    ) -> Result<Raw<V, S>, VdbError> {
        debug_assert_eq!(std::mem::size_of::<V>(), 4 * api.comps);
        let g = grid.raw as *const G;
        // SAFETY: g is valid while `grid` lives.
        let (n, t) = unsafe { ((api.leaf_count)(g), (api.tile_count)(g)) };
        let mut leaf_origins = vec![[0i32; 3]; n];
        let mut leaf_masks = vec![[0u64; 8]; n];
        let mut tile_origins = vec![[0i32; 3]; t];
        let mut tile_sizes = vec![0i32; t];
        let mut tile_values = vec![V::default(); t];
        let mut err = new_error();
        // SAFETY: [i32; 3], [u64; 8] and V (comps f32) arrays are contiguous i32 / u64 /
        // f32 buffers of the sizes the header documents (3, 8 and comps per leaf or tile).
        let ok = unsafe {
            (api.copy_leaves)(
                g,
                leaf_origins.as_mut_ptr().cast(),
                leaf_masks.as_mut_ptr().cast(),
                &mut err,
            ) == ffi::FvStatus::FV_OK
                && (api.copy_tiles)(
                    g,
                    tile_origins.as_mut_ptr().cast(),
                    tile_sizes.as_mut_ptr(),
                    tile_values.as_mut_ptr().cast(),
                    &mut err,
                ) == ffi::FvStatus::FV_OK
        };
        if !ok {
            return Err(self.grid_error(d, format!("cannot copy voxels: {}", message_of(&err))));
        }
        let per_leaf_values = 512;
        if values.len() != per_leaf_values * n {
            values = vec![V::default(); per_leaf_values * n];
            advise_huge_pages(&mut values);
        }
        // One result per leaf, written in place by the task that decoded the leaf.
        let mut results: Vec<S> = std::iter::repeat_with(S::default).take(n).collect();
        let failure = values
            .par_chunks_mut(per_leaf_values * LEAVES_PER_TASK)
            .zip(results.par_chunks_mut(LEAVES_PER_TASK))
            .enumerate()
            .filter_map(|(c, (chunk, out))| {
                let mut err = new_error();
                let first = c * LEAVES_PER_TASK;
                // SAFETY: chunk holds exactly per_leaf_values floats for each of its leaves.
                let status = unsafe {
                    (api.decode)(
                        grid.raw as *const G,
                        first,
                        chunk.len() / per_leaf_values,
                        chunk.as_mut_ptr().cast(),
                        &mut err,
                    )
                };
                if status != ffi::FvStatus::FV_OK {
                    return Some((c, message_of(&err)));
                }
                for (j, (v, r)) in chunk.chunks_exact(per_leaf_values).zip(out).enumerate() {
                    *r = per_leaf(leaf_origins[first + j], &leaf_masks[first + j], v);
                }
                None
            })
            .min_by_key(|(c, _)| *c);
        if let Some((_, message)) = failure {
            let size = std::fs::metadata(self.path()).map(|m| m.len()).unwrap_or(0);
            return Err(self.grid_error(
                d,
                format!(
                    "cannot read voxels (file of {size} bytes truncated or corrupt?): {message}"
                ),
            ));
        }
        Ok(Raw {
            leaf_origins,
            leaf_masks,
            values,
            tiles: tile_origins.into_iter().zip(tile_sizes).collect(),
            tile_values,
            per_leaf: results,
        })
    }

    /// Reads a float or double grid (half on disk arrives as float) as leaves and tiles.
    pub fn read_scalar_grid(&self, name: &str) -> Result<SparseData<f32>, VdbError> {
        Ok(self.read_scalar_grid_with(name, |_, _, _| ())?.0)
    }

    /// Reads a float or double grid as [`read_scalar_grid`](Self::read_scalar_grid) does,
    /// and returns `per_leaf(origin, mask, values)` of every leaf in leaf order, computed
    /// by the decoding task right after it decoded the leaf (one pass over the values
    /// while they are in cache, instead of a second pass over the whole grid).
    pub fn read_scalar_grid_with<S: Default + Send>(
        &self,
        name: &str,
        per_leaf: impl Fn([i32; 3], &[u64; 8], &[f32]) -> S + Sync,
    ) -> Result<(SparseData<f32>, Vec<S>), VdbError> {
        let d = self.find_grid(name)?;
        if !d.value_type.is_scalar() {
            return Err(self.wrong_type(d, "scalar (float or double)"));
        }
        let mut err = new_error();
        let mut raw: *mut ffi::FvScalarGrid = std::ptr::null_mut();
        let leaves = d.leaf_count.unwrap_or(0) as usize;
        // SAFETY: valid handle and index; raw is a valid out pointer.
        let (values, status) = prefaulted::<f32, _>(leaves, || unsafe {
            ffi::fv_read_scalar_grid(self.handle.as_ptr(), d.index, &mut raw, &mut err)
        });
        if status != ffi::FvStatus::FV_OK || raw.is_null() {
            return Err(self.read_error(d, &err));
        }
        let grid = Grid {
            raw,
            free: ffi::fv_scalar_grid_free,
        };
        // SAFETY: grid.raw is valid until `grid` drops.
        let background = unsafe { ffi::fv_scalar_grid_background(grid.raw) };
        let api = Api {
            comps: 1,
            leaf_count: ffi::fv_scalar_grid_leaf_count,
            tile_count: ffi::fv_scalar_grid_tile_count,
            copy_leaves: ffi::fv_scalar_grid_copy_leaves,
            decode: ffi::fv_scalar_grid_decode_leaves,
            copy_tiles: ffi::fv_scalar_grid_copy_tiles,
        };
        Ok(self
            .read_raw::<_, f32, S>(d, &grid, &api, &per_leaf, values)?
            .into_sparse(background))
    }

    /// Reads a vec3s or vec3d grid (e.g. velocity) as leaves and tiles of `[x, y, z]`.
    pub fn read_vec3_grid(&self, name: &str) -> Result<SparseData<[f32; 3]>, VdbError> {
        let d = self.find_grid(name)?;
        if !d.value_type.is_vec3() {
            return Err(self.wrong_type(d, "vec3 (vec3s or vec3d)"));
        }
        let mut err = new_error();
        let mut raw: *mut ffi::FvVec3Grid = std::ptr::null_mut();
        let leaves = d.leaf_count.unwrap_or(0) as usize;
        // SAFETY: valid handle and index; raw is a valid out pointer.
        let (values, status) = prefaulted::<[f32; 3], _>(leaves, || unsafe {
            ffi::fv_read_vec3_grid(self.handle.as_ptr(), d.index, &mut raw, &mut err)
        });
        if status != ffi::FvStatus::FV_OK || raw.is_null() {
            return Err(self.read_error(d, &err));
        }
        let grid = Grid {
            raw,
            free: ffi::fv_vec3_grid_free,
        };
        let mut background = [0f32; 3];
        // SAFETY: grid.raw is valid; background has 3 floats.
        unsafe { ffi::fv_vec3_grid_background(grid.raw, background.as_mut_ptr()) };
        let api = Api {
            comps: 3,
            leaf_count: ffi::fv_vec3_grid_leaf_count,
            tile_count: ffi::fv_vec3_grid_tile_count,
            copy_leaves: ffi::fv_vec3_grid_copy_leaves,
            decode: ffi::fv_vec3_grid_decode_leaves,
            copy_tiles: ffi::fv_vec3_grid_copy_tiles,
        };
        Ok(self
            .read_raw::<_, [f32; 3], ()>(d, &grid, &api, &|_, _, _| (), values)?
            .into_sparse(background)
            .0)
    }

    /// Reads grid `name` with OpenVDB's own reader (`io::File::readGrid`) instead of
    /// fumee's: the reference the decoder is tested against. Scalars come back as
    /// `[v, 0, 0]`. Also returns OpenVDB's `memUsage()` of the grid in bytes.
    pub fn read_grid_openvdb(&self, name: &str) -> Result<(SparseData<[f32; 3]>, u64), VdbError> {
        let d = self.find_grid(name)?;
        let mut err = new_error();
        let mut raw: *mut ffi::FvReferenceGrid = std::ptr::null_mut();
        // SAFETY: valid handle and index; raw is a valid out pointer.
        let status =
            unsafe { ffi::fv_reference_read(self.handle.as_ptr(), d.index, &mut raw, &mut err) };
        if status != ffi::FvStatus::FV_OK || raw.is_null() {
            return Err(self.read_error(d, &err));
        }
        let grid = Grid {
            raw,
            free: ffi::fv_reference_free,
        };
        let mut info = ffi::FvReferenceInfo::default();
        // SAFETY: grid.raw is valid; info is a valid out struct.
        unsafe { ffi::fv_reference_info(grid.raw, &mut info) };
        let (n, t, c) = (info.leaf_count, info.tile_count, info.comps as usize);
        let mut origins = vec![[0i32; 3]; n];
        let mut masks = vec![[0u64; 8]; n];
        let mut values = vec![0f32; c * 512 * n];
        let mut tile_origins = vec![[0i32; 3]; t];
        let mut tile_sizes = vec![0i32; t];
        let mut tile_values = vec![0f32; c * t];
        // SAFETY: buffers have the sizes the header documents.
        let status = unsafe {
            ffi::fv_reference_copy(
                grid.raw,
                origins.as_mut_ptr().cast(),
                values.as_mut_ptr(),
                masks.as_mut_ptr().cast(),
                tile_origins.as_mut_ptr().cast(),
                tile_sizes.as_mut_ptr(),
                tile_values.as_mut_ptr(),
                &mut err,
            )
        };
        if status != ffi::FvStatus::FV_OK {
            return Err(self.grid_error(d, format!("cannot copy voxels: {}", message_of(&err))));
        }
        let vec3 = |s: &[f32]| {
            if c == 3 {
                [s[0], s[1], s[2]]
            } else {
                [s[0], 0.0, 0.0]
            }
        };
        Ok((
            SparseData {
                background: vec3(&info.background[..c.max(1)]),
                leaf_origins: origins,
                leaf_values: values.chunks_exact(c).map(vec3).collect(),
                leaf_masks: masks,
                tiles: tile_origins
                    .into_iter()
                    .zip(tile_sizes)
                    .zip(tile_values.chunks_exact(c))
                    .map(|((o, s), v)| (o, s, vec3(v)))
                    .collect(),
            },
            info.mem_usage,
        ))
    }
}

/// What a plain OpenVDB read of a file found: total `memUsage()` and active voxels of its grids.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct OpenVdbRead {
    pub memory_bytes: u64,
    pub active_voxels: u64,
}

/// Reads every grid of `path` with OpenVDB alone (`io::File::open`, `getGrids`, none of
/// fumee's checks or conversions): the baseline `fumee bench load` times fumee's load against.
pub fn openvdb_plain_read(path: impl AsRef<Path>) -> Result<OpenVdbRead, VdbError> {
    let path = path.as_ref();
    let p = path_string(path);
    let c_path = CString::new(path.as_os_str().as_encoded_bytes()).map_err(|_| VdbError::Io {
        path: p.clone(),
        message: "path contains a NUL byte".into(),
    })?;
    let mut err = new_error();
    let (mut mem, mut active) = (0u64, 0u64);
    // SAFETY: valid C string and out pointers.
    let status =
        unsafe { ffi::fv_openvdb_plain_read(c_path.as_ptr(), &mut mem, &mut active, &mut err) };
    if status != ffi::FvStatus::FV_OK {
        return Err(VdbError::Io {
            path: p,
            message: format!("OpenVDB cannot read it: {}", message_of(&err)),
        });
    }
    Ok(OpenVdbRead {
        memory_bytes: mem,
        active_voxels: active,
    })
}
