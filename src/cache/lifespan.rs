//! Temporal radiance caching over the known frames of a sequence (Gautron, Bouatouch,
//! Pattanaik, "Temporal radiance caching", IEEE TVCG 2007, in its offline form).
//!
//! A CFD sequence is on disk before rendering starts, so a record's estimate need not be
//! extrapolated from its past: it can be computed at later frames too and interpolated
//! in between. With `[cache] temporal_span = K` (> 1):
//!
//! - **Key frames** are the sequence positions 0, K, 2K, … and the last one
//!   ([`key_frames`]). The fill runs at key frames only, each with its own record
//!   streams ([`key_stream_base`]), so a key's records depend on that key's scene alone.
//! - **Lifespan.** A record created at key `c` lives over the two intervals next to `c`.
//!   Over the interval `[a, b]` it is evaluated at the other end (the same point, the
//!   same random stream: [`CachedVolume::create_record`] on that frame's scene, so the
//!   paths are the creation's where the smoke is the same and the difference of the two
//!   estimates is mostly the smoke's change, not noise), then halved where its estimate
//!   is not linear in time: at the middle `m` of an interval `[lo, hi]` of its keys it is
//!   evaluated again, and while `|Y(E_m) − Y(E_lo + (E_hi − E_lo)(m − lo)/(hi − lo))| >
//!   temporal_error · Ȳ + 2σ_δ` (Y luminance, Ȳ the mean |Y| of the three estimates,
//!   σ_δ the standard error of the difference from the paired per-direction
//!   differences, [`TimedRecord::interpolation_error`]: a difference within its own
//!   noise is no evidence of a change) both halves are tested the same way, down to
//!   adjacent frames. The records of the temporal cache draw each direction's path from
//!   its own stream (`CachedVolume::paired_streams`), so two estimates of one record
//!   share every path the smoke's change leaves alone. Its lifespan is thus set by how
//!   much its estimate actually changes; a record whose light varies linearly in time
//!   keeps two keys per interval.
//! - **Interpolation.** At frame `t` in `[a, b]` a record's irradiance, per-axis fits and
//!   zone lengths are the piecewise-linear interpolation of its keys
//!   ([`TimedRecord::at`]; each key's zone passed the interpolation-error test at its own
//!   frame). Frame `t`'s cache
//!   is the records of both keys `a` and `b` (their fills followed cameras `a` and `b`,
//!   which bracket `t`'s): all of key `a`'s, and those of key `b` whose point the zones
//!   of `a`'s records at `b` do not cover (the rest would be evaluated for a region
//!   already served). A frame runs no fill of its own: where no zone covers a point the
//!   render lattice blends the covered corners around it.
//!
//! Every evaluation is a pure function of (frame scene, point, stream index), so a frame's
//! records depend only on the frames of its interval: shards, resumed runs and frames
//! rendered in any order give identical images, whatever the thread count.
//! The cost per interval is one fill (the next key's), two evaluations per record (each
//! key's records at the interval's other end) and the evaluations of the halving; every
//! frame still runs the render pass.

use super::create::RecordEstimate;
use super::frame::FrameCache;
use super::volume::CachedVolume;
use super::{VolumeCache, VolumeRecord, zone::AXES};
use crate::scene::Scene;
use crate::surface::luminance;
use glam::Vec3;
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::Instant;

/// A key's fill: its records, each with its paths' per-direction contributions.
type KeyFill = Vec<(VolumeRecord, Vec<f32>)>;

/// The scene of a sequence position (0-based), built on demand.
pub type SceneOf<'p> = dyn Fn(usize) -> Result<Arc<Scene>, String> + Sync + 'p;

/// Key frame positions of a sequence of `n` frames with lifespan `span` frames: every
/// `span`-th position from 0, and the last position.
pub fn key_frames(n: usize, span: usize) -> Vec<usize> {
    let span = span.max(1);
    let mut k: Vec<usize> = (0..n).step_by(span).collect();
    if n > 0 && k.last() != Some(&(n - 1)) {
        k.push(n - 1);
    }
    k
}

/// First record stream index of the fill at key position `c`: 2³² streams per key, so
/// no two keys' records share a random stream.
pub fn key_stream_base(c: usize) -> u64 {
    (c as u64 + 1) << 32
}

