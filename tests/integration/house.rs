//! The house rules, checked on the sources: no import cycles between the modules of a crate
//! (nor between the files of a module directory), and no source file past [`MAX_LINES`] lines
//! (split it along its responsibilities instead).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use turbine_tests::workspace_root;

/// Longest source file allowed (the guide's "about 800 lines", with a little slack).
const MAX_LINES: usize = 850;

/// Every `.rs` file under `dir`, recursively.
fn rust_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap() {
            let p = entry.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|e| e == "rs") {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

/// The crates' `src` directories (the workspace's members under `nodes/` and `msgs/`).
fn source_roots() -> Vec<PathBuf> {
    let root = workspace_root();
    let mut roots = Vec::new();
    for group in ["nodes", "msgs"] {
        for entry in std::fs::read_dir(root.join(group)).unwrap() {
            let src = entry.unwrap().path().join("src");
            if src.is_dir() {
                roots.push(src);
            }
        }
    }
    roots.sort();
    assert!(roots.len() >= 7, "found only {roots:?}");
    roots
}

/// The text of a source file without its comments (line and doc comments), so that a
/// module named in documentation is no import.
fn code_of(text: &str) -> String {
    text.lines()
        .map(|l| match l.find("//") {
            Some(i) => &l[..i],
            None => l,
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The module names `prefix` is followed by in `code` (`crate::model::x` → `model`; a group
/// `crate::{model::x, study}` → `model`, `study`).
fn referenced(code: &str, prefix: &str) -> BTreeSet<String> {
    let ident = |s: &str| -> String {
        s.trim_start()
            .chars()
            .take_while(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || *c == '_')
            .collect()
    };
    let mut names = BTreeSet::new();
    let mut rest = code;
    while let Some(i) = rest.find(prefix) {
        let before = rest[..i].chars().next_back();
        rest = &rest[i + prefix.len()..];
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
            continue;
        }
        if let Some(group) = rest.strip_prefix('{') {
            // The first segment of each path of the group, at its own depth.
            let (mut depth, mut start) = (0usize, 0usize);
            for (k, c) in group.char_indices() {
                match c {
                    '{' => depth += 1,
                    '}' if depth == 0 => {
                        names.insert(ident(&group[start..k]));
                        break;
                    }
                    '}' => depth -= 1,
                    ',' if depth == 0 => {
                        names.insert(ident(&group[start..k]));
                        start = k + 1;
                    }
                    _ => {}
                }
            }
        } else {
            names.insert(ident(rest));
        }
    }
    names.remove("");
    names.remove("self");
    names
}

/// The modules of a directory: its `.rs` files (but `mod.rs`, `lib.rs`, `main.rs`) and its
/// subdirectories, each with the files it is made of.
fn modules_of(dir: &Path) -> BTreeMap<String, Vec<PathBuf>> {
    let mut modules: BTreeMap<String, Vec<PathBuf>> = BTreeMap::new();
    for entry in std::fs::read_dir(dir).unwrap() {
        let p = entry.unwrap().path();
        let stem = p.file_stem().unwrap().to_string_lossy().into_owned();
        if p.is_dir() {
            modules.entry(stem).or_default().extend(rust_files(&p));
        } else if p.extension().is_some_and(|e| e == "rs")
            && !["mod", "lib", "main"].contains(&stem.as_str())
        {
            modules.entry(stem).or_default().push(p);
        }
    }
    modules
}

/// A cycle in `edges`, as the path that closes it, if any.
fn find_cycle(edges: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        n: &str,
        edges: &BTreeMap<String, BTreeSet<String>>,
        path: &mut Vec<String>,
        done: &mut BTreeSet<String>,
    ) -> Option<Vec<String>> {
        if let Some(i) = path.iter().position(|p| p == n) {
            let mut cycle = path[i..].to_vec();
            cycle.push(n.to_string());
            return Some(cycle);
        }
        if done.contains(n) {
            return None;
        }
        path.push(n.to_string());
        for m in edges.get(n).into_iter().flatten() {
            if let Some(c) = visit(m, edges, path, done) {
                return Some(c);
            }
        }
        path.pop();
        done.insert(n.to_string());
        None
    }
    let mut done = BTreeSet::new();
    edges
        .keys()
        .find_map(|n| visit(n, edges, &mut Vec::new(), &mut done))
}

/// The import graph among the modules of `dir`: `prefixes` name a sibling from inside one
/// (`crate::` at a crate's root, `crate::<module>::` inside a module directory, and `super::`
/// from the directory's own files).
fn graph(dir: &Path, prefixes: &[String]) -> BTreeMap<String, BTreeSet<String>> {
    let modules = modules_of(dir);
    let mut edges: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (name, files) in &modules {
        for file in files {
            let direct = file.parent() == Some(dir);
            let code = code_of(&std::fs::read_to_string(file).unwrap());
            for prefix in prefixes {
                // `super::` names a sibling only from the directory's own files.
                if prefix == "super::" && !direct {
                    continue;
                }
                for m in referenced(&code, prefix) {
                    if m != *name && modules.contains_key(&m) {
                        edges.entry(name.clone()).or_default().insert(m);
                    }
                }
            }
        }
    }
    edges
}

#[test]
fn no_module_imports_a_module_that_imports_it() {
    let mut cycles = Vec::new();
    for src in source_roots() {
        if let Some(c) = find_cycle(&graph(&src, &["crate::".into(), "super::".into()])) {
            cycles.push(format!("{}: {}", src.display(), c.join(" → ")));
        }
        for (name, _) in modules_of(&src) {
            let dir = src.join(&name);
            if !dir.is_dir() {
                continue;
            }
            let prefixes = [format!("crate::{name}::"), "super::".to_string()];
            if let Some(c) = find_cycle(&graph(&dir, &prefixes)) {
                cycles.push(format!("{}: {}", dir.display(), c.join(" → ")));
            }
        }
    }
    assert!(cycles.is_empty(), "import cycles:\n{}", cycles.join("\n"));
}

#[test]
fn the_cycle_finder_finds_cycles() {
    // The rule's own check must be able to fail.
    let edges = |pairs: &[(&str, &str)]| {
        let mut e: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
        for (a, b) in pairs {
            e.entry(a.to_string()).or_default().insert(b.to_string());
        }
        e
    };
    assert_eq!(
        find_cycle(&edges(&[("control", "model"), ("model", "control")])),
        Some(vec!["control".into(), "model".into(), "control".into()])
    );
    assert_eq!(
        find_cycle(&edges(&[("a", "b"), ("b", "c"), ("c", "a")])).map(|c| c.len()),
        Some(4)
    );
    assert_eq!(
        find_cycle(&edges(&[("study", "model"), ("faults", "model")])),
        None
    );
    let code = "use crate::model::plant;\n let x = crate::study::run(); // crate::faults\n\
                use crate::{wind::{Series, parse}, monitor};\n";
    let names = referenced(&code_of(code), "crate::");
    assert_eq!(
        names.into_iter().collect::<Vec<_>>(),
        vec!["model", "monitor", "study", "wind"]
    );
}

#[test]
fn no_source_file_is_longer_than_the_house_allows() {
    let mut long = Vec::new();
    let root = workspace_root();
    let mut files: Vec<PathBuf> = source_roots()
        .iter()
        .flat_map(|src| rust_files(src))
        .collect();
    files.extend(rust_files(&root.join("tests")));
    for f in files {
        let n = std::fs::read_to_string(&f).unwrap().lines().count();
        if n > MAX_LINES {
            long.push(format!("{} ({n} lines)", f.display()));
        }
    }
    assert!(
        long.is_empty(),
        "split along their responsibilities:\n{}",
        long.join("\n")
    );
}
