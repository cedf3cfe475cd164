//! The layering of `ARCHITECTURE.md`, checked on the source: every `crate::` path in `src/` (and
//! every `super::` path inside `log`) must point down the data flow, never up or sideways.

use std::{collections::BTreeSet, path::Path};

use crate::common::root;

/// The library's top-level modules and their layers (`ARCHITECTURE.md`).
const LAYERS: &[(&str, u32)] = &[
    ("stats", 0),
    ("classes", 0),
    ("cache", 0),
    ("geom", 0),
    ("sets", 0),
    ("log", 1),
    ("perception", 2),
    ("labels", 2),
    ("info", 3),
    ("model", 3),
    ("grasp", 4),
    ("replay", 5),
    ("sim", 5),
    ("review", 6),
    ("report", 6),
    ("dataset", 6),
    ("real_frames", 6),
    ("rerun_export", 6),
    ("evaluate", 7),
    ("training", 7),
    ("sensor_compare", 7),
    ("hostile", 8),
];

/// The sub-layers inside `log` (`mod` is `log/mod.rs`, the opened `TrialLog`).
const LOG_LAYERS: &[(&str, u32)] = &[
    ("types", 0),
    ("file", 1),
    ("ros", 1),
    ("rig", 2),
    ("found", 3),
    ("index", 4),
    ("scan", 5),
    ("follow", 6),
    ("mod", 6),
];

fn rank(table: &[(&str, u32)], name: &str) -> Option<u32> {
    table.iter().find(|(n, _)| *n == name).map(|(_, r)| *r)
}

/// The source without comments (doc links name modules without depending on them) and without
/// string literals.
fn code(text: &str) -> String {
    let mut out = String::new();
    for line in text.lines() {
        let mut in_str = false;
        let mut prev = ' ';
        let mut kept = String::new();
        let chars: Vec<char> = line.chars().collect();
        let mut i = 0;
        while i < chars.len() {
            let c = chars[i];
            if !in_str && c == '/' && chars.get(i + 1) == Some(&'/') {
                break;
            }
            if c == '"' && prev != '\\' {
                in_str = !in_str;
            } else if !in_str {
                kept.push(c);
            }
            prev = if prev == '\\' && c == '\\' { ' ' } else { c };
            i += 1;
        }
        out.push_str(&kept);
        out.push('\n');
    }
    out
}

/// The first path segment after each `prefix` in `code`, including the items of a
/// `prefix{a, b::c}` group (`use crate::{a, b::c}`).
fn targets(code: &str, prefix: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let ident = |s: &str| -> String {
        s.chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect()
    };
    let mut rest = code;
    while let Some(at) = rest.find(prefix) {
        let before = rest[..at].chars().last();
        rest = &rest[at + prefix.len()..];
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
            continue;
        }
        if let Some(group) = rest.strip_prefix('{') {
            // Top-level items of the group, up to its closing brace.
            let (mut depth, mut item_start) = (0, true);
            for (i, c) in group.char_indices() {
                match c {
                    '{' => depth += 1,
                    '}' if depth == 0 => break,
                    '}' => depth -= 1,
                    ',' if depth == 0 => item_start = true,
                    c if item_start && !c.is_whitespace() => {
                        item_start = false;
                        let name = ident(&group[i..]);
                        if !name.is_empty() && name != "self" {
                            out.insert(name);
                        }
                    }
                    _ => {}
                }
            }
        } else {
            let name = ident(rest);
            if !name.is_empty() {
                out.insert(name);
            }
        }
    }
    out
}

fn sources(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            sources(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

#[test]
fn imports_point_down_the_data_flow() {
    let src = root().join("src");
    let mut files = Vec::new();
    sources(&src, &mut files);
    files.sort();
    let mut wrong = Vec::new();
    let mut checked = 0;
    for file in &files {
        let rel = file.strip_prefix(&src).unwrap();
        let parts: Vec<String> = rel
            .with_extension("")
            .iter()
            .map(|c| c.to_string_lossy().into_owned())
            .collect();
        // The command line sits above the library.
        if parts[0] == "main" || parts[0] == "cli" || parts[0] == "lib" {
            continue;
        }
        let top = parts[0].as_str();
        let own = rank(LAYERS, top).unwrap_or_else(|| panic!("{}: not in LAYERS", rel.display()));
        let text = code(&std::fs::read_to_string(file).unwrap());
        for target in targets(&text, "crate::") {
            checked += 1;
            if target == top {
                continue;
            }
            match rank(LAYERS, &target) {
                Some(r) if r < own => {}
                Some(r) => wrong.push(format!(
                    "{}: {top} (layer {own}) uses {target} (layer {r})",
                    rel.display()
                )),
                None => wrong.push(format!("{}: crate::{target} is not a layer", rel.display())),
            }
        }
        if top != "log" {
            continue;
        }
        // Inside log: the sub-layer of this file (`log/rig/topics.rs` and `log/rig/mod.rs` are
        // `rig`, `log/scan.rs` is `scan`), and the sub-layers its paths reach: `crate::log::X`,
        // and `super::X` from a file whose parent is log itself.
        let sub = parts[1].as_str();
        if sub == "mod" {
            continue;
        }
        let own =
            rank(LOG_LAYERS, sub).unwrap_or_else(|| panic!("{}: not in LOG_LAYERS", rel.display()));
        let mut reached = targets(&text, "crate::log::");
        if parts.len() == 2 || parts[2] == "mod" {
            reached.extend(targets(&text, "super::"));
        }
        for target in reached {
            checked += 1;
            if target == sub {
                continue;
            }
            match rank(LOG_LAYERS, &target) {
                Some(r) if r < own => {}
                Some(r) => wrong.push(format!(
                    "{}: log::{sub} (sub-layer {own}) uses log::{target} (sub-layer {r})",
                    rel.display()
                )),
                // An item of log's top (`TrialLog`, a re-export): `follow` sits beside the
                // top; below it, name the sub-layer.
                None if own >= rank(LOG_LAYERS, "mod").unwrap() => {}
                None => wrong.push(format!(
                    "{}: log::{sub} uses log::{target}, an item of log's top",
                    rel.display()
                )),
            }
        }
    }
    assert!(
        checked > 100,
        "only {checked} paths found: is the scan broken?"
    );
    assert!(
        wrong.is_empty(),
        "imports that do not point down:\n{}",
        wrong.join("\n")
    );
}

#[test]
fn the_scan_finds_grouped_and_plain_paths() {
    let text = code(
        "use crate::{log::Outcome, perception::{self, DepthView}};\n\
         let x = crate::geom::vector(p); // crate::sim is a comment\n\
         let s = \"crate::report\";\n",
    );
    let found = targets(&text, "crate::");
    let expected: BTreeSet<String> = ["geom", "log", "perception"]
        .into_iter()
        .map(String::from)
        .collect();
    assert_eq!(found, expected);
}
