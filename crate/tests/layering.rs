//! The crate's layering: no import circle between its modules.
//!
//! Every file under `crate/src` is one module (`log/ulog/mod.rs` is `log::ulog`). A module
//! depends on another when its code outside `#[cfg(test)]` names it through `crate::` or
//! `super::` (in `use` trees and in paths). A module's use of its own submodules does not count:
//! declaring and re-exporting its children is what a parent is for. Any other loop of dependencies
//! is a circle, and this test names each one, so a new circle fails the build.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

type Module = Vec<String>;

fn module_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).expect("crate/src is readable") {
        let path = entry.expect("a directory entry").path();
        if path.is_dir() {
            // The binary is its own crate and reaches the library as `magcomp::`.
            if path.file_name().is_some_and(|n| n != "bin") {
                module_files(&path, out);
            }
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// `src/a/b.rs` → `[a, b]`, `src/a/mod.rs` → `[a]`, `src/lib.rs` → `[]`.
fn module_of(src: &Path, file: &Path) -> Module {
    let rel = file.strip_prefix(src).expect("a file under src");
    let mut parts: Vec<String> = rel
        .iter()
        .map(|p| p.to_string_lossy().into_owned())
        .collect();
    let last = parts.pop().expect("a file name");
    let stem = last.trim_end_matches(".rs");
    if stem != "mod" && stem != "lib" {
        parts.push(stem.to_string());
    }
    parts
}

/// The code of a file without comments, string literals and its `#[cfg(test)]` items.
fn code_of(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let bytes = text.as_bytes();
    let mut i = 0;
    while i < bytes.len() {
        if text[i..].starts_with("//") {
            while i < bytes.len() && bytes[i] != b'\n' {
                i += 1;
            }
        } else if text[i..].starts_with("/*") {
            i += text[i..].find("*/").map_or(bytes.len() - i, |e| e + 2);
        } else if text[i..].starts_with("#[cfg(test)]") {
            // Skip the attribute and the item it guards: up to the end of its braces or `;`.
            i += "#[cfg(test)]".len();
            let mut depth = 0usize;
            while i < bytes.len() {
                match bytes[i] {
                    b'{' => depth += 1,
                    b'}' => {
                        depth -= 1;
                        if depth == 0 {
                            i += 1;
                            break;
                        }
                    }
                    b';' if depth == 0 => {
                        i += 1;
                        break;
                    }
                    _ => {}
                }
                i += 1;
            }
        } else if bytes[i] == b'"' {
            i += 1;
            while i < bytes.len() && bytes[i] != b'"' {
                i += if bytes[i] == b'\\' { 2 } else { 1 };
            }
            i += 1;
        } else if bytes[i] == b'\'' && text[i..].chars().nth(2) == Some('\'') {
            // A character literal such as '{' (lifetimes have no closing quote).
            i += text[i..].chars().take(3).map(char::len_utf8).sum::<usize>();
        } else {
            let c = text[i..].chars().next().expect("a character");
            out.push(c);
            i += c.len_utf8();
        }
    }
    out
}

fn is_ident(c: char) -> bool {
    c.is_alphanumeric() || c == '_'
}

/// Parses a use tree or path at `s` (after `crate::` or `super::`), pushing every full path.
fn paths_at(s: &str, prefix: &[String], out: &mut Vec<Vec<String>>) -> usize {
    let mut path = prefix.to_vec();
    let mut i = 0;
    loop {
        let rest = &s[i..];
        let trimmed = rest.trim_start();
        i += rest.len() - trimmed.len();
        if trimmed.starts_with('{') {
            i += 1;
            loop {
                let rest = &s[i..];
                let trimmed = rest.trim_start();
                i += rest.len() - trimmed.len();
                if trimmed.starts_with('}') {
                    return i + 1;
                }
                if trimmed.starts_with(',') {
                    i += 1;
                    continue;
                }
                let used = paths_at(&s[i..], &path, out);
                if used == 0 {
                    return i;
                }
                i += used;
            }
        }
        let len: usize = trimmed
            .chars()
            .take_while(|&c| is_ident(c))
            .map(char::len_utf8)
            .sum();
        if len == 0 {
            out.push(path);
            return i;
        }
        path.push(trimmed[..len].to_string());
        i += len;
        if s[i..].starts_with("::") {
            i += 2;
        } else {
            out.push(path);
            return i;
        }
    }
}

/// The modules `module`'s code names, resolved to the longest known module prefix.
fn dependencies(module: &Module, code: &str, known: &BTreeSet<Module>) -> BTreeSet<Module> {
    let mut paths = Vec::new();
    let chars: Vec<(usize, char)> = code.char_indices().collect();
    for (pos, _) in chars {
        // Only where a path starts: not inside an identifier or after `::` (`super::super::`).
        if code[..pos].chars().next_back().is_some_and(is_ident) || code[..pos].ends_with("::") {
            continue;
        }
        let rest = &code[pos..];
        if let Some(after) = rest.strip_prefix("crate::") {
            paths_at(after, &[], &mut paths);
        } else if rest.starts_with("super::") {
            let mut base = module.clone();
            let mut after = rest;
            while let Some(a) = after.strip_prefix("super::") {
                base.pop();
                after = a;
            }
            paths_at(after, &base, &mut paths);
        }
    }
    paths
        .into_iter()
        .filter_map(|p| {
            (0..=p.len())
                .rev()
                .map(|n| p[..n].to_vec())
                .find(|prefix| known.contains(prefix))
        })
        // Its own submodules (and itself) are not dependencies of a module.
        .filter(|d| !d.starts_with(module))
        .collect()
}

/// The strongly connected components with more than one module (Tarjan's algorithm).
fn circles(graph: &BTreeMap<Module, BTreeSet<Module>>) -> Vec<Vec<Module>> {
    struct State<'a> {
        graph: &'a BTreeMap<Module, BTreeSet<Module>>,
        index: BTreeMap<&'a Module, usize>,
        low: BTreeMap<&'a Module, usize>,
        stack: Vec<&'a Module>,
        on_stack: BTreeSet<&'a Module>,
        found: Vec<Vec<Module>>,
    }
    fn visit<'a>(s: &mut State<'a>, v: &'a Module) {
        let n = s.index.len();
        s.index.insert(v, n);
        s.low.insert(v, n);
        s.stack.push(v);
        s.on_stack.insert(v);
        let graph = s.graph;
        for w in graph.get(v).into_iter().flatten() {
            let Some((w, _)) = graph.get_key_value(w) else {
                continue;
            };
            if !s.index.contains_key(w) {
                visit(s, w);
                let low = s.low[v].min(s.low[w]);
                s.low.insert(v, low);
            } else if s.on_stack.contains(w) {
                let low = s.low[v].min(s.index[w]);
                s.low.insert(v, low);
            }
        }
        if s.low[v] == s.index[v] {
            let mut component = Vec::new();
            loop {
                let w = s.stack.pop().expect("v is on the stack");
                s.on_stack.remove(w);
                component.push(w.clone());
                if w == v {
                    break;
                }
            }
            if component.len() > 1 {
                component.sort();
                s.found.push(component);
            }
        }
    }
    let mut s = State {
        graph,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        on_stack: BTreeSet::new(),
        found: Vec::new(),
    };
    for v in graph.keys() {
        if !s.index.contains_key(v) {
            visit(&mut s, v);
        }
    }
    s.found
}

