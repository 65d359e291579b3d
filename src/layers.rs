//! The library's layers, and the test that keeps them pointing one way.
//!
//! Each top-level module of `src/` sits on a layer ([`LAYERS`], bottom
//! first) and may name only modules on the layers below its own: nothing
//! on its own layer but itself, nothing above. So no two modules name each
//! other, a change low down never needs one higher up, and a new module
//! must be given a place here before it builds. The acquisition layer
//! reaches the reduction only through its live-points facade
//! ([`FACADES`]). The binary's `cli/` sits on top of everything and is not
//! scanned (it names the library as `wtdaq::`).
//!
//! The check reads every `src/**/*.rs`, blanks out comments and string
//! literals (doc links and messages may name any module), and looks at
//! each `crate::<module>` path and each `crate::{…}` group in the code
//! that is left, inline paths included. Run by `cargo test`.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// The layers, bottom first. A module may name the modules of the layers
/// before its own, and no other.
const LAYERS: &[&[&str]] = &[
    // Units and their conversions, under everything.
    &["units"],
    // Leaves: air physics, axes, published curves, hashing, progress,
    // warnings, seeded randomness.
    &["air", "frames", "correlations", "digest", "progress", "warning", "rng"],
    // Configuration files, calibration files, wire protocols.
    &["config", "calibration", "protocol"],
    // The run format: writing and reading runs, run discovery, file names.
    &["record"],
    // What produces runs or consumes them beside the reduction: test
    // planning, the simulator, the importers (`import`),
    // the Parquet export.
    &["plan", "sim", "import", "archive"],
    &["reduce"],
    &["report"],
    // Acquisition and its live console.
    &["acquire"],
    &["demo"],
];

/// `(from, to, through)`: `from` may name `to` only as `to::through`.
const FACADES: &[(&str, &str, &str)] = &[("acquire", "reduce", "live")];

/// `(from, to, why)`: references allowed for now, whatever the rules say.
/// An entry no longer needed fails the test, so the list only shrinks.
const PENDING: &[(&str, &str, &str)] = &[];

/// The layer of a top-level module, when it has one.
fn layer_of(module: &str) -> Option<usize> {
    LAYERS.iter().position(|l| l.contains(&module))
}

