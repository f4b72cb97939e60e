//! The vertices a dataset stores ([`VertexSelection`]) and the hash that names them in a
//! manifest.

use super::SynthError;

/// The vertices a dataset stores: a selection of the body's vertices (the model's level of the
/// mesh hierarchy), in order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct VertexSelection {
    /// Indices into the full body's vertices.
    pub indices: Vec<u32>,
    /// The hierarchy level it is, if it is one.
    pub level: Option<u32>,
}

impl VertexSelection {
    /// A selection.
    pub fn new(indices: Vec<u32>, level: Option<u32>) -> Self {
        Self { indices, level }
    }

    /// Every `step`-th of `vertex_count` vertices (a stand-in for tests and experiments).
    pub fn every(step: usize, vertex_count: usize) -> Self {
        Self {
            indices: (0..vertex_count).step_by(step.max(1)).map(|i| i as u32).collect(),
            level: None,
        }
    }

    /// A stable hash of the indices (FNV-1a 64 over their little-endian bytes), as hex.
    pub fn hash(&self) -> String {
        selection_hash(&self.indices)
    }

    /// Checks that the selection is non-empty, in range and without repeats.
    pub fn validate(&self, vertex_count: usize) -> Result<(), SynthError> {
        if self.indices.is_empty() {
            return Err(SynthError::Settings("the vertex selection is empty".into()));
        }
        if let Some(i) = self.indices.iter().find(|i| **i as usize >= vertex_count) {
            return Err(SynthError::Settings(format!(
                "the vertex selection holds {i}, the body has {vertex_count} vertices"
            )));
        }
        let mut seen = vec![false; vertex_count];
        for &i in &self.indices {
            if std::mem::replace(&mut seen[i as usize], true) {
                return Err(SynthError::Settings(format!("the vertex selection repeats {i}")));
            }
        }
        Ok(())
    }
}

/// FNV-1a 64 of u32 indices, as `fnv1a64:<16 hex digits>`.
pub(crate) fn selection_hash(indices: &[u32]) -> String {
    let mut h: u64 = 0xcbf29ce484222325;
    for i in indices {
        for b in i.to_le_bytes() {
            h ^= b as u64;
            h = h.wrapping_mul(0x100000001b3);
        }
    }
    format!("fnv1a64:{h:016x}")
}
