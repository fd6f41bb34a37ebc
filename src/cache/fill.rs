//! The fill passes: where records are created.
//!
//! **Fill pass** (Algorithm 1, batch-synchronous so that it is parallel and
//! deterministic): pixel-centre rays in coarse-to-fine order (every 16th pixel, then
//! 8th, 4th, 2nd, all), in chunks of 512 rays. For each ray crossing a medium on
//! [x_e, x_s]: collect the zones it crosses (bounding sphere and box + dichotomic
//! search); if parts are uncovered, propose `n` new records there (`records_per_step`),
//! placed with density ∝ `T(x_e, x) σ_s(x)` over the uncovered parts (METHOD.md's
//! proposed importance: an interval's expected contribution to the pixel; with
//! `first_records = "uniform"`, a ray no zone crosses gets its first records uniformly
//! on `[x_e, x_s]`, as the thesis writes it); repeat until
//! the ray is covered, or its estimate `∫ T σ_s L_i` changes by at most `variability`
//! (relative) while its uncovered parts hold at most `variability` of its `∫ T σ_s`.
//! Proposals of a chunk are created in parallel, each record with its own random
//! stream (seed, record index), appended in ray order, then the tree is rebuilt.
//!
//! The surface cache's fill (METHOD.md §2):
//! (deterministic in parallel, like the volume cache's): pixel-centre camera
//! rays in coarse-to-fine order (every 16th pixel, then 8th, 4th, 2nd, all) in chunks of
//! 512; within a chunk, up to 8 rounds: the chunk's first hits on diffuse surfaces that
//! no record covers propose records, kept at least 3 pixels apart within the round;
//! records are created in parallel (each with its own random stream) and appended in
//! pixel order, then the tree is rebuilt.

use super::RecordSite;
use super::coverage;
use super::estimate::ProfilePoint;
use super::surface::{CachedSurfaces, SmokeSegments, frame};
use super::surface_record::SurfaceRecord;
use super::volume::CachedVolume;
use crate::sampling::Rng;
use crate::scene::{FirstRecords, SurfaceMethod};
use crate::surface::luminance;
use glam::Vec3;
use rayon::prelude::*;

/// The thesis' hierarchical pixel order for filling: every 16th pixel in both
/// directions, then the pixels new at spacing 8, 4, 2 and 1; each pixel once.
pub fn coarse_to_fine_levels(w: u32, h: u32) -> Vec<Vec<(u32, u32)>> {
    let mut levels = Vec::new();
    for s in [16u32, 8, 4, 2, 1] {
        let mut v = Vec::new();
        for j in (0..h).step_by(s as usize) {
            for i in (0..w).step_by(s as usize) {
                let coarser = s < 16 && i % (2 * s) == 0 && j % (2 * s) == 0;
                if !coarser {
                    v.push((i, j));
                }
            }
        }
        levels.push(v);
    }
    levels
}

impl<'a> CachedVolume<'a> {
    pub(super) fn run_fill(&mut self, progress: bool) {
        let cam = &self.scene.camera;
        let (w, h) = (cam.width, cam.height);
        let levels = coarse_to_fine_levels(w, h);
        let total: usize = levels.iter().map(Vec::len).sum();
        let bar = crate::progress::bar(
            progress,
            total as u64,
            "{spinner} filling cache [{bar:40}] {percent:>3}% rays {pos}/{len} · {msg} · ETA {eta}",
        );
        let seed = self.scene.settings.seed;
        self.complete = vec![false; w as usize * h as usize];
        let last = levels.len() - 1;
        for (n, level) in levels.into_iter().enumerate() {
            let level = if n == last && self.settings.fill_skip_covered {
                let before = level.len();
                let kept: Vec<(u32, u32)> = level
                    .into_iter()
                    .filter(|&(i, j)| !self.neighbours_complete(i, j))
                    .collect();
                self.stats.fill_rays_skipped += before - kept.len();
                bar.inc((before - kept.len()) as u64);
                kept
            } else {
                level
            };
            for chunk in level.chunks(512) {
                self.fill_chunk(chunk, seed);
                bar.inc(chunk.len() as u64);
                bar.set_message(format!("{} records", self.cache.records.len()));
                self.stats.fill_rays += chunk.len();
            }
        }
        bar.finish_and_clear();
    }

