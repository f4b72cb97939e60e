//! Model files: the weights in burn's own format (burnpack) beside a `config.json` that holds
//! the architecture and the topology it was trained on, so that a file for another body, level
//! or version is refused with a clear message instead of a shape panic.

use super::ModelError;
use super::cvae::{Cvae, CvaeConfig};
use burn::module::Module;
use burn::prelude::*;
use burn::store::ModuleRecord;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The format name in `config.json`.
pub const FORMAT: &str = "posa-cvae";
/// The format version this build reads and writes.
pub const VERSION: u32 = 1;

/// `config.json`: what a weights file is.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ModelHeader {
    /// Always [`FORMAT`].
    pub format: String,
    /// Always [`VERSION`].
    pub version: u32,
    /// The body it was trained for (`default`, or an SMPL-X file's name).
    pub body: String,
    /// The topology hash of the body hierarchy it runs on.
    pub topology: String,
    /// The hierarchy level it runs on (2).
    pub level: usize,
    /// The architecture.
    pub config: CvaeConfig,
    /// Free-form notes: how it was trained.
    #[serde(default)]
    pub training: serde_json::Value,
}

impl ModelHeader {
    /// Checks the header against what this build and a hierarchy expect.
    pub fn check(&self, path: &Path, topology: &str, vertices: &[usize]) -> Result<(), ModelError> {
        let bad = |why: String| ModelError::File { path: path.to_path_buf(), why };
        if self.format != FORMAT {
            return Err(bad(format!("format {:?}, expected {FORMAT:?}", self.format)));
        }
        if self.version != VERSION {
            return Err(bad(format!("version {}, this build reads {VERSION}", self.version)));
        }
        if self.topology != topology {
            return Err(bad(format!(
                "trained for body topology {} but this body's is {topology} (another body model; \
                 train one for it with `posa train`)",
                self.topology
            )));
        }
        if self.config.vertices != vertices {
            return Err(bad(format!(
                "level vertex counts {:?}, the hierarchy has {vertices:?}",
                self.config.vertices
            )));
        }
        Ok(())
    }
}

/// The header path beside a weights file (`model.bpk` -> `model.json`).
pub fn header_path(weights: &Path) -> PathBuf {
    weights.with_extension("json")
}

/// Writes weights and header atomically.
pub fn save(model: &Cvae, header: &ModelHeader, weights: &Path) -> Result<(), ModelError> {
    let bytes = model
        .clone()
        .into_record()
        .into_bytes()
        .map_err(|e| ModelError::File { path: weights.to_path_buf(), why: e.to_string() })?;
    crate::atomic::write_atomic(weights, &bytes).map_err(ModelError::from)?;
    let json = serde_json::to_string_pretty(header).expect("a header serialises");
    let hp = header_path(weights);
    crate::atomic::write_atomic(&hp, json.as_bytes()).map_err(ModelError::from)
}

/// Reads a header.
pub fn read_header(path: &Path, text: &str) -> Result<ModelHeader, ModelError> {
    serde_json::from_str(text)
        .map_err(|e| ModelError::File { path: path.to_path_buf(), why: format!("header: {e}") })
}

/// Builds a model from a header and weight bytes (`path` names them in errors).
pub fn load_bytes(
    header: &ModelHeader,
    bytes: Vec<u8>,
    path: &Path,
    device: &Device,
) -> Result<Cvae, ModelError> {
    let bad = |why: String| ModelError::File { path: path.to_path_buf(), why };
    let record = ModuleRecord::from_bytes(burn::tensor::Bytes::from_bytes_vec(bytes))
        .map_err(|e| bad(format!("not a weights file: {e}")))?;
    let model = header.config.init(device);
    let model = model.try_load_record(record).map_err(|e| bad(e.to_string()))?;
    let mut finite = true;
    model.visit(&mut FiniteCheck { finite: &mut finite });
    if !finite {
        return Err(bad("weights contain NaN or infinite values".into()));
    }
    Ok(model)
}

/// Reads a weights file and its header, checked against a hierarchy.
pub fn load(
    weights: &Path,
    topology: &str,
    vertices: &[usize],
    device: &Device,
) -> Result<(Cvae, ModelHeader), ModelError> {
    let hp = header_path(weights);
    let text =
        std::fs::read_to_string(&hp).map_err(|e| ModelError::Io { path: hp.clone(), source: e })?;
    let header = read_header(&hp, &text)?;
    header.check(&hp, topology, vertices)?;
    let bytes =
        std::fs::read(weights).map_err(|e| ModelError::Io { path: weights.into(), source: e })?;
    Ok((load_bytes(&header, bytes, weights, device)?, header))
}

struct FiniteCheck<'a> {
    finite: &'a mut bool,
}

impl burn::module::ModuleVisitor for FiniteCheck<'_> {
    fn visit_float<const D: usize>(&mut self, param: &burn::module::Param<Tensor<D>>) {
        let t = param.val();
        if !t.is_finite().all().into_scalar::<bool>() {
            *self.finite = false;
        }
    }
}
