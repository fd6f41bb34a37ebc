//! What a cached render hands to the next frame of a sequence ([`FrameCache`]), and the
//! signature of what every record depends on besides the local smoke.

use super::memo::RecordMemo;
use super::{SurfaceFrame, VolumeCache, zone};
use crate::scene::Scene;

/// What a cached render hands to the next frame of a sequence (temporal reuse).
#[derive(Clone, Debug, Default)]
pub struct FrameCache {
    pub cache: VolumeCache,
    /// Per record: optical depth along each axis in the frame that created it.
    pub(super) depths: Vec<[f32; zone::AXES]>,
    /// Hash of what every record depends on besides the local smoke.
    pub(super) signature: u64,
    /// First record stream index free for the next frame.
    pub(super) next_index: u64,
    /// The memoised irradiance of the records (`cache::memo`).
    pub(super) memo: Option<RecordMemo>,
    /// The surface cache's records (`[cache] surfaces`), validated by their own smoke
    /// test (`CachedSurfaces::reuse`) when the signature still matches.
    pub(super) surface: Option<SurfaceFrame>,
    /// The records are this frame's whole volume cache (no validation, no fill):
    /// [`FrameCache::fixed`].
    pub(super) fixed: bool,
    /// Fixed frames: the render lattice, with the fingerprint of the smoke, lights and
    /// settings its corner values were computed for (`cache::lifespan`).
    pub(super) lattice: Option<std::sync::Arc<super::lattice::Lattice>>,
    pub(super) fingerprint: Option<u64>,
}

impl FrameCache {
    /// The cache that starts a sequence: no records, but the frame it seeds builds the
    /// irradiance lattice (`[cache] temporal_lattice`) that the next frame carries.
    pub fn start() -> FrameCache {
        FrameCache::default()
    }

    /// A frame's whole volume cache given in advance: the render uses exactly `records`
    /// (the temporal cache's records evaluated at the frame's time,
    /// `cache::lifespan`), with no validation and no fill; `next_index` is the first
    /// record stream index of the records' own numbering the frame may not reuse.
    pub fn fixed(records: Vec<super::VolumeRecord>, next_index: u64) -> FrameCache {
        let mut cache = VolumeCache::default();
        cache.extend(records);
        FrameCache {
            cache,
            next_index,
            fixed: true,
            ..FrameCache::default()
        }
    }

    /// [`fixed`](Self::fixed) for a frame whose smoke, lights and settings have the
    /// fingerprint `fingerprint`, carrying from `previous` (what the frame before,
    /// rendered from a fixed cache, handed on) the render lattice when its records are
    /// exactly `records` and its fingerprint is this one.
    pub fn fixed_after(
        records: Vec<super::VolumeRecord>,
        next_index: u64,
        fingerprint: u64,
        previous: Option<FrameCache>,
    ) -> FrameCache {
        let same = previous.filter(|p| p.fixed && p.cache.records == records);
        let mut f = FrameCache::fixed(records, next_index);
        f.fingerprint = Some(fingerprint);
        if let Some(p) = same
            && p.fingerprint == Some(fingerprint)
        {
            f.lattice = p.lattice;
        }
        f
    }

    /// Volume records carried.
    pub fn len(&self) -> usize {
        self.cache.records.len()
    }

    /// Surface records carried.
    pub fn surface_len(&self) -> usize {
        self.surface.as_ref().map_or(0, |s| s.len())
    }

    pub fn is_empty(&self) -> bool {
        self.cache.records.is_empty()
    }
}

/// Hash of the geometry, lights, media coefficients and settings a scene's records depend
/// on (and the camera's position in anisotropic smoke, `cache::view_phase`).
pub(super) fn scene_signature(scene: &Scene) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut h = std::collections::hash_map::DefaultHasher::new();
    scene.surfaces.fingerprint().hash(&mut h);
    format!("{:?}", scene.lights.lights).hash(&mut h);
    for m in &scene.media {
        format!("{:?} {:?} {}", m.sigma_t_scale, m.sigma_s_scale, m.g).hash(&mut h);
        m.emission.is_some().hash(&mut h);
    }
    // Anisotropic smoke: records hold the light scattered toward the camera.
    if scene.media.iter().any(|m| m.g != 0.0) {
        format!("{:?}", scene.camera.position).hash(&mut h);
    }
    let s = &scene.settings;
    let mut c = s.cache.clone();
    c.temporal_tolerance = 0.0;
    c.record_image = false;
    format!(
        "{:?} {} {} {}",
        c, s.max_bounces, s.volume_bounces, s.surface_bounces
    )
    .hash(&mut h);
    h.finish()
}