    /// Whether the already-filled neighbours of a finest-level pixel `(i, j)` (the
    /// pixels of the spacing-2 level next to it: left/right, above/below, or the four
    /// diagonals) all ended fully covered: then its own ray, between theirs, is taken as
    /// covered and the fill skips it (`[cache] fill_skip_covered`).
    pub(super) fn neighbours_complete(&self, i: u32, j: u32) -> bool {
        let (w, h) = (
            self.scene.camera.width as i64,
            self.scene.camera.height as i64,
        );
        let (i, j) = (i as i64, j as i64);
        let offsets: &[(i64, i64)] = match (i % 2, j % 2) {
            (1, 0) => &[(-1, 0), (1, 0)],
            (0, 1) => &[(0, -1), (0, 1)],
            _ => &[(-1, -1), (1, -1), (-1, 1), (1, 1)],
        };
        let mut seen = 0;
        for &(di, dj) in offsets {
            let (x, y) = (i + di, j + dj);
            if x < 0 || y < 0 || x >= w || y >= h {
                continue;
            }
            if !self.complete[(y * w + x) as usize] {
                return false;
            }
            seen += 1;
        }
        seen >= 2
    }

    pub(super) fn fill_chunk(&mut self, chunk: &[(u32, u32)], seed: u64) {
        let cam = &self.scene.camera;
        let s = self.settings.clone();
        struct RayState {
            o: Vec3,
            d: Vec3,
            pixel: u64,
            pts: Vec<ProfilePoint>,
            /// The ray's whole `∫ T σ_s` (luminance), the scale of the coverage test.
            scattering: f32,
            prev: Option<f32>,
            active: bool,
            /// Coverage by the first `seen` records (records are only added).
            covered: Vec<(f32, f32)>,
            seen: usize,
            /// Interpolation sums `(Σ w, Σ w E)` of the first `seen` records at each
            /// profile point: the estimate is extended with the new records only.
            sums: Vec<(f32, Vec3)>,
        }
        struct Proposal {
            ray: usize,
            positions: Vec<Vec3>,
            estimate: f32,
            /// The ray counts as complete for the finest level's skip: fully covered,
            /// or converged at once in a seeded frame.
            full: bool,
            covered: Vec<(f32, f32)>,
            sums: Option<Vec<(f32, Vec3)>>,
        }
        let mut rays: Vec<RayState> = chunk
            .par_iter()
            .filter_map(|&(i, j)| {
                let o = cam.position;
                let d = cam.direction(i as f32 + 0.5, j as f32 + 0.5);
                let t_max = self
                    .scene
                    .surfaces
                    .closest_hit(o, d, 0.0, f32::INFINITY)
                    .map_or(f32::INFINITY, |h| h.t);
                let (te, ts) = self.medium_span(o, d, t_max)?;
                let (pts, _) = self.profile(o, d, te, ts, 0.5);
                let scattering: f32 = pts.iter().map(|p| luminance(p.tr * p.sigma_s)).sum();
                pts.iter()
                    .any(|p| p.sigma_s != Vec3::ZERO)
                    .then_some(RayState {
                        o,
                        d,
                        pixel: j as u64 * cam.width as u64 + i as u64,
                        scattering,
                        prev: None,
                        active: true,
                        sums: vec![(0.0, Vec3::ZERO); pts.len()],
                        covered: Vec::new(),
                        seen: 0,
                        pts,
                    })
            })
            .collect();
        for &(i, j) in chunk {
            self.complete[j as usize * cam.width as usize + i as usize] = true;
        }
        for r in &rays {
            self.complete[r.pixel as usize] = false;
        }
        // Temporal reuse: a ray of a seeded frame whose uncovered parts hold at most
        // `variability` of its `∫ T σ_s` is taken as converged (see the module doc).
        let seeded = self.stats.kept > 0;
        for it in 0..s.max_iterations {
            let n_records = self.cache.records.len();
            let done = |ray, full, covered| Proposal {
                ray,
                positions: Vec::new(),
                estimate: 0.0,
                full,
                covered,
                sums: None,
            };
            let proposals: Vec<Proposal> = rays
                .par_iter()
                .enumerate()
                .filter(|(_, r)| r.active)
                .map(|(k, r)| {
                    let (te, ts) = (
                        r.pts[0].t - 0.5 * r.pts[0].dt,
                        r.pts.last().map_or(0.0, |p| p.t + 0.5 * p.dt),
                    );
                    let chords = self.cache.chords_from(r.o, r.d, te, ts, r.seen);
                    let covered =
                        self.cache
                            .cover_chords(r.o, r.d, s.bisections, &chords, r.covered.clone());
                    let uncovered = coverage::complement(&covered, te, ts);
                    if uncovered.is_empty() {
                        return done(k, true, covered);
                    }
                    // Importance: T σ_s over profile points in uncovered parts. Computed
                    // before the estimate: a ray with no scattering left uncovered is done
                    // whatever the estimate says, and needs no interpolation.
                    let in_unc = |t: f32| uncovered.iter().any(|&(a, b)| t >= a && t <= b);
                    let weights: Vec<f32> = r
                        .pts
                        .iter()
                        .map(|p| {
                            if in_unc(p.t) {
                                luminance(p.tr * p.sigma_s)
                            } else {
                                0.0
                            }
                        })
                        .collect();
                    let total: f32 = weights.iter().sum();
                    if total <= 0.0 {
                        return done(k, true, covered);
                    }
                    // Whether the uncovered parts hold at most `variability` of the ray's
                    // whole `∫ T σ_s`.
                    let mostly_covered = total <= s.variability * r.scattering;
                    if seeded && r.prev.is_none() && mostly_covered {
                        // Complete for the finest level's skip too: a ray between two
                        // such rays would be taken as converged at once as well.
                        return done(k, true, covered);
                    }
                    let mut sums = r.sums.clone();
                    self.extend_sums(&r.pts, &mut sums, &chords);
                    let est = luminance(Self::estimate(&r.pts, &sums));
                    // Converged: a stable estimate, and uncovered parts (counted as 0 in the
                    // estimate) holding at most `variability` of the ray's scattering. A
                    // stable estimate alone stopped rays whose uncovered parts one record
                    // at a time barely moved (light inside the smoke 25 % dark with one
                    // record per step).
                    let converged = mostly_covered
                        && r.prev
                            .is_some_and(|p| (est - p).abs() <= s.variability * est.abs());
                    if converged {
                        return done(k, false, covered);
                    }
                    let mut rng = Rng::for_sample(seed ^ 0x000F_111C_AC4E, r.pixel, it as u64);
                    let mut out = Vec::with_capacity(s.records_per_step);
                    if covered.is_empty() && s.first_records == FirstRecords::Uniform {
                        // The thesis' first records: uniform on [x_e, x_s].
                        for _ in 0..s.records_per_step {
                            out.push(r.o + r.d * (te + rng.uniform() * (ts - te)));
                        }
                    }
                    while out.len() < s.records_per_step {
                        let mut u = rng.uniform() * total;
                        let mut idx = weights.len() - 1;
                        for (n, wgt) in weights.iter().enumerate() {
                            if u < *wgt {
                                idx = n;
                                break;
                            }
                            u -= wgt;
                        }
                        let p = r.pts[idx];
                        let t = p.t + (rng.uniform() - 0.5) * p.dt;
                        out.push(r.o + r.d * t);
                    }
                    Proposal {
                        ray: k,
                        positions: out,
                        estimate: est,
                        full: false,
                        covered,
                        sums: Some(sums),
                    }
                })
                .collect();
            let mut positions = Vec::new();
            for p in proposals {
                let r = &mut rays[p.ray];
                r.covered = p.covered;
                r.seen = n_records;
                if let Some(sums) = p.sums {
                    r.sums = sums;
                }
                if p.positions.is_empty() {
                    r.active = false;
                    if p.full {
                        self.complete[r.pixel as usize] = true;
                    }
                } else {
                    // The estimate with the records before this iteration's (the
                    // cache has not changed since the proposals were made).
                    r.prev = Some(p.estimate);
                    positions.extend_from_slice(&p.positions);
                }
            }
            if positions.is_empty() {
                break;
            }
            let room = s.max_records.saturating_sub(self.cache.records.len());
            if positions.len() > room {
                self.stats.rejected += positions.len() - room;
                positions.truncate(room);
            }
            let base = self.index_base + self.cache.records.len() as u64;
            let new: Vec<super::create::RecordEstimate> = positions
                .par_iter()
                .enumerate()
                .map(|(n, &x)| self.create_record_with_error(x, seed, base + n as u64))
                .collect();
            let mut records = Vec::with_capacity(new.len());
            for e in new {
                records.push(e.record);
                if self.paired_streams {
                    self.per_direction.push(e.per_direction);
                }
            }
            self.cache.extend(records);
            if self.cache.records.len() >= s.max_records {
                break;
            }
        }
    }
}

