//! The layers of the library, checked from its sources against `ARCHITECTURE.md`:
//! - the library never depends on the editor's crates;
//! - every module of `src/` is listed in ARCHITECTURE.md's tables;
//! - a top-level module uses only the modules its row's "may use" column names;
//! - neither the top-level modules nor the files inside one module depend on each other in a
//!   cycle.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

fn src() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

/// The library's files with their module paths (`src/place/populate.rs` is `place::populate`,
/// `src/place/mod.rs` is `place`); the binary's `main.rs` and `cli/` are left out.
fn library_modules() -> Vec<(Vec<String>, String)> {
    let src = src();
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let mut out = Vec::new();
    for f in files {
        let rel = f.strip_prefix(&src).unwrap();
        if rel == Path::new("main.rs") || rel == Path::new("lib.rs") || rel.starts_with("cli") {
            continue;
        }
        let mut path: Vec<String> =
            rel.iter().map(|c| c.to_string_lossy().trim_end_matches(".rs").to_string()).collect();
        if path.last().is_some_and(|l| l == "mod") {
            path.pop();
        }
        out.push((path, std::fs::read_to_string(&f).unwrap()));
    }
    out.sort();
    out
}

/// The text without comments (line comments and doc comments: their links are no dependency).
fn code_of(text: &str) -> String {
    text.lines()
        .map(|l| match l.find("//") {
            // a `//` inside a string literal on the line (a URL) keeps the line
            Some(i) if l[..i].matches('"').count() % 2 == 0 => &l[..i],
            _ => l,
        })
        .collect::<Vec<_>>()
        .join("\n")
}

fn ident_at(s: &str) -> &str {
    let end = s.find(|c: char| !(c.is_alphanumeric() || c == '_')).unwrap_or(s.len());
    &s[..end]
}

/// The first path segments after every `prefix::` in `code`, following one level of braces
/// (`use super::{energy::Energy, populate::World}` gives `energy` and `populate`).
fn segments_after(code: &str, prefix: &str) -> Vec<String> {
    let mut out = Vec::new();
    let needle = format!("{prefix}::");
    let mut rest = code;
    while let Some(i) = rest.find(&needle) {
        let before = rest[..i].chars().last();
        rest = &rest[i + needle.len()..];
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_' || c == ':') {
            continue;
        }
        if let Some(group) = rest.strip_prefix('{') {
            let mut depth = 1;
            let mut item = String::new();
            let mut items = Vec::new();
            for c in group.chars() {
                match c {
                    '{' => depth += 1,
                    '}' => depth -= 1,
                    _ => {}
                }
                if depth == 0 {
                    items.push(std::mem::take(&mut item));
                    break;
                }
                if c == ',' && depth == 1 {
                    items.push(std::mem::take(&mut item));
                } else {
                    item.push(c);
                }
            }
            out.extend(items.iter().map(|i| ident_at(i.trim()).to_string()));
        } else {
            out.push(ident_at(rest).to_string());
        }
    }
    out.retain(|s| !s.is_empty() && s != "self");
    out
}

/// Each module's references to other modules of the library, as module paths that exist.
fn references() -> BTreeMap<Vec<String>, BTreeSet<Vec<String>>> {
    let modules = library_modules();
    let known: BTreeSet<Vec<String>> = modules.iter().map(|(p, _)| p.clone()).collect();
    let mut out = BTreeMap::new();
    for (path, text) in &modules {
        let code = code_of(text);
        let mut refs = BTreeSet::new();
        for seg in segments_after(&code, "crate") {
            refs.insert(vec![seg]);
        }
        // `super` from a file `a/b.rs` is `a`; from `a/b/mod.rs` it is `a` as well
        let parent: Vec<String> = path[..path.len() - 1].to_vec();
        for seg in segments_after(&code, "super") {
            let mut p = parent.clone();
            p.push(seg);
            refs.insert(p);
        }
        // nested paths: `crate::place::energy` is `place::energy` where that module exists
        for seg in segments_after(&code, "crate") {
            let needle = format!("crate::{seg}::");
            for (i, _) in code.match_indices(&needle) {
                let sub = ident_at(&code[i + needle.len()..]);
                let p = vec![seg.clone(), sub.to_string()];
                if known.contains(&p) {
                    refs.insert(p);
                }
            }
        }
        let refs: BTreeSet<Vec<String>> =
            refs.into_iter().filter(|r| known.contains(r) && r != path).collect();
        out.insert(path.clone(), refs);
    }
    out
}

