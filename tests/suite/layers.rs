//! The architecture, kept true: each folder of the library (and each file
//! at the top of `src/`) is in one layer of the table in `src/lib.rs`,
//! every file imports only from its own layer or the layers below, and no
//! files import each other in a circle.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The layer table of `src/lib.rs`: rows `//! | N name | `a/`, `b.rs` |`
/// under `## Layers`, each entry a folder or a file at the top of `src/`,
/// kept as its top-level module's name (`a`, `b`).
fn layer_table(lib: &str) -> Vec<(u32, String, Vec<String>)> {
    let mut rows = Vec::new();
    let mut inside = false;
    for line in lib.lines() {
        let Some(doc) = line.strip_prefix("//!") else {
            break;
        };
        let doc = doc.trim();
        if doc.starts_with("## ") {
            inside = doc == "## Layers";
            continue;
        }
        if !inside || !doc.starts_with('|') {
            continue;
        }
        let cells: Vec<&str> = doc.trim_matches('|').split('|').map(str::trim).collect();
        let Some((n, name)) = cells[0].split_once(' ') else {
            continue;
        };
        let Ok(n) = n.parse::<u32>() else {
            continue;
        };
        let modules = cells[1]
            .split(',')
            .map(|m| {
                let m = m.trim().trim_matches('`');
                m.strip_suffix('/')
                    .or_else(|| m.strip_suffix(".rs"))
                    .unwrap_or(m)
                    .to_owned()
            })
            .filter(|m| !m.is_empty())
            .collect();
        rows.push((n, name.to_owned(), modules));
    }
    rows
}

/// Every `.rs` file below `src`.
fn rust_files(src: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![src.to_owned()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "rs") {
                out.push(p);
            }
        }
    }
    out
}

/// The Python module's crate: it uses the library as any user does
/// (`exobench::…`), so it has no place among the library's layers; its
/// files keep the same lengths.
const PYTHON_CRATE: &str = "python";

/// Every library file by module path (`foxglove::server`).
fn modules(src: &Path) -> BTreeMap<String, PathBuf> {
    let mut out = BTreeMap::new();
    for p in rust_files(src) {
        if p.strip_prefix(src.join(PYTHON_CRATE)).is_ok() {
            continue;
        }
        let rel = p.strip_prefix(src).unwrap().with_extension("");
        let mut parts: Vec<String> = rel
            .iter()
            .map(|s| s.to_string_lossy().into_owned())
            .collect();
        // The binary (main.rs and its cli/) is above every layer.
        if parts[0] == "main" || parts[0] == "lib" || parts[0] == "cli" {
            continue;
        }
        if parts.last().is_some_and(|s| s == "mod") {
            parts.pop();
        }
        out.insert(parts.join("::"), p);
    }
    out
}

