//! fumee: a physically based renderer for simulated smoke stored as OpenVDB grids.
//!
//! Data flows one way: `vdb` (FFI to OpenVDB) → `volume` (sparse grids) → `medium`
//! (optical coefficients, majorants, tracking) and `scene` (camera, lights,
//! `surface`s from glTF) → `integrator` (path tracer) → `film` (images, EXR/PNG,
//! metrics); `denoise` filters a finished image with Open Image Denoise, loaded at run
//! time (`denoise::ffi`, the other FFI).
pub mod args;
pub mod bench;
pub mod cache;
pub mod cli;
pub mod cycles;
pub mod denoise;
pub mod film;
pub mod info;
pub mod integrator;
pub mod medium;
pub mod photometry;
pub mod preview;
pub mod progress;
pub mod ray;
pub mod samples;
pub mod sampling;
pub mod scene;
pub mod sequence;
pub mod stdout;
pub mod surface;
pub mod sweep;
pub mod transport;
pub mod vdb;
pub mod visibility;
pub mod volume;
