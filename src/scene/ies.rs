//! IES LM-63 photometric profiles (files `.ies`) for point and spot lights.
//!
//! Read: LM-63-1986 (no first line), LM-91 (`IESNA91`), LM-63-1995 and LM-63-2002
//! (`IESNA:LM-63-1995`, `IESNA:LM-63-2002`): keyword lines (`[TEST] ...`) up to the
//! `TILT=` line; `TILT=NONE` or `TILT=INCLUDE` (the lamp-to-luminaire geometry, the count
//! and the angle/factor pairs are read and checked; the luminaire is rendered in its
//! photometered position, so they do not change the intensity); then, whitespace- or
//! comma-separated over any number of lines: number of lamps, lumens per lamp (−1:
//! absolute photometry), candela multiplier, number of vertical and of horizontal angles,
//! photometric type, units, width, length, height; ballast factor, ballast-lamp factor
//! (LM-63-1995; "future use", 1, in 2002), input watts; the vertical angles; the
//! horizontal angles; the candela values, one run of vertical angles per horizontal angle.
//!
//! Only type C photometry (type 1) is accepted. Vertical angles θ run 0–90, 0–180 or
//! 90–180 (θ = 0 is the nadir, straight down from the luminaire); outside the measured
//! range the intensity is 0. Horizontal angles φ (the C-planes, counter-clockwise seen from
//! above): a single 0 (axially symmetric), 0–90 (symmetric in each quadrant), 0–180
//! (symmetric about the 0–180 plane), 90–270 (symmetric about the 90–270 plane) or 0–360;
//! the symmetric ranges are unfolded to the full circle when read.
//!
//! The intensity is `I(θ, φ) = multiplier · ballast factor · ballast-lamp factor ·
//! value(θ, φ)` cd, with `value` bilinear in (θ, φ) between the tabulated angles.
//! Every error names the file and, where there is one, the line.

use glam::Vec3;
use std::path::Path;

/// A type C intensity table unfolded to the full circle of horizontal angles.
#[derive(Clone, Debug)]
pub struct IesProfile {
    /// Vertical angles θ, degrees, ascending.
    theta: Vec<f64>,
    /// Horizontal angles φ, degrees, ascending from 0 to 360 (one angle, 0, when the
    /// profile is axially symmetric).
    phi: Vec<f64>,
    /// `cd[j · theta.len() + i]`: intensity at `(theta[i], phi[j])`, candela (multipliers
    /// applied).
    cd: Vec<f64>,
    /// The largest tabulated intensity, cd.
    pub peak_cd: f64,
    /// Lumens per lamp as the file states them (−1: absolute photometry).
    pub lamp_lumens: f64,
    /// The file's name, for messages.
    pub source: String,
}

/// One number of the file with the line it is on.
struct Token<'a> {
    text: &'a str,
    line: usize,
}

/// Reads the numbers after the `TILT=` line in order, with their lines.
struct Tokens<'a> {
    tokens: Vec<Token<'a>>,
    next: usize,
    source: String,
    last_line: usize,
}

impl<'a> Tokens<'a> {
    /// The next number, described as `what` in messages.
    fn number(&mut self, what: &str) -> Result<f64, String> {
        let Some(t) = self.tokens.get(self.next) else {
            return Err(format!(
                "{}: the file ends at line {} before {what} (truncated, or a count is wrong)",
                self.source, self.last_line
            ));
        };
        self.next += 1;
        match t.text.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(format!(
                "{} line {}: {what} must be a number (got {:?})",
                self.source, t.line, t.text
            )),
        }
    }

    /// The next number as a count in `min..=max`.
    fn count(&mut self, what: &str, min: usize, max: usize) -> Result<usize, String> {
        let line = self
            .tokens
            .get(self.next)
            .map_or(self.last_line, |t| t.line);
        let v = self.number(what)?;
        if v.fract() != 0.0 || v < min as f64 || v > max as f64 {
            return Err(format!(
                "{} line {line}: {what} must be a whole number in [{min}, {max}] (got {v})",
                self.source
            ));
        }
        Ok(v as usize)
    }

    /// `n` numbers (`what` numbered from 1 in messages), with the line of the first.
    fn numbers(&mut self, what: &str, n: usize) -> Result<(Vec<f64>, usize), String> {
        let line = self
            .tokens
            .get(self.next)
            .map_or(self.last_line, |t| t.line);
        let mut v = Vec::with_capacity(n);
        for k in 0..n {
            v.push(self.number(&format!("{what} {} of {n}", k + 1))?);
        }
        Ok((v, line))
    }
}

