//! A look-at pinhole camera with Blender Cycles' exact pixel convention.
//!
//! Frame: `f = normalize(look_at − position)`, `r = normalize(f × up)`, `u = r × f`.
//! The ray through image point (x, y) in pixels, y counted from the top row, is
//! `d ∝ f + (2x/W − 1)·tan(fov/2)·(W/H)·r + (1 − 2y/H)·tan(fov/2)·u` with `fov`
//! the vertical field of view (Cycles with `sensor_fit = VERTICAL`). Pixel (i, j)
//! spans x ∈ [i, i+1), y ∈ [j, j+1); its centre is (i+½, j+½).

use super::file::PixelFilter;
use glam::Vec3;

#[derive(Clone, Debug)]
pub struct Camera {
    pub position: Vec3,
    pub look_at: Vec3,
    pub up: Vec3,
    /// Vertical field of view, radians.
    pub fov: f32,
    pub width: u32,
    pub height: u32,
    pub filter: PixelFilter,
    forward: Vec3,
    right: Vec3,
    upv: Vec3,
    tan_half: f32,
}

/// Why a camera cannot be built.
#[derive(Debug, thiserror::Error)]
pub enum CameraError {
    #[error("camera: position and look_at coincide")]
    Degenerate,
    #[error("camera: up is parallel to the viewing direction")]
    UpParallel,
    #[error("camera: fov must be in (0, 180) degrees (got {0})")]
    Fov(f32),
    #[error("camera: resolution must be at least 1x1 and at most 16384x16384 (got {0}x{1})")]
    Resolution(u32, u32),
    #[error("camera: {0} is not finite")]
    NotFinite(&'static str),
}

/// The 8 corners of the box `[lo, hi]`.
pub fn box_corners(lo: Vec3, hi: Vec3) -> [Vec3; 8] {
    std::array::from_fn(|k| {
        Vec3::new(
            if k & 1 == 0 { lo.x } else { hi.x },
            if k & 2 == 0 { lo.y } else { hi.y },
            if k & 4 == 0 { lo.z } else { hi.z },
        )
    })
}

/// Fraction of the image kept free around the framed box, on its tighter side.
pub const FRAMING_MARGIN: f32 = 0.06;

impl Camera {
    /// Builds the camera; `fov_deg` is the vertical field of view in degrees.
    pub fn new(
        position: Vec3,
        look_at: Vec3,
        up: Vec3,
        fov_deg: f32,
        width: u32,
        height: u32,
        filter: PixelFilter,
    ) -> Result<Self, CameraError> {
        for (v, n) in [(position, "position"), (look_at, "look_at"), (up, "up")] {
            if !v.is_finite() {
                return Err(CameraError::NotFinite(n));
            }
        }
        if !(fov_deg > 0.0 && fov_deg < 180.0) {
            return Err(CameraError::Fov(fov_deg));
        }
        if width == 0 || height == 0 || width > 16384 || height > 16384 {
            return Err(CameraError::Resolution(width, height));
        }
        let to = look_at - position;
        if to.length() < 1e-9 {
            return Err(CameraError::Degenerate);
        }
        let forward = to.normalize();
        let r = forward.cross(up);
        if r.length() < 1e-6 * up.length().max(1e-30) {
            return Err(CameraError::UpParallel);
        }
        let right = r.normalize();
        let upv = right.cross(forward);
        let fov = fov_deg.to_radians();
        Ok(Camera {
            position,
            look_at,
            up,
            fov,
            width,
            height,
            filter,
            forward,
            right,
            upv,
            tan_half: (fov / 2.0).tan(),
        })
    }

    /// Unit direction of the ray through image point (x, y) in pixel units.
    #[inline]
    pub fn direction(&self, x: f32, y: f32) -> Vec3 {
        let w = self.width as f32;
        let h = self.height as f32;
        let sx = (2.0 * x / w - 1.0) * self.tan_half * (w / h);
        let sy = (1.0 - 2.0 * y / h) * self.tan_half;
        (self.forward + self.right * sx + self.upv * sy).normalize()
    }

    /// The ray of pixel (i, j) for a sample with jitter (u1, u2) ∈ [0,1)²
    /// (ignored by the point filter, which uses the pixel centre).
    #[inline]
    pub fn ray(&self, i: u32, j: u32, u1: f32, u2: f32) -> (Vec3, Vec3) {
        let (dx, dy) = match self.filter {
            PixelFilter::Box => (u1, u2),
            PixelFilter::Point => (0.5, 0.5),
        };
        (self.position, self.direction(i as f32 + dx, j as f32 + dy))
    }

    /// The same camera with another image size (the vertical field of view is kept).
    pub fn with_resolution(&self, width: u32, height: u32) -> Result<Self, CameraError> {
        Camera::new(
            self.position,
            self.look_at,
            self.up,
            self.fov.to_degrees(),
            width,
            height,
            self.filter,
        )
    }

    /// Pixel coordinates (x right, y down, in pixels) of world point `p`, if in front.
    pub fn project(&self, p: Vec3) -> Option<(f32, f32)> {
        let v = p - self.position;
        let z = v.dot(self.forward);
        if z <= 0.0 {
            return None;
        }
        let (w, h) = (self.width as f32, self.height as f32);
        let sx = v.dot(self.right) / (z * self.tan_half * (w / h));
        let sy = v.dot(self.upv) / (z * self.tan_half);
        let (x, y) = ((sx + 1.0) * 0.5 * w, (1.0 - sy) * 0.5 * h);
        (x >= 0.0 && y >= 0.0).then_some((x, y))
    }