impl CachedSurfaces<'_> {
    pub(super) fn run_fill(&mut self, progress: bool, smoke: Option<&dyn SmokeSegments>) {
        let cam = &self.scene.camera;
        let (w, h) = (cam.width, cam.height);
        let levels = coarse_to_fine_levels(w, h);
        let total: usize = levels.iter().map(Vec::len).sum();
        let bar = crate::progress::bar(
            progress,
            total as u64,
            "{spinner} filling surface cache [{bar:40}] {percent:>3}% rays {pos}/{len} · ETA {eta}",
        );
        let seed = self.scene.settings.seed;
        for level in levels {
            for chunk in level.chunks(512) {
                self.fill_chunk(chunk, seed, smoke);
                bar.inc(chunk.len() as u64);
                self.stats.fill_rays += chunk.len();
            }
        }
        bar.finish_and_clear();
    }

    pub(super) fn fill_chunk(
        &mut self,
        chunk: &[(u32, u32)],
        seed: u64,
        smoke: Option<&dyn SmokeSegments>,
    ) {
        let cam = &self.scene.camera;
        let surfaces = &self.scene.surfaces;
        // (pixel, x, ng, ns, view direction, albedo) of diffuse first hits.
        type Cand = ((u32, u32), Vec3, Vec3, Vec3, Vec3, Vec3);
        let cands: Vec<Cand> = chunk
            .par_iter()
            .filter_map(|&(i, j)| {
                let d = cam.direction(i as f32 + 0.5, j as f32 + 0.5);
                let h = surfaces.closest_hit(cam.position, d, 0.0, f32::INFINITY)?;
                let albedo = surfaces.albedo_at(&h);
                if albedo == Vec3::ZERO {
                    return None;
                }
                let (x, ng, ns, _) = frame(&h, d);
                Some(((i, j), x, ng, ns, d, albedo))
            })
            .collect();
        const GAP: u32 = 3;
        for _round in 0..8 {
            let uncovered: Vec<&Cand> = cands
                .par_iter()
                .filter(|c| self.cache.interpolate(c.1, c.3).is_none())
                .collect();
            if uncovered.is_empty() {
                break;
            }
            let mut chosen: Vec<&Cand> = Vec::new();
            for c in uncovered {
                let far = chosen
                    .iter()
                    .all(|o| o.0.0.abs_diff(c.0.0) >= GAP || o.0.1.abs_diff(c.0.1) >= GAP);
                if far {
                    chosen.push(c);
                }
            }
            let base = self.next_stream_index();
            let new: Vec<SurfaceRecord> = chosen
                .par_iter()
                .enumerate()
                .map(|(k, c)| {
                    let index = base + k as u64;
                    let site = RecordSite {
                        x: c.1,
                        ng: c.2,
                        ns: c.3,
                        view: c.4,
                        albedo: c.5,
                    };
                    self.create_record_with(site, seed, index, smoke)
                })
                .collect();
            self.cache
                .extend_clamped(new, self.method == SurfaceMethod::Hmdic);
        }
    }
}