/// Checks that `a` ascends strictly, naming `what` and the line `line` where the list starts.
fn check_ascending(source: &str, line: usize, what: &str, a: &[f64]) -> Result<(), String> {
    if let Some(k) = (1..a.len()).find(|&k| a[k] <= a[k - 1]) {
        return Err(format!(
            "{source} line {line}: the {what} must increase (angle {} is {} after {})",
            k + 1,
            a[k],
            a[k - 1]
        ));
    }
    Ok(())
}

impl IesProfile {
    /// Reads and checks the file `path` ([`IesProfile::parse`]).
    pub fn load(path: &Path) -> Result<IesProfile, String> {
        let bytes =
            std::fs::read(path).map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
        // IES files are ASCII; Latin-1 bytes in keyword lines are kept as replacement chars.
        let text = String::from_utf8_lossy(&bytes);
        Self::parse(&text, &path.display().to_string())
    }

    /// Parses the text of an LM-63 file; `source` names it in messages.
    pub fn parse(text: &str, source: &str) -> Result<IesProfile, String> {
        let lines: Vec<&str> = text.lines().collect();
        let is_tilt = |l: &str| {
            let u = l.trim_start().to_ascii_uppercase();
            u.strip_prefix("TILT")
                .is_some_and(|r| r.trim_start().starts_with('='))
        };
        let Some(tilt_at) = lines.iter().position(|l| is_tilt(l)) else {
            return Err(format!(
                "{source}: no TILT= line: not an IES LM-63 file, or its header is cut (a TILT=NONE or TILT=INCLUDE line must end the keywords)"
            ));
        };
        let tilt_line = lines[tilt_at].trim();
        let raw = tilt_line
            .split_once('=')
            .map(|(_, v)| v.trim().to_string())
            .ok_or_else(|| {
                format!(
                    "{source} line {}: expected TILT=NONE or TILT=INCLUDE (got {tilt_line:?})",
                    tilt_at + 1
                )
            })?;
        let mut tokens = Tokens {
            tokens: Vec::new(),
            next: 0,
            source: source.to_string(),
            last_line: lines.len(),
        };
        for (n, l) in lines.iter().enumerate().skip(tilt_at + 1) {
            for t in l.split(|c: char| c.is_whitespace() || c == ',') {
                if !t.is_empty() {
                    tokens.tokens.push(Token {
                        text: t,
                        line: n + 1,
                    });
                }
            }
        }
        match raw.to_ascii_uppercase().as_str() {
            "NONE" => {}
            "INCLUDE" => {
                let geometry = tokens.count("the TILT lamp-to-luminaire geometry", 1, 3)?;
                let _ = geometry;
                let n = tokens.count("the number of TILT angles", 1, 10_000)?;
                let (angles, line) = tokens.numbers("TILT angle", n)?;
                check_ascending(source, line, "TILT angles", &angles)?;
                let (factors, line) = tokens.numbers("TILT factor", n)?;
                if let Some(f) = factors.iter().find(|f| **f < 0.0) {
                    return Err(format!(
                        "{source} line {line}: TILT factors must be >= 0 (got {f})"
                    ));
                }
            }
            _ => {
                return Err(format!(
                    "{source} line {}: TILT={raw}: a tilt file beside the profile is not read; give TILT=NONE or TILT=INCLUDE with the tilt data in the file",
                    tilt_at + 1
                ));
            }
        }
        let lamps = tokens.number("the number of lamps")?;
        let lamp_lumens = tokens.number("the lumens per lamp")?;
        let multiplier = tokens.number("the candela multiplier")?;
        let nv = tokens.count("the number of vertical angles", 1, 100_000)?;
        let nh = tokens.count("the number of horizontal angles", 1, 100_000)?;
        let type_line = tokens.tokens.get(tokens.next).map_or(0, |t| t.line);
        let kind = tokens.count("the photometric type", 1, 3)?;
        if kind != 1 {
            return Err(format!(
                "{source} line {type_line}: photometric type {} ({}) is not supported: fumee reads type C (1) profiles, those of building and road luminaires",
                kind,
                if kind == 2 {
                    "type B, floodlights"
                } else {
                    "type A, automotive"
                }
            ));
        }
        let _units = tokens.count("the units type (1 feet, 2 metres)", 1, 2)?;
        for what in [
            "the luminaire width",
            "the luminaire length",
            "the luminaire height",
        ] {
            tokens.number(what)?;
        }
        let ballast = tokens.number("the ballast factor")?;
        let ballast_lamp = tokens.number("the ballast-lamp photometric factor")?;
        let _watts = tokens.number("the input watts")?;
        if lamps < 1.0 || lamps.fract() != 0.0 {
            return Err(format!(
                "{source}: the number of lamps must be a whole number >= 1 (got {lamps})"
            ));
        }
        if !(lamp_lumens == -1.0 || lamp_lumens > 0.0) {
            return Err(format!(
                "{source}: lumens per lamp must be > 0, or -1 for absolute photometry (got {lamp_lumens})"
            ));
        }
        for (what, v) in [
            ("candela multiplier", multiplier),
            ("ballast factor", ballast),
            ("ballast-lamp photometric factor", ballast_lamp),
        ] {
            if v <= 0.0 {
                return Err(format!("{source}: the {what} must be > 0 (got {v})"));
            }
        }
        let (theta, v_line) = tokens.numbers("vertical angle", nv)?;
        check_ascending(source, v_line, "vertical angles", &theta)?;
        let (first, last) = (theta[0], theta[nv - 1]);
        if !matches!((first, last), (0.0, 90.0) | (0.0, 180.0) | (90.0, 180.0)) {
            return Err(format!(
                "{source} line {v_line}: type C vertical angles must run 0-90, 0-180 or 90-180 degrees (got {first}-{last})"
            ));
        }
        let (phi, h_line) = tokens.numbers("horizontal angle", nh)?;
        check_ascending(source, h_line, "horizontal angles", &phi)?;
        let (p0, p1) = (phi[0], phi[nh - 1]);
        let symmetry = match (p0, p1) {
            (0.0, 0.0) => Symmetry::Axial,
            (0.0, 90.0) => Symmetry::Quadrant,
            (0.0, 180.0) => Symmetry::Bilateral0,
            (90.0, 270.0) => Symmetry::Bilateral90,
            (0.0, 360.0) => Symmetry::None,
            _ => {
                return Err(format!(
                    "{source} line {h_line}: type C horizontal angles must be 0 alone or run 0-90, 0-180, 90-270 or 0-360 degrees (got {p0}-{p1})"
                ));
            }
        };
        let (values, c_line) = tokens.numbers("candela value", nv * nh)?;
        if let Some(k) = values.iter().position(|v| *v < 0.0) {
            let line = tokens.tokens[tokens.next - nv * nh + k].line;
            return Err(format!(
                "{source} line {line}: candela values must be >= 0 (got {})",
                values[k]
            ));
        }
        let _ = c_line;
        if let Some(t) = tokens.tokens.get(tokens.next) {
            return Err(format!(
                "{source} line {}: unexpected {:?} after the {} candela values ({nv} vertical × {nh} horizontal angles): a count is wrong",
                t.line,
                t.text,
                nv * nh
            ));
        }
        let scale = multiplier * ballast * ballast_lamp;
        let at = |j: usize, i: usize| values[j * nv + i] * scale;
        // Unfold to 0..=360 by the symmetry: each full-circle angle maps to a tabulated one.
        let (full_phi, map): (Vec<f64>, Vec<usize>) = if symmetry == Symmetry::Axial {
            (vec![0.0], vec![0])
        } else {
            let mut angles: Vec<(f64, usize)> = Vec::new();
            for (j, &p) in phi.iter().enumerate() {
                let images: &[f64] = match symmetry {
                    Symmetry::Quadrant => &[p, 180.0 - p, 180.0 + p, 360.0 - p],
                    Symmetry::Bilateral0 => &[p, 360.0 - p],
                    // The mirror about the 90–270 plane: φ ↦ 180° − φ.
                    Symmetry::Bilateral90 => &[p, (180.0 - p).rem_euclid(360.0)],
                    _ => &[p],
                };
                angles.extend(images.iter().map(|&q| (q, j)));
            }
            angles.sort_by(|a, b| a.0.total_cmp(&b.0));
            angles.dedup_by(|a, b| (a.0 - b.0).abs() < 1e-9);
            if angles.last().map(|a| a.0) != Some(360.0) {
                angles.push((360.0, angles[0].1));
            }
            angles.into_iter().unzip()
        };
        let mut cd = Vec::with_capacity(full_phi.len() * nv);
        for &j in &map {
            for i in 0..nv {
                cd.push(at(j, i));
            }
        }
        let peak_cd = cd.iter().copied().fold(0.0, f64::max);
        if peak_cd <= 0.0 {
            return Err(format!(
                "{source} line {c_line}: every candela value is 0: the profile emits no light"
            ));
        }
        Ok(IesProfile {
            theta,
            phi: full_phi,
            cd,
            peak_cd,
            lamp_lumens,
            source: source.to_string(),
        })
    }

