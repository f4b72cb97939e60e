//! The statistics of a generated dataset, per family: samples, held-out samples, contacts,
//! the classes touched and why attempts were refused.

use super::Sample;
use crate::scene::labels::{CLASSES, VOID};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Per-family statistics of a generated dataset.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FamilyStats {
    /// Samples of the family.
    pub samples: usize,
    /// Of which held out.
    pub held_out: usize,
    /// Mean selected vertices in contact per sample.
    pub mean_contact_vertices: f64,
    /// Samples touching each class (class name -> samples with at least one contact vertex).
    pub samples_touching: BTreeMap<String, usize>,
}

/// Statistics of a generated dataset.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SynthStats {
    /// Samples written.
    pub samples: usize,
    /// Training samples.
    pub train: usize,
    /// Held-out samples.
    pub held_out: usize,
    /// Refused attempts by reason.
    pub rejected: BTreeMap<String, usize>,
    /// Per family.
    pub families: BTreeMap<String, FamilyStats>,
}

impl SynthStats {
    /// Counts a sample of `family` and the attempts refused before it.
    pub(super) fn add(&mut self, family: &str, sample: &Sample, rejected: &[&'static str]) {
        self.samples += 1;
        if sample.split == 0 {
            self.train += 1;
        } else {
            self.held_out += 1;
        }
        for r in rejected {
            *self.rejected.entry(r.to_string()).or_default() += 1;
        }
        let f = self.families.entry(family.to_string()).or_default();
        let n = f.samples as f64;
        f.samples += 1;
        f.held_out += sample.split as usize;
        let contacts = sample.features.contact_count() as f64;
        f.mean_contact_vertices = (f.mean_contact_vertices * n + contacts) / (n + 1.0);
        let mut touched = [false; CLASSES.len()];
        for &c in &sample.features.class {
            touched[c as usize] = true;
        }
        for (c, t) in touched.iter().enumerate() {
            if *t && c != VOID as usize {
                *f.samples_touching.entry(CLASSES[c].to_string()).or_default() += 1;
            }
        }
    }
}