/// One estimate of a record at a frame: E, the per-axis fits and the zone's lengths.
#[derive(Clone, Debug)]
struct Key {
    frame: usize,
    irradiance: Vec3,
    g1: [Vec3; AXES],
    g2: [Vec3; AXES],
    lengths: [f32; AXES],
    /// Y(e_k) of each direction's path (paired streams).
    per_direction: Vec<f32>,
}

impl Key {
    fn of(frame: usize, r: &VolumeRecord, per_direction: Vec<f32>) -> Key {
        Key {
            frame,
            per_direction,
            irradiance: r.irradiance,
            g1: r.g1,
            g2: r.g2,
            lengths: r.lengths,
        }
    }
}

/// A record over one interval between key frames: its point and its estimates at its
/// keys (sorted by frame).
#[derive(Clone, Debug)]
pub struct TimedRecord {
    record: VolumeRecord,
    /// The random stream: the creating key's seed and the record's index.
    seed: u64,
    index: u64,
    keys: Vec<Key>,
}

impl TimedRecord {
    fn new(
        frame: usize,
        record: VolumeRecord,
        per_direction: Vec<f32>,
        seed: u64,
        index: u64,
    ) -> TimedRecord {
        TimedRecord {
            keys: vec![Key::of(frame, &record, per_direction)],
            record,
            seed,
            index,
        }
    }

    /// Adds the estimate `e` at `frame` (the same point) as a key.
    fn add(&mut self, frame: usize, e: &RecordEstimate) {
        let at = self.keys.partition_point(|k| k.frame < frame);
        self.keys
            .insert(at, Key::of(frame, &e.record, e.per_direction.clone()));
    }

    /// Number of keys.
    pub fn keys(&self) -> usize {
        self.keys.len()
    }

    /// The record at `frame`: E, fits and zone lengths interpolated linearly between the
    /// keys around it, `E(t) = E_i + (E_{i+1} − E_i)(t − t_i)/(t_{i+1} − t_i)` (held
    /// outside the keys). Each key's zone passed the interpolation-error test at its
    /// frame; between two keys the zone moves from one to the other.
    pub fn at(&self, frame: usize) -> VolumeRecord {
        let mut r = self.record.clone();
        let (lo, hi, w) = self.bracket(frame);
        r.irradiance = lo.irradiance.lerp(hi.irradiance, w);
        r.g1 = std::array::from_fn(|a| lo.g1[a].lerp(hi.g1[a], w));
        r.g2 = std::array::from_fn(|a| lo.g2[a].lerp(hi.g2[a], w));
        r.lengths = std::array::from_fn(|a| lo.lengths[a] + (hi.lengths[a] - lo.lengths[a]) * w);
        r.max_length = r.lengths.iter().copied().fold(0.0, f32::max);
        r
    }

    /// The keys around `frame` and its weight between them, `(t − t_i)/(t_{i+1} − t_i)`
    /// (the nearest key twice, weight 0, outside the keys).
    fn bracket(&self, frame: usize) -> (&Key, &Key, f32) {
        let k = &self.keys;
        let i = k.partition_point(|x| x.frame <= frame);
        let (lo, hi) = match i {
            0 => (&k[0], &k[0]),
            i if i == k.len() => (&k[i - 1], &k[i - 1]),
            i => (&k[i - 1], &k[i]),
        };
        let w = if hi.frame > lo.frame {
            (frame - lo.frame) as f32 / (hi.frame - lo.frame) as f32
        } else {
            0.0
        };
        (lo, hi, w)
    }

