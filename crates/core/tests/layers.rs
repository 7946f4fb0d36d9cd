//! The layer table of ARCHITECTURE.md, checked on the sources: `cargo test -p terrasweep-core
//! --test layers`. Cargo already refuses an upward dependency between crates (the core cannot
//! name the learners or the app); this test does the same for the modules inside each crate:
//!
//! - in the core, every module uses only the modules its row of the table allows;
//! - in every crate, no two top-level modules use each other, directly or through others (the
//!   crate root, which wires the modules together, is not a module here);
//! - in the learners, `config` is a leaf and no learner uses the dispatcher (`learner`).
//!
//! What counts is every `crate::module` path outside a file's `#[cfg(test)] mod tests` (unit
//! tests sit at the bottom of the file they test and may fly it with what sits above).

// Helpers outside #[test] functions may unwrap too: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The core's layer table: each module and the modules it may use.
const CORE_TABLE: &[(&str, &[&str])] = &[
    ("geometry", &[]),
    ("io", &[]),
    ("lock", &[]),
    ("stats", &[]),
    ("formats", &["io"]),
    ("terrain", &["geometry", "io"]),
    ("area", &["geometry", "formats", "terrain"]),
    ("scenario", &["geometry", "io", "terrain"]),
    ("sim", &["geometry", "io", "terrain", "area", "scenario"]),
    ("trajectory", &["geometry", "scenario", "sim"]),
    (
        "planner",
        &["geometry", "area", "scenario", "sim", "stats", "trajectory"],
    ),
    ("export", &["geometry", "io", "formats", "trajectory"]),
    (
        "survey",
        &[
            "geometry", "io", "formats", "terrain", "area", "scenario", "sim", "planner",
        ],
    ),
];

