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