/// `code` with every comment and string or character literal replaced by
/// spaces (newlines kept, so line numbers hold).
fn blank_comments_and_strings(code: &str) -> String {
    let b = code.as_bytes();
    let mut out = b.to_vec();
    let blank = |out: &mut Vec<u8>, from: usize, to: usize| {
        for c in &mut out[from..to] {
            if *c != b'\n' {
                *c = b' ';
            }
        }
    };
    let mut i = 0;
    while i < b.len() {
        match b[i] {
            b'/' if b.get(i + 1) == Some(&b'/') => {
                let end = b[i..].iter().position(|&c| c == b'\n').map_or(b.len(), |k| i + k);
                blank(&mut out, i, end);
                i = end;
            }
            b'/' if b.get(i + 1) == Some(&b'*') => {
                let (mut depth, mut j) = (1, i + 2);
                while j < b.len() && depth > 0 {
                    if b[j] == b'/' && b.get(j + 1) == Some(&b'*') {
                        depth += 1;
                        j += 2;
                    } else if b[j] == b'*' && b.get(j + 1) == Some(&b'/') {
                        depth -= 1;
                        j += 2;
                    } else {
                        j += 1;
                    }
                }
                blank(&mut out, i, j);
                i = j;
            }
            b'r' if matches!(b.get(i + 1), Some(b'"' | b'#'))
                && (i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_')) =>
            {
                let hashes = b[i + 1..].iter().take_while(|&&c| c == b'#').count();
                if b.get(i + 1 + hashes) != Some(&b'"') {
                    i += 1;
                    continue;
                }
                let close: Vec<u8> = std::iter::once(b'"').chain(std::iter::repeat_n(b'#', hashes)).collect();
                let start = i + 2 + hashes;
                let end =
                    b[start..].windows(close.len()).position(|w| w == close).map_or(b.len(), |k| start + k);
                let end = (end + close.len()).min(b.len());
                blank(&mut out, i, end);
                i = end;
            }
            b'"' => {
                let mut j = i + 1;
                while j < b.len() && b[j] != b'"' {
                    j += if b[j] == b'\\' { 2 } else { 1 };
                }
                let end = (j + 1).min(b.len());
                blank(&mut out, i, end);
                i = end;
            }
            b'\'' => {
                // A character literal ('x', '\n', '"'), or a lifetime ('a).
                let end = if b.get(i + 1) == Some(&b'\\') {
                    b[i + 3..].iter().position(|&c| c == b'\'').map(|k| i + 3 + k + 1)
                } else {
                    let ch_len = code[i + 1..].chars().next().map_or(1, char::len_utf8);
                    (b.get(i + 1 + ch_len) == Some(&b'\'')).then_some(i + 2 + ch_len)
                };
                match end {
                    Some(end) => {
                        blank(&mut out, i, end);
                        i = end;
                    }
                    None => i += 1,
                }
            }
            _ => i += 1,
        }
    }
    String::from_utf8(out).expect("only ASCII bytes were replaced")
}

/// The path items of a `use` tree or path text: `a::b::{c, d}` is one
/// item, `{a::b, c}` two. Splits `text` at its top-level commas.
fn group_items(group: &str) -> Vec<&str> {
    let (mut depth, mut start, mut items) = (0, 0, Vec::new());
    for (k, c) in group.char_indices() {
        match c {
            '{' => depth += 1,
            '}' => depth -= 1,
            ',' if depth == 0 => {
                items.push(group[start..k].trim());
                start = k + 1;
            }
            _ => {}
        }
    }
    items.push(group[start..].trim());
    items.into_iter().filter(|s| !s.is_empty()).collect()
}

/// The path text that starts at `s` (identifiers, `::`, balanced `{…}`).
fn path_text(s: &str) -> &str {
    let (mut depth, mut end) = (0i32, 0);
    for (k, c) in s.char_indices() {
        match c {
            '{' => depth += 1,
            '}' if depth == 0 => break,
            '}' => depth -= 1,
            c if c.is_alphanumeric() || c == '_' || c == ':' => {}
            c if depth > 0 && (c == ',' || c == '*' || c.is_whitespace()) => {}
            _ if depth > 0 => {}
            _ => break,
        }
        end = k + c.len_utf8();
    }
    &s[..end]
}

/// A reference to a top-level module: the module, and the path segment
/// after it (`None` when the path stops at the module).
#[derive(Debug)]
struct Reference {
    line: usize,
    module: String,
    next: Option<String>,
}

/// Every `crate::…` reference in `code` (already blanked).
fn references(code: &str) -> Vec<Reference> {
    let mut refs = Vec::new();
    for (at, _) in code.match_indices("crate::") {
        if at > 0 && code[..at].chars().next_back().is_some_and(|c| c.is_alphanumeric() || c == '_') {
            continue; // e.g. `mycrate::`
        }
        let line = code[..at].matches('\n').count() + 1;
        let text = path_text(&code[at + "crate::".len()..]);
        let items = match text.strip_prefix('{') {
            Some(inner) => group_items(inner.strip_suffix('}').unwrap_or(inner)),
            None => vec![text],
        };
        for item in items {
            let mut segs = item.splitn(2, "::");
            let module = segs.next().unwrap_or("").trim().to_owned();
            let next = segs.next().map(|s| s.trim().to_owned());
            refs.push(Reference { line, module, next });
        }
    }
    refs
}

/// Whether the path after the module, `next`, goes through `through` only.
fn only_through(next: Option<&str>, through: &str) -> bool {
    let Some(next) = next else { return false };
    let first = |item: &str| item.split("::").next().unwrap_or("").trim().to_owned();
    match next.strip_prefix('{') {
        Some(inner) => {
            group_items(inner.strip_suffix('}').unwrap_or(inner)).iter().all(|i| first(i) == through)
        }
        None => first(next) == through,
    }
}

/// The top-level module a file of `src/` belongs to (`None`: the crate
/// roots, the binary's `cli/`, and this test).
fn module_of(rel: &Path) -> Option<String> {
    let first = rel.components().next()?.as_os_str().to_str()?;
    let name = first.strip_suffix(".rs").unwrap_or(first);
    (!matches!(name, "lib" | "main" | "cli" | "layers")).then(|| name.to_owned())
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).expect("src is listable") {
        let p = e.expect("src is listable").path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The rule broken by a reference from `from` to `r`, if any.
fn violation(from: &str, r: &Reference) -> Option<String> {
    let to = r.module.as_str();
    let (Some(lf), Some(lt)) = (layer_of(from), layer_of(to)) else { return None };
    if to == from || PENDING.iter().any(|(f, t, _)| *f == from && *t == to) {
        return None;
    }
    if lt >= lf {
        let how = if lt == lf { "on its own layer" } else { "on a layer above it" };
        return Some(format!("`{from}` names `{to}`, {how} (see LAYERS in src/layers.rs)"));
    }
    for (f, t, through) in FACADES {
        if *f == from && *t == to && !only_through(r.next.as_deref(), through) {
            return Some(format!("`{from}` names `{to}` other than through `{to}::{through}`"));
        }
    }
    None
}

/// Every broken rule of the sources under `src`, as `file:line: what`, and
/// the edges seen.
fn check(src: &Path) -> (Vec<String>, BTreeSet<(String, String)>) {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    files.sort();
    let (mut bad, mut edges) = (Vec::new(), BTreeSet::new());
    for f in files {
        let rel = f.strip_prefix(src).expect("under src");
        let Some(from) = module_of(rel) else { continue };
        if layer_of(&from).is_none() {
            bad.push(format!("src/{}: module `{from}` is on no layer: add it to LAYERS", rel.display()));
            continue;
        }
        let code = blank_comments_and_strings(&std::fs::read_to_string(&f).expect("source is UTF-8"));
        for r in references(&code) {
            if layer_of(&r.module).is_some() && r.module != from {
                edges.insert((from.clone(), r.module.clone()));
            }
            if let Some(why) = violation(&from, &r) {
                bad.push(format!("src/{}:{}: {why}", rel.display(), r.line));
            }
        }
    }
    (bad, edges)
}

#[test]
fn modules_name_only_the_layers_below_them() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let (bad, edges) = check(&src);
    assert!(bad.is_empty(), "layer rules broken:\n{}", bad.join("\n"));
    for (from, to, why) in PENDING {
        assert!(
            edges.contains(&(from.to_string(), to.to_string())),
            "allow-list entry `{from}` → `{to}` ({why}) is no longer needed: remove it from PENDING"
        );
    }
}

#[test]
fn the_scanner_finds_inline_paths_and_groups_but_not_comments() {
    let code = blank_comments_and_strings(
        "use crate::{units, reduce::live::{A, B}};\n\
         // crate::acquire in a comment\n\
         let s = \"crate::acquire in a string\"; let c = '\"';\n\
         /* crate::report */ f(crate::report::x(), 'a');\n\
         let r = r#\"crate::demo\"#; use crate::reduce::{bins, live::C};\n",
    );
    let refs: Vec<(usize, String)> = references(&code).into_iter().map(|r| (r.line, r.module)).collect();
    let want = [(1, "units"), (1, "reduce"), (4, "report"), (5, "reduce")];
    assert_eq!(refs, want.map(|(l, m)| (l, m.to_owned())));
    // Acquisition through the facade passes; around it, upwards, or on its
    // own layer fails.
    let r = |line, module: &str, next: Option<&str>| Reference {
        line,
        module: module.to_owned(),
        next: next.map(str::to_owned),
    };
    assert_eq!(violation("acquire", &r(1, "reduce", Some("live::Binned"))), None);
    assert_eq!(violation("acquire", &r(1, "reduce", Some("{live::A, live::B}"))), None);
    assert!(violation("acquire", &r(1, "reduce", Some("{live::A, bins::B}"))).is_some());
    assert!(violation("acquire", &r(1, "reduce", Some("bins::TunnelBin"))).is_some());
    assert!(violation("acquire", &r(1, "reduce", None)).is_some());
    assert!(violation("reduce", &r(1, "acquire", Some("live"))).is_some());
    assert!(violation("sim", &r(1, "plan", Some("Schedule"))).is_some());
    assert_eq!(violation("record", &r(1, "config", Some("num"))), None);
    assert_eq!(violation("record", &r(1, "record", Some("RUN_TOML"))), None);
}

// One error style: no `Result<_, String>` anywhere in `src/` (typed
// `thiserror` errors instead), and `anyhow` only in the binary's `cli/`.

/// `(file under src/, why)`: files still returning `Result<_, String>`,
/// allowed for now. An entry no longer needed fails the test.
const PENDING_STRING_ERRORS: &[(&str, &str)] = &[];

/// `(file under src/, why)`: library files still naming `anyhow`, allowed
/// for now. An entry no longer needed fails the test.
const PENDING_ANYHOW: &[(&str, &str)] = &[];

/// The lines of `code` (comments and strings blanked) with a `Result<…>`
/// whose error type is `String`, or a `type Err = String`.
fn string_error_lines(code: &str) -> Vec<usize> {
    let b = code.as_bytes();
    let line_of = |i: usize| code[..i].matches('\n').count() + 1;
    let mut lines = Vec::new();
    let mut from = 0;
    while let Some(k) = code[from..].find("Result<") {
        let start = from + k;
        from = start + "Result<".len();
        if start > 0 && (b[start - 1].is_ascii_alphanumeric() || b[start - 1] == b'_') {
            continue;
        }
        // The top-level arguments of `Result<…>`.
        let (mut depth, mut arg_start, mut args) = (1usize, from, Vec::new());
        let mut i = from;
        while i < b.len() && depth > 0 {
            match b[i] {
                b'<' | b'(' | b'[' => depth += 1,
                b'>' if b[i - 1] == b'-' => {}
                b'>' | b')' | b']' => {
                    depth -= 1;
                    if depth == 0 {
                        args.push(&code[arg_start..i]);
                    }
                }
                b',' if depth == 1 => {
                    args.push(&code[arg_start..i]);
                    arg_start = i + 1;
                }
                _ => {}
            }
            i += 1;
        }
        if args.len() == 2 && args[1].trim() == "String" {
            lines.push(line_of(start));
        }
    }
    let mut from = 0;
    while let Some(k) = code[from..].find("type Err") {
        let start = from + k;
        from = start + 1;
        let rest = code[start + "type Err".len()..].trim_start();
        if rest.strip_prefix('=').is_some_and(|r| r.trim_start().starts_with("String;")) {
            lines.push(line_of(start));
        }
    }
    lines.sort_unstable();
    lines
}

/// Whether `code` (comments and strings blanked) names `anyhow`.
fn names_anyhow(code: &str) -> bool {
    code.match_indices("anyhow").any(|(i, _)| {
        let word = |c: Option<u8>| c.is_some_and(|c| c.is_ascii_alphanumeric() || c == b'_');
        !word(code[..i].bytes().next_back()) && !word(code[i + "anyhow".len()..].bytes().next())
    })
}

#[test]
fn one_error_style() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    files.sort();
    let (mut bad, mut string_seen, mut anyhow_seen) = (Vec::new(), BTreeSet::new(), BTreeSet::new());
    for f in files {
        let rel = f.strip_prefix(&src).expect("under src").to_string_lossy().replace('\\', "/");
        let code = blank_comments_and_strings(&std::fs::read_to_string(&f).expect("source is UTF-8"));
        let lines = string_error_lines(&code);
        if !lines.is_empty() {
            string_seen.insert(rel.clone());
            if !PENDING_STRING_ERRORS.iter().any(|(p, _)| *p == rel) {
                for l in lines {
                    bad.push(format!(
                        "src/{rel}:{l}: an error of type String: return a typed (thiserror) error"
                    ));
                }
            }
        }
        if !rel.starts_with("cli/") && rel != "layers.rs" && names_anyhow(&code) {
            anyhow_seen.insert(rel.clone());
            if !PENDING_ANYHOW.iter().any(|(p, _)| *p == rel) {
                bad.push(format!(
                    "src/{rel}: names anyhow outside src/cli/: return a typed (thiserror) error"
                ));
            }
        }
    }
    assert!(bad.is_empty(), "error style broken:\n{}", bad.join("\n"));
    for (list, seen) in [(PENDING_STRING_ERRORS, &string_seen), (PENDING_ANYHOW, &anyhow_seen)] {
        for (p, why) in list {
            assert!(seen.contains(*p), "allow-list entry `{p}` ({why}) is no longer needed: remove it");
        }
    }
}

#[test]
fn the_error_style_scanner_sees_string_errors_and_anyhow() {
    let code = blank_comments_and_strings(
        "fn a() -> Result<(), String> {}\n\
         fn b() -> Result<Vec<(String, String)>, String> {}\n\
         fn c() -> Result<String, MyError> {}\n\
         fn d() -> Result<impl Fn(u8) -> u8, String> {}\n\
         type Err = String;\n\
         // Result<(), String> in a comment\n\
         fn e() -> io::Result<String> {}\n\
         type Err = MyError;\n",
    );
    assert_eq!(string_error_lines(&code), vec![1, 2, 4, 5]);
    assert!(names_anyhow(&blank_comments_and_strings("fn f() -> anyhow::Result<()> {}")));
    assert!(!names_anyhow(&blank_comments_and_strings("// anyhow\nlet s = \"anyhow\"; let not_anyhow = 1;")));
}