    /// Intensity in cd at vertical angle `theta` and horizontal angle `phi` (degrees,
    /// `phi` taken modulo 360): bilinear between the tabulated angles, 0 outside the
    /// vertical range.
    pub fn candela(&self, theta: f64, phi: f64) -> f64 {
        let nv = self.theta.len();
        let (t0, t1) = (self.theta[0], self.theta[nv - 1]);
        if !(t0..=t1).contains(&theta) {
            return 0.0;
        }
        let (i, wi) = bracket(&self.theta, theta);
        let row = |j: usize| {
            let r = &self.cd[j * nv..(j + 1) * nv];
            if nv == 1 {
                r[0]
            } else {
                r[i] * (1.0 - wi) + r[i + 1] * wi
            }
        };
        if self.phi.len() == 1 {
            return row(0);
        }
        let p = phi.rem_euclid(360.0);
        let (j, wj) = bracket(&self.phi, p);
        row(j) * (1.0 - wj) + row(j + 1) * wj
    }

    /// `∫ w(θ, φ) I(θ, φ) dω` over the sphere (angles in degrees), lm with `w = 1` (the
    /// luminaire's flux): the midpoint rule `Σ I w sin θ Δθ Δφ` on a grid of at least
    /// 720 × 720 cells, 4 per tabulated interval where the table is finer.
    pub fn integrate(&self, w: impl Fn(f64, f64) -> f64) -> f64 {
        let n_t = (4 * self.theta.len()).max(720);
        let n_p = (4 * self.phi.len()).max(720);
        let (t0, t1) = (self.theta[0], self.theta[self.theta.len() - 1]);
        let dt = (t1 - t0) / n_t as f64;
        let dp = 360.0 / n_p as f64;
        let mut sum = 0.0;
        for a in 0..n_t {
            let t = t0 + (a as f64 + 0.5) * dt;
            let mut ring = 0.0;
            for b in 0..n_p {
                let p = (b as f64 + 0.5) * dp;
                ring += self.candela(t, p) * w(t, p);
            }
            sum += ring * t.to_radians().sin();
        }
        sum * dt.to_radians() * dp.to_radians()
    }