/// The code of a file without its comments (doc links may point anywhere).
fn code(text: &str) -> String {
    text.lines()
        .map(|l| match l.find("//") {
            Some(i) => &l[..i],
            None => l,
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The modules a file refers to: every `crate::a::b…` path (in `use` lines,
/// grouped `use crate::{…}` lines and inline paths) and every `super::`
/// path, resolved to the longest module it names.
fn imports(module: &str, text: &str, all: &BTreeMap<String, PathBuf>) -> BTreeSet<String> {
    let resolve = |path: &str| -> Option<String> {
        let segs: Vec<&str> = path.split("::").collect();
        (1..=segs.len())
            .rev()
            .map(|i| segs[..i].join("::"))
            .find(|m| all.contains_key(m))
    };
    let ident = |s: &str| -> String {
        s.chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '_' || *c == ':')
            .collect::<String>()
            .trim_end_matches(':')
            .to_owned()
    };
    let mut out = BTreeSet::new();
    let code = code(text);
    let mut add = |target: Option<String>| {
        if let Some(t) = target {
            if t != module && !module.starts_with(&format!("{t}::")) {
                out.insert(t);
            }
        }
    };
    for (i, _) in code.match_indices("crate::") {
        let rest = &code[i + "crate::".len()..];
        if let Some(group) = rest.strip_prefix('{') {
            let group = &group[..group.find('}').unwrap_or(group.len())];
            for item in group.split(',') {
                add(resolve(&ident(item.trim())));
            }
        } else {
            add(resolve(&ident(rest)));
        }
    }
    for (i, _) in code.match_indices("super::") {
        if i >= 2 && &code[i - 2..i] == "::" {
            continue;
        }
        let mut base: Vec<&str> = module.split("::").collect();
        // A file `a/b.rs` is module a::b: `super` is a.
        base.pop();
        let mut rest = &code[i..];
        while let Some(r) = rest.strip_prefix("super::") {
            rest = r;
            if rest.starts_with("super::") {
                base.pop();
            }
        }
        let tail = ident(rest);
        let full = if base.is_empty() {
            tail
        } else {
            format!("{}::{tail}", base.join("::"))
        };
        add(resolve(&full).or_else(|| Some(base.join("::")).filter(|b| all.contains_key(b))));
    }
    out
}

fn layer_of(module: &str, table: &[(u32, String, Vec<String>)]) -> Option<u32> {
    // A module is in the layer of its folder (or of its file at the top).
    let top = module.split("::").next().unwrap_or(module);
    table
        .iter()
        .find(|(_, _, entries)| entries.iter().any(|e| e == top))
        .map(|(n, _, _)| *n)
}

#[test]
fn every_file_imports_only_its_own_layer_or_below_and_none_in_a_circle() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let lib = std::fs::read_to_string(root.join("src/lib.rs")).unwrap();
    let table = layer_table(&lib);
    assert!(table.len() >= 5, "no layer table in src/lib.rs: {table:?}");
    let all = modules(&root.join("src"));
    let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let mut problems = Vec::new();
    for (m, path) in &all {
        let Some(lm) = layer_of(m, &table) else {
            problems.push(format!(
                "{m} ({}) is in no layer of src/lib.rs",
                path.display()
            ));
            continue;
        };
        let deps = imports(m, &std::fs::read_to_string(path).unwrap(), &all);
        for d in &deps {
            match layer_of(d, &table) {
                Some(ld) if ld > lm => {
                    let name = |n: u32| &table.iter().find(|r| r.0 == n).unwrap().1;
                    problems.push(format!(
                        "{m} (layer {lm} {}) imports {d} (layer {ld} {}): up a layer",
                        name(lm),
                        name(ld)
                    ))
                }
                _ => {}
            }
        }
        graph.insert(m.clone(), deps);
    }
    for c in circles(&graph) {
        problems.push(format!("import circle: {c}"));
    }
    // The same between folders (and top files): a folder's files import
    // another's only where that one's import none of its.
    let mut folders: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let top = |m: &str| m.split("::").next().unwrap_or(m).to_owned();
    for (m, deps) in &graph {
        let f = folders.entry(top(m)).or_default();
        f.extend(deps.iter().map(|d| top(d)).filter(|d| *d != top(m)));
    }
    for c in circles(&folders) {
        problems.push(format!("folder import circle: {c}"));
    }
    assert!(problems.is_empty(), "\n{}", problems.join("\n"));
}

/// Every circle a depth-first search meets: a module reached again while
/// still open.
fn circles(graph: &BTreeMap<String, BTreeSet<String>>) -> Vec<String> {
    fn visit(
        m: &str,
        graph: &BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<String, u8>,
        path: &mut Vec<String>,
        circles: &mut Vec<String>,
    ) {
        state.insert(m.to_owned(), 1);
        path.push(m.to_owned());
        for d in graph.get(m).into_iter().flatten() {
            match state.get(d.as_str()).copied().unwrap_or(0) {
                0 => visit(d, graph, state, path, circles),
                1 => {
                    let from = path.iter().position(|x| x == d).unwrap();
                    circles.push(format!("{} → {d}", path[from..].join(" → ")));
                }
                _ => {}
            }
        }
        path.pop();
        state.insert(m.to_owned(), 2);
    }
    let mut state = BTreeMap::new();
    let mut found = Vec::new();
    for m in graph.keys() {
        if !state.contains_key(m.as_str()) {
            visit(m, graph, &mut state, &mut Vec::new(), &mut found);
        }
    }
    found
}

/// The checker itself finds what it must: an import up a layer, a `super::`
/// import, a grouped `use crate::{…}`, and a circle.
#[test]
fn the_layer_check_sees_inline_grouped_and_super_imports() {
    let all: BTreeMap<String, PathBuf> = ["a", "a::b", "a::c", "d"]
        .iter()
        .map(|m| (m.to_string(), PathBuf::new()))
        .collect();
    let got = imports(
        "a::b",
        "use crate::{d::X, error};\nuse super::c::Y;\n// crate::zzz in a comment\nfn f() { crate::a::c::g() }",
        &all,
    );
    assert_eq!(got, ["a::c", "d"].iter().map(|s| s.to_string()).collect());
    let table =
        layer_table("//! ## Layers\n//! | 1 top | `a/`, `d.rs` |\n//! | 0 bottom | `e.rs` |\n");
    assert_eq!(layer_of("a", &table), Some(1));
    assert_eq!(layer_of("a::b", &table), Some(1));
    assert_eq!(layer_of("e", &table), Some(0));
    assert_eq!(layer_of("x", &table), None);
    let graph: BTreeMap<String, BTreeSet<String>> = [("a", "d"), ("d", "e"), ("e", "a")]
        .iter()
        .map(|(m, d)| (m.to_string(), [d.to_string()].into()))
        .collect();
    assert_eq!(circles(&graph), ["a → d → e → a"]);
}

/// The most lines a file of the library may have: one job per file.
const FILE_LINES: usize = 700;
/// The most lines a function may have, its signature to its closing brace.
const FUNCTION_LINES: usize = 150;

/// `text` with every comment, string and character literal blanked out
/// (their newlines kept), so that braces and `fn` are only code's.
fn code_only(text: &str) -> String {
    let c: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(text.len());
    let ident = |ch: char| ch.is_alphanumeric() || ch == '_';
    let mut i = 0;
    // Blanks `c[from..to]`, newlines kept.
    let blank = |out: &mut String, from: usize, to: usize| {
        for &ch in &c[from..to.min(c.len())] {
            out.push(if ch == '\n' { '\n' } else { ' ' });
        }
    };
    while i < c.len() {
        let at = |k: usize| c.get(i + k).copied().unwrap_or('\0');
        let start = i;
        if at(0) == '/' && at(1) == '/' {
            while i < c.len() && c[i] != '\n' {
                i += 1;
            }
        } else if at(0) == '/' && at(1) == '*' {
            let mut depth = 0;
            while i < c.len() {
                if c[i] == '/' && c.get(i + 1) == Some(&'*') {
                    depth += 1;
                    i += 2;
                } else if c[i] == '*' && c.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    i += 1;
                }
            }
        } else if at(0) == 'r'
            && (at(1) == '"' || at(1) == '#')
            && (i == 0 || !ident(c[i - 1]) || c[i - 1] == 'b')
        {
            let mut hashes = 0;
            let mut k = i + 1;
            while c.get(k) == Some(&'#') {
                hashes += 1;
                k += 1;
            }
            if c.get(k) != Some(&'"') {
                out.push(c[i]);
                i += 1;
                continue;
            }
            k += 1;
            let closes = |k: usize| c[k] == '"' && (1..=hashes).all(|h| c.get(k + h) == Some(&'#'));
            while k < c.len() && !closes(k) {
                k += 1;
            }
            i = (k + 1 + hashes).min(c.len());
        } else if at(0) == '"' {
            i += 1;
            while i < c.len() && c[i] != '"' {
                i += if c[i] == '\\' { 2 } else { 1 };
            }
            i += 1;
        } else if at(0) == '\'' && (at(1) == '\\' || at(2) == '\'') {
            // A character literal (a lifetime has no closing quote).
            i += 2;
            while i < c.len() && c[i] != '\'' {
                i += 1;
            }
            i += 1;
        } else {
            out.push(c[i]);
            i += 1;
            continue;
        }
        blank(&mut out, start, i);
    }
    out
}

/// Each function with a body in `text`: its name, first line (from 1) and
/// length in lines, from its `fn` line to the line of its body's closing
/// brace.
fn functions(text: &str) -> Vec<(String, usize, usize)> {
    let code = code_only(text);
    let lines: Vec<&str> = code.lines().collect();
    let mut out = Vec::new();
    for (n, line) in lines.iter().enumerate() {
        let Some(name) = line
            .split_whitespace()
            .collect::<Vec<_>>()
            .windows(2)
            .find(|w| w[0] == "fn")
            .map(|w| w[1].split(['(', '<']).next().unwrap_or("").to_owned())
            .filter(|name| !name.is_empty())
        else {
            continue;
        };
        let mut depth = 0i64;
        let mut end = None;
        'body: for (k, l) in lines.iter().enumerate().skip(n) {
            for ch in l.chars() {
                match ch {
                    '{' => depth += 1,
                    '}' => {
                        depth -= 1;
                        if depth == 0 {
                            end = Some(k);
                            break 'body;
                        }
                    }
                    ';' if depth == 0 => break 'body,
                    _ => {}
                }
            }
        }
        if let Some(k) = end {
            out.push((name, n + 1, k - n + 1));
        }
    }
    out
}