    /// Relative difference (luminance) between the estimate `e` at `frame` and the
    /// current keys' interpolation there, beyond the difference's noise:
    /// `max(0, |δ| − 2σ_δ) / Ȳ` with `δ = Y(E) − Y(E(t))`, Ȳ the mean |Y| of `e` and of
    /// the two keys around `frame`. With paired streams, σ_δ comes from the paired
    /// per-direction differences `d_k = Y(e_k) − Y(e_k(t))` (interpolated the same way),
    /// `σ_δ² = Σ d_k² − (Σ d_k)²/N`: paths the smoke left alone differ by nothing, so only
    /// the change the smoke made counts as noise. Otherwise σ_δ is the standard error of
    /// Y(E) alone.
    fn interpolation_error(&self, frame: usize, e: &RecordEstimate) -> f32 {
        let (lo, hi, w) = self.bracket(frame);
        let y = luminance(e.record.irradiance);
        let delta = y - luminance(lo.irradiance.lerp(hi.irradiance, w));
        let n = e.per_direction.len();
        let sigma = if n > 0 && lo.per_direction.len() == n && hi.per_direction.len() == n {
            let w = w as f64;
            let (mut sum, mut sum2) = (0.0f64, 0.0f64);
            for k in 0..n {
                let (a, b) = (lo.per_direction[k] as f64, hi.per_direction[k] as f64);
                let d = e.per_direction[k] as f64 - (a + (b - a) * w);
                sum += d;
                sum2 += d * d;
            }
            (sum2 - sum * sum / n as f64).max(0.0).sqrt() as f32
        } else {
            e.sigma
        };
        let scale =
            (y.abs() + luminance(lo.irradiance).abs() + luminance(hi.irradiance).abs()) / 3.0;
        (delta.abs() - 2.0 * sigma).max(0.0) / scale.max(1e-30)
    }
}

/// Figures of the temporal cache for one frame.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct TemporalStats {
    /// Key fills run for this frame (0 when its interval was ready).
    pub key_fills: usize,
    /// Seconds in those fills.
    pub fill_seconds: f64,
    /// Records evaluated at other frames than their creation's, for this frame.
    pub evaluations: usize,
    /// Seconds in those evaluations.
    pub evaluation_seconds: f64,
    /// Evaluations not run because the frame's smoke, lights and settings are the
    /// creating key's (the creation's estimate copied).
    pub copied: usize,
    /// Records in this frame's cache (both keys' records).
    pub records: usize,
    /// Mean number of keys per record over this frame's interval.
    pub keys_per_record: f64,
    /// The frame's interval `[a, b]` (sequence positions).
    pub interval: (usize, usize),
}

/// The temporal radiance cache of a sequence (module doc): key fills, records over
/// intervals, and each frame's records interpolated in time.
pub struct TemporalCache<'p> {
    keys: Vec<usize>,
    tolerance: f32,
    scene_of: &'p SceneOf<'p>,
    scenes: BTreeMap<usize, Arc<Scene>>,
    fills: BTreeMap<usize, Arc<KeyFill>>,
    /// `(creation key position, interval index)` → the records over that interval.
    intervals: BTreeMap<(usize, usize), Arc<Vec<TimedRecord>>>,
    /// Per position, [`frame_fingerprint`] of its scene.
    fingerprints: BTreeMap<usize, u64>,
}

/// A hash of everything a record's estimate and a render-lattice corner depend on in
/// `scene`: the scene signature (geometry, lights, media coefficients, cache settings,
/// the camera in anisotropic smoke), the seed and every medium's density and emission
/// grids' content. Two frames with equal fingerprints give every record the same
/// estimate and every lattice corner the same value.
fn frame_fingerprint(scene: &Scene) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut h = std::collections::hash_map::DefaultHasher::new();
    super::frame::scene_signature(scene).hash(&mut h);
    scene.settings.seed.hash(&mut h);
    for m in &scene.media {
        m.density.fingerprint().hash(&mut h);
        if let Some(e) = &m.emission {
            (e.grid.fingerprint(), format!("{:?}", e.scale)).hash(&mut h);
        }
    }
    h.finish()
}

