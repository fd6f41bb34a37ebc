//! Animation curves: the camera path (Catmull–Rom on positions and look_at points,
//! linear on the field of view) and linear light keyframes. Time is in output frame
//! numbers (a key at `time = 12.5` lies halfway between frames 12 and 13); before the
//! first key and after the last one the curves hold the end values.
//!
//! Catmull–Rom with non-uniform key times: on each segment `[t_i, t_{i+1}]` a cubic
//! Hermite curve with tangents `m_i = (P_{i+1} − P_{i−1}) / (t_{i+1} − t_{i−1})`
//! (one-sided differences at the two end keys), so the curve passes through every
//! key and its velocity is continuous.

use glam::Vec3;

/// A key's time must be finite and keys strictly increasing.
fn check_times(what: &str, times: &[f64]) -> Result<(), String> {
    if times.is_empty() {
        return Err(format!("{what}: no keyframes"));
    }
    for (k, t) in times.iter().enumerate() {
        if !t.is_finite() || t.abs() > 1e9 {
            return Err(format!("{what}[{k}].time must be finite (got {t})"));
        }
        if k > 0 && *t <= times[k - 1] {
            return Err(format!(
                "{what}: key times must increase strictly (key {k} at {t} after {})",
                times[k - 1]
            ));
        }
    }
    Ok(())
}

/// Index of the segment holding `t` and the parameter in it, or the clamped end key.
fn locate(times: &[f64], t: f64) -> Result<(usize, f64), usize> {
    let n = times.len();
    if n == 1 || t <= times[0] {
        return Err(0);
    }
    if t >= times[n - 1] {
        return Err(n - 1);
    }
    let i = times.partition_point(|&x| x <= t) - 1;
    Ok((i, (t - times[i]) / (times[i + 1] - times[i])))
}

/// Catmull–Rom interpolation of `points` at key `times` (see the module doc).
pub fn catmull_rom(times: &[f64], points: &[Vec3], t: f64) -> Vec3 {
    let (i, s) = match locate(times, t) {
        Ok(x) => x,
        Err(k) => return points[k],
    };
    let n = times.len();
    let tangent = |k: usize| -> Vec3 {
        let (a, b) = (k.saturating_sub(1), (k + 1).min(n - 1));
        (points[b] - points[a]) / (times[b] - times[a]) as f32
    };
    let dt = (times[i + 1] - times[i]) as f32;
    let (m0, m1) = (tangent(i) * dt, tangent(i + 1) * dt);
    let s = s as f32;
    let (s2, s3) = (s * s, s * s * s);
    let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
    let h10 = s3 - 2.0 * s2 + s;
    let h01 = -2.0 * s3 + 3.0 * s2;
    let h11 = s3 - s2;
    points[i] * h00 + m0 * h10 + points[i + 1] * h01 + m1 * h11
}

/// Linear interpolation of `values` at key `times`, holding the end values.
pub fn linear<T>(times: &[f64], values: &[T], t: f64) -> T
where
    T: Copy + std::ops::Mul<f32, Output = T> + std::ops::Add<Output = T>,
{
    match locate(times, t) {
        Err(k) => values[k],
        Ok((i, s)) => values[i] * (1.0 - s as f32) + values[i + 1] * s as f32,
    }
}

/// A camera keyframe.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraKey {
    pub time: f64,
    pub position: Vec3,
    pub look_at: Vec3,
    /// Vertical field of view, degrees.
    pub fov: f32,
}

/// A camera path through keyframes.
#[derive(Clone, Debug)]
pub struct CameraPath {
    times: Vec<f64>,
    positions: Vec<Vec3>,
    look_ats: Vec<Vec3>,
    fovs: Vec<f32>,
}