/// Every file under `src/` is at most [`FILE_LINES`] lines, and every
/// function at most [`FUNCTION_LINES`].
#[test]
fn every_file_and_function_of_the_library_is_within_its_length() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let files = rust_files(&root.join("src"));
    let mut problems = Vec::new();
    for p in &files {
        let text = std::fs::read_to_string(p).unwrap();
        let rel = p.strip_prefix(&root).unwrap().display().to_string();
        let n = text.lines().count();
        if n > FILE_LINES {
            problems.push(format!("{rel}: {n} lines (at most {FILE_LINES})"));
        }
        for (name, line, len) in functions(&text) {
            if len > FUNCTION_LINES {
                problems.push(format!(
                    "{rel}:{line}: fn {name} is {len} lines (at most {FUNCTION_LINES})"
                ));
            }
        }
    }
    assert!(files.len() > 100, "{} files", files.len());
    assert!(problems.is_empty(), "\n{}", problems.join("\n"));
}

/// The length checker sees through strings, characters, lifetimes, raw
/// strings and comments, skips bodiless declarations, and counts a
/// function from its `fn` line to its closing brace.
#[test]
fn the_length_check_counts_functions_to_their_closing_brace() {
    let text = "trait T {\n    fn decl(&self);\n}\n\
        pub(crate) async fn a<'x>(s: &'x str) -> char {\n\
        let _ = \"}}{\";\n    let _ = r#\"}\"#;\n    // }\n    /* { */\n\
        let _ = '}';\n    let _ = '\\'';\n    '{'\n}\n\
        fn b() {}\n";
    let got = functions(text);
    assert_eq!(
        got,
        [("a".to_owned(), 4, 9), ("b".to_owned(), 13, 1)],
        "{}",
        code_only(text)
    );
}
