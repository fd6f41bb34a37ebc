//! `method = "path"`: the reference path tracer ([`crate::transport::PathTracer`]), one
//! path per camera sample.

use super::Integrator;
use crate::sampling::Rng;
use crate::transport::{FirstHit, PathTracer};
use glam::Vec3;

impl Integrator for PathTracer<'_> {
    fn radiance(
        &self,
        o: Vec3,
        d: Vec3,
        rng: &mut Rng,
        want_transmittance: bool,
    ) -> (Vec3, FirstHit, f32) {
        PathTracer::radiance(self, o, d, rng, want_transmittance)
    }
}