impl<'p> TemporalCache<'p> {
    /// The cache of a sequence of `n` frames whose position `f` has the scene
    /// `scene_of(f)`; lifespan and tolerance from `[cache] temporal_span` and
    /// `temporal_error` of `settings`.
    pub fn new(
        n: usize,
        settings: &crate::scene::CacheSettings,
        scene_of: &'p SceneOf<'p>,
    ) -> TemporalCache<'p> {
        TemporalCache {
            keys: key_frames(n, settings.temporal_span as usize),
            tolerance: settings.temporal_error,
            scene_of,
            scenes: BTreeMap::new(),
            fills: BTreeMap::new(),
            intervals: BTreeMap::new(),
            fingerprints: BTreeMap::new(),
        }
    }

    /// [`frame_fingerprint`] of position `f`'s scene, computed once.
    fn fingerprint(&mut self, f: usize) -> Result<u64, String> {
        if let Some(&h) = self.fingerprints.get(&f) {
            return Ok(h);
        }
        let h = frame_fingerprint(&*self.scene(f)?);
        self.fingerprints.insert(f, h);
        Ok(h)
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.keys.last().map_or(0, |&k| k + 1)
    }

    pub fn is_empty(&self) -> bool {
        self.keys.is_empty()
    }

    /// The scene of position `f` (built once while its interval is in use).
    pub fn scene(&mut self, f: usize) -> Result<Arc<Scene>, String> {
        if let Some(s) = self.scenes.get(&f) {
            return Ok(s.clone());
        }
        let s = (self.scene_of)(f)?;
        self.scenes.insert(f, s.clone());
        Ok(s)
    }

    /// Index of the interval holding position `f`: the last `j` with `keys[j] ≤ f`,
    /// and the last interval for the last position.
    fn interval_of(&self, f: usize) -> usize {
        let j = self.keys.partition_point(|&k| k <= f).saturating_sub(1);
        j.min(self.keys.len().saturating_sub(2))
    }

    /// The fill at key position `c` (module doc), with its own record streams.
    fn fill(&mut self, c: usize, stats: &mut TemporalStats) -> Result<Arc<KeyFill>, String> {
        if let Some(r) = self.fills.get(&c) {
            return Ok(r.clone());
        }
        let scene = self.scene(c)?;
        let start = Instant::now();
        let mut v = CachedVolume::unfilled(&scene);
        v.index_base = key_stream_base(c);
        v.paired_streams = true;
        if v.bounds.is_some() {
            v.run_fill(false);
        }
        let records: Arc<KeyFill> =
            Arc::new(v.cache.records.into_iter().zip(v.per_direction).collect());
        stats.key_fills += 1;
        stats.fill_seconds += start.elapsed().as_secs_f64();
        self.fills.insert(c, records.clone());
        Ok(records)
    }

    /// Evaluates `records[i].record`'s point with its stream at position `f`, for each
    /// `i` of `which` (records created at key `c`). Where `f`'s scene has `c`'s
    /// fingerprint (static smoke and lights) the estimate is the creation's, copied.
    fn evaluate(
        &mut self,
        records: &[TimedRecord],
        which: &[usize],
        (c, f): (usize, usize),
        stats: &mut TemporalStats,
    ) -> Result<Vec<RecordEstimate>, String> {
        if self.fingerprint(f)? == self.fingerprint(c)? {
            stats.copied += which.len();
            return Ok(which
                .iter()
                .map(|&i| {
                    let r = &records[i];
                    let key = r.keys.iter().find(|k| k.frame == c).unwrap_or(&r.keys[0]);
                    RecordEstimate {
                        record: r.record.clone(),
                        sigma: 0.0,
                        per_direction: key.per_direction.clone(),
                    }
                })
                .collect());
        }
        let scene = self.scene(f)?;
        let start = Instant::now();
        let mut v = CachedVolume::unfilled(&scene);
        v.paired_streams = true;
        let out = which
            .par_iter()
            .map(|&i| {
                let r = &records[i];
                v.create_record_with_error(r.record.position, r.seed, r.index)
            })
            .collect();
        stats.evaluations += which.len();
        stats.evaluation_seconds += start.elapsed().as_secs_f64();
        Ok(out)
    }

    /// The records created at key `c` over interval `j` (`c` is one of its ends): each
    /// evaluated at the other end, then halved where not linear in time (module doc).
    fn interval_records(
        &mut self,
        c: usize,
        j: usize,
        covered: Option<&VolumeCache>,
        stats: &mut TemporalStats,
    ) -> Result<Arc<Vec<TimedRecord>>, String> {
        if let Some(r) = self.intervals.get(&(c, j)) {
            return Ok(r.clone());
        }
        let (a, b) = (self.keys[j], self.keys[j + 1]);
        let base = key_stream_base(c);
        let created = self.fill(c, stats)?;
        let seed = self.scene(c)?.settings.seed;
        let mut timed: Vec<TimedRecord> = created
            .iter()
            .enumerate()
            .filter(|(_, (r, _))| covered.is_none_or(|v| v.covering(r.position).is_empty()))
            .map(|(i, (r, d))| TimedRecord::new(c, r.clone(), d.clone(), seed, base + i as u64))
            .collect();
        let all: Vec<usize> = (0..timed.len()).collect();
        let other = if c == a { b } else { a };
        if other != c {
            let ends = self.evaluate(&timed, &all, (c, other), stats)?;
            for (t, e) in timed.iter_mut().zip(&ends) {
                t.add(other, e);
            }
        }
        // Halving: intervals (record, lo, hi) whose middle is still to be tested.
        let mut todo: Vec<(usize, usize, usize)> = if b - a >= 2 {
            all.iter().map(|&i| (i, a, b)).collect()
        } else {
            Vec::new()
        };
        while !todo.is_empty() {
            let mut by_middle: BTreeMap<usize, Vec<(usize, usize, usize)>> = BTreeMap::new();
            for (i, lo, hi) in todo {
                by_middle
                    .entry((lo + hi) / 2)
                    .or_default()
                    .push((i, lo, hi));
            }
            let mut next = Vec::new();
            for (m, items) in by_middle {
                let which: Vec<usize> = items.iter().map(|x| x.0).collect();
                let estimates = self.evaluate(&timed, &which, (c, m), stats)?;
                for (&(i, lo, hi), e) in items.iter().zip(&estimates) {
                    let error = timed[i].interpolation_error(m, e);
                    timed[i].add(m, e);
                    if error > self.tolerance {
                        if m - lo >= 2 {
                            next.push((i, lo, m));
                        }
                        if hi - m >= 2 {
                            next.push((i, m, hi));
                        }
                    }
                }
            }
            todo = next;
        }
        let timed = Arc::new(timed);
        self.intervals.insert((c, j), timed.clone());
        Ok(timed)
    }

    /// Frame `f`'s scene and its whole volume cache ([`FrameCache::fixed_after`]): the
    /// records of the two keys of its interval at `f`'s time, with the render lattice of
    /// `previous` (what the frame before handed on) when its records, smoke, lights and
    /// settings were the same. Drops
    /// what earlier positions only needed, so frames are best asked for in increasing
    /// order (any order gives the same records and image).
    pub fn frame(
        &mut self,
        f: usize,
        previous: Option<FrameCache>,
    ) -> Result<(Arc<Scene>, FrameCache, TemporalStats), String> {
        if f >= self.len() {
            return Err(format!(
                "frame position {f} is past the sequence's {} frames",
                self.len()
            ));
        }
        let mut stats = TemporalStats::default();
        let mut records: Vec<VolumeRecord> = Vec::new();
        let (mut keys, mut count) = (0usize, 0usize);
        if self.keys.len() == 1 {
            records = (self.fill(self.keys[0], &mut stats)?.iter())
                .map(|(r, _)| r.clone())
                .collect();
            stats.interval = (f, f);
            (keys, count) = (records.len(), records.len());
        } else {
            let j = self.interval_of(f);
            let (a, b) = (self.keys[j], self.keys[j + 1]);
            stats.interval = (a, b);
            // What no later position in increasing order needs.
            self.intervals.retain(|&(_, jj), _| jj >= j);
            self.fills.retain(|&c, _| c >= a);
            let forward = self.interval_records(a, j, None, &mut stats)?;
            let backward = if self.intervals.contains_key(&(b, j)) {
                self.interval_records(b, j, None, &mut stats)?
            } else {
                let mut at_b = VolumeCache::default();
                at_b.extend(forward.iter().map(|t| t.at(b)));
                self.interval_records(b, j, Some(&at_b), &mut stats)?
            };
            for timed in [forward, backward] {
                keys += timed.iter().map(TimedRecord::keys).sum::<usize>();
                count += timed.len();
                records.extend(timed.iter().map(|t| t.at(f)));
            }
        }
        let scene = self.scene(f)?;
        self.scenes.retain(|&p, _| p >= f);
        let first_kept = self.keys[self.interval_of(f)];
        self.fingerprints.retain(|&p, _| p >= first_kept);
        stats.records = records.len();
        stats.keys_per_record = keys as f64 / count.max(1) as f64;
        let next = key_stream_base(self.len());
        let fingerprint = self.fingerprint(f)?;
        Ok((
            scene,
            FrameCache::fixed_after(records, next, fingerprint, previous),
            stats,
        ))
    }
}