    /// The luminaire's flux `∫ I dω`, lm.
    pub fn flux(&self) -> f64 {
        self.integrate(|_, _| 1.0)
    }
}

/// The symmetry a type C file's horizontal angles declare.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Symmetry {
    Axial,
    Quadrant,
    Bilateral0,
    Bilateral90,
    None,
}

/// The interval `[a[i], a[i+1]]` holding `x` (clamped to the ends) and the weight of
/// `a[i+1]`.
fn bracket(a: &[f64], x: f64) -> (usize, f64) {
    let n = a.len();
    let i = a.partition_point(|&v| v <= x).clamp(1, n - 1) - 1;
    let w = ((x - a[i]) / (a[i + 1] - a[i])).clamp(0.0, 1.0);
    (i, w)
}

/// A profile placed in the world: nadir (θ = 0) along `nadir`, the C-plane φ = 0 along
/// `u` and φ = 90° along `v = u × nadir` (counter-clockwise seen from above, looking down
/// the nadir), relative intensities `I(θ, φ) / I_peak`.
#[derive(Clone, Debug)]
pub struct OrientedProfile {
    pub profile: std::sync::Arc<IesProfile>,
    pub nadir: Vec3,
    pub u: Vec3,
    pub v: Vec3,
    /// `∫ I dω / (4π I_peak)`: the mean intensity over the sphere in units of the peak.
    pub mean_factor: f32,
}

