//! The launcher's and the wire crate's top-level modules import one another without a circle:
//! each names (`crate::x`) only modules below it, so any part can be read from its leaves up.
//! Read from the source (tests included, comment lines not).

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// Top-level module → the top-level modules it names, for the crate whose source is `src`.
fn imports(src: &Path) -> BTreeMap<String, BTreeSet<String>> {
    let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let mut stack = vec![src.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).expect("the source folder") {
            let path = entry.expect("a folder entry").path();
            if path.is_dir() {
                stack.push(path);
                continue;
            }
            let rel = path.strip_prefix(src).expect("under src");
            let first = rel.components().next().expect("a component");
            let top = first
                .as_os_str()
                .to_string_lossy()
                .trim_end_matches(".rs")
                .to_string();
            if path.extension().is_none_or(|e| e != "rs") || top == "main" || top == "lib" {
                continue;
            }
            let text = std::fs::read_to_string(&path).expect("a source file");
            // Tests count too: a test module importing its crate's parts is an import.
            for line in text.lines() {
                let code = line.trim_start();
                if code.starts_with("//") {
                    continue;
                }
                for name in named_modules(code) {
                    let exists =
                        src.join(&name).exists() || src.join(format!("{name}.rs")).exists();
                    if name != top && exists {
                        graph.entry(top.clone()).or_default().insert(name);
                    }
                }
            }
        }
    }
    graph
}

/// The first segments of every `crate::` path in `line`, the names of a group
/// (`crate::{a, b::c}`) each.
fn named_modules(line: &str) -> Vec<String> {
    let ident = |s: &str| -> String {
        s.trim_start()
            .chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect()
    };
    let mut out = Vec::new();
    for (i, _) in line.match_indices("crate::") {
        let rest = &line[i + "crate::".len()..];
        match rest.strip_prefix('{') {
            Some(group) => {
                let group = group.split('}').next().unwrap_or("");
                out.extend(group.split(',').map(ident));
            }
            None => out.push(ident(rest)),
        }
    }
    out.retain(|n| !n.is_empty());
    out
}

/// A circle of imports, if the graph has one.
fn circle(graph: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        node: &str,
        graph: &BTreeMap<String, BTreeSet<String>>,
        path: &mut Vec<String>,
        done: &mut BTreeSet<String>,
    ) -> Option<Vec<String>> {
        if let Some(at) = path.iter().position(|n| n == node) {
            let mut c = path[at..].to_vec();
            c.push(node.to_string());
            return Some(c);
        }
        if done.contains(node) {
            return None;
        }
        path.push(node.to_string());
        for next in graph.get(node).into_iter().flatten() {
            if let Some(c) = visit(next, graph, path, done) {
                return Some(c);
            }
        }
        path.pop();
        done.insert(node.to_string());
        None
    }
    let mut done = BTreeSet::new();
    graph
        .keys()
        .find_map(|n| visit(n, graph, &mut Vec::new(), &mut done))
}

#[test]
fn no_module_of_the_launcher_or_the_wire_crate_imports_itself_round_a_circle() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    // Edges known to be there: the reading sees imports at all.
    let known = [
        ("src", "mission", "command"),
        ("../shared/src", "service_loop", "mesh"),
    ];
    for (folder, from, to) in known {
        let src = root.join(folder);
        let graph = imports(&src);
        assert!(
            graph.get(from).is_some_and(|to_| to_.contains(to)),
            "{}: {from} -> {to} not seen in {graph:?}",
            src.display()
        );
        assert_eq!(circle(&graph), None, "{}: {graph:?}", src.display());
    }
}

#[test]
fn grouped_and_nested_paths_name_their_first_module() {
    assert_eq!(
        named_modules("use crate::{mission, sys::exit::Failure};"),
        ["mission", "sys"]
    );
    assert_eq!(named_modules("x = crate::stats::quantile(&v);"), ["stats"]);
}

#[test]
fn a_circle_is_found() {
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    g.entry("a".into()).or_default().insert("b".into());
    g.entry("b".into()).or_default().insert("c".into());
    assert_eq!(circle(&g), None);
    g.entry("c".into()).or_default().insert("a".into());
    assert_eq!(
        circle(&g),
        Some(vec!["a".into(), "b".into(), "c".into(), "a".into()])
    );
}
