//! fumee: a physically based renderer for simulated smoke stored as OpenVDB grids.
//!
//! Data flows one way: `vdb` (the only FFI) → `volume` (sparse grids) → `medium`
//! (optical coefficients, majorants) and `scene` (camera, lights, surfaces) →
//! `integrator` (path tracer, ...) → `film` (images, EXR/PNG, metrics).

pub mod info;
pub mod samples;
pub mod vdb;
pub mod volume;
