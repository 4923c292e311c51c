//! No crate's modules import each other in a circle: a module that needs another's
//! types sits below it. Read from the sources' `crate::` paths (comments aside), per
//! top-level module (a folder of files is one module; `lib.rs`, which only declares and
//! re-exports, is left out).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Top-level module -> the top-level modules it names through `crate::`.
type Graph = BTreeMap<String, BTreeSet<String>>;

fn rs_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            rs_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The code of a file without its comments.
fn code(text: &str) -> String {
    text.lines()
        .map(|l| match l.find("//") {
            Some(i) => &l[..i],
            None => l,
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The first segments named after each `crate::` (a `crate::{a, b::C}` group names a, b).
fn named(code: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let ident = |s: &str| -> String {
        s.trim_start()
            .chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect()
    };
    for (i, _) in code.match_indices("crate::") {
        let rest = &code[i + "crate::".len()..];
        if let Some(group) = rest.strip_prefix('{') {
            let mut depth = 1;
            let mut item_start = true;
            for (j, c) in group.char_indices() {
                match c {
                    '{' => depth += 1,
                    '}' => depth -= 1,
                    ',' if depth == 1 => item_start = true,
                    _ if item_start && depth == 1 && !c.is_whitespace() => {
                        out.insert(ident(&group[j..]));
                        item_start = false;
                    }
                    _ => {}
                }
                if depth == 0 {
                    break;
                }
            }
        } else {
            out.insert(ident(rest));
        }
    }
    out.retain(|s| !s.is_empty());
    out
}

fn graph_of(src: &Path) -> Graph {
    let mut files = Vec::new();
    rs_files(src, &mut files);
    let mut g = Graph::new();
    for f in files {
        let rel = f.strip_prefix(src).unwrap();
        let first = rel
            .components()
            .next()
            .unwrap()
            .as_os_str()
            .to_string_lossy();
        let module = first.trim_end_matches(".rs").to_string();
        if module == "lib" || module == "main" {
            continue;
        }
        let text = std::fs::read_to_string(&f).unwrap();
        let uses = named(&code(&text));
        let e = g.entry(module.clone()).or_default();
        e.extend(uses.into_iter().filter(|n| *n != module));
    }
    // Only edges to modules of this crate (not `crate::SomeReexport`).
    let modules: BTreeSet<String> = g.keys().cloned().collect();
    for to in g.values_mut() {
        to.retain(|n| modules.contains(n));
    }
    g
}

/// A circle through `start`, if there is one.
fn circle_from(g: &Graph, start: &str) -> Option<Vec<String>> {
    fn walk(
        g: &Graph,
        at: &str,
        start: &str,
        path: &mut Vec<String>,
        seen: &mut BTreeSet<String>,
    ) -> bool {
        for n in g.get(at).into_iter().flatten() {
            if n == start {
                return true;
            }
            if seen.insert(n.clone()) {
                path.push(n.clone());
                if walk(g, n, start, path, seen) {
                    return true;
                }
                path.pop();
            }
        }
        false
    }
    let mut path = vec![start.to_string()];
    let mut seen = BTreeSet::new();
    walk(g, start, start, &mut path, &mut seen).then(|| {
        path.push(start.to_string());
        path
    })
}

#[test]
fn the_reader_finds_grouped_and_plain_paths() {
    let n = named(&code(
        "use crate::a::X;\nuse crate::{b, c::{D, E}};\nlet x = crate::d::f(); // crate::nope",
    ));
    assert_eq!(n, ["a", "b", "c", "d"].map(String::from).into());
    let mut g = Graph::new();
    g.entry("a".into()).or_default().insert("b".into());
    g.entry("b".into()).or_default().insert("a".into());
    assert_eq!(circle_from(&g, "a").unwrap(), ["a", "b", "a"]);
}

#[test]
fn no_crate_imports_its_own_modules_in_a_circle() {
    let crates = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut circles = Vec::new();
    let mut checked = 0;
    for e in std::fs::read_dir(&crates).unwrap().flatten() {
        let src = e.path().join("src");
        if !src.is_dir() {
            continue;
        }
        let g = graph_of(&src);
        checked += g.len();
        for m in g.keys() {
            if let Some(c) = circle_from(&g, m) {
                circles.push(format!(
                    "{}: {}",
                    e.file_name().to_string_lossy(),
                    c.join(" -> ")
                ));
                break;
            }
        }
    }
    assert!(checked > 40, "read only {checked} modules");
    assert!(
        circles.is_empty(),
        "import circles:\n{}",
        circles.join("\n")
    );
}
