//! Temporal reuse of the volume records in a sequence.
//!
//! **Temporal reuse** (sequences; `[cache] temporal`, on by default): a render can be
//! seeded with the previous frame's records ([`FrameCache`], from
//! `integrator::render_with_cache`). Before the fill, a validation pass keeps a record
//! only if
//! (a) the geometry is the same (hash of triangles and materials), (b) the lights, the
//! media's coefficients per unit density and the cache/bounce settings are the same
//! (else every record is dropped: a record's E holds light from everywhere),
//! (c) the smoke around it has not changed: σ_t is sampled at the centre and at the
//! midpoint and end of each of its 18 axes; per axis the optical depth τ_k (Simpson's
//! rule) is compared with the one stored when the record was *created*, and the record
//! is kept while `Σ_k |τ'_k − τ_k| ≤ tolerance · (Σ_k τ_k + 18 · 0.02)` (the floor
//! makes changes in nearly clear air, τ < 0.02 per axis, count as relative to 0.02;
//! comparing with the creating frame, not the previous one, bounds slow drift), and
//! (d) its zone is still in view (the centre or an axis end projects into the image).
//! The normal fill then runs over the kept records: rays already covered create
//! nothing, uncovered parts get new records (with record streams numbered after every
//! earlier frame's, so no random stream is reused). In a seeded frame (some record
//! kept) a ray whose uncovered parts hold at most `variability` of its `∫ T σ_s` is
//! converged at once: the records missing there could change its estimate by about that
//! fraction, the fill's own stopping test. Without this, every ray touching a hole left
//! by a dropped record proposed records on its first iteration (the convergence test
//! needs two estimates), so holes were refilled by many full-size zones overlapping the
//! kept ones and the cache grew to twice the independent record count.
//!
//! **Records' memo** (`[cache] temporal_lattice`, on by default; `cache::memo`): in a
//! sequence frame the records' interpolated E is memoised at the voxel centres of the
//! first medium's density grid (trilinear blend of the covered corners, each computed
//! once on first use); the render pass's lattice corners (`cache::lattice`) read the
//! records through it. The memo is carried to the next frame, and a value is kept
//! unless a record dropped by the validation pass or created by the fill has a bounding
//! sphere containing it (a memo value depends only on the records whose zones contain
//! it, so the kept values are those a fresh memo would compute, up to float summation
//! order). It changes a frame by trilinear interpolation between voxel centres (exact
//! for a linear E): 0.9 % relative RMSE on the bundled frame at 48x36, where the
//! cache's seed-to-seed variation is 19 %. A sequence is started with
//! [`FrameCache::start`] (no records, but the memo is built); a plain render
//! (`integrator::render`) never uses it.
//! Tried and dropped: reading the fill's estimates through the memo too (invalidated
//! chunk by chunk as records are added) saved nothing at 256x256.
//!
//! The image therefore depends on the previous frames by design, within the cache's
//! tolerance, but not on the thread count (validation is a per-record pure function,
//! kept in record order; memo and lattice values are pure functions of the records).
//!

use super::frame::{FrameCache, scene_signature};
use super::memo::RecordMemo;
use super::volume::CachedVolume;
use super::{VolumeRecord, zone};
use rayon::prelude::*;

/// Optical depth per axis below which a zone counts as clear air (temporal reuse).
pub(super) const CLEAR_TAU: f32 = 0.02;

impl<'a> CachedVolume<'a> {
    /// Optical depth along each axis of `r`'s zone in this frame (Simpson's rule on σ_t at
    /// the centre, midpoint and end).
    pub(super) fn axis_depths(&self, r: &VolumeRecord) -> [f32; zone::AXES] {
        let s0 = self.sigma_t(r.position);
        std::array::from_fn(|k| {
            let (dir, l) = (zone::AXIS_DIRECTIONS[k], r.lengths[k]);
            let mid = self.sigma_t(r.position + dir * (0.5 * l));
            let end = self.sigma_t(r.position + dir * l);
            l * (s0 + 4.0 * mid + end) / 6.0
        })
    }

