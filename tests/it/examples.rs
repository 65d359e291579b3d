//! The examples stand alone: every example in `wtdaq … --help`, README.md and
//! docs/*.md names files that exist in a clone of the repository (or that an
//! earlier example of the same text writes), and the cheap ones (`cal show`,
//! `cal apply`, `plan`, `import lvm`, `import csv`, `import tdms`) run, from the repository root, with
//! their output folders moved into a temporary folder.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use crate::support::cli;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// Extensions of the data files examples read and write.
const DATA_EXT: [&str; 7] = [".cal", ".toml", ".lvm", ".csv", ".json", ".parquet", ".tdms"];
/// Options whose value is a file or folder the command writes.
const OUTPUT_FLAGS: [&str; 4] = ["--out", "--write-cal", "-o", "--campaign"];

/// The `--help` text of `wtdaq ARGS…`.
fn help(args: &[String]) -> String {
    let out = cli::cmd().args(args).arg("--help").output().unwrap();
    assert!(
        out.status.success(),
        "wtdaq {} --help failed: {}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// The subcommands listed under `Commands:` in a help text (without `help`).
fn commands_in(help_text: &str) -> Vec<String> {
    let mut names = Vec::new();
    let mut inside = false;
    for line in help_text.lines() {
        if line.trim_end() == "Commands:" {
            inside = true;
        } else if inside {
            if line.trim().is_empty() || !line.starts_with("  ") {
                break;
            }
            let name = line.split_whitespace().next().unwrap_or("");
            if !name.is_empty() && name != "help" {
                names.push(name.to_string());
            }
        }
    }
    names
}

/// Every (sub)command path and its help text, found from `wtdaq --help` down.
fn all_help_texts() -> Vec<(String, String)> {
    let mut out = Vec::new();
    let mut todo: Vec<Vec<String>> = vec![vec![]];
    while let Some(path) = todo.pop() {
        let text = help(&path);
        for c in commands_in(&text) {
            let mut p = path.clone();
            p.push(c);
            todo.push(p);
        }
        out.push((format!("`wtdaq {} --help`", path.join(" ")), text));
    }
    out
}

/// One example command: where it was found, its words, and whether the
/// text shows it failing (an `error` line right after it).
#[derive(Debug)]
struct Example {
    at: String,
    words: Vec<String>,
    expect_error: bool,
}

/// Split a shell command line into words: single and double quotes group,
/// and the command ends at a pipe, a redirection or a comment.
fn shell_words(line: &str) -> Vec<String> {
    let mut words = Vec::new();
    let mut cur = String::new();
    let mut quote: Option<char> = None;
    let mut any = false;
    for ch in line.chars() {
        match quote {
            Some(q) if ch == q => quote = None,
            Some(_) => cur.push(ch),
            None if ch == '\'' || ch == '"' => {
                quote = Some(ch);
                any = true;
            }
            None if ch.is_whitespace() => {
                if any || !cur.is_empty() {
                    words.push(std::mem::take(&mut cur));
                }
                any = false;
            }
            None => cur.push(ch),
        }
    }
    if any || !cur.is_empty() {
        words.push(cur);
    }
    let end = words.iter().position(|w| {
        w == "|"
            || w.starts_with('>')
            || (w.starts_with('#') && !w[1..].starts_with(|c: char| c.is_ascii_digit()))
            || w == "2>&1"
    });
    words.truncate(end.unwrap_or(words.len()));
    words
}

/// The `wtdaq …` commands of a text: `lines` are (line number, text) pairs
/// of a help text or of a markdown code block. A line ending in `\` goes on.
fn commands_of(at: &str, lines: &[(usize, &str)]) -> Vec<Example> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < lines.len() {
        let (no, raw) = lines[i];
        let t = raw.trim();
        let t = t.strip_prefix("$ ").unwrap_or(t);
        i += 1;
        if !t.starts_with("wtdaq ") {
            continue;
        }
        let mut cmd = t.to_string();
        while cmd.ends_with('\\') && i < lines.len() {
            cmd.pop();
            cmd.push(' ');
            cmd.push_str(lines[i].1.trim());
            i += 1;
        }
        // The command's shown output runs to the next prompt or comment.
        let expect_error = lines[i..]
            .iter()
            .map(|(_, l)| l.trim())
            .take_while(|l| !l.starts_with('$') && !l.starts_with('#') && !l.starts_with("wtdaq "))
            .any(|l| l.starts_with("error"));
        out.push(Example { at: format!("{at}:{no}"), words: shell_words(&cmd), expect_error });
    }
    out
}

/// The fenced code blocks of a markdown file, as (line number, text) lines.
fn code_blocks(md: &str) -> Vec<Vec<(usize, &str)>> {
    let mut blocks = Vec::new();
    let mut cur: Option<Vec<(usize, &str)>> = None;
    for (i, line) in md.lines().enumerate() {
        if line.trim_start().starts_with("```") {
            match cur.take() {
                Some(b) => blocks.push(b),
                None => cur = Some(Vec::new()),
            }
        } else if let Some(b) = cur.as_mut() {
            b.push((i + 1, line));
        }
    }
    blocks
}

fn markdown_files() -> Vec<PathBuf> {
    let mut files = vec![Path::new(ROOT).join("README.md")];
    let mut docs: Vec<PathBuf> = std::fs::read_dir(Path::new(ROOT).join("docs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    docs.sort();
    files.extend(docs);
    files
}

/// Every example command, with the source it came from.
fn all_examples() -> Vec<(String, Vec<Example>)> {
    let mut all = Vec::new();
    for (at, text) in all_help_texts() {
        let lines: Vec<(usize, &str)> = text.lines().enumerate().map(|(i, l)| (i + 1, l)).collect();
        all.push((at.clone(), commands_of(&at, &lines)));
    }
    for path in markdown_files() {
        let md = std::fs::read_to_string(&path).unwrap();
        let name = path.strip_prefix(ROOT).unwrap().display().to_string();
        let mut ex = Vec::new();
        for block in code_blocks(&md) {
            ex.extend(commands_of(&name, &block));
        }
        all.push((name, ex));
    }
    all
}

/// A placeholder rather than a file: `FILE.cal`, `SCHEDULE.toml`, `TEMP_DIR/…`.
fn is_placeholder(path: &str) -> bool {
    let stem = Path::new(path).file_stem().and_then(|s| s.to_str()).unwrap_or("");
    path.split('/').any(|part| {
        let p = part.split('.').next().unwrap_or("");
        !p.is_empty() && p.chars().all(|c| c.is_ascii_uppercase() || c == '_')
    }) || stem.is_empty()
}

fn is_data_file(word: &str) -> bool {
    DATA_EXT.iter().any(|e| word.ends_with(e))
}

/// The files an example reads: data-file words that are not the value of an
/// output option, and the `cal=` / `schedule=` values inside addresses.
/// Returns (inputs, outputs).
fn files_of(ex: &Example) -> (Vec<String>, Vec<String>) {
    let (mut inputs, mut outputs) = (Vec::new(), Vec::new());
    for (k, w) in ex.words.iter().enumerate() {
        let prev = if k > 0 { ex.words[k - 1].as_str() } else { "" };
        if OUTPUT_FLAGS.contains(&prev) {
            outputs.push(w.clone());
            continue;
        }
        if w.contains("://") || w.starts_with("sim:") || w.starts_with("replay:") || w.starts_with("daqmx:") {
            for part in w.split(['?', '&']) {
                for key in ["cal=", "schedule=", "config="] {
                    if let Some(v) = part.strip_prefix(key) {
                        inputs.push(v.to_string());
                    }
                }
            }
        } else if let Some(v) = w.strip_prefix("--out=") {
            outputs.push(v.to_string());
        } else if is_data_file(w) && !w.starts_with('-') {
            inputs.push(w.clone());
        }
    }
    (inputs, outputs)
}

#[test]
fn every_example_names_files_in_the_repository() {
    let mut missing = Vec::new();
    let mut checked = BTreeSet::new();
    let mut n_examples = 0;
    for (_, examples) in all_examples() {
        // Files written by an earlier example of the same text may be read later.
        let mut written: BTreeSet<String> = BTreeSet::new();
        for ex in &examples {
            n_examples += 1;
            let (inputs, outputs) = files_of(ex);
            for f in inputs {
                if is_placeholder(&f)
                    || written.contains(&f)
                    || written.iter().any(|w| f.starts_with(&format!("{w}/")))
                {
                    continue;
                }
                // Recordings and reports are made by the examples themselves.
                if (f.starts_with("runs/") && !f.starts_with("runs/fixtures/")) || f.starts_with("reports/") {
                    continue;
                }
                checked.insert(f.clone());
                if !Path::new(ROOT).join(&f).exists() {
                    missing.push(format!(
                        "{}: `{}` names `{f}`, which is not in the repository",
                        ex.at,
                        ex.words.join(" ")
                    ));
                }
            }
            written.extend(outputs);
        }
    }
    assert!(missing.is_empty(), "examples that cannot run from a fresh clone:\n{}", missing.join("\n"));
    // The test must have something to check: the calibration, LabVIEW and
    // tunnel files of the examples at least.
    assert!(n_examples >= 30, "only {n_examples} examples found");
    for f in [
        "calibration/sim-gamma-si-130-10.cal",
        "tests/data/ati/synthetic-gamma-si-65-5.cal",
        "tests/data/lvm/ladisk/short.lvm",
        "tests/data/lvm/example_forces.lvm",
        "calibration/ncsu-subsonic.toml",
    ] {
        assert!(checked.contains(f), "no example names {f}; checked {checked:?}");
    }
}

/// Paths under the fixture folders, anywhere in the docs (prose and code).
#[test]
fn every_fixture_path_in_the_docs_exists() {
    let mut missing = Vec::new();
    let mut seen = 0;
    for path in markdown_files() {
        let md = std::fs::read_to_string(&path).unwrap();
        let name = path.strip_prefix(ROOT).unwrap().display().to_string();
        for (no, line) in md.lines().enumerate() {
            for prefix in ["calibration/", "tests/data/"] {
                let mut rest = line;
                while let Some(k) = rest.find(prefix) {
                    let tail = &rest[k..];
                    let end = tail
                        .find(|c: char| !(c.is_ascii_alphanumeric() || "._/-".contains(c)))
                        .unwrap_or(tail.len());
                    let p = tail[..end].trim_end_matches(['.', '/']);
                    rest = &tail[end..];
                    // A preceding `/` or letter means another path (`src/calibration/…`).
                    let before = line[..line.len() - tail.len()].chars().last();
                    if before.is_some_and(|c| c.is_ascii_alphanumeric() || c == '/' || c == '_') {
                        continue;
                    }
                    if is_placeholder(p) || p.contains("my-") {
                        continue;
                    }
                    seen += 1;
                    if !Path::new(ROOT).join(p).exists() {
                        missing.push(format!("{name}:{}: `{p}` is not in the repository", no + 1));
                    }
                }
            }
        }
    }
    assert!(missing.is_empty(), "{}", missing.join("\n"));
    assert!(seen >= 10, "only {seen} fixture paths found in the docs");
}

/// Whether an example is cheap enough to run here (no instruments, no rig).
fn is_cheap(words: &[String]) -> bool {
    let w: Vec<&str> = words.iter().map(String::as_str).collect();
    matches!(w.get(1..3), Some(["cal", "show" | "apply"]) | Some(["import", "lvm" | "csv" | "tdms"]))
        || w.get(1) == Some(&"plan")
}

#[test]
fn cheap_examples_run_from_the_repository_root() {
    let dir = tempfile::tempdir().unwrap();
    let mut ran = BTreeMap::<String, usize>::new();
    let mut failures = Vec::new();
    for (n, (_, examples)) in all_examples().into_iter().enumerate() {
        // Output paths of one text map to one temporary folder, so that a
        // later example reads what an earlier one wrote.
        let base = dir.path().join(format!("t{n}"));
        let mut moved = BTreeMap::<String, String>::new();
        for ex in examples.iter().filter(|e| is_cheap(&e.words)) {
            let mut args: Vec<String> = ex.words[1..].to_vec();
            for k in 1..args.len() {
                let prev = args[k - 1].clone();
                let dest = base.join(format!("o{}", moved.len())).display().to_string();
                if OUTPUT_FLAGS.contains(&prev.as_str()) {
                    let to = moved.entry(args[k].clone()).or_insert(dest).clone();
                    args[k] = to;
                } else if let Some(to) = moved.get(&args[k]) {
                    args[k] = to.clone();
                }
            }
            std::fs::create_dir_all(&base).unwrap();
            let out = cli::cmd().args(&args).current_dir(ROOT).output().unwrap();
            let err = String::from_utf8_lossy(&out.stderr);
            if out.status.success() == ex.expect_error || err.contains("panicked") {
                failures.push(format!(
                    "{}: `{}` {} (stderr: {err})",
                    ex.at,
                    ex.words.join(" "),
                    if ex.expect_error { "succeeded, but the text shows an error" } else { "failed" }
                ));
            }
            *ran.entry(format!("{} {}", ex.words[1], ex.words.get(2).map_or("", |s| s))).or_default() += 1;
        }
    }
    assert!(failures.is_empty(), "examples that do not run from a fresh clone:\n{}", failures.join("\n"));
    // Each kind of cheap example ran at least once (from --help and the docs).
    for kind in ["cal show", "cal apply", "import lvm", "import tdms"] {
        assert!(
            ran.get(kind).copied().unwrap_or(0) >= 2,
            "{kind} ran {:?} times; ran {ran:?}",
            ran.get(kind)
        );
    }
    let plans: usize = ran.iter().filter(|(k, _)| k.starts_with("plan")).map(|(_, n)| n).sum();
    assert!(plans >= 4, "plan examples ran {plans} times");
}

#[test]
fn the_example_reader_finds_what_it_should() {
    // The helpers above on a known text, so that a broken helper cannot pass
    // the tests above by finding nothing.
    let text = "Examples:\n  wtdaq cal show calibration/x.cal --json | jq .matrix\n  \
                wtdaq acquire --loadcell 'tcp://h:1?format=gauge-frames&cal=a/b.cal' \\\n      \
                --out runs/c1 --tunnel sim:\n$ wtdaq plan --wind 2:1e300 --out s.toml\nerror: bad\n";
    let lines: Vec<(usize, &str)> = text.lines().enumerate().map(|(i, l)| (i + 1, l)).collect();
    let ex = commands_of("t", &lines);
    assert_eq!(ex.len(), 3, "{ex:?}");
    assert_eq!(ex[0].words, ["wtdaq", "cal", "show", "calibration/x.cal", "--json"]);
    assert_eq!(files_of(&ex[0]).0, ["calibration/x.cal"]);
    assert_eq!(files_of(&ex[1]), (vec!["a/b.cal".to_string()], vec!["runs/c1".to_string()]));
    assert!(ex[2].expect_error && !ex[0].expect_error);
    assert_eq!(files_of(&ex[2]).1, ["s.toml"]);
    assert!(
        is_placeholder("FILE.cal")
            && is_placeholder("TEMP_DIR/x.cal")
            && !is_placeholder("calibration/x.cal")
    );
    assert_eq!(commands_in("Usage: x\n\nCommands:\n  cal   Read\n  help  Print\n\nOptions:\n"), ["cal"]);
}
