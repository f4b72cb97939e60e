//! The 42 semantic classes (MPCAT40 with void and unlabeled, in the authors' index order) and the
//! mapping from part names to classes (`assets/labels.json`, extendable by users).
//!
//! A name is split into lower-case words ([`words`]: at non-letters and camelCase, so digits
//! vanish) and read from its last word to its first, because the head noun comes last
//! (`sofa_cushion` is a cushion, `table_top` a table). At each word a synonym that matches
//! exactly is tried first (longer synonyms first, so "chest of drawers" wins over "chest"), then
//! a near spelling: a word of at least [`FUZZY_MIN_LETTERS`] letters, with the synonym's first
//! letter, one edit (an insertion, deletion, substitution or swap of neighbours) from it
//! (`chiar`, `matress`, `couch_cusion`, `pilow`, `sofaa`). Generic words (`mesh`, `object`,
//! `cube`, `material`, `node`, `group`, `default`..., and anything one edit from them) carry no
//! class and are never read as near spellings.
//!
//! A part's names are evidence in this order; the first step that matches decides
//! ([`LabelMap::classify_part`]):
//! 1. its own names (glTF node and mesh, OBJ group and object, PLY id name), most specific
//!    first, where one matches exactly at its head;
//! 2. its own names where one matches as a near spelling (exact matches win over near ones);
//! 3. its material names, exact matches only: material vocabularies (`stone`, `Light_Oak`,
//!    `Mat_01`) sit close to furniture words, so they are weaker evidence than any own name (a
//!    node `Chair` with a material `Sofa_Fabric` is a chair), and the words of
//!    `generic_in_materials` (`mat`, `light`, `dark`) name nothing in them;
//! 4. the groups above the part (glTF parent nodes), nearest first, exact then near; the words
//!    of `generic_in_groups` (`room`, which holds everything) name nothing in them.
//!
//! Where no name matches, the part's shape may still decide ([`super::shape_labels`]).

use serde::Deserialize;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The fewest letters a word needs to be read as a near spelling of a synonym (shorter words
/// match exactly only: `bath` and `bat`, `mat` and `map` are different words).
pub const FUZZY_MIN_LETTERS: usize = 5;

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
    #[serde(default)]
    generic: Vec<String>,
    #[serde(default)]
    generic_in_materials: Vec<String>,
    #[serde(default)]
    generic_in_groups: Vec<String>,
}

/// Synonyms (as word sequences) for each class, and the words that name no class.
#[derive(Debug, Clone)]
pub struct LabelMap {
    /// `(words, class)`, longest first, so that "chest of drawers" wins over "chest".
    entries: Vec<(Vec<String>, u8)>,
    /// Words that carry no class in any name and are never read as near spellings.
    generic: BTreeSet<String>,
    /// Words that carry no class in material names.
    generic_in_materials: BTreeSet<String>,
    /// Words that carry no class in the names of enclosing groups.
    generic_in_groups: BTreeSet<String>,
}

/// What kind of name a name is: how strong its evidence is ([`LabelMap::classify_part`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NameKind {
    /// The part's own name (node, mesh, OBJ group or object).
    Own,
    /// A material's name (exact matches only).
    Material,
    /// The name of a group (parent node) above the part.
    Group,
}

/// A part's names by kind, each list as [`super::Part`] keeps them.
#[derive(Debug, Clone, Copy, Default)]
pub struct PartNames<'a> {
    /// The part's own names, most specific first.
    pub own: &'a [String],
    /// Its material names.
    pub materials: &'a [String],
    /// The groups above it, outermost first (read nearest first).
    pub groups: &'a [String],
}

/// The name that decided a class, and how.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NameMatch {
    /// The class id.
    pub class: u8,
    /// The name that matched.
    pub name: String,
    /// The synonym it matched, its words joined by spaces.
    pub synonym: String,
    /// The words of the name that matched, joined by spaces (a near spelling differs from
    /// `synonym`).
    pub words: String,
    /// Whether the words are a near spelling of the synonym rather than the synonym itself.
    pub fuzzy: bool,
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

