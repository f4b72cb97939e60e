//! The 42 semantic classes (MPCAT40 with void and unlabeled, in the authors' index order) and the
//! mapping from part names to classes (`assets/labels.json`, extendable by users).

use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The class names, indexed by class id (REFERENCE.md §1).
pub const CLASSES: [&str; 42] = [
    "void",
    "wall",
    "floor",
    "chair",
    "door",
    "table",
    "picture",
    "cabinet",
    "cushion",
    "window",
    "sofa",
    "bed",
    "curtain",
    "chest_of_drawers",
    "plant",
    "sink",
    "stairs",
    "ceiling",
    "toilet",
    "stool",
    "towel",
    "mirror",
    "tv_monitor",
    "shower",
    "column",
    "bathtub",
    "counter",
    "fireplace",
    "lighting",
    "beam",
    "railing",
    "shelving",
    "blinds",
    "gym_equipment",
    "seating",
    "board_panel",
    "furniture",
    "appliances",
    "clothes",
    "objects",
    "misc",
    "unlabeled",
];

/// Class 0: no contact / nothing.
pub const VOID: u8 = 0;
/// Class 41: a surface whose class is unknown.
pub const UNLABELED: u8 = 41;

/// The id of a class by name.
pub fn class_id(name: &str) -> Option<u8> {
    CLASSES.iter().position(|c| *c == name).map(|i| i as u8)
}

/// An error reading a label mapping.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {problem}")]
pub struct LabelMapError {
    /// The mapping file.
    pub path: PathBuf,
    /// What is wrong.
    pub problem: String,
}

#[derive(Deserialize)]
struct LabelFile {
    synonyms: BTreeMap<String, Vec<String>>,
}

/// Synonyms (as word sequences) for each class.
#[derive(Debug, Clone)]
pub struct LabelMap {
    /// `(words, class)`, longest first, so that "chest of drawers" wins over "chest".
    entries: Vec<(Vec<String>, u8)>,
}

const BUNDLED: &str = include_str!("../../assets/labels.json");

/// Splits a name into lower-case words: at every non-letter and at lower-to-upper case changes
/// ("OakChair_01" -> ["oak", "chair"]).
pub fn words(name: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut prev_lower = false;
    for ch in name.chars() {
        if ch.is_alphabetic() {
            if ch.is_uppercase() && prev_lower && !cur.is_empty() {
                out.push(std::mem::take(&mut cur));
            }
            prev_lower = ch.is_lowercase();
            cur.extend(ch.to_lowercase());
        } else {
            prev_lower = false;
            if !cur.is_empty() {
                out.push(std::mem::take(&mut cur));
            }
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

impl LabelMap {
    /// The mapping shipped in `assets/labels.json`.
    pub fn bundled() -> Self {
        Self::from_json(Path::new("assets/labels.json"), BUNDLED)
            .expect("the bundled mapping is valid")
    }

    /// Reads a mapping file (same format as `assets/labels.json`).
    pub fn load(path: &Path) -> Result<Self, LabelMapError> {
        let text = std::fs::read_to_string(path).map_err(|e| LabelMapError {
            path: path.into(),
            problem: format!("cannot read: {e}"),
        })?;
        Self::from_json(path, &text)
    }

    /// Parses a mapping; `path` names it in errors.
    pub fn from_json(path: &Path, text: &str) -> Result<Self, LabelMapError> {
        let err = |problem: String| LabelMapError { path: path.into(), problem };
        let file: LabelFile =
            serde_json::from_str(text).map_err(|e| err(format!("not a label mapping: {e}")))?;
        let mut entries = Vec::new();
        for (class, syns) in file.synonyms {
            let id = class_id(&class).ok_or_else(|| err(format!("unknown class `{class}`")))?;
            for s in syns {
                let w = words(&s);
                if w.is_empty() {
                    return Err(err(format!("an empty synonym for `{class}`")));
                }
                entries.push((w, id));
            }
        }
        entries.sort_by_key(|e| std::cmp::Reverse(e.0.len()));
        Ok(Self { entries })
    }

    /// Adds the synonyms of another map, which take precedence over this one's.
    pub fn extend(&mut self, other: LabelMap) {
        let mut entries = other.entries;
        entries.append(&mut self.entries);
        entries.sort_by_key(|e| std::cmp::Reverse(e.0.len()));
        self.entries = entries;
    }

    /// The class of one name: words are read from the last to the first (the head noun of
    /// "sofa_cushion" is cushion, of "table_top" table), trying longer synonyms first.
    pub fn classify_name(&self, name: &str) -> Option<(u8, String)> {
        let w = words(name);
        for end in (1..=w.len()).rev() {
            for (syn, id) in &self.entries {
                let n = syn.len();
                if n <= end && w[end - n..end] == syn[..] {
                    return Some((*id, syn.join(" ")));
                }
            }
        }
        None
    }

    /// The class of a part from its names, the most specific first (node, mesh, group,
    /// material): the first that matches decides.
    pub fn classify<'a>(&self, names: impl IntoIterator<Item = &'a str>) -> Option<(u8, String)> {
        names.into_iter().find_map(|n| self.classify_name(n))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_label_themselves() {
        let m = LabelMap::bundled();
        let c = |n: &str| m.classify_name(n).map(|x| CLASSES[x.0 as usize]);
        assert_eq!(c("oak_chair_1"), Some("chair"));
        assert_eq!(c("Couch"), Some("sofa"));
        assert_eq!(c("ArmChair.002"), Some("chair"));
        assert_eq!(c("room"), Some("floor"));
        assert_eq!(c("north_wall"), Some("wall"));
        assert_eq!(c("sofa_cushion_left"), Some("cushion"));
        assert_eq!(c("chest_of_drawers_2"), Some("chest_of_drawers"));
        assert_eq!(c("coffeeTable"), Some("table"));
        assert_eq!(c("mattress"), Some("bed"));
        assert_eq!(c("Object_117"), None, "exporters' generic names stay unlabeled");
        assert_eq!(c("mesh_0"), None);
        assert_eq!(CLASSES.len(), 42);
        assert_eq!(class_id("unlabeled"), Some(UNLABELED));
    }

    #[test]
    fn user_synonyms_extend_and_bad_files_are_named() {
        let mut m = LabelMap::bundled();
        let user =
            LabelMap::from_json(Path::new("mine.json"), r#"{"synonyms":{"bed":["cot"]}}"#).unwrap();
        m.extend(user);
        assert_eq!(m.classify_name("baby_cot").map(|x| x.0), class_id("bed"));
        let e = LabelMap::from_json(Path::new("mine.json"), r#"{"synonyms":{"beds":["cot"]}}"#)
            .unwrap_err();
        assert!(e.to_string().contains("mine.json") && e.to_string().contains("beds"));
    }
}
