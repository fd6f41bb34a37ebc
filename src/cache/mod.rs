//! The thesis' method: volume and surface irradiance caches (METHOD.md §2–3).
//!
//! Where each part lives:
//! - [`CachedVolume`] (`volume.rs`): the method over one scene, its figures.
//! - the fill, Algorithm 1 and the surface fill: [`fill`];
//! - creating a volume record (its paths, equivalent sources, zone): `create.rs`, with
//!   the zone's 18 axes and border in [`zone`], the shortening test in [`record`], the
//!   equivalent point sources and fits in [`sources`];
//! - which parts of a ray the zones cover (bounding sphere, dichotomic zone
//!   intersection, unions, the trapezoid rule): [`coverage`], over the record tree
//!   ([`tree`]) and [`VolumeCache`] (records + tree, interpolation);
//! - the integral along a ray, voxel or trapezoid (`estimate.rs`), the lookups through
//!   the render lattice ([`lattice`]) and the records' memo ([`memo`]) (`lookup.rs`);
//! - anisotropic smoke: records of the light scattered toward the camera
//!   ([`view_phase`]);
//! - temporal reuse in sequences: `temporal.rs` (volume records, what a frame hands to
//!   the next in `frame.rs`), `surface_temporal.rs`; temporal radiance caching over
//!   known frames (records interpolated in time between keys): [`lifespan`];
//! - the surface cache (ARIC, MDIC, HMDIC, Hessian): [`surface`], records created in
//!   `surface_create.rs`, zones in [`surface_zone`] and [`surface_record`], the
//!   Hessian baseline's ellipses in [`surface_hessian`].
//!
//! `integrator::cached` is the method as a rendering method (one camera sample).

pub mod coverage;
mod create;
mod estimate;
pub mod fill;
mod frame;
pub mod lattice;
pub mod lifespan;
mod lookup;
pub mod memo;
pub mod record;
pub mod sources;
pub mod surface;
mod surface_create;
pub mod surface_guide;
pub mod surface_hessian;
pub mod surface_record;
mod surface_temporal;
pub mod surface_zone;
mod temporal;
pub mod tree;
pub mod view_phase;
mod volume;
pub mod zone;

pub use frame::FrameCache;
pub use lifespan::{TemporalCache, TemporalStats};
pub use record::VolumeRecord;
pub use surface::{CachedSurfaces, SegmentSmoke, SmokeSegments, SurfaceFrame, SurfaceStats};
pub use surface_create::{RecordSite, shadow_subsets};
pub use volume::{CacheStats, CachedVolume};

use glam::Vec3;
use tree::SphereTree;

/// Records and their tree.
#[derive(Clone, Debug, Default)]
pub struct VolumeCache {
    pub records: Vec<VolumeRecord>,
    /// Each record's zone bounding box ([`VolumeRecord::bounding_box`]).
    boxes: Vec<(Vec3, Vec3)>,
    /// Each record's border planes (the fast inside test of the coverage search).
    planes: Vec<zone::BorderPlanes>,
    tree: SphereTree,
}

impl VolumeCache {
    /// Adds records and rebuilds the tree (over the zones' bounding boxes).
    pub fn extend(&mut self, new: impl IntoIterator<Item = VolumeRecord>) {
        // Per-record bounds of the records already there are kept (records are only
        // appended); recomputed whole if `records` was changed directly.
        if self.boxes.len() != self.records.len() || self.planes.len() != self.records.len() {
            self.boxes.clear();
            self.planes.clear();
        }
        self.records.extend(new);
        let known = self.boxes.len();
        for r in &self.records[known..] {
            self.boxes.push(r.bounding_box());
            self.planes.push(zone::BorderPlanes::new(&r.lengths));
        }
        let c: Vec<Vec3> = self.records.iter().map(|r| r.position).collect();
        self.tree = SphereTree::build_boxes(&c, &self.boxes);
    }

    /// Whether `p` is inside record `i`'s zone (the border-plane test, same verdict as
    /// [`VolumeRecord::contains`] up to rounding at the border).
    #[inline]
    pub fn zone_contains(&self, i: usize, p: Vec3) -> bool {
        let r = &self.records[i];
        if r.sphere {
            return (p - r.position).length_squared() < r.max_length * r.max_length;
        }
        self.planes[i].contains(r.max_length, p - r.position)
    }

    /// The part of `[t0, t1]` of the ray `o + t d` inside record `i`'s bounding sphere
    /// and zone bounding box: the chord the dichotomic search bisects.
    pub fn chord(&self, i: usize, o: Vec3, d: Vec3, t0: f32, t1: f32) -> Option<(f32, f32)> {
        let r = &self.records[i];
        let (a, b) = crate::ray::sphere_span(o, d, r.position, r.max_length, t0, t1)?;
        let (lo, hi) = self.boxes[i];
        let (a, b) = crate::ray::box_span(o, Vec3::ONE / d, lo, hi, a, b);
        (a < b).then_some((a, b))
    }

