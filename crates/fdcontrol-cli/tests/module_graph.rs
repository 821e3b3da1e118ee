//! The modules of every crate of the workspace depend on one another one way: the graph of
//! `crate::` paths (in `use` lines and inline, comments left out) has no cycle.
//!
//! A path is resolved to the longest module it names; a name the crate root re-exports
//! (`pub use error::FileError`) to the module it comes from. Edges to the root itself (items
//! defined in `lib.rs`) and from a module to its own ancestors (a test module using its
//! parent) are left out: the root is the facade, and a parent declares its children. In
//! `fdcontrol-cli` a module must not reach anything through the root at all. Run with
//! `--nocapture` to print each crate's graph.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Module name -> the modules it depends on.
type Graph = BTreeMap<String, BTreeSet<String>>;

/// The crates of the workspace, by their directory.
fn crates() -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(&root)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.join("src/lib.rs").exists())
        .collect();
    dirs.sort();
    assert!(
        dirs.len() >= 4,
        "the workspace crates are missing under {root:?}"
    );
    dirs
}

/// Every `.rs` file under `dir`.
fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            sources(&path, out);
        } else if path.extension().is_some_and(|x| x == "rs") {
            out.push(path);
        }
    }
}

/// `a::b` for `src/a/b.rs` and `src/a/b/mod.rs`; `""` for `src/lib.rs` and `src/main.rs`.
fn module_of(src: &Path, file: &Path) -> String {
    let rel = file.strip_prefix(src).unwrap().with_extension("");
    let mut parts: Vec<String> = rel
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    if matches!(
        parts.last().map(String::as_str),
        Some("mod" | "lib" | "main")
    ) {
        parts.pop();
    }
    parts.join("::")
}

/// `text` without `//` comments (doc comments included).
fn code(text: &str) -> String {
    text.lines()
        .map(|line| line.split_once("//").map_or(line, |(code, _)| code))
        .collect::<Vec<_>>()
        .join("\n")
}

/// The paths that follow `crate::` in `code`, a `{...}` group split into its items:
/// `crate::{a::X, b}` gives `a::X` and `b`.
fn crate_paths(code: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = code;
    while let Some(at) = rest.find("crate::") {
        let before = rest[..at].chars().next_back();
        rest = &rest[at + "crate::".len()..];
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
            continue; // e.g. `fdcontrol_crate::`
        }
        if let Some(group) = rest.strip_prefix('{') {
            let mut depth = 1;
            let end = group
                .char_indices()
                .find(|&(_, c)| {
                    depth += match c {
                        '{' => 1,
                        '}' => -1,
                        _ => 0,
                    };
                    depth == 0
                })
                .map_or(group.len(), |(i, _)| i);
            out.extend(split_top_level(&group[..end]));
        } else {
            let end = rest
                .find(|c: char| !(c.is_alphanumeric() || c == '_' || c == ':'))
                .unwrap_or(rest.len());
            out.push(rest[..end].trim_end_matches(':').to_owned());
        }
    }
    out
}

/// The items of a `use` group, split at the commas outside nested groups.
fn split_top_level(group: &str) -> Vec<String> {
    let (mut items, mut depth, mut start) = (Vec::new(), 0, 0);
    for (i, c) in group.char_indices() {
        match c {
            '{' => depth += 1,
            '}' => depth -= 1,
            ',' if depth == 0 => {
                items.push(group[start..i].trim().to_owned());
                start = i + 1;
            }
            _ => {}
        }
    }
    items.push(group[start..].trim().to_owned());
    items.retain(|s| !s.is_empty());
    items
}

/// Names the root re-exports, by the module they come from (`pub use a::{X, Y}`).
fn reexports(root_code: &str) -> BTreeMap<String, String> {
    let mut names = BTreeMap::new();
    for statement in root_code.split(';') {
        let Some(path) = statement.trim().strip_prefix("pub use ") else {
            continue;
        };
        let path = path.trim().trim_start_matches("self::");
        let Some((module, items)) = path.split_once("::") else {
            continue;
        };
        let items = items.trim();
        let items = match items.strip_prefix('{') {
            Some(group) => split_top_level(group.trim_end_matches('}')),
            None => vec![items.to_owned()],
        };
        for item in items {
            let name = item.rsplit("::").next().unwrap_or(&item);
            let name = name.split(" as ").last().unwrap_or(name).trim();
            names.insert(name.to_owned(), module.to_owned());
        }
    }
    names
}

/// The module a `crate::` path points into (`""`: the root).
fn resolve(
    path: &str,
    modules: &BTreeSet<String>,
    reexported: &BTreeMap<String, String>,
) -> String {
    let segments: Vec<&str> = path.split("::").filter(|s| !s.is_empty()).collect();
    for n in (1..=segments.len()).rev() {
        let candidate = segments[..n].join("::");
        if modules.contains(&candidate) {
            return candidate;
        }
    }
    segments
        .first()
        .and_then(|first| reexported.get(*first))
        .cloned()
        .unwrap_or_default()
}

