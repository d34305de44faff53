//! Tidy checks of the source tree, in the manner of rust-analyzer's `tidy.rs`: the modules of the
//! library and of the command-line tool depend on each other only as the layer tables of
//! ARCHITECTURE.md allow, sibling modules form no cycle, clap stays in the CLI's `args.rs`, and
//! every `docs/METHOD.md §n` citation names a section that exists.
//!
//! The module edges are read from the sources: every path that starts at `crate`, `super` or
//! `self` (in `use` items and in expressions), outside comments, strings and items compiled only
//! for tests, resolved through the modules' `pub use` re-exports to the module that defines it.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::{Path, PathBuf};

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

// ---------------------------------------------------------------------------------------------
// Tokens

#[derive(Clone, Debug, PartialEq)]
enum Tok {
    Ident(String),
    /// `::`
    Path,
    Punct(char),
}

/// The identifiers and punctuation of Rust source `src`, with their line numbers; comments,
/// string, byte-string, raw-string and character literals are dropped.
fn tokens(src: &str) -> Vec<(Tok, usize)> {
    let c: Vec<char> = src.chars().collect();
    let (mut i, mut line, mut out) = (0, 1, Vec::new());
    let at = |i: usize| c.get(i).copied().unwrap_or('\0');
    while i < c.len() {
        let ch = c[i];
        if ch == '\n' {
            line += 1;
            i += 1;
        } else if ch.is_whitespace() {
            i += 1;
        } else if ch == '/' && at(i + 1) == '/' {
            while i < c.len() && c[i] != '\n' {
                i += 1;
            }
        } else if ch == '/' && at(i + 1) == '*' {
            let mut depth = 0;
            loop {
                if at(i) == '/' && at(i + 1) == '*' {
                    depth += 1;
                    i += 2;
                } else if at(i) == '*' && at(i + 1) == '/' {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    if at(i) == '\n' {
                        line += 1;
                    }
                    i += 1;
                    assert!(i <= c.len(), "unterminated block comment");
                }
            }
        } else if ch == '"' || ((ch == 'b' || ch == 'c') && at(i + 1) == '"') {
            i += if ch == '"' { 1 } else { 2 };
            while i < c.len() && c[i] != '"' {
                if at(i) == '\\' {
                    i += 1;
                }
                if at(i) == '\n' {
                    line += 1;
                }
                i += 1;
            }
            i += 1;
        } else if (ch == 'r' || (ch == 'b' && at(i + 1) == 'r'))
            && matches!(at(i + 1 + usize::from(ch == 'b')), '"' | '#')
            && {
                let mut j = i + 1 + usize::from(ch == 'b');
                while at(j) == '#' {
                    j += 1;
                }
                at(j) == '"'
            }
        {
            let mut j = i + 1 + usize::from(ch == 'b');
            let mut hashes = 0;
            while at(j) == '#' {
                hashes += 1;
                j += 1;
            }
            j += 1;
            while j < c.len() {
                if at(j) == '"' && (1..=hashes).all(|k| at(j + k) == '#') {
                    j += 1 + hashes;
                    break;
                }
                if at(j) == '\n' {
                    line += 1;
                }
                j += 1;
            }
            i = j;
        } else if ch == '\'' {
            // A character literal ('x', '\n', '\u{..}') or a lifetime ('a).
            if at(i + 1) == '\\' {
                i += 2;
                while i < c.len() && c[i] != '\'' {
                    i += 1;
                }
                i += 1;
            } else if at(i + 2) == '\'' {
                i += 3;
            } else {
                i += 1;
                while at(i).is_alphanumeric() || at(i) == '_' {
                    i += 1;
                }
            }
        } else if ch.is_alphanumeric() || ch == '_' {
            let start = i;
            while at(i).is_alphanumeric() || at(i) == '_' {
                i += 1;
            }
            let word: String = c[start..i].iter().collect();
            if !ch.is_ascii_digit() {
                out.push((Tok::Ident(word), line));
            }
        } else if ch == ':' && at(i + 1) == ':' {
            out.push((Tok::Path, line));
            i += 2;
        } else {
            out.push((Tok::Punct(ch), line));
            i += 1;
        }
    }
    out
}