    /// Interpolated E_4π at `p`: `Σ w_R E_R(p) / Σ w_R` over records whose zone
    /// contains p; `None` when no zone does.
    pub fn interpolate(&self, p: Vec3) -> Option<Vec3> {
        let mut sums = (0.0f32, Vec3::ZERO);
        self.tree
            .point(p, |i| self.accumulate(i as usize, p, &mut sums));
        let (sw, se) = sums;
        (sw > 0.0).then(|| se / sw)
    }

    /// Adds record `i`'s terms of the interpolation sums `(Σ w_R, Σ w_R E_R(p))` at `p`
    /// (nothing when its zone does not contain p): the terms [`interpolate`](Self::interpolate)
    /// adds up, so that sums can be kept and extended as records are created.
    #[inline]
    pub fn accumulate(&self, i: usize, p: Vec3, sums: &mut (f32, Vec3)) {
        if !self.zone_contains(i, p) {
            return;
        }
        if let Some((w, e)) = self.records[i].lookup(p) {
            let w = w.min(1e6);
            sums.0 += w;
            sums.1 += w * e;
        }
    }

    /// Indices of the records whose zone contains `p` (via the tree).
    pub fn covering(&self, p: Vec3) -> Vec<u32> {
        let mut v = Vec::new();
        self.tree.point(p, |i| {
            if self.zone_contains(i as usize, p) {
                v.push(i)
            }
        });
        v.sort_unstable();
        v
    }

    /// Sorted disjoint intervals of `[t0, t1]` (ray `o + t d`, unit d) covered by zones:
    /// for each record whose bounds the ray crosses, the dichotomic zone interval on the
    /// chord through its bounding sphere and box
    /// ([`chords_from`](Self::chords_from) from record 0, then
    /// [`cover_chords`](Self::cover_chords)).
    pub fn covered(&self, o: Vec3, d: Vec3, t0: f32, t1: f32, bisections: u32) -> Vec<(f32, f32)> {
        let chords = self.chords_from(o, d, t0, t1, 0);
        self.cover_chords(o, d, bisections, &chords, Vec::new())
    }

    /// Each zone's own interval on `[t0, t1]` of the ray (unit d), found by the
    /// dichotomic search on its record's chord ([`chords_from`](Self::chords_from)), in the
    /// chords' order: the intervals the thesis' trapezoid rule takes its control points
    /// from (entry, middle and exit of every record crossed).
    pub fn zone_intervals(
        &self,
        o: Vec3,
        d: Vec3,
        t0: f32,
        t1: f32,
        bisections: u32,
    ) -> Vec<(f32, f32)> {
        self.chords_from(o, d, t0, t1, 0)
            .into_iter()
            .filter_map(|(i, a, b)| {
                coverage::dichotomic_interval(a, b, bisections, |t| {
                    self.zone_contains(i as usize, o + d * t)
                })
            })
            .collect()
    }

    /// The chords `(record, a, b)` of `[t0, t1]` through the bounding sphere and box of
    /// each record from index `first` on (via the tree), longest first (ties by index).
    pub fn chords_from(
        &self,
        o: Vec3,
        d: Vec3,
        t0: f32,
        t1: f32,
        first: usize,
    ) -> Vec<(u32, f32, f32)> {
        let mut chords: Vec<(u32, f32, f32)> = Vec::new();
        self.tree.segment(o, d, t0, t1, |i| {
            if (i as usize) < first {
                return;
            }
            if let Some((a, b)) = self.chord(i as usize, o, d, t0, t1) {
                chords.push((i, a, b));
            }
        });
        chords.sort_unstable_by(|x, y| (y.2 - y.1).total_cmp(&(x.2 - x.1)).then(x.0.cmp(&y.0)));
        chords
    }

    /// The union of `known` and the zone intervals of `chords` (longest first, from
    /// [`chords_from`](Self::chords_from)). With `known` the coverage by the records
    /// before index `first` and `chords` those of the records from `first` on, this is
    /// [`covered`](Self::covered) by all of them: the fill adds records between its
    /// iterations and only tests the new ones. A chord already inside the union is
    /// skipped without its dichotomic search: its zone interval is part of the chord, so
    /// it cannot change the union (the result is the same union, cheaper where zones
    /// overlap); longest chords first lets the most later ones be skipped.
    pub fn cover_chords(
        &self,
        o: Vec3,
        d: Vec3,
        bisections: u32,
        chords: &[(u32, f32, f32)],
        known: Vec<(f32, f32)>,
    ) -> Vec<(f32, f32)> {
        let mut u = known;
        for &(i, a, b) in chords {
            if coverage::contains(&u, a, b) {
                continue;
            }
            let i = i as usize;
            if let Some(iv) = coverage::dichotomic_interval(a, b, bisections, |t| {
                self.zone_contains(i, o + d * t)
            }) {
                coverage::insert(&mut u, iv);
            }
        }
        u
    }

    /// Records whose bounding sphere and zone box the segment crosses (via the tree), sorted.
    pub fn crossing(&self, o: Vec3, d: Vec3, t0: f32, t1: f32) -> Vec<u32> {
        let mut v = Vec::new();
        self.tree.segment(o, d, t0, t1, |i| {
            if self.chord(i as usize, o, d, t0, t1).is_some() {
                v.push(i)
            }
        });
        v.sort_unstable();
        v
    }
}