/// A cycle in `graph`, if it has one (as the nodes along it).
fn find_cycle(graph: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        n: &str,
        graph: &BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<String, u8>,
        stack: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        state.insert(n.to_string(), 1);
        stack.push(n.to_string());
        for m in graph.get(n).into_iter().flatten() {
            match state.get(m.as_str()).copied().unwrap_or(0) {
                1 => {
                    let at = stack.iter().position(|s| s == m).unwrap();
                    let mut cycle = stack[at..].to_vec();
                    cycle.push(m.clone());
                    return Some(cycle);
                }
                0 => {
                    if let Some(c) = visit(m, graph, state, stack) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        stack.pop();
        state.insert(n.to_string(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for n in graph.keys() {
        if state.get(n.as_str()).copied().unwrap_or(0) == 0 {
            let mut stack = Vec::new();
            if let Some(c) = visit(n, graph, &mut state, &mut stack) {
                return Some(c);
            }
        }
    }
    None
}

/// The top-level graph: module -> the other top-level modules it uses.
fn top_level_graph() -> BTreeMap<String, BTreeSet<String>> {
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (from, refs) in references() {
        let entry = g.entry(from[0].clone()).or_default();
        for r in refs {
            if r[0] != from[0] {
                entry.insert(r[0].clone());
            }
        }
    }
    g
}

/// ARCHITECTURE.md's module rows: the first column's module paths, and the modules named in
/// the "may use" column (the last).
fn documented() -> BTreeMap<String, BTreeSet<String>> {
    let text =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("ARCHITECTURE.md"))
            .unwrap();
    let mut rows = BTreeMap::new();
    for line in text.lines().filter(|l| l.starts_with("| `")) {
        let cells: Vec<&str> = line.trim_matches('|').split('|').map(str::trim).collect();
        let names = |cell: &str| -> Vec<String> {
            cell.split('`').skip(1).step_by(2).map(|s| s.trim().to_string()).collect()
        };
        let uses: BTreeSet<String> = names(cells.last().unwrap())
            .into_iter()
            .map(|u| u.split("::").next().unwrap().to_string())
            .collect();
        for m in names(cells[0]) {
            rows.insert(m, uses.clone());
        }
    }
    rows
}

#[test]
fn the_library_does_not_use_egui_wgpu_or_rfd() {
    for (path, text) in library_modules() {
        for banned in [
            "egui::",
            "eframe::",
            "wgpu::",
            "rfd::",
            "winit::",
            "use egui",
            "use eframe",
            "use wgpu",
        ] {
            assert!(!text.contains(banned), "{} mentions {banned}", path.join("::"));
        }
    }
}

#[test]
fn every_module_is_listed_in_architecture_md() {
    let documented = documented();
    let missing: Vec<String> = library_modules()
        .into_iter()
        .map(|(p, _)| p.join("::"))
        .filter(|m| !documented.contains_key(m))
        .collect();
    assert!(missing.is_empty(), "ARCHITECTURE.md does not list: {missing:?}");
}

#[test]
fn each_module_uses_only_what_architecture_md_allows() {
    let documented = documented();
    let mut broken = Vec::new();
    for (from, uses) in top_level_graph() {
        let Some(allowed) = documented.get(&from) else {
            broken.push(format!("`{from}` has no row"));
            continue;
        };
        for u in uses {
            if !allowed.contains(&u) {
                broken.push(format!("`{from}` uses `{u}`"));
            }
        }
    }
    assert!(
        broken.is_empty(),
        "uses that ARCHITECTURE.md's \"may use\" column does not allow (add them there only if \
         the layering stays acyclic): {broken:?}"
    );
}

#[test]
fn the_top_level_modules_have_no_cycle() {
    let g = top_level_graph();
    assert!(find_cycle(&g).is_none(), "a cycle between modules: {:?}", find_cycle(&g));
}

#[test]
fn the_files_of_each_module_have_no_cycle() {
    // the edges between siblings (files of one folder); a file's use of its folder's `mod.rs`
    // (an error type, a re-export) and the reverse are not counted
    let mut graphs: BTreeMap<Vec<String>, BTreeMap<String, BTreeSet<String>>> = BTreeMap::new();
    for (from, refs) in references() {
        if from.len() < 2 {
            continue;
        }
        let parent = from[..from.len() - 1].to_vec();
        let g = graphs.entry(parent.clone()).or_default();
        let entry = g.entry(from.last().unwrap().clone()).or_default();
        for r in refs {
            if r.len() == from.len() && r[..r.len() - 1] == parent[..] {
                entry.insert(r.last().unwrap().clone());
            }
        }
    }
    for (parent, g) in graphs {
        assert!(
            find_cycle(&g).is_none(),
            "a cycle between the files of `{}`: {:?}",
            parent.join("::"),
            find_cycle(&g)
        );
    }
}

#[test]
fn the_checks_see_a_cycle_and_a_use_through_braces() {
    // the parser and the cycle finder on known inputs, so that the checks above cannot pass by
    // seeing nothing
    let segs = segments_after(
        "use super::{energy::{Energy, Rigid}, populate::World};\nuse crate::sdf::Sdf; a::crate::x",
        "super",
    );
    assert_eq!(segs, ["energy", "populate"]);
    assert_eq!(segments_after("use crate::sdf::Sdf; foo::crate::x", "crate"), ["sdf"]);
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    g.entry("a".into()).or_default().insert("b".into());
    g.entry("b".into()).or_default().insert("c".into());
    assert!(find_cycle(&g).is_none());
    g.entry("c".into()).or_default().insert("a".into());
    assert_eq!(find_cycle(&g).unwrap(), ["a", "b", "c", "a"]);
    // and the library's own graph is not empty
    let top = top_level_graph();
    assert!(top.get("place").is_some_and(|u| u.contains("sdf")), "{top:?}");
    assert!(references().values().map(BTreeSet::len).sum::<usize>() > 50);
}
