//! Multi-jittered pixel samples: stratified and unbiased, and a lower error than
//! independent jitter on a pixel with an edge.

use fumee::sampling::{Rng, multi_jittered, pixel_pattern};

#[test]
fn multi_jittered_samples_are_stratified_on_the_grid_and_both_axes() {
    for n in [1u32, 2, 3, 4, 7, 9, 12, 16, 30, 64, 100] {
        for pattern in [1u32, 77, 0xDEAD_BEEF] {
            let pts: Vec<(f32, f32)> = (0..n).map(|s| multi_jittered(s, n, pattern)).collect();
            for &(x, y) in &pts {
                assert!((0.0..1.0).contains(&x) && (0.0..1.0).contains(&y));
            }
            let m = ((n as f32).sqrt() as u32).max(1);
            if n % m == 0 {
                // One point per cell of the m × n/m grid.
                let rows = n / m;
                let mut cells: Vec<u32> = pts
                    .iter()
                    .map(|&(x, y)| (y * rows as f32) as u32 * m + (x * m as f32) as u32)
                    .collect();
                cells.sort_unstable();
                assert_eq!(cells, (0..n).collect::<Vec<_>>(), "grid, n = {n}");
                // n-rooks: one point per 1/n column and per 1/n row.
                for axis in 0..2 {
                    let mut c: Vec<u32> = pts
                        .iter()
                        .map(|&p| ((if axis == 0 { p.0 } else { p.1 }) * n as f32) as u32)
                        .collect();
                    c.sort_unstable();
                    assert_eq!(c, (0..n).collect::<Vec<_>>(), "rooks, n = {n}, axis {axis}");
                }
            }
        }
    }
}

#[test]
fn each_multi_jittered_sample_is_uniform_over_the_pixel() {
    // Over many patterns, sample s's position has the uniform mean 1/2 and variance 1/12
    // (within 4 standard errors of 20 000 draws).
    let (n, draws) = (16u32, 20_000u32);
    for s in [0u32, 5, 15] {
        let (mut sx, mut sxx) = (0.0f64, 0.0f64);
        for p in 0..draws {
            let (x, _) = multi_jittered(s, n, pixel_pattern(9, p as u64));
            sx += x as f64;
            sxx += (x as f64) * (x as f64);
        }
        let mean = sx / draws as f64;
        let var = sxx / draws as f64 - mean * mean;
        let se = (1.0f64 / 12.0 / draws as f64).sqrt();
        assert!((mean - 0.5).abs() < 4.0 * se, "sample {s}: mean {mean}");
        assert!(
            (var - 1.0 / 12.0).abs() < 0.004,
            "sample {s}: variance {var}"
        );
    }
}

#[test]
fn multi_jittered_pixels_estimate_an_edge_with_less_error_than_independent_jitter() {
    // Coverage of the half-plane x + 0.3 y < 0.65 in the unit pixel (exact 0.5) by 64
    // samples: stratified sampling's error on an edge falls as n^-3/4 instead of n^-1/2
    // (a ratio of 64^-1/4 ≈ 0.35 at 64); require at most half of independent jitter's RMS.
    let inside = |x: f32, y: f32| f64::from(u8::from(x + 0.3 * y < 0.65));
    let exact = 0.5;
    let (n, trials) = (64u32, 2000u64);
    let (mut e_mj, mut e_ind) = (0.0f64, 0.0f64);
    for t in 0..trials {
        let pattern = pixel_pattern(3, t);
        let mj: f64 = (0..n)
            .map(|s| {
                let (x, y) = multi_jittered(s, n, pattern);
                inside(x, y)
            })
            .sum::<f64>()
            / n as f64;
        let mut rng = Rng::for_sample(3, t, 0);
        let ind: f64 = (0..n)
            .map(|_| inside(rng.uniform(), rng.uniform()))
            .sum::<f64>()
            / n as f64;
        e_mj += (mj - exact).powi(2);
        e_ind += (ind - exact).powi(2);
    }
    let (e_mj, e_ind) = (
        (e_mj / trials as f64).sqrt(),
        (e_ind / trials as f64).sqrt(),
    );
    assert!(
        e_mj < 0.5 * e_ind,
        "multi-jittered {e_mj} vs independent {e_ind}"
    );
}

/// `[render] edge_spp`: pixels straddling a geometric edge take more samples. An
/// emissive quad (radiance 1) covers the image left of x = 8.3 pixels (plane facing the
/// camera, so coverage is exact: pixel column 8 is 30 % covered). With 4 spp the
/// column-8 pixels miss 0.3 by ≥ 0.04 somewhere (the control); with 1024 samples in edge
/// pixels every one is within 0.02, `is_edge_pixel` picks column 8 and no other, and
/// every other pixel is bit-identical to the 4-spp render (same samples).
#[test]
fn edge_pixels_take_edge_spp_and_only_they_change() {
    let dir = tempfile::tempdir().unwrap();
    let (w, d, half) = (16.0f32, 3.0f32, 10f32.to_radians().tan());
    let x_edge = (2.0 * 8.3 / w - 1.0) * d * half;
    let text = |edge: u32| {
        format!(
            "light = []\n[camera]\nposition = [0, -3, 0]\nlook_at = [0, 0, 0]\nup = [0, 0, 1]\nfov = 20\nresolution = [16, 16]\n\
             [render]\nmethod = \"path\"\nspp = 4\nedge_spp = {edge}\n\
             [[quad]]\ncorner = [{}, 0, -5]\nedge_u = [10, 0, 0]\nedge_v = [0, 0, 10]\nalbedo = 0\nemission = 1\n",
            x_edge - 10.0
        )
    };
    let render = |edge: u32| {
        let p = dir.path().join(format!("edge_{edge}.toml"));
        std::fs::write(&p, text(edge)).unwrap();
        let scene = fumee::scene::Scene::load(&p).unwrap();
        let edges: Vec<(u32, u32)> = (0..16)
            .flat_map(|j| (0..16).map(move |i| (i, j)))
            .filter(|&(i, j)| fumee::integrator::is_edge_pixel(&scene, i, j))
            .collect();
        (fumee::integrator::render(&scene, false).0, edges)
    };
    let (plain, edges) = render(0);
    let (sharp, _) = render(1024);
    assert_eq!(edges, (0..16).map(|j| (8, j)).collect::<Vec<_>>());
    let value = |img: &fumee::film::Image, i: usize, j: usize| img.pixels[j * 16 + i][1];
    let worst = |img: &fumee::film::Image| {
        (0..16)
            .map(|j| (value(img, 8, j) - 0.3).abs())
            .fold(0.0f32, f32::max)
    };
    assert!(worst(&plain) >= 0.04, "4 spp: {}", worst(&plain));
    assert!(worst(&sharp) < 0.02, "edge_spp 1024: {}", worst(&sharp));
    for j in 0..16 {
        for i in (0..16).filter(|&i| i != 8) {
            assert_eq!(
                plain.pixels[j * 16 + i],
                sharp.pixels[j * 16 + i],
                "({i}, {j})"
            );
        }
    }
}
