//! Reading and writing OpenVDB files through the C++ shim in `wrapper/`.
//!
//! This module holds the only `unsafe` code of fumee: the bindgen bindings of
//! `wrapper/fumee_vdb.h` and the safe API over them. Nothing outside it knows
//! that OpenVDB exists. Every error names the file, and the grid when there is one.
//!
//! Grids are handed over sparsely, as OpenVDB stores them: 8³ leaf nodes
//! ("bricks", 512 values each plus an active mask) and active constant tiles.

mod error;
mod ffi;
mod file;
mod grid;
mod read;
mod write;

pub use error::VdbError;
pub use file::VdbFile;
pub use grid::{
    FloatGridSpec, GridClass, GridDescriptor, GridTransform, Metadata, SparseData, ValueType,
};
pub use read::{OpenVdbRead, openvdb_plain_read};
pub use write::write_float_grids;
