//! The body mesh hierarchy for the model: levels made by quadric edge collapse (down-sampling is
//! a vertex selection, up-sampling barycentric) and the spiral neighbourhoods of each level.
//!
//! - [`decimate`]: half-edge quadric edge collapse that keeps a subset of the vertices.
//! - [`spiral`]: the spirals of a mesh (the vertex, its 1-ring, then the 2-ring).
//! - [`hierarchy`]: the levels, the steps between them, and their `.npz` file.

pub mod decimate;
pub mod hierarchy;
pub mod spiral;

pub use hierarchy::{Barycentric, DEFAULT_LEVELS, Hierarchy, HierarchyError, Level, Step};
pub use spiral::SPIRAL_LEN;