type Graph = BTreeMap<String, BTreeSet<String>>;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    for path in entries {
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The top-level module a file belongs to; `None` for the crate root.
fn module_of(src: &Path, file: &Path) -> Option<String> {
    let rel = file.strip_prefix(src).unwrap();
    let first = rel
        .components()
        .next()?
        .as_os_str()
        .to_string_lossy()
        .into_owned();
    let name = first.trim_end_matches(".rs").to_string();
    (!matches!(name.as_str(), "lib" | "main")).then_some(name)
}

/// The text of a file without its unit tests and its comments.
fn code_of(text: &str) -> String {
    let text = match text.find("#[cfg(test)]\nmod tests") {
        Some(i) => &text[..i],
        None => text,
    };
    text.lines()
        .map(|line| match line.find("//") {
            Some(i) => &line[..i],
            None => line,
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The first path segments after each `crate::` in `code`, `crate::{a, b::c}` giving a and b.
fn crate_paths(code: &str) -> BTreeSet<String> {
    paths_after(code, "crate::")
}

/// The first path segments after each `prefix` in `code` (grouped ones too).
fn paths_after(code: &str, prefix: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let ident = |s: &str| -> String {
        s.trim()
            .chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
            .collect()
    };
    for (i, _) in code.match_indices(prefix) {
        // `crate::sim::` is not a `sim::` path of its own.
        if prefix != "crate::" && code[..i].ends_with("::") {
            continue;
        }
        let rest = &code[i + prefix.len()..];
        if let Some(group) = rest.strip_prefix('{') {
            let end = group.find('}').unwrap_or(group.len());
            out.extend(group[..end].split(',').map(ident));
        } else {
            out.insert(ident(rest));
        }
    }
    out.retain(|s| !s.is_empty());
    out
}

/// Which top-level module of the crate in `src` uses which others.
fn module_graph(src: &Path) -> Graph {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    let modules: BTreeSet<String> = files.iter().filter_map(|f| module_of(src, f)).collect();
    let mut graph: Graph = modules
        .iter()
        .map(|m| (m.clone(), BTreeSet::new()))
        .collect();
    for file in &files {
        let Some(from) = module_of(src, file) else {
            continue;
        };
        let code = code_of(&std::fs::read_to_string(file).unwrap());
        for to in crate_paths(&code) {
            if to != from && modules.contains(&to) {
                graph.entry(from.clone()).or_default().insert(to);
            }
        }
    }
    graph
}

/// Which submodule of the folder module `module` (of the crate in `src`) uses which others:
/// its files' `crate::module::x` paths, and `super::x` in the files directly in its folder.
fn submodule_graph(src: &Path, module: &str) -> Graph {
    let dir = src.join(module);
    let mut files = Vec::new();
    rust_files(&dir, &mut files);
    let sub_of = |file: &Path| -> Option<String> {
        let first = file.strip_prefix(&dir).ok()?.components().next()?;
        let name = first.as_os_str().to_string_lossy();
        let name = name.trim_end_matches(".rs").to_string();
        (name != "mod").then_some(name)
    };
    let subs: BTreeSet<String> = files.iter().filter_map(|f| sub_of(f)).collect();
    let mut graph: Graph = subs.iter().map(|m| (m.clone(), BTreeSet::new())).collect();
    for file in &files {
        let Some(from) = sub_of(file) else {
            continue;
        };
        let code = code_of(&std::fs::read_to_string(file).unwrap());
        let mut uses = paths_after(&code, &format!("crate::{module}::"));
        if file.parent() == Some(dir.as_path()) {
            uses.extend(paths_after(&code, "super::"));
        }
        for to in uses {
            if to != from && subs.contains(&to) {
                graph.entry(from.clone()).or_default().insert(to);
            }
        }
    }
    graph
}

/// A cycle of the graph, if it has one (as the modules in order, the first repeated last).
fn cycle(graph: &Graph) -> Option<Vec<String>> {
    fn visit(
        node: &str,
        graph: &Graph,
        state: &mut BTreeMap<String, u8>,
        path: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        state.insert(node.to_string(), 1);
        path.push(node.to_string());
        for next in graph.get(node).into_iter().flatten() {
            match state.get(next.as_str()).copied().unwrap_or(0) {
                1 => {
                    let start = path.iter().position(|p| p == next).unwrap();
                    let mut found = path[start..].to_vec();
                    found.push(next.clone());
                    return Some(found);
                }
                0 => {
                    if let Some(found) = visit(next, graph, state, path) {
                        return Some(found);
                    }
                }
                _ => {}
            }
        }
        path.pop();
        state.insert(node.to_string(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for node in graph.keys() {
        if state.get(node.as_str()).copied().unwrap_or(0) == 0
            && let Some(found) = visit(node, graph, &mut state, &mut Vec::new())
        {
            return Some(found);
        }
    }
    None
}

const CRATES: [&str; 6] = [
    "crates/core/src",
    "crates/mavlink/src",
    "crates/learn/src",
    "crates/app/src",
    "crates/full/src",
    "src",
];

#[test]
fn every_core_module_uses_only_what_its_row_of_the_layer_table_allows() {
    // A module of the core uses only the modules its row names, and every module is in the table.
    let graph = module_graph(&repo().join("crates/core/src"));
    let table: BTreeMap<&str, &[&str]> = CORE_TABLE.iter().copied().collect();
    let mut wrong = Vec::new();
    for (module, uses) in &graph {
        let Some(allowed) = table.get(module.as_str()) else {
            wrong.push(format!("{module} is not in the layer table"));
            continue;
        };
        for used in uses {
            if !allowed.contains(&used.as_str()) {
                wrong.push(format!("{module} uses {used}"));
            }
        }
    }
    // The table's order is a real order: a row names only rows above it.
    for (i, (module, allowed)) in CORE_TABLE.iter().enumerate() {
        for a in *allowed {
            let above = CORE_TABLE[..i].iter().any(|(m, _)| m == a);
            assert!(
                above,
                "the table lets {module} use {a}, which is not above it"
            );
        }
    }
    assert!(wrong.is_empty(), "up the layer table: {}", wrong.join("; "));
}

#[test]
fn no_two_modules_of_a_crate_use_each_other() {
    // In every crate, the top-level modules' uses form no circle.
    for src in CRATES {
        let graph = module_graph(&repo().join(src));
        assert!(
            graph.len() > 1 || src.ends_with("full/src") || src == "src",
            "{src}: {graph:?}"
        );
        if let Some(found) = cycle(&graph) {
            panic!("{src}: a circle of modules: {}", found.join(" -> "));
        }
    }
}

#[test]
fn no_two_submodules_of_a_module_use_each_other() {
    // Inside every folder module of every crate (the core's sim, planner, terrain, ...), the
    // submodules' uses form no circle either: sim::egocentric and sim::observation once did.
    let mut folders = 0;
    for src in CRATES {
        let src = repo().join(src);
        let mut dirs: Vec<PathBuf> = std::fs::read_dir(&src)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.is_dir())
            .collect();
        dirs.sort();
        for dir in dirs {
            let module = dir.file_name().unwrap().to_string_lossy().into_owned();
            let graph = submodule_graph(&src, &module);
            folders += 1;
            if let Some(found) = cycle(&graph) {
                panic!(
                    "{}: a circle of {module}'s submodules: {}",
                    src.display(),
                    found.join(" -> ")
                );
            }
        }
    }
    assert!(folders >= 5, "{folders} folder modules");
}

#[test]
fn the_learners_configuration_is_a_leaf_and_their_dispatcher_is_on_top() {
    // learn::config uses no other module of the learners; td3, sac and ppo never use learner.
    let graph = module_graph(&repo().join("crates/learn/src"));
    assert_eq!(graph.get("config"), Some(&BTreeSet::new()), "{graph:?}");
    for learner in ["td3", "sac", "ppo", "actor", "critic", "preset"] {
        assert!(
            !graph[learner].contains("learner"),
            "{learner} uses the dispatcher"
        );
    }
}

#[test]
fn the_checker_sees_grouped_paths_and_circles() {
    // What the checks rest on: grouped imports are read, and a circle is found.
    let code = code_of("use crate::{sim::Env, io};\nuse crate::terrain::x; // crate::app\n");
    let paths: Vec<String> = crate_paths(&code).into_iter().collect();
    assert_eq!(paths, ["io", "sim", "terrain"]);
    let mut graph = Graph::new();
    graph.entry("a".into()).or_default().insert("b".into());
    graph.entry("b".into()).or_default().insert("c".into());
    assert_eq!(cycle(&graph), None);
    graph.entry("c".into()).or_default().insert("a".into());
    assert_eq!(cycle(&graph).map(|c| c.len()), Some(4));
    // A submodule's paths: `crate::sim::x` and `super::{y, z}`, not `crate::sim::` itself
    // read as a `sim::` path elsewhere.
    let code = code_of("use crate::sim::comm::Net;\nuse super::{plots, reward::R};\n");
    let paths: Vec<String> = paths_after(&code, "crate::sim::").into_iter().collect();
    assert_eq!(paths, ["comm"]);
    let paths: Vec<String> = paths_after(&code, "super::").into_iter().collect();
    assert_eq!(paths, ["plots", "reward"]);
}
