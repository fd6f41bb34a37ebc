//! Surface records in smoke whose hemisphere rays take their first segment's smoke from
//! the volume cache (`[cache] surface_smoke`): in-scattered light integrated along the
//! segment with the volume records' E, transmittance as a weight, instead of
//! delta-tracked collisions.

mod common;

use common::{write_box, write_scene};
use fumee::cache::CachedVolume;
use fumee::cache::{CachedSurfaces, RecordSite};
use fumee::scene::Scene;
use fumee::surface::luminance;
use glam::Vec3;

/// A 4 × 4 m grey floor (albedo 0.5) at z = 0 under a 0.4 m emissive panel at z = 1.2,
/// with a 1 m wide, 0.5 m high slab of thin homogeneous smoke (σ_t = 0.8 /m, albedo 0.9:
/// τ = 0.4 across it) from z = 0.25 to 0.75. No other light. `camera` and `cache` set
/// the view (the volume cache's fill follows the camera rays) and the settings.
fn smoke_room(camera: &str, cache: &str, albedo: f32) -> String {
    format!(
        "light = []\n{camera}\n[render]\nmethod = \"cached\"\nspp = 4\n[cache]\n{cache}\n\
         [[volume]]\nfile = \"slab.vdb\"\ndensity_scale = 0.8\nalbedo = {albedo}\n\
         [[quad]]\ncorner = [-2, -2, 0]\nedge_u = [4, 0, 0]\nedge_v = [0, 4, 0]\nalbedo = 0.5\n\
         [[quad]]\ncorner = [-0.2, -0.2, 1.2]\nedge_u = [0.4, 0, 0]\nedge_v = [0, 0.4, 0]\nalbedo = 0\nemission = 40\n"
    )
}

fn mean_sd(v: &[f32]) -> (f32, f32) {
    let n = v.len() as f32;
    let m = v.iter().sum::<f32>() / n;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f32>() / (n - 1.0);
    (m, var.sqrt())
}

/// A floor record under the slab: E with its hemisphere rays' smoke from the volume
/// cache agrees with E from path-traced rays (16384 of them) within 3 % (the volume
/// cache's interpolation error in homogeneous smoke, ~1–2 %, plus the records' noise:
/// the mean of 6 seeds of 1024 rays), while the in-scattered light the smoke adds is
/// ≥ 10 % of E (so the test sees it; measured +1.0 %). And it is less noisy: with
/// 16384 light samples (so the direct part's noise is small) the spread over seeds is
/// below 0.6 × the path-traced spread with the same 1024 rays (measured 0.26: each ray
/// integrates the slab's light instead of colliding with it with probability
/// 1 − e^{−τ} ≈ 0.3 and carrying all of it).
#[test]
fn surface_records_take_the_smoke_from_the_volume_cache() {
    let dir = tempfile::tempdir().unwrap();
    // Voxels of 1/16 m: x, y ∈ [−0.5, 0.5], z ∈ [0.25, 0.75] (centres one voxel inside).
    let h = 1.0 / 16.0;
    write_box(
        dir.path(),
        "slab.vdb",
        h,
        [-0.5 + h / 2.0, -0.5 + h / 2.0, 0.25 + h / 2.0],
        [0, 0, 0],
        [15, 15, 7],
        1.0,
    );
    let overview = "[camera]\nposition = [0, -2.2, 1.6]\nlook_at = [0, 0, 0.4]\nfov = 60\nresolution = [48, 36]";
    let one_pixel = "[camera]\nposition = [1.5, 1.5, 2.0]\nlook_at = [1.5, 1.5, 0]\nup = [0, 1, 0]\nfov = 1\nresolution = [1, 1]";
    let load = |camera: &str, cache: &str, albedo: f32| {
        Scene::load(&write_scene(dir.path(), &smoke_room(camera, cache, albedo))).unwrap()
    };
    // The volume cache: tight zones (0.25 mean free path), as for the corridor bench.
    let volume_scene = load(
        overview,
        "max_optical_radius = 0.25\nmax_radius_voxels = 4",
        0.9,
    );
    let volume = CachedVolume::fill(&volume_scene, false);
    assert!(volume.cache.records.len() > 20, "the fill made records");
    let aric = load(
        one_pixel,
        "surfaces = \"aric\"\nsurface_directions = 1024\nsurface_light_samples = 16384",
        0.9,
    );
    let surfaces = CachedSurfaces::fill(&aric, false).unwrap();
    let hi_scene = load(
        one_pixel,
        "surfaces = \"aric\"\nsurface_directions = 16384\nsurface_light_samples = 4096",
        0.9,
    );
    let hi = CachedSurfaces::fill(&hi_scene, false).unwrap();
    let clear_scene = load(
        one_pixel,
        "surfaces = \"aric\"\nsurface_directions = 16384\nsurface_light_samples = 4096",
        0.0,
    );
    let clear = CachedSurfaces::fill(&clear_scene, false).unwrap();
    let (x, z, albedo) = (Vec3::new(0.1, 0.05, 0.0), Vec3::Z, Vec3::splat(0.5));
    let e = |t: &CachedSurfaces, seed: u64, smoke: bool| {
        let oracle: Option<&dyn fumee::cache::SmokeSegments> = smoke.then_some(&volume);
        luminance(
            t.create_record_with(
                RecordSite {
                    x,
                    ng: z,
                    ns: z,
                    view: -z,
                    albedo,
                },
                seed,
                0,
                oracle,
            )
            .irradiance,
        )
    };
    let truth = e(&hi, 100, false);
    let absorbing = e(&clear, 100, false);
    assert!(
        truth > 1.1 * absorbing,
        "the slab's in-scattered light is {truth} − {absorbing}: too small to test"
    );
    let with_cache: Vec<f32> = (1..=6).map(|s| e(&surfaces, s, true)).collect();
    let with_paths: Vec<f32> = (1..=6).map(|s| e(&surfaces, s, false)).collect();
    let (m_cache, sd_cache) = mean_sd(&with_cache);
    let (m_path, sd_path) = mean_sd(&with_paths);
    println!(
        "E: truth {truth:.4} (absorbing smoke {absorbing:.4}); cache {m_cache:.4} ± {sd_cache:.4}, paths {m_path:.4} ± {sd_path:.4}"
    );
    assert!(
        (m_cache - truth).abs() < 0.03 * truth,
        "volume-cache smoke: E {m_cache} vs {truth}"
    );
    assert!(
        sd_cache < 0.6 * sd_path,
        "spread with the volume cache {sd_cache} vs path-traced {sd_path}"
    );
}