/// Whether `a` is at most one edit from `b`: one insertion, deletion or substitution, or a swap
/// of two neighbouring letters (the optimal string alignment distance, bounded at 1; written
/// here because `strsim` is not a dependency of the library).
pub fn one_edit_apart(a: &str, b: &str) -> bool {
    let a: Vec<char> = a.chars().collect();
    let b: Vec<char> = b.chars().collect();
    let (short, long) = if a.len() <= b.len() { (&a, &b) } else { (&b, &a) };
    if long.len() - short.len() > 1 {
        return false;
    }
    let Some(i) = short.iter().zip(long.iter()).position(|(x, y)| x != y) else {
        return true; // equal, or one letter added at the end
    };
    if short.len() == long.len() {
        // a substitution at i, or a swap of i and i + 1
        short[i + 1..] == long[i + 1..]
            || (i + 1 < short.len()
                && short[i] == long[i + 1]
                && short[i + 1] == long[i]
                && short[i + 2..] == long[i + 2..])
    } else {
        // the longer one has a letter inserted at i
        short[i..] == long[i + 1..]
    }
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

    /// Parses a mapping; `path` names it in errors. `synonyms` maps class names to synonyms;
    /// the optional `generic`, `generic_in_materials` and `generic_in_groups` list words that
    /// name no class (in every name, in material names, in group names).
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
        let word_set = |list: Vec<String>, key: &str| -> Result<BTreeSet<String>, LabelMapError> {
            let mut set = BTreeSet::new();
            for entry in list {
                match &words(&entry)[..] {
                    [w] => set.insert(w.clone()),
                    _ => return Err(err(format!("`{key}`: \"{entry}\" is not one word"))),
                };
            }
            Ok(set)
        };
        Ok(Self {
            entries,
            generic: word_set(file.generic, "generic")?,
            generic_in_materials: word_set(file.generic_in_materials, "generic_in_materials")?,
            generic_in_groups: word_set(file.generic_in_groups, "generic_in_groups")?,
        })
    }

    /// Adds the synonyms and generic words of another map; its synonyms take precedence over
    /// this one's.
    pub fn extend(&mut self, other: LabelMap) {
        let mut entries = other.entries;
        entries.append(&mut self.entries);
        entries.sort_by_key(|e| std::cmp::Reverse(e.0.len()));
        self.entries = entries;
        self.generic.extend(other.generic);
        self.generic_in_materials.extend(other.generic_in_materials);
        self.generic_in_groups.extend(other.generic_in_groups);
    }

    /// Whether a word carries no class in any name.
    pub fn is_generic(&self, word: &str) -> bool {
        self.generic.contains(word)
    }

    /// Whether `word` may be read as a near spelling: long enough, and neither generic nor one
    /// edit from a generic word (`planes`, `objet`).
    fn may_be_misspelt(&self, word: &str) -> bool {
        word.chars().count() >= FUZZY_MIN_LETTERS
            && !self.generic.iter().any(|g| one_edit_apart(word, g))
    }

    /// Whether `word` is a near spelling of the synonym word `syn`.
    fn near(&self, word: &str, syn: &str) -> bool {
        word != syn
            && word.chars().next() == syn.chars().next()
            && self.may_be_misspelt(word)
            && one_edit_apart(word, syn)
    }

    /// The match of one name of a kind: its words from the last to the first, at each an exact
    /// synonym first (longer first), then (not for materials) a near spelling.
    pub fn match_name(&self, name: &str, kind: NameKind) -> Option<NameMatch> {
        let blank = match kind {
            NameKind::Own => None,
            NameKind::Material => Some(&self.generic_in_materials),
            NameKind::Group => Some(&self.generic_in_groups),
        };
        // words generic in this kind of name match nothing
        let w: Vec<String> = words(name)
            .into_iter()
            .map(|w| if blank.is_some_and(|b| b.contains(&w)) { String::new() } else { w })
            .collect();
        let found = |id: u8, syn: &[String], end: usize, fuzzy: bool| NameMatch {
            class: id,
            name: name.to_string(),
            synonym: syn.join(" "),
            words: w[end - syn.len()..end].join(" "),
            fuzzy,
        };
        for end in (1..=w.len()).rev() {
            if w[end - 1].is_empty() {
                continue;
            }
            for (syn, id) in &self.entries {
                let n = syn.len();
                if n <= end && w[end - n..end] == syn[..] {
                    return Some(found(*id, syn, end, false));
                }
            }
            if kind == NameKind::Material {
                continue;
            }
            for (syn, id) in &self.entries {
                let n = syn.len();
                if n <= end
                    && w[end - n..end].iter().zip(syn).all(|(a, b)| a == b || self.near(a, b))
                {
                    return Some(found(*id, syn, end, true));
                }
            }
        }
        None
    }

    /// The class of one name read as a part's own name ([`Self::match_name`]): the class and
    /// the synonym matched.
    pub fn classify_name(&self, name: &str) -> Option<(u8, String)> {
        self.match_name(name, NameKind::Own).map(|m| (m.class, m.synonym))
    }

    /// The class of a part from its names, in the order of evidence of the module docs: own
    /// names exactly, own names nearly, material names exactly, group names (nearest first)
    /// exactly, then nearly.
    pub fn classify_part(&self, names: PartNames) -> Option<NameMatch> {
        let first = |list: &mut dyn Iterator<Item = &String>, kind, fuzzy: bool| {
            list.filter_map(|n| self.match_name(n, kind)).find(|m| m.fuzzy == fuzzy)
        };
        first(&mut names.own.iter(), NameKind::Own, false)
            .or_else(|| first(&mut names.own.iter(), NameKind::Own, true))
            .or_else(|| first(&mut names.materials.iter(), NameKind::Material, false))
            .or_else(|| first(&mut names.groups.iter().rev(), NameKind::Group, false))
            .or_else(|| first(&mut names.groups.iter().rev(), NameKind::Group, true))
    }

    /// The class of a part from its own names, the most specific first ([`Self::classify_part`]
    /// with no material or group names): the class and the synonym matched.
    pub fn classify<'a>(&self, names: impl IntoIterator<Item = &'a str>) -> Option<(u8, String)> {
        let own: Vec<String> = names.into_iter().map(String::from).collect();
        self.classify_part(PartNames { own: &own, ..Default::default() })
            .map(|m| (m.class, m.synonym))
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
        for generic in ["Mesh_12", "Object001", "Cube.003", "Material.001", "Plane.002", "Node_3"] {
            assert_eq!(c(generic), None, "{generic}");
        }
        assert_eq!(c("chiar"), Some("chair"));
        assert_eq!(c("matress"), Some("bed"));
        assert_eq!(c("couch_cusion"), Some("cushion"), "the head noun, misspelt, wins");
        assert_eq!(c("pilow"), Some("cushion"));
        assert_eq!(c("sofaa"), Some("sofa"));
        assert_eq!(c("throw_pillow"), Some("cushion"));
        assert_eq!(c("Bolster"), Some("cushion"));
        assert_eq!(c("cable"), None, "an edit at the first letter is no misspelling");
        assert_eq!(c("bedd"), None, "four letters match exactly only");
        assert_eq!(c("chairs"), Some("chair"));
        assert_eq!(CLASSES.len(), 42);
        assert_eq!(class_id("unlabeled"), Some(UNLABELED));
    }

    #[test]
    fn one_edit_is_an_insertion_deletion_substitution_or_swap() {
        for (a, b) in
            [("chair", "chiar"), ("mattress", "matress"), ("sofa", "sofaa"), ("pillow", "pilow")]
        {
            assert!(one_edit_apart(a, b) && one_edit_apart(b, a), "{a} {b}");
        }
        assert!(one_edit_apart("table", "cable") && one_edit_apart("same", "same"));
        for (a, b) in [("chair", "cahri"), ("sofa", "sofaaa"), ("bed", "bath"), ("abc", "bca")] {
            assert!(!one_edit_apart(a, b), "{a} {b}");
        }
    }

    #[test]
    fn exact_names_win_over_near_ones_and_materials_over_nothing() {
        let m = LabelMap::bundled();
        let own: Vec<String> = vec!["chiar".into(), "Table_Mesh".into()];
        let mats: Vec<String> = vec!["Sofa_Fabric".into()];
        let got = m.classify_part(PartNames { own: &own, materials: &mats, groups: &[] }).unwrap();
        assert_eq!((CLASSES[got.class as usize], got.fuzzy), ("table", false));
        let own: Vec<String> = vec!["chiar".into()];
        let got = m.classify_part(PartNames { own: &own, materials: &mats, groups: &[] }).unwrap();
        assert_eq!((CLASSES[got.class as usize], got.words.as_str()), ("chair", "chiar"));
        let own: Vec<String> = vec!["Mesh_2".into()];
        let got = m.classify_part(PartNames { own: &own, materials: &mats, groups: &[] }).unwrap();
        assert_eq!((CLASSES[got.class as usize], got.name.as_str()), ("sofa", "Sofa_Fabric"));
        // material names: exact only, and `mat` / `light` name nothing there
        for mat in ["Light_Grey", "Mat_01", "Stone", "chiar"] {
            let mats = vec![mat.to_string()];
            assert_eq!(
                m.classify_part(PartNames { own: &own, materials: &mats, groups: &[] }),
                None,
                "{mat}"
            );
        }
        assert_eq!(m.match_name("bath_mat", NameKind::Own).map(|x| x.class), class_id("floor"));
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