impl OrientedProfile {
    /// The frame of nadir `nadir` (unit): `u` is world +X projected onto the plane
    /// normal to the nadir (+Y when the nadir is along X), turned by `rotate_deg` about
    /// the nadir towards `v`.
    pub fn new(profile: std::sync::Arc<IesProfile>, nadir: Vec3, rotate_deg: f32) -> Self {
        let mut u0 = Vec3::X - nadir * nadir.dot(Vec3::X);
        if u0.length() < 1e-3 {
            u0 = Vec3::Y - nadir * nadir.dot(Vec3::Y);
        }
        let u0 = u0.normalize();
        let v0 = u0.cross(nadir);
        let (s, c) = rotate_deg.to_radians().sin_cos();
        let u = u0 * c + v0 * s;
        let mean_factor = (profile.flux() / (4.0 * std::f64::consts::PI * profile.peak_cd)) as f32;
        OrientedProfile {
            profile,
            nadir,
            u,
            v: u.cross(nadir),
            mean_factor,
        }
    }

    /// `(θ, φ)` in degrees of the unit direction `d` from the light.
    pub fn angles(&self, d: Vec3) -> (f64, f64) {
        let c = f64::from(d.dot(self.nadir)).clamp(-1.0, 1.0);
        let phi = f64::from(d.dot(self.v))
            .atan2(f64::from(d.dot(self.u)))
            .to_degrees();
        (c.acos().to_degrees(), phi.rem_euclid(360.0))
    }

    /// `I(ω) / I_peak` toward the unit direction `d` from the light.
    pub fn factor(&self, d: Vec3) -> f32 {
        let (t, p) = self.angles(d);
        (self.profile.candela(t, p) / self.profile.peak_cd) as f32
    }

    /// `∫ w(ω) I(ω) dω / I_peak` with `w` given on the world direction `ω` (the luminaire
    /// flux in units of the peak, weighted).
    pub fn relative_flux(&self, w: impl Fn(Vec3) -> f64) -> f64 {
        self.profile.integrate(|t, p| {
            let (st, ct) = t.to_radians().sin_cos();
            let (sp, cp) = p.to_radians().sin_cos();
            let d = self.nadir * ct as f32 + (self.u * cp as f32 + self.v * sp as f32) * st as f32;
            w(d)
        }) / self.profile.peak_cd
    }
}