    /// Whether some point of `r`'s zone (centre, axis ends) projects into the image.
    pub(super) fn in_view(&self, r: &VolumeRecord) -> bool {
        let cam = &self.scene.camera;
        let (w, h) = (cam.width as f32, cam.height as f32);
        std::iter::once(r.position)
            .chain((0..zone::AXES).map(|k| r.position + zone::AXIS_DIRECTIONS[k] * r.lengths[k]))
            .any(|p| cam.project(p).is_some_and(|(x, y)| x <= w && y <= h))
    }

    /// The validation pass of temporal reuse (module doc): keeps the valid records of
    /// `prev` as this frame's initial cache.
    /// `same_scene`: `prev`'s signature is this scene's ([`scene_signature`]).
    pub(super) fn reuse(&mut self, prev: FrameCache, same_scene: bool) {
        self.index_base = prev.next_index;
        if !same_scene {
            self.stats.dropped_scene = prev.cache.records.len();
            return;
        }
        let tol = self.settings.temporal_tolerance;
        // 0 keep, 1 smoke, 2 view.
        let verdict: Vec<u8> = prev
            .cache
            .records
            .par_iter()
            .zip(prev.depths.par_iter())
            .map(|(r, old)| {
                if !self.in_view(r) {
                    return 2;
                }
                let new = self.axis_depths(r);
                let change: f32 = new.iter().zip(old).map(|(a, b)| (a - b).abs()).sum();
                let scale: f32 = old.iter().sum::<f32>() + zone::AXES as f32 * CLEAR_TAU;
                if change <= tol * scale { 0 } else { 1 }
            })
            .collect();
        let mut kept = Vec::new();
        for ((r, d), v) in prev.cache.records.into_iter().zip(prev.depths).zip(verdict) {
            match v {
                0 => {
                    kept.push(r);
                    self.kept_depths.push(d);
                }
                1 => {
                    self.stats.dropped_smoke += 1;
                    self.dropped_spheres.push((r.position, r.max_length));
                }
                _ => {
                    self.stats.dropped_view += 1;
                    self.dropped_spheres.push((r.position, r.max_length));
                }
            }
        }
        self.stats.kept = kept.len();
        self.cache.extend(kept);
    }

    /// Temporal reuse, after the fill: the records' memo over the first medium's
    /// voxel centres, seeded with `previous`'s values except within the bounding spheres
    /// of the records dropped by the validation pass and of those the fill created (the
    /// only points whose interpolated irradiance can differ; every previous value is
    /// dropped when the scene signature changed, since then no record was kept).
    pub(super) fn build_memo(&mut self, previous: Option<RecordMemo>) {
        let Some(mut memo) = self
            .scene
            .media
            .first()
            .and_then(|m| RecordMemo::new(&m.density))
        else {
            return;
        };
        if let Some(prev) = previous
            && self.stats.dropped_scene == 0
        {
            let mut changed = std::mem::take(&mut self.dropped_spheres);
            changed.extend(
                self.cache.records[self.stats.kept..]
                    .iter()
                    .map(|r| (r.position, r.max_length)),
            );
            self.stats.lattice_carried = memo.carry(prev, &changed);
        }
        self.memo = Some(memo);
    }

    /// The records for the next frame: the kept ones with their creation-frame depths,
    /// the new ones with this frame's.
    pub fn into_frame_cache(mut self) -> FrameCache {
        if self.from_fixed {
            // Records given whole: what the next fixed frame may carry is the render lattice.
            let mut f = FrameCache::fixed(std::mem::take(&mut self.cache.records), self.index_base);
            f.lattice = self.lattice.take();
            f.fingerprint = self.fixed_fingerprint;
            return f;
        }
        let mut depths = self.kept_depths.clone();
        let fresh: Vec<[f32; zone::AXES]> = self.cache.records[depths.len()..]
            .par_iter()
            .map(|r| self.axis_depths(r))
            .collect();
        depths.extend(fresh);
        FrameCache {
            surface: self.surface.take().map(|s| s.into_frame()),
            next_index: self.index_base + self.cache.records.len() as u64,
            signature: scene_signature(self.scene),
            depths,
            memo: self.memo.take(),
            cache: self.cache,
            fixed: false,
            lattice: None,
            fingerprint: None,
        }
    }
}