/// Whether `ancestor` is `module` or one of its parents.
fn is_ancestor(ancestor: &str, module: &str) -> bool {
    ancestor.is_empty() || module == ancestor || module.starts_with(&format!("{ancestor}::"))
}

/// The module graph of the crate in `dir`, and the modules that reach through the root.
fn graph(dir: &Path) -> (Graph, BTreeSet<String>) {
    let src = dir.join("src");
    let mut files = Vec::new();
    sources(&src, &mut files);
    let texts: BTreeMap<String, String> = files
        .iter()
        .map(|f| {
            (
                module_of(&src, f),
                code(&std::fs::read_to_string(f).unwrap()),
            )
        })
        .collect();
    let modules: BTreeSet<String> = texts.keys().cloned().collect();
    let reexported = reexports(texts.get("").map_or("", String::as_str));
    let mut edges = Graph::new();
    let mut through_root = BTreeSet::new();
    for (module, text) in &texts {
        let deps = edges.entry(module.clone()).or_default();
        for path in crate_paths(text) {
            let target = resolve(&path, &modules, &reexported);
            if target.is_empty() && !module.is_empty() && !path.is_empty() {
                through_root.insert(format!("{module} -> crate::{path}"));
            }
            if !is_ancestor(&target, module) {
                deps.insert(target);
            }
        }
    }
    (edges, through_root)
}

/// A cycle of `graph`, as the modules along it (the first repeated at the end).
fn find_cycle(graph: &Graph) -> Option<Vec<String>> {
    fn visit(
        node: &str,
        graph: &Graph,
        state: &mut BTreeMap<String, u8>,
        path: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        state.insert(node.to_owned(), 1);
        path.push(node.to_owned());
        for next in graph.get(node).into_iter().flatten() {
            match state.get(next.as_str()).copied().unwrap_or(0) {
                1 => {
                    let start = path.iter().position(|m| m == next).unwrap_or(0);
                    let mut cycle = path[start..].to_vec();
                    cycle.push(next.clone());
                    return Some(cycle);
                }
                0 => {
                    if let Some(cycle) = visit(next, graph, state, path) {
                        return Some(cycle);
                    }
                }
                _ => {}
            }
        }
        path.pop();
        state.insert(node.to_owned(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for node in graph.keys() {
        if state.get(node.as_str()).copied().unwrap_or(0) == 0
            && let Some(cycle) = visit(node, graph, &mut state, &mut Vec::new())
        {
            return Some(cycle);
        }
    }
    None
}

#[test]
fn no_crate_of_the_workspace_has_a_module_cycle() {
    for dir in crates() {
        let name = dir.file_name().unwrap().to_string_lossy().into_owned();
        let (graph, through_root) = graph(&dir);
        println!("{name}:");
        for (module, deps) in &graph {
            let deps: Vec<&str> = deps.iter().map(String::as_str).collect();
            let module = if module.is_empty() { "(root)" } else { module };
            println!("  {module} -> {}", deps.join(", "));
        }
        assert!(graph.len() > 3, "{name}: too few modules found");
        if let Some(cycle) = find_cycle(&graph) {
            panic!("{name}: module cycle {}", cycle.join(" -> "));
        }
        if name == "fdcontrol-cli" {
            assert!(
                through_root.is_empty(),
                "{name}: modules reach items through the crate root: {through_root:?}"
            );
        }
    }
}

#[test]
fn the_parser_sees_groups_reexports_and_a_planted_cycle() {
    let paths = crate_paths(&code(
        "use crate::{a::X, b::{Y, Z}};\nlet v = crate::c::f(); // crate::d\n",
    ));
    assert_eq!(paths, ["a::X", "b::{Y, Z}", "c::f"]);
    let paths = crate_paths(&code("use crate::e; // crate::d\n/// [`crate::f`]\n"));
    assert_eq!(paths, ["e"]);
    let names = reexports("pub use error::FileError;\npub use model::{A, B as C};\nmod x;");
    assert_eq!(names.get("FileError").map(String::as_str), Some("error"));
    assert_eq!(names.get("C").map(String::as_str), Some("model"));
    let modules: BTreeSet<String> = ["a", "a::tests", "error"].map(String::from).into();
    assert_eq!(resolve("a::tests::x", &modules, &names), "a::tests");
    assert_eq!(resolve("FileError", &modules, &names), "error");
    assert_eq!(resolve("MAX", &modules, &names), "");
    let mut planted = Graph::new();
    for (from, to) in [
        ("args", "replay"),
        ("replay", "sampling"),
        ("sampling", "args"),
    ] {
        planted.entry(from.into()).or_default().insert(to.into());
    }
    let cycle = find_cycle(&planted).expect("the planted cycle is found");
    assert_eq!(cycle.first(), cycle.last());
    assert_eq!(cycle.len(), 4);
    planted.get_mut("sampling").unwrap().clear();
    assert_eq!(find_cycle(&planted), None);
}