    /// The viewing direction.
    pub fn forward(&self) -> Vec3 {
        self.forward
    }

    /// A camera that frames the world box `[lo, hi]`: [`Camera::framing_points`] of its
    /// 8 corners.
    pub fn framing(
        lo: Vec3,
        hi: Vec3,
        from: Vec3,
        fov_deg: f32,
        width: u32,
        height: u32,
        filter: PixelFilter,
    ) -> Result<Self, CameraError> {
        Self::framing_points(&box_corners(lo, hi), from, fov_deg, width, height, filter)
    }

    /// A camera that frames the world points `points` from the direction `from` (world,
    /// e.g. [`super::auto::three_quarter_view`]), as close as the image allows. With the
    /// camera basis (right `r`, up `u`, forward `f = −from`) and each point at
    /// `x r + y u + z f` (from the points' centre), a camera at `c_x r + c_y u − D f`
    /// sees the point inside the image up to a margin of [`FRAMING_MARGIN`] when
    /// `|x − c_x| ≤ t_x (z + D)` and `|y − c_y| ≤ t_y (z + D)`, with
    /// `t = tan(fov/2) · (1 − margin)` per axis. Per axis, with `A = max(x − t z)` and
    /// `B = min(x + t z)`, this holds for every point iff `A − t D ≤ c_x ≤ B + t D`: the
    /// smallest distance is `D = (A − B)/(2t)`; within that range, `c_x` is the offset that
    /// centres the points' perspective extent (not just their box), so the nearer and
    /// farther ends of a layer seen from above get equal margins. `D` is the larger of the two axes' and a
    /// little more than the nearest point's depth, so the camera stays outside the points.
    /// Fails on an empty slice.
    pub fn framing_points(
        points: &[Vec3],
        from: Vec3,
        fov_deg: f32,
        width: u32,
        height: u32,
        filter: PixelFilter,
    ) -> Result<Self, CameraError> {
        let back = from.normalize();
        let (right, up, forward) = view_basis(from);
        // Each point in camera-basis coordinates (x along r, y along u, z along f).
        let coords: Vec<Vec3> = points
            .iter()
            .map(|p| Vec3::new(p.dot(right), p.dot(up), p.dot(forward)))
            .collect();
        let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
        for &q in &coords {
            lo = lo.min(q);
            hi = hi.max(q);
        }
        if !(lo.is_finite() && hi.is_finite()) {
            return Err(CameraError::Degenerate);
        }
        let mid = (lo + hi) * 0.5;
        let radius = ((hi - lo) * 0.5).length().max(1e-3);
        let vfov = fov_deg.to_radians();
        let t_y = (vfov / 2.0).tan() * (1.0 - FRAMING_MARGIN);
        let t_x = (vfov / 2.0).tan() * width as f32 / height as f32 * (1.0 - FRAMING_MARGIN);
        // Per axis: (A, B) = (max(x − t z), min(x + t z)) over the points.
        let mut ax = (f32::NEG_INFINITY, f32::INFINITY);
        let mut ay = (f32::NEG_INFINITY, f32::INFINITY);
        let mut z_min = f32::INFINITY;
        for &q in &coords {
            let Vec3 { x, y, z } = q - mid;
            ax = (ax.0.max(x - t_x * z), ax.1.min(x + t_x * z));
            ay = (ay.0.max(y - t_y * z), ay.1.min(y + t_y * z));
            z_min = z_min.min(z);
        }
        let dist = ((ax.0 - ax.1) / (2.0 * t_x))
            .max((ay.0 - ay.1) / (2.0 * t_y))
            .max(-z_min + 0.05 * radius);
        // Within the feasible range of each offset, the one that centres the points'
        // perspective extent: `max (x − c)/(z + D) = −min (x − c)/(z + D)`, found by
        // bisection (the sum of the two is decreasing in c).
        let centred = |(a, b): (f32, f32), t: f32, coord: fn(Vec3) -> f32| {
            let (mut lo, mut hi) = (a - t * dist, b + t * dist);
            for _ in 0..40 {
                let c = 0.5 * (lo + hi);
                let (mut smin, mut smax) = (f32::INFINITY, f32::NEG_INFINITY);
                for &q in &coords {
                    let v = q - mid;
                    let s = (coord(v) - c) / (v.z + dist);
                    smin = smin.min(s);
                    smax = smax.max(s);
                }
                if smin + smax > 0.0 { lo = c } else { hi = c }
            }
            0.5 * (lo + hi)
        };
        let cx = centred(ax, t_x, |v| v.x);
        let cy = centred(ay, t_y, |v| v.y);
        let centre = right * (mid.x + cx) + up * (mid.y + cy) + forward * mid.z;
        Camera::new(
            centre + back * dist,
            centre,
            Vec3::Z,
            fov_deg,
            width,
            height,
            filter,
        )
    }
}

/// The basis of a camera looking along `−from` with Z up: right `r = f × Z` (X when
/// looking straight up or down), up `u = r × f`, forward `f = −from/|from|`.
pub fn view_basis(from: Vec3) -> (Vec3, Vec3, Vec3) {
    let forward = -from.normalize();
    let right = forward.cross(Vec3::Z).try_normalize().unwrap_or(Vec3::X);
    (right, right.cross(forward), forward)
}