fn is_ident(t: &Tok, word: &str) -> bool {
    matches!(t, Tok::Ident(w) if w == word)
}

/// Index just past the bracketed group that opens at `toks[i]`.
fn skip_group(toks: &[(Tok, usize)], mut i: usize) -> usize {
    let mut depth = 0i32;
    loop {
        match &toks[i].0 {
            Tok::Punct('(' | '[' | '{') => depth += 1,
            Tok::Punct(')' | ']' | '}') => depth -= 1,
            _ => {}
        }
        i += 1;
        if depth == 0 {
            return i;
        }
    }
}

/// `toks` without the items that are compiled only for tests (`#[cfg(test)]`,
/// `#[cfg(all(test, …))]`, …, but not `#[cfg(not(test))]`).
fn without_test_items(toks: &[(Tok, usize)]) -> Vec<(Tok, usize)> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < toks.len() {
        let is_attr = toks[i].0 == Tok::Punct('#')
            && toks.get(i + 1).is_some_and(|t| t.0 == Tok::Punct('['))
            && toks.get(i + 2).is_some_and(|t| is_ident(&t.0, "cfg"));
        if is_attr {
            let end = skip_group(toks, i + 1);
            let inner = &toks[i + 3..end];
            let test = inner.iter().any(|t| is_ident(&t.0, "test"))
                && !inner.iter().any(|t| is_ident(&t.0, "not"));
            if test {
                // Skip further attributes, then the item up to its `;` or its braced body.
                let mut j = end;
                while toks.get(j).is_some_and(|t| t.0 == Tok::Punct('#')) {
                    j = skip_group(toks, j + 1);
                }
                while j < toks.len() {
                    match toks[j].0 {
                        Tok::Punct(';') => {
                            j += 1;
                            break;
                        }
                        Tok::Punct('{') => {
                            j = skip_group(toks, j);
                            break;
                        }
                        Tok::Punct('(' | '[') => j = skip_group(toks, j),
                        _ => j += 1,
                    }
                }
                i = j;
                continue;
            }
        }
        out.push(toks[i].clone());
        i += 1;
    }
    out
}

// ---------------------------------------------------------------------------------------------
// Modules and their edges

/// A crate's modules (paths from the crate root, the root itself empty) and their files.
struct Crate {
    name: &'static str,
    files: BTreeMap<Vec<String>, PathBuf>,
    /// Per module, the items it re-exports from its child modules: name → child.
    exports: HashMap<Vec<String>, HashMap<String, String>>,
}