impl CameraPath {
    /// Checks the keys (finite, increasing times, fov in (0, 180), position ≠ look_at).
    pub fn new(keys: &[CameraKey]) -> Result<CameraPath, String> {
        let times: Vec<f64> = keys.iter().map(|k| k.time).collect();
        check_times("sequence.camera", &times)?;
        for (n, k) in keys.iter().enumerate() {
            for (what, v) in [("position", k.position), ("look_at", k.look_at)] {
                if !v.is_finite() || v.abs().max_element() > 1e7 {
                    return Err(format!(
                        "sequence.camera[{n}].{what} must be finite and within ±1e7 m (got {:?})",
                        v.to_array()
                    ));
                }
            }
            if (k.position - k.look_at).length() < 1e-6 {
                return Err(format!(
                    "sequence.camera[{n}]: position and look_at coincide"
                ));
            }
            if !k.fov.is_finite() || k.fov <= 0.0 || k.fov >= 180.0 {
                return Err(format!(
                    "sequence.camera[{n}].fov must be in (0, 180) degrees (got {})",
                    k.fov
                ));
            }
        }
        Ok(CameraPath {
            times,
            positions: keys.iter().map(|k| k.position).collect(),
            look_ats: keys.iter().map(|k| k.look_at).collect(),
            fovs: keys.iter().map(|k| k.fov).collect(),
        })
    }

    /// Reads a CSV path: a header `time,px,py,pz,lx,ly,lz,fov` then one key per line
    /// (`#` comments and blank lines are ignored).
    pub fn from_csv(text: &str, what: &str) -> Result<CameraPath, String> {
        let mut keys = Vec::new();
        let mut header = false;
        for (n, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let cells: Vec<&str> = line.split(',').map(str::trim).collect();
            if !header {
                let want = ["time", "px", "py", "pz", "lx", "ly", "lz", "fov"];
                if cells != want {
                    return Err(format!(
                        "{what}:{}: the header must be time,px,py,pz,lx,ly,lz,fov (got '{line}')",
                        n + 1
                    ));
                }
                header = true;
                continue;
            }
            if cells.len() != 8 {
                return Err(format!(
                    "{what}:{}: expected 8 numbers, got {} ('{line}')",
                    n + 1,
                    cells.len()
                ));
            }
            let mut v = [0f64; 8];
            for (k, c) in cells.iter().enumerate() {
                v[k] = c
                    .parse()
                    .map_err(|_| format!("{what}:{}: '{c}' is not a number", n + 1))?;
            }
            keys.push(CameraKey {
                time: v[0],
                position: Vec3::new(v[1] as f32, v[2] as f32, v[3] as f32),
                look_at: Vec3::new(v[4] as f32, v[5] as f32, v[6] as f32),
                fov: v[7] as f32,
            });
        }
        if keys.is_empty() {
            return Err(format!(
                "{what}: no keyframes (a header and at least one line)"
            ));
        }
        CameraPath::new(&keys).map_err(|e| format!("{what}: {e}"))
    }

    /// Position, look_at and fov (degrees) at time `t` (frames).
    pub fn at(&self, t: f64) -> (Vec3, Vec3, f32) {
        (
            catmull_rom(&self.times, &self.positions, t),
            catmull_rom(&self.times, &self.look_ats, t),
            linear(&self.times, &self.fovs, t),
        )
    }
}

/// Linear keyframes of one light's position and/or intensity (W/sr for point and spot
/// lights, W/m² irradiance for a sun).
#[derive(Clone, Debug, Default)]
pub struct LightTrack {
    pub light: usize,
    pub times: Vec<f64>,
    pub positions: Option<Vec<Vec3>>,
    pub intensities: Option<Vec<Vec3>>,
}

impl LightTrack {
    /// Position (if animated) and intensity (if animated) at time `t`.
    pub fn at(&self, t: f64) -> (Option<Vec3>, Option<Vec3>) {
        (
            self.positions.as_ref().map(|p| linear(&self.times, p, t)),
            self.intensities.as_ref().map(|p| linear(&self.times, p, t)),
        )
    }

    /// Checks times and values.
    pub fn check(&self) -> Result<(), String> {
        let what = format!("sequence.light (light {})", self.light);
        check_times(&what, &self.times)?;
        if let Some(p) = &self.positions
            && let Some(v) = p
                .iter()
                .find(|v| !v.is_finite() || v.abs().max_element() > 1e7)
        {
            return Err(format!(
                "{what}: position must be finite and within ±1e7 m (got {:?})",
                v.to_array()
            ));
        }
        if let Some(p) = &self.intensities
            && let Some(v) = p
                .iter()
                .find(|v| !v.is_finite() || v.min_element() < 0.0 || v.max_element() > 1e12)
        {
            return Err(format!(
                "{what}: intensity must be finite and within [0, 1e12] (got {:?})",
                v.to_array()
            ));
        }
        Ok(())
    }
}
