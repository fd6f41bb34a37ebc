//! A fingerprint of a scalar grid's content: equal fingerprints mean (up to a 64-bit hash
//! collision) the same values at the same voxels with the same transform, so anything
//! computed from one grid holds for the other.

use super::{BRICK_VOXELS, SparseGrid};
use rayon::prelude::*;
use std::hash::{Hash, Hasher};

impl SparseGrid<f32> {
    /// A 64-bit hash of the background, the transform and voxel-centre convention, every
    /// brick's origin, mask and values (bit patterns) and every tile, the same at any
    /// thread count: bricks are hashed in chunks in parallel and the chunk hashes combined
    /// in order.
    pub fn fingerprint(&self) -> u64 {
        const CHUNK: usize = 64;
        let chunks: Vec<u64> = (0..self.leaf_origins.len().div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                let mut h = std::collections::hash_map::DefaultHasher::new();
                let (a, b) = (c * CHUNK, ((c + 1) * CHUNK).min(self.leaf_origins.len()));
                for l in a..b {
                    self.leaf_origins[l].to_array().hash(&mut h);
                    self.leaf_masks[l].hash(&mut h);
                    for v in &self.leaf_values[l * BRICK_VOXELS..(l + 1) * BRICK_VOXELS] {
                        v.to_bits().hash(&mut h);
                    }
                }
                h.finish()
            })
            .collect();
        let mut h = std::collections::hash_map::DefaultHasher::new();
        self.background.to_bits().hash(&mut h);
        format!("{:?} {:?}", self.transform, self.centre).hash(&mut h);
        self.leaf_values.len().hash(&mut h);
        chunks.hash(&mut h);
        for t in &self.tiles {
            (t.min.to_array(), t.size, t.value.to_bits()).hash(&mut h);
        }
        h.finish()
    }
}
