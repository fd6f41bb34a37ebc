//! The affine map between a grid's index space and world space.

use glam::{Affine3A, DAffine3, DMat3, DVec3, Vec3};

/// `world = A·index + t` (column-vector form of OpenVDB's row-vector matrix),
/// kept in f64 for exact bounds and in f32 for lookups.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IndexTransform {
    index_to_world: DAffine3,
    world_to_index: DAffine3,
    index_to_world_f32: Affine3A,
    world_to_index_f32: Affine3A,
}

/// Why a matrix cannot serve as an index-to-world transform.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TransformError {
    #[error("the index-to-world matrix is not affine (its last column is not (0,0,0,1))")]
    NotAffine,
    #[error("the index-to-world matrix is singular or not finite (determinant {0:e})")]
    Singular(f64),
}

impl IndexTransform {
    /// From OpenVDB's row-major, row-vector matrix: `world = [i j k 1] · M`.
    pub fn from_openvdb_rows(m: &[[f64; 4]; 4]) -> Result<Self, TransformError> {
        if m[0][3] != 0.0 || m[1][3] != 0.0 || m[2][3] != 0.0 || m[3][3] != 1.0 {
            return Err(TransformError::NotAffine);
        }
        // Row r of M is the image of index axis r: it becomes column r of A.
        let a = DMat3::from_cols(
            DVec3::new(m[0][0], m[0][1], m[0][2]),
            DVec3::new(m[1][0], m[1][1], m[1][2]),
            DVec3::new(m[2][0], m[2][1], m[2][2]),
        );
        let t = DVec3::new(m[3][0], m[3][1], m[3][2]);
        Self::from_affine(DAffine3::from_mat3_translation(a, t))
    }

    /// From a column-vector affine map `world = A·index + t`.
    pub fn from_affine(index_to_world: DAffine3) -> Result<Self, TransformError> {
        let det = index_to_world.matrix3.determinant();
        if !det.is_finite() || det.abs() < 1e-300 || !index_to_world.translation.is_finite() {
            return Err(TransformError::Singular(det));
        }
        let world_to_index = index_to_world.inverse();
        Ok(Self {
            index_to_world,
            world_to_index,
            index_to_world_f32: affine_f32(&index_to_world),
            world_to_index_f32: affine_f32(&world_to_index),
        })
    }

    /// Uniform voxels of edge `voxel_size` with the index origin at `translation`.
    pub fn uniform(voxel_size: f64, translation: DVec3) -> Self {
        Self::from_affine(DAffine3::from_scale_rotation_translation(
            DVec3::splat(voxel_size),
            glam::DQuat::IDENTITY,
            translation,
        ))
        .expect("a positive voxel size gives an invertible map")
    }

    /// The same map followed by an object-to-world transform: `world = O·(A·index + t)`.
    pub fn then(&self, object_to_world: DAffine3) -> Result<Self, TransformError> {
        Self::from_affine(object_to_world * self.index_to_world)
    }

    /// The map in f64.
    pub fn index_to_world(&self) -> DAffine3 {
        self.index_to_world
    }
    /// The inverse map in f64.
    pub fn world_to_index_f64(&self) -> DAffine3 {
        self.world_to_index
    }
    /// OpenVDB's row-vector 4×4 matrix of the map.
    pub fn to_openvdb_rows(&self) -> [[f64; 4]; 4] {
        let a = self.index_to_world.matrix3;
        let t = self.index_to_world.translation;
        [
            [a.x_axis.x, a.x_axis.y, a.x_axis.z, 0.0],
            [a.y_axis.x, a.y_axis.y, a.y_axis.z, 0.0],
            [a.z_axis.x, a.z_axis.y, a.z_axis.z, 0.0],
            [t.x, t.y, t.z, 1.0],
        ]
    }

    /// Index coordinate of world point `p` (f32).
    #[inline]
    pub fn world_to_index(&self, p: Vec3) -> Vec3 {
        self.world_to_index_f32.transform_point3(p)
    }
    /// World point of index coordinate `u` (f32).
    #[inline]
    pub fn index_to_world_point(&self, u: Vec3) -> Vec3 {
        self.index_to_world_f32.transform_point3(u)
    }
    /// Index-space vector of world vector `d` (f32).
    #[inline]
    pub fn world_to_index_vector(&self, d: Vec3) -> Vec3 {
        self.world_to_index_f32.transform_vector3(d)
    }

    /// World length of one step along each index axis.
    pub fn voxel_size(&self) -> DVec3 {
        let a = self.index_to_world.matrix3;
        DVec3::new(a.x_axis.length(), a.y_axis.length(), a.z_axis.length())
    }

    /// Axis-aligned world box of an index-space box (all 8 corners mapped).
    pub fn world_box_of_index_box(&self, lo: DVec3, hi: DVec3) -> (DVec3, DVec3) {
        let mut wmin = DVec3::splat(f64::INFINITY);
        let mut wmax = DVec3::splat(f64::NEG_INFINITY);
        for n in 0..8 {
            let c = DVec3::new(
                if n & 1 == 0 { lo.x } else { hi.x },
                if n & 2 == 0 { lo.y } else { hi.y },
                if n & 4 == 0 { lo.z } else { hi.z },
            );
            let w = self.index_to_world.transform_point3(c);
            wmin = wmin.min(w);
            wmax = wmax.max(w);
        }
        (wmin, wmax)
    }
}

fn affine_f32(a: &DAffine3) -> Affine3A {
    Affine3A::from_mat3_translation(a.matrix3.as_mat3(), a.translation.as_vec3())
}