/// Module path of `file` below `src` (`lib.rs`/`main.rs` → root, `a/mod.rs` → `a`).
fn module_path(src: &Path, file: &Path) -> Vec<String> {
    let rel = file.strip_prefix(src).expect("below src");
    let mut parts: Vec<String> = rel
        .with_extension("")
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    if matches!(
        parts.last().map(String::as_str),
        Some("mod" | "lib" | "main")
    ) {
        parts.pop();
    }
    parts
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).expect("source folder") {
        let path = entry.expect("entry").path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

impl Crate {
    fn load(name: &'static str, src: &Path) -> Self {
        let mut paths = Vec::new();
        rust_files(src, &mut paths);
        let files: BTreeMap<_, _> = paths
            .into_iter()
            .map(|f| (module_path(src, &f), f))
            .collect();
        let mut krate = Self {
            name,
            files,
            exports: HashMap::new(),
        };
        let modules: Vec<Vec<String>> = krate.files.keys().cloned().collect();
        for module in modules {
            let toks = without_test_items(&tokens(&read(&krate.files[&module])));
            let mut map = HashMap::new();
            for (k, w) in toks.windows(2).enumerate() {
                // `use CHILD::…;` after `pub`, `pub(crate)` or `pub(super)`.
                let (Tok::Ident(kw), Tok::Ident(child)) = (&w[0].0, &w[1].0) else {
                    continue;
                };
                // `pub use` or `pub(…) use`.
                let public = k > 0
                    && (matches!(toks[k - 1].0, Tok::Ident(ref p) if p == "pub")
                        || toks[k - 1].0 == Tok::Punct(')'));
                let mut child_path = module.clone();
                child_path.push(child.clone());
                if kw != "use" || !public || !krate.files.contains_key(&child_path) {
                    continue;
                }
                for path in use_tree(&toks, k + 1).0 {
                    if let Some(item) = path.last().filter(|_| path.len() >= 2) {
                        map.insert(item.clone(), child.clone());
                    }
                }
            }
            krate.exports.insert(module, map);
        }
        krate
    }

    /// The module that `path` (absolute, from the crate root) names or defines its item in.
    fn resolve(&self, path: &[String]) -> Vec<String> {
        let mut cur: Vec<String> = Vec::new();
        for seg in path {
            let mut next = cur.clone();
            next.push(seg.clone());
            if self.files.contains_key(&next) {
                cur = next;
                continue;
            }
            match self.exports.get(&cur).and_then(|m| m.get(seg)) {
                Some(child) => {
                    cur.push(child.clone());
                    // Re-exported again from there?
                    continue;
                }
                None => break,
            }
        }
        cur
    }

    /// Every edge `(from module, to module, file:line)` of the crate, test items left out.
    fn edges(&self) -> Vec<(Vec<String>, Vec<String>, String)> {
        let mut out = Vec::new();
        for (module, file) in &self.files {
            let toks = without_test_items(&tokens(&read(file)));
            let where_ = |line: usize| {
                format!(
                    "{}:{line}",
                    file.strip_prefix(workspace())
                        .unwrap_or(file)
                        .to_string_lossy()
                        .trim_start_matches("crates/")
                )
            };
            // Inline modules (`mod name { … }`) shift `self` and `super`.
            let mut inline: Vec<(String, i32)> = Vec::new();
            let mut depth = 0i32;
            let mut i = 0;
            while i < toks.len() {
                match &toks[i].0 {
                    Tok::Punct('{') => depth += 1,
                    Tok::Punct('}') => {
                        depth -= 1;
                        if inline.last().is_some_and(|(_, d)| *d == depth) {
                            inline.pop();
                        }
                    }
                    Tok::Ident(w) if w == "mod" => {
                        if let (Some((Tok::Ident(name), _)), Some((Tok::Punct('{'), _))) =
                            (toks.get(i + 1), toks.get(i + 2))
                        {
                            inline.push((name.clone(), depth));
                        }
                    }
                    Tok::Ident(w)
                        if matches!(w.as_str(), "crate" | "super" | "self")
                            && toks.get(i + 1).is_some_and(|t| t.0 == Tok::Path)
                            && !(i > 0 && toks[i - 1].0 == Tok::Path) =>
                    {
                        let mut here = module.clone();
                        here.extend(inline.iter().map(|(n, _)| n.clone()));
                        let (paths, end) = use_tree(&toks, i);
                        for rel in paths {
                            let abs = absolute(&here, &rel);
                            let to = self.resolve(&abs);
                            out.push((module.clone(), to, where_(toks[i].1)));
                        }
                        i = end;
                        continue;
                    }
                    _ => {}
                }
                i += 1;
            }
        }
        out
    }
}

/// The paths of the use tree (or plain path) starting at `toks[i]`, and the index after it.
fn use_tree(toks: &[(Tok, usize)], mut i: usize) -> (Vec<Vec<String>>, usize) {
    let mut prefix = Vec::new();
    loop {
        match toks.get(i).map(|t| &t.0) {
            Some(Tok::Ident(w)) => {
                prefix.push(w.clone());
                i += 1;
            }
            Some(Tok::Punct('{')) => {
                let mut paths = Vec::new();
                i += 1;
                while toks.get(i).is_some_and(|t| t.0 != Tok::Punct('}')) {
                    let (sub, end) = use_tree(toks, i);
                    paths.extend(sub.into_iter().map(|s| {
                        let mut p = prefix.clone();
                        p.extend(s);
                        p
                    }));
                    i = end;
                    if toks.get(i).is_some_and(|t| t.0 == Tok::Punct(',')) {
                        i += 1;
                    }
                }
                return (paths, i + 1);
            }
            _ => return (vec![prefix], i),
        }
        if toks.get(i).is_some_and(|t| t.0 == Tok::Path) {
            i += 1;
        } else {
            return (vec![prefix], i);
        }
    }
}

/// `rel` (starting at `crate`, `self` or `super`) as a path from the crate root, seen from `here`.
fn absolute(here: &[String], rel: &[String]) -> Vec<String> {
    let mut base = here.to_vec();
    let mut rest = rel;
    match rel.first().map(String::as_str) {
        Some("crate") => {
            base.clear();
            rest = &rel[1..];
        }
        Some("self") => rest = &rel[1..],
        _ => {
            while rest.first().is_some_and(|s| s == "super") {
                base.pop();
                rest = &rest[1..];
            }
        }
    }
    base.extend(rest.iter().filter(|s| *s != "self").cloned());
    base
}

// ---------------------------------------------------------------------------------------------
// The layer tables of ARCHITECTURE.md

/// The table of ARCHITECTURE.md whose header's first cell is `first_cell`: per module, the modules
/// it may use. A row lists its modules in backticks in the first cell and what they may use in the
/// second (backticked names, or no names for "nothing of the crate").
fn layer_table(first_cell: &str) -> BTreeMap<String, BTreeSet<String>> {
    let text = read(&workspace().join("ARCHITECTURE.md"));
    let header = format!("| {first_cell} | may use |");
    let mut lines = text.lines().skip_while(|l| l.trim() != header);
    assert!(
        lines.next().is_some(),
        "ARCHITECTURE.md has no table headed `{header}`"
    );
    let ticked = |cell: &str| -> Vec<String> {
        cell.split('`')
            .skip(1)
            .step_by(2)
            .map(str::to_owned)
            .collect()
    };
    let mut table = BTreeMap::new();
    for line in lines.skip(1).take_while(|l| l.starts_with('|')) {
        let cells: Vec<&str> = line.split('|').collect();
        assert!(cells.len() >= 4, "ARCHITECTURE.md: bad table row `{line}`");
        let allowed: BTreeSet<String> = ticked(cells[2]).into_iter().collect();
        for module in ticked(cells[1]) {
            table.insert(module, allowed.clone());
        }
    }
    table
}

/// Checks `krate`'s edges against its layer table and its sibling modules for cycles; returns
/// the problems found.
fn check_layers(krate: &Crate, first_cell: &str) -> Vec<String> {
    let table = layer_table(first_cell);
    let mut problems = Vec::new();
    let tops: BTreeSet<String> = krate
        .files
        .keys()
        .filter_map(|m| m.first().cloned())
        .collect();
    for top in &tops {
        if !table.contains_key(top) {
            problems.push(format!(
                "{}: module `{top}` is not in ARCHITECTURE.md's table `{first_cell}`",
                krate.name
            ));
        }
    }
    let mut siblings: BTreeMap<Vec<String>, BTreeMap<Vec<String>, String>> = BTreeMap::new();
    let mut seen = BTreeSet::new();
    for (from, to, at) in krate.edges() {
        let (Some(a), Some(b)) = (from.first(), to.first()) else {
            continue;
        };
        if a != b {
            let allowed = table.get(a).is_some_and(|set| set.contains(b));
            if !allowed && seen.insert((a.clone(), b.clone())) {
                problems.push(format!(
                    "{at}: `{a}` uses `{b}`, which ARCHITECTURE.md's table does not allow"
                ));
            }
            continue;
        }
        let common = from.iter().zip(&to).take_while(|(x, y)| x == y).count();
        if from.len() > common && to.len() > common {
            siblings
                .entry(from[..=common].to_vec())
                .or_default()
                .entry(to[..=common].to_vec())
                .or_insert(at);
        }
    }
    problems.extend(cycles(&siblings));
    problems
}

/// The cycles of the sibling-module graph, one line each.
fn cycles(graph: &BTreeMap<Vec<String>, BTreeMap<Vec<String>, String>>) -> Vec<String> {
    fn visit(
        node: &Vec<String>,
        graph: &BTreeMap<Vec<String>, BTreeMap<Vec<String>, String>>,
        stack: &mut Vec<Vec<String>>,
        done: &mut BTreeSet<Vec<String>>,
        out: &mut Vec<String>,
    ) {
        if let Some(k) = stack.iter().position(|n| n == node) {
            let ring: Vec<String> = stack[k..]
                .iter()
                .chain(std::iter::once(node))
                .map(|n| n.join("::"))
                .collect();
            let at = &graph[&stack[stack.len() - 1]][node];
            out.push(format!("{at}: modules in a cycle: {}", ring.join(" → ")));
            return;
        }
        if !done.insert(node.clone()) {
            return;
        }
        stack.push(node.clone());
        for next in graph.get(node).into_iter().flat_map(BTreeMap::keys) {
            visit(next, graph, stack, done, out);
        }
        stack.pop();
    }
    let mut out = Vec::new();
    let mut done = BTreeSet::new();
    for node in graph.keys() {
        visit(node, graph, &mut Vec::new(), &mut done, &mut out);
    }
    out
}

#[test]
fn library_modules_depend_one_way_as_architecture_md_says() {
    let krate = Crate::load("pistex", &workspace().join("crates/pistex/src"));
    let problems = check_layers(&krate, "module");
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn cli_modules_depend_one_way_as_architecture_md_says() {
    let krate = Crate::load("pistex-cli", &workspace().join("crates/pistex-cli/src"));
    let problems = check_layers(&krate, "CLI module");
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

/// The checker itself: a cycle and a forbidden edge in a made-up crate are found, and a path in
/// a comment, a string or a test item is not an edge.
#[test]
fn the_layer_check_finds_what_it_is_for() {
    let toks = tokens(
        "use crate::a::{b::C, d};\n// crate::e\nlet s = \"crate::f\";\n#[cfg(test)]\nmod tests { use crate::g; }\nfn x() { super::h::i(); }",
    );
    let toks = without_test_items(&toks);
    let mut found = Vec::new();
    for (i, t) in toks.iter().enumerate() {
        if matches!(&t.0, Tok::Ident(w) if w == "crate" || w == "super")
            && toks.get(i + 1).is_some_and(|t| t.0 == Tok::Path)
        {
            found.extend(use_tree(&toks, i).0.into_iter().map(|p| p.join("::")));
        }
    }
    assert_eq!(
        found,
        ["crate::a::b::C", "crate::a::d", "super::h::i"],
        "paths read from the source"
    );
    let node = |s: &str| vec!["m".to_owned(), s.to_owned()];
    let mut graph: BTreeMap<Vec<String>, BTreeMap<Vec<String>, String>> = BTreeMap::new();
    graph
        .entry(node("a"))
        .or_default()
        .insert(node("b"), "a.rs:1".into());
    assert!(cycles(&graph).is_empty(), "one edge is no cycle");
    graph
        .entry(node("b"))
        .or_default()
        .insert(node("a"), "b.rs:2".into());
    assert_eq!(cycles(&graph).len(), 1, "a ↔ b is a cycle");
}

// ---------------------------------------------------------------------------------------------
// clap and METHOD.md citations

#[test]
fn clap_is_used_only_in_the_cli_argument_module() {
    let src = workspace().join("crates/pistex-cli/src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let mut users = Vec::new();
    for file in files.iter().filter(|f| !f.ends_with("args.rs")) {
        let toks = tokens(&read(file));
        if let Some((_, line)) = toks.iter().find(|t| is_ident(&t.0, "clap")) {
            users.push(format!("{}:{line}", file.display()));
        }
    }
    assert!(users.is_empty(), "clap outside args.rs: {users:?}");
}

/// The section numbers of docs/METHOD.md's headings (`## 3.`, `### 3.2`).
fn method_sections() -> BTreeSet<String> {
    read(&workspace().join("docs/METHOD.md"))
        .lines()
        .filter(|l| l.starts_with("## ") || l.starts_with("### ") || l.starts_with("#### "))
        .filter_map(|l| {
            let number = l.trim_start_matches('#').trim().split(' ').next()?;
            let number = number.trim_end_matches('.');
            (number.starts_with(|c: char| c.is_ascii_digit())).then(|| number.to_owned())
        })
        .collect()
}

/// Every `§n` of each `METHOD.md §n, §m and §k` citation in `text`.
fn method_citations(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate() {
        for (k, _) in line.match_indices("METHOD.md") {
            let mut rest = line[k + "METHOD.md".len()..].trim_start();
            while let Some(after) = rest.strip_prefix('§') {
                let len = after
                    .find(|c: char| !(c.is_ascii_digit() || c == '.'))
                    .unwrap_or(after.len());
                let number = after[..len].trim_end_matches('.');
                if !number.is_empty() {
                    out.push((n + 1, number.to_owned()));
                }
                rest = after[len..].trim_start_matches([',', ' ', '–', '-']);
                rest = rest.strip_prefix("and ").unwrap_or(rest);
            }
        }
    }
    out
}

fn text_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned());
        if name
            .as_deref()
            .is_some_and(|n| n.starts_with('.') || n == "target" || n == "node_modules")
        {
            continue;
        }
        if path.is_dir() {
            text_files(&path, out);
        } else if path.extension().is_some_and(|e| {
            ["rs", "md", "py", "sh", "wgsl", "js", "html", "toml"].contains(&&*e.to_string_lossy())
        }) {
            out.push(path);
        }
    }
}

#[test]
fn every_method_md_citation_names_a_section_that_exists() {
    let sections = method_sections();
    assert!(
        sections.contains("3.2") && sections.contains("18"),
        "METHOD.md's headings were read: {sections:?}"
    );
    let root = workspace();
    let mut files = Vec::new();
    for dir in ["crates", "docs", "fuzz", "examples", "benches"] {
        text_files(&root.join(dir), &mut files);
    }
    files.extend(["README.md", "ARCHITECTURE.md", "CHANGELOG.md"].map(|f| root.join(f)));
    let mut missing = Vec::new();
    let mut count = 0;
    for file in &files {
        let Ok(text) = std::fs::read_to_string(file) else {
            continue;
        };
        for (line, number) in method_citations(&text) {
            count += 1;
            if !sections.contains(&number) {
                let rel = file.strip_prefix(&root).unwrap_or(file);
                missing.push(format!("{}:{line}: §{number}", rel.display()));
            }
        }
    }
    assert!(count > 50, "citations were read: {count}");
    assert!(
        missing.is_empty(),
        "citations of docs/METHOD.md sections that do not exist:\n{}",
        missing.join("\n")
    );
}

#[test]
fn citations_are_read_as_written() {
    assert_eq!(
        // Built at run time, so that this file does not cite sections itself.
        method_citations(&format!(
            "see docs/{0} §4, §5.2 and §10 (and {0} §3.4.)",
            "METHOD.md"
        )),
        [
            (1, "4".to_owned()),
            (1, "5.2".to_owned()),
            (1, "10".to_owned()),
            (1, "3.4".to_owned())
        ],
        "every section of a list"
    );
}
