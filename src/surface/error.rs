//! Errors raised while loading or assembling surfaces.

use std::path::PathBuf;

/// Everything that can go wrong while loading glTF surfaces or building a [`super::Surfaces`].
///
/// Every variant names its source: the file path for glTF files, or a label such as
/// `<triangles>` for surfaces built in memory.
#[derive(Debug, thiserror::Error)]
pub enum SurfaceError {
    /// The file does not exist.
    #[error("surface file {} not found", path.display())]
    NotFound {
        /// The path that was asked for.
        path: PathBuf,
    },
    /// The file exists but could not be read.
    #[error("cannot read surface file {}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The file is neither glTF JSON nor binary glTF (.glb), or its JSON is not a valid glTF document.
    #[error("{} is not a glTF 2.0 file: {reason}", path.display())]
    NotGltf {
        /// The file.
        path: PathBuf,
        /// What the parser said.
        reason: String,
    },
    /// The glTF document parsed but its buffers or images could not be loaded.
    #[error("cannot load glTF file {}: {source}", path.display())]
    Gltf {
        /// The file.
        path: PathBuf,
        /// The gltf crate's error.
        source: gltf::Error,
    },
    /// Triangles with zero area or non-finite coordinates (after all transforms).
    #[error(
        "{source_name}: mesh \"{mesh}\" has {count} degenerate triangle(s) (zero area or non-finite coordinates), first at triangle {first} of the mesh"
    )]
    Degenerate {
        /// The file path or in-memory label.
        source_name: String,
        /// The mesh name (glTF mesh name, else node name, else `mesh #index`).
        mesh: String,
        /// How many triangles of that mesh are degenerate.
        count: usize,
        /// Index (within the mesh) of the first degenerate triangle.
        first: usize,
    },
    /// A primitive's index buffer refers to a vertex that does not exist, or its attributes are inconsistent.
    #[error("{source_name}: mesh \"{mesh}\": {reason}")]
    InvalidPrimitive {
        /// The file path or in-memory label.
        source_name: String,
        /// The mesh name.
        mesh: String,
        /// What is wrong.
        reason: String,
    },
    /// A triangle refers to a material that does not exist.
    #[error(
        "{source_name}: triangle {triangle} uses material {material} but only {count} material(s) exist"
    )]
    InvalidMaterial {
        /// The file path or in-memory label.
        source_name: String,
        /// The triangle index.
        triangle: usize,
        /// The material index it uses.
        material: u32,
        /// The number of materials.
        count: usize,
    },
    /// A material value out of its range ([`super::Material::check_values`]).
    #[error("{source_name}: material \"{material}\": {reason}")]
    MaterialValue {
        /// The file path or in-memory label.
        source_name: String,
        /// The material name.
        material: String,
        /// Which value, its range and what it was.
        reason: String,
    },
    /// The node hierarchy is deeper than [`super::MAX_NODE_DEPTH`] (most likely a cycle).
    #[error("{}: node hierarchy deeper than {depth} levels (cycle?)", path.display())]
    NodeDepth {
        /// The file.
        path: PathBuf,
        /// The depth limit.
        depth: usize,
    },
    /// The total number of triangles does not fit in a `u32`.
    #[error("{source_name}: too many triangles ({count})")]
    TooManyTriangles {
        /// The file path or in-memory label.
        source_name: String,
        /// The count.
        count: usize,
    },
}