fn name(m: &Module) -> String {
    if m.is_empty() {
        "crate".into()
    } else {
        m.join("::")
    }
}

fn graph_of(src: &Path) -> BTreeMap<Module, BTreeSet<Module>> {
    let mut files = Vec::new();
    module_files(src, &mut files);
    let modules: Vec<(Module, String)> = files
        .iter()
        .map(|f| {
            let text = std::fs::read_to_string(f).expect("a source file is UTF-8");
            (module_of(src, f), code_of(&text))
        })
        .collect();
    let known: BTreeSet<Module> = modules.iter().map(|(m, _)| m.clone()).collect();
    modules
        .iter()
        .map(|(m, code)| (m.clone(), dependencies(m, code, &known)))
        .collect()
}

#[test]
fn no_module_imports_itself_through_others() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let graph = graph_of(&src);
    let found = circles(&graph);
    let described: Vec<String> = found
        .iter()
        .map(|c| {
            let members: BTreeSet<&Module> = c.iter().collect();
            let edges: Vec<String> = c
                .iter()
                .flat_map(|m| {
                    graph[m]
                        .iter()
                        .filter(|d| members.contains(d))
                        .map(move |d| format!("{} → {}", name(m), name(d)))
                })
                .collect();
            format!("circle of {}: {}", c.len(), edges.join(", "))
        })
        .collect();
    assert!(
        found.is_empty(),
        "import circles:\n{}",
        described.join("\n")
    );
}

#[test]
fn the_circle_check_finds_a_circle() {
    // Three modules in a loop, one parent using its child (allowed) and a test module (ignored).
    let known: BTreeSet<Module> = [
        vec![],
        vec!["a".into()],
        vec!["b".into()],
        vec!["b".into(), "c".into()],
    ]
    .into_iter()
    .collect();
    let a: Module = vec!["a".into()];
    let b: Module = vec!["b".into()];
    let c: Module = vec!["b".into(), "c".into()];
    let code_a = code_of("use crate::b::{self, c::Thing};\n// crate::nothing\n");
    let code_b = code_of("use c::Thing; fn f() { let s = \"crate::a\"; }\n#[cfg(test)]\nmod tests { use crate::a; }\n");
    let code_c = code_of("use super::super::a::X;\n");
    let graph: BTreeMap<Module, BTreeSet<Module>> = [
        (a.clone(), dependencies(&a, &code_a, &known)),
        (b.clone(), dependencies(&b, &code_b, &known)),
        (c.clone(), dependencies(&c, &code_c, &known)),
    ]
    .into_iter()
    .collect();
    assert_eq!(graph[&a], [b.clone(), c.clone()].into_iter().collect());
    assert!(graph[&b].is_empty(), "{:?}", graph[&b]);
    assert_eq!(graph[&c], [a.clone()].into_iter().collect());
    assert_eq!(circles(&graph), vec![vec![a, c]]);
}
