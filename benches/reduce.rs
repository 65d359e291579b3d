//! Reduction benchmark: `wtdaq::reduce::reduce_campaign` on a synthetic
//! campaign of about 700 MB of CSV and on its Parquet export (`wtdaq export
//! parquet`), side by side with the polars and pandas scripts
//! (benches/polars_reduce.py, benches/pandas_reduce.py) on the same files,
//! interleaved in one run so that all four see the same load.
//!
//! Why a benchmark and not a test: speed depends on the machine and on who
//! else is using it, so it is measured on demand (`cargo bench --bench
//! reduce`) and the figures go in docs/performance.md, never asserted in CI.
//!
//! The campaign is written once by the physics-based synthesiser the
//! closed-loop tests use (tests/it/support), into `target/bench-campaign/`, and
//! reused while its `.complete` marker matches this file's spec version. It
//! is a sting tare and five models at 10 kHz / 1 kHz, each with three 30 s
//! holds, as in the thesis. The timed figure is MB/s = bytes of
//! `loadcell.csv` + `tunnel.csv` / wall seconds of the whole
//! `reduce_campaign` (reading, binning, plateaus, tares, coefficients; no
//! SHA-256 of the inputs: `ReduceOptions::default()`, like a bare `wtdaq
//! reduce`, does not hash them), warm page cache.
//!
//! Options (after `--`, or as environment variables):
//! - `--runs N` / `WTDAQ_BENCH_RUNS=N`: timed repetitions (default 5).
//! - `--no-pandas` / `WTDAQ_BENCH_NO_PANDAS=1`: skip the pandas and polars comparison.
//! - `--hour` / `WTDAQ_BENCH_HOUR=1`: instead, one one-hour 10 kHz run
//!   (several GB, written once) reduced once from CSV, exported, and reduced
//!   once from Parquet, to measure peak memory on each path.
//!
//! - `--check`: instead, reduce the bench campaign, its Parquet export,
//!   the closed-loop tests' standard campaign and the bench campaign in
//!   each CSV style once each, write their outputs to
//!   `target/bench-campaign/check/` and print a SHA-256 fingerprint of
//!   every run's bins (not counting the bytes read), to show that a speed
//!   change left the results identical and that the export and every style
//!   reduce to the same bins as the CSV.
//!
//! CSV styles: the campaign is also rewritten (once, into
//! `target/bench-campaign/style-*`) the ways other tools write CSV: a
//! quoted header, CR LF line ends, a UTF-8 BOM, and pandas' `to_csv` (SI,
//! shortest round trip: up to 17 significant digits, `1.5e-05`). Each
//! style is timed beside polars and pandas on the same files, and beside
//! the time `cat` takes to read the files from the page cache.
//!
//! Run as a test (`cargo test --benches`), it does nothing: only `cargo
//! bench` (which passes `--bench`) runs it.
//!
//! Peak memory is VmHWM of this process (reset through
//! `/proc/self/clear_refs` before each measured phase).

#[path = "../tests/it/support/mod.rs"]
mod support;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use support::styles::{STYLES, Style, restyle};
use support::{BOX_KITE, RunSpec, SPHERE, write_run};
use wtdaq::record::RunKind;
use wtdaq::reduce::{ReduceOptions, reduce_campaign};

#[path = "common/cpu.rs"]
mod cpu;
use cpu::cpu_s;

/// Bumped whenever the campaign's specification changes, to regenerate it.
const SPEC_VERSION: &str = "wtdaq-bench-campaign/1";
/// Bumped whenever how a style is written changes.
const STYLE_VERSION: &str = "styles/1";

struct Opts {
    runs: usize,
    pandas: bool,
    hour: bool,
    check: bool,
}

fn opts() -> Opts {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let env_on = |k: &str| std::env::var(k).is_ok_and(|v| !v.is_empty() && v != "0");
    let mut o = Opts {
        runs: std::env::var("WTDAQ_BENCH_RUNS").ok().and_then(|v| v.parse().ok()).unwrap_or(5),
        pandas: !env_on("WTDAQ_BENCH_NO_PANDAS"),
        hour: env_on("WTDAQ_BENCH_HOUR"),
        check: false,
    };
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--runs" => o.runs = it.next().and_then(|v| v.parse().ok()).unwrap_or(o.runs),
            "--no-pandas" => o.pandas = false,
            "--hour" => o.hour = true,
            "--check" => o.check = true,
            _ => {} // cargo passes `--bench`; ignore what is not ours
        }
    }
    o.runs = o.runs.max(1);
    o
}

fn bench_root() -> PathBuf {
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("target"));
    target.join("bench-campaign")
}

/// The standard bench campaign: a sting tare and five models at α = β = 0,
/// three 30 s holds each (80, 250, 600 Pa), 10 kHz load cell, 1 kHz tunnel.
fn campaign_specs() -> Vec<RunSpec> {
    let holds = |s: &mut RunSpec| {
        s.setpoints_pa = vec![80.0, 250.0, 600.0];
        s.hold_s = 30.0;
        s.transition_s = 6.0;
        s.wind_off_s = 12.0;
    };
    let mut tare = RunSpec::new("sting-a0", RunKind::Tare, "sting", None);
    holds(&mut tare);
    tare.seed = 101;
    let mut specs = vec![tare];
    let models = [
        ("sphere-d080", "sphere", SPHERE, 0.080),
        ("sphere-d100", "sphere", SPHERE, 0.100),
        ("sphere-d120", "sphere", SPHERE, 0.120),
        ("boxkite-1", "box-kite", BOX_KITE, 0.100),
        ("boxkite-2", "box-kite", BOX_KITE, 0.120),
    ];
    for (k, (id, model, truth, d)) in models.into_iter().enumerate() {
        let mut s = RunSpec::new(id, RunKind::Model, model, Some(truth));
        holds(&mut s);
        s.d_m = d;
        s.tare_run = Some("sting-a0".into());
        s.seed = 102 + k as u64;
        specs.push(s);
    }
    specs
}

/// One model run of about an hour: 98 holds of 30 s cycling through 60..900 Pa.
fn hour_specs() -> Vec<RunSpec> {
    let mut s = RunSpec::new("sphere-hour", RunKind::Model, "sphere", Some(SPHERE));
    s.setpoints_pa = (0..98).map(|k| 60.0 + 840.0 * ((k % 14) as f64) / 13.0).collect();
    s.hold_s = 30.0;
    s.transition_s = 6.5;
    s.wind_off_s = 12.0;
    s.seed = 201;
    vec![s]
}

/// Write the campaign unless a complete one with this spec is already there.
fn ensure_campaign(dir: &Path, name: &str, specs: &[RunSpec]) {
    let marker = dir.join(".complete");
    let want = format!("{SPEC_VERSION} {name} {}\n", specs.len());
    if std::fs::read_to_string(&marker).is_ok_and(|m| m == want) {
        return;
    }
    eprintln!("writing the {name} campaign into {} (once) ...", dir.display());
    let t0 = Instant::now();
    let _ = std::fs::remove_dir_all(dir);
    std::fs::create_dir_all(dir).expect("create bench campaign folder");
    std::thread::scope(|s| {
        for sp in specs {
            s.spawn(move || write_run(dir, sp));
        }
    });
    std::fs::write(&marker, want).expect("write marker");
    eprintln!("  written in {:.1} s", t0.elapsed().as_secs_f64());
}

/// Bytes of the stream files (loadcell.csv + tunnel.csv) of every run.
fn stream_bytes(dir: &Path) -> u64 {
    let mut total = 0;
    for e in std::fs::read_dir(dir).expect("list campaign").flatten() {
        for f in ["loadcell.csv", "tunnel.csv"] {
            total += std::fs::metadata(e.path().join(f)).map(|m| m.len()).unwrap_or(0);
        }
    }
    total
}

/// Reset this process's peak RSS (Linux >= 4.0); false where not possible.
fn reset_peak_rss() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

/// Peak RSS (VmHWM) of this process, MB.
fn peak_rss_mb() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

/// The 1-minute load average: how busy the machine was (other users).
fn load_avg() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|s| s.split_whitespace().next().map(str::to_owned))
        .unwrap_or_else(|| "?".into())
}

/// The machine's CPU time so far from /proc/stat, in ticks: (all, stolen).
/// Stolen time is time this virtual machine wanted to run and the host
/// gave to another: on a shared host it inflates every wall time here,
/// unevenly, so the bench says how much there was.
fn cpu_ticks() -> Option<(u64, u64)> {
    let text = std::fs::read_to_string("/proc/stat").ok()?;
    let v: Vec<u64> = text.lines().next()?.split_whitespace().skip(1).map_while(|x| x.parse().ok()).collect();
    Some((v.iter().take(8).sum(), *v.get(7)?))
}

/// Percentage of the machine's time stolen by the host since `from`.
fn steal_since(from: Option<(u64, u64)>) -> String {
    match (from, cpu_ticks()) {
        (Some((a0, s0)), Some((a1, s1))) if a1 > a0 => {
            format!("{:.0} %", 100.0 * (s1 - s0) as f64 / (a1 - a0) as f64)
        }
        _ => "?".into(),
    }
}

fn mb(bytes: u64) -> f64 {
    bytes as f64 / 1e6
}

fn secs(d: Duration) -> f64 {
    d.as_secs_f64()
}

/// Whether python3 with `module` and numpy is there; why not, if not.
fn python_has(module: &str) -> Result<(), String> {
    match Command::new("python3").args(["-c", &format!("import {module}, numpy")]).output() {
        Ok(out) if out.status.success() => Ok(()),
        Ok(_) => Err(format!("python3 has no {module}/numpy (pip install {module} numpy)")),
        Err(e) => Err(format!("cannot run python3 ({e})")),
    }
}

/// One run of a Python script: (wall s, CPU s, stdout), or why it failed.
fn run_pandas(script: &Path, dir: &Path) -> Result<(f64, f64, String), String> {
    let t0 = Instant::now();
    let c0 = cpu_s(false);
    let out = Command::new("python3").arg(script).arg(dir).output().map_err(|e| e.to_string())?;
    let wall = secs(t0.elapsed());
    let cpu = cpu_s(false) - c0;
    if !out.status.success() {
        return Err(String::from_utf8_lossy(&out.stderr).into_owned());
    }
    Ok((wall, cpu, String::from_utf8_lossy(&out.stdout).into_owned()))
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Wall and CPU seconds of repeated runs of one contender, and its last output.
#[derive(Default)]
struct Series {
    wall: Vec<f64>,
    cpu: Vec<f64>,
    out: String,
}

impl Series {
    fn medians(&mut self) -> (f64, f64) {
        (median(&mut self.wall), median(&mut self.cpu))
    }
}

/// Time `f` (this process's CPU time).
fn timed<T>(series: &mut Series, f: impl FnOnce() -> T) -> T {
    let t0 = Instant::now();
    let c0 = cpu_s(true);
    let r = f();
    series.cpu.push(cpu_s(true) - c0);
    series.wall.push(secs(t0.elapsed()));
    r
}

/// Export `dir` afresh into `archive` (timed): (seconds, CSV bytes, Parquet bytes).
fn export_archive(dir: &Path, archive: &Path) -> (f64, u64, u64) {
    let fresh = archive.with_extension("new");
    let _ = std::fs::remove_dir_all(&fresh);
    let t0 = Instant::now();
    let sum =
        wtdaq::archive::export_campaign(dir, &fresh, &Default::default()).expect("export bench campaign");
    let el = secs(t0.elapsed());
    let _ = std::fs::remove_dir_all(archive);
    std::fs::rename(&fresh, archive).expect("move the archive into place");
    (el, sum.csv_bytes, sum.parquet_bytes)
}

/// Bytes of a folder's files, recursively.
fn tree_bytes(dir: &Path) -> u64 {
    std::fs::read_dir(dir)
        .map(|rd| {
            rd.flatten()
                .map(|e| {
                    let p = e.path();
                    if p.is_dir() { tree_bytes(&p) } else { std::fs::metadata(&p).map_or(0, |m| m.len()) }
                })
                .sum()
        })
        .unwrap_or(0)
}

/// The standard campaign rewritten in `style` beside it (once, kept while
/// its marker matches), or the standard campaign itself for the recorder's style.
fn styled_campaign(root: &Path, standard: &Path, style: &Style) -> PathBuf {
    if style.name == "recorder" {
        return standard.to_owned();
    }
    let dir = root.join(format!("style-{}", style.name));
    let marker = dir.join(".complete");
    let want = format!("{SPEC_VERSION} style {} {STYLE_VERSION}\n", style.name);
    if std::fs::read_to_string(&marker).is_ok_and(|m| m == want) {
        return dir;
    }
    eprintln!("writing the campaign in the {} style into {} (once) ...", style.name, dir.display());
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create styled campaign");
    let entries: Vec<PathBuf> =
        std::fs::read_dir(standard).expect("list campaign").flatten().map(|e| e.path()).collect();
    std::thread::scope(|s| {
        for from in &entries {
            let to = dir.join(from.file_name().expect("name"));
            s.spawn(move || {
                if from.is_dir() {
                    std::fs::create_dir_all(&to).expect("create run folder");
                    for e in std::fs::read_dir(from).expect("list run").flatten() {
                        let (f, t) = (e.path(), to.join(e.file_name()));
                        match e.file_name().to_str() {
                            Some("loadcell.csv" | "tunnel.csv") => restyle(&f, &t, style),
                            _ => {
                                std::fs::copy(&f, &t).expect("copy run file");
                            }
                        }
                    }
                } else if from.file_name().is_some_and(|n| n != ".complete") {
                    std::fs::copy(from, &to).expect("copy campaign file");
                }
            });
        }
    });
    std::fs::write(&marker, want).expect("write marker");
    dir
}

/// Wall seconds to read every stream file of `dir` from the page cache (`cat` to /dev/null).
fn cat_time(dir: &Path) -> f64 {
    let files: Vec<PathBuf> = std::fs::read_dir(dir)
        .expect("list campaign")
        .flatten()
        .flat_map(|e| ["loadcell.csv", "tunnel.csv"].map(|f| e.path().join(f)))
        .filter(|p| p.is_file())
        .collect();
    let t0 = Instant::now();
    let ok = Command::new("cat")
        .args(&files)
        .stdout(std::process::Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if ok { secs(t0.elapsed()) } else { f64::NAN }
}

fn main() {
    // `cargo bench` passes `--bench`; `cargo test --benches` (or
    // `--all-targets`) does not, and must not write a gigabyte of CSV.
    if !std::env::args().any(|a| a == "--bench") {
        println!("reduce bench: not run under `cargo test`; use `cargo bench --bench reduce`");
        return;
    }
    let o = opts();
    let root = bench_root();
    if o.hour {
        return hour(&root);
    }
    let dir = root.join("standard");
    ensure_campaign(&dir, "standard", &campaign_specs());
    let archive = root.join("standard-parquet");
    if o.check {
        if !wtdaq::archive::is_archive(&archive) {
            export_archive(&dir, &archive);
        }
        let styled: Vec<(String, PathBuf)> = STYLES[1..]
            .iter()
            .map(|st| (format!("style-{}", st.name), styled_campaign(&root, &dir, st)))
            .collect();
        return check(&root, &dir, &archive, &styled);
    }
    let bytes = stream_bytes(&dir);
    println!("campaign: {} ({} runs, {:.0} MB of stream CSV)", dir.display(), 6, mb(bytes));
    println!(
        "machine: {} cores, {}; load average {} at the start",
        std::thread::available_parallelism().map_or(0, |n| n.get()),
        cpu_model(),
        load_avg()
    );
    let (ex_s, ex_csv, ex_pq) = export_archive(&dir, &archive);
    println!(
        "export: {:.0} MB of CSV (all three streams) to {:.0} MB of Parquet ({:.1}x smaller) in {ex_s:.2} s: {:.0} MB/s of CSV; load average {}",
        mb(ex_csv),
        mb(ex_pq),
        ex_csv as f64 / ex_pq as f64,
        mb(ex_csv) / ex_s,
        load_avg()
    );
    println!("  archive on disk: {:.1} MB in {}", mb(tree_bytes(&archive)), archive.display());
    let benches = Path::new(env!("CARGO_MANIFEST_DIR")).join("benches");
    let (pandas_py, polars_py) = (benches.join("pandas_reduce.py"), benches.join("polars_reduce.py"));
    let pandas = if o.pandas { python_has("pandas") } else { Err("--no-pandas".into()) };
    let polars = if o.pandas { python_has("polars") } else { Err("--no-pandas".into()) };
    for (name, r) in [("pandas", &pandas), ("polars", &polars)] {
        if let Err(why) = r {
            println!("{name} comparison skipped: {why}");
        }
    }

    // The same campaign in every style (written once), each checked to
    // reduce to the recorder style's points bit for bit.
    let styled: Vec<(Style, PathBuf, u64)> = STYLES
        .iter()
        .map(|st| {
            let d = styled_campaign(&root, &dir, st);
            let b = stream_bytes(&d);
            (*st, d, b)
        })
        .collect();
    let unnamed = |r: &wtdaq::reduce::CampaignResult| {
        let mut v = r.points.clone();
        v.iter_mut().for_each(|p| p.campaign.clear());
        v
    };

    // Warm-up (fills the page cache), then timed repetitions, interleaved:
    // each style by wtdaq, `cat`, polars (3 times) and pandas (once), then
    // the Parquet archive by wtdaq and polars, so every contender sees the
    // same load.
    let t0 = Instant::now();
    let res = reduce_campaign(&dir, &ReduceOptions::default()).expect("reduce bench campaign");
    for (st, d, _) in &styled[1..] {
        let r = reduce_campaign(d, &ReduceOptions::default()).expect("reduce styled campaign");
        assert!(unnamed(&r) == unnamed(&res), "the {} style reduces to other points", st.name);
    }
    let res_pq = reduce_campaign(&archive, &ReduceOptions::default()).expect("reduce bench archive");
    let first = t0.elapsed();
    let worst_pq = res
        .points
        .iter()
        .zip(&res_pq.points)
        .map(|(a, b)| ((a.cd - b.cd) / a.cd).abs())
        .fold(0.0f64, f64::max);
    assert_eq!(res.points.len(), res_pq.points.len());
    assert!(worst_pq <= 1e-9, "Parquet cd differs by {worst_pq}");
    let rss_reset = reset_peak_rss();
    let ticks0 = cpu_ticks();
    let load0 = load_avg();
    let n = styled.len();
    let (mut ours, mut cat) = ((0..n).map(|_| Series::default()).collect::<Vec<_>>(), vec![Vec::new(); n]);
    let (mut pol, mut pan) = (
        (0..n).map(|_| Series::default()).collect::<Vec<_>>(),
        (0..n).map(|_| Series::default()).collect::<Vec<_>>(),
    );
    let (mut pq_s, mut pol_pq) = (Series::default(), Series::default());
    let (mut polars_ok, mut pandas_ok) = (polars.is_ok(), pandas.is_ok());
    let script = |py: &Path, on: &Path, series: &mut Series, ok: &mut bool, name: &str| {
        if !*ok {
            return;
        }
        match run_pandas(py, on) {
            Ok((w, c, out)) => {
                series.wall.push(w);
                series.cpu.push(c);
                series.out = out;
            }
            Err(e) => {
                println!("{name} failed:\n{e}");
                *ok = false;
            }
        }
    };
    for i in 0..o.runs {
        for (k, (st, d, _)) in styled.iter().enumerate() {
            cat[k].push(cat_time(d));
            let r =
                timed(&mut ours[k], || reduce_campaign(d, &ReduceOptions::default()).expect("reduce csv"));
            assert_eq!(r.points.len(), res.points.len());
            if i < 3 {
                script(&polars_py, d, &mut pol[k], &mut polars_ok, &format!("polars, {}", st.name));
            }
            if i == 0 {
                script(&pandas_py, d, &mut pan[k], &mut pandas_ok, &format!("pandas, {}", st.name));
            }
        }
        let r = timed(&mut pq_s, || reduce_campaign(&archive, &ReduceOptions::default()).expect("reduce pq"));
        assert_eq!(r.points.len(), res.points.len());
        if i < 3 {
            script(&polars_py, &archive, &mut pol_pq, &mut polars_ok, "polars, Parquet");
        }
    }
    let rss = peak_rss_mb();
    println!("wtdaq reduce_campaign: {} points from {} runs", res.points.len(), res.runs.len());
    println!(
        "  warm-up (every style, then Parquet): {:.3} s; {} timed runs of wtdaq and cat, 3 of polars, 1 of pandas, interleaved; every style gives the recorder style's points bit for bit; Parquet cd within {worst_pq:.1e} of CSV",
        secs(first),
        o.runs
    );
    match (rss, rss_reset) {
        (Some(r), true) => println!("  peak RSS during the timed runs: {r:.0} MB"),
        (Some(r), false) => println!("  peak RSS of the process (could not reset): {r:.0} MB"),
        _ => println!("  peak RSS: not available"),
    }
    let med = |v: &[f64]| if v.is_empty() { f64::NAN } else { median(&mut v.to_vec()) };
    println!(
        "  medians; wall s (CPU s); x polars = polars s / wtdaq s, wall (CPU); x cat = wtdaq wall / cat wall"
    );
    println!(
        "  {:<9} {:>7} {:>7} {:>15} {:>15} {:>15} {:>14} {:>6}",
        "style", "MB", "cat s", "wtdaq", "polars", "pandas", "x polars", "x cat"
    );
    for (k, (st, _, b)) in styled.iter().enumerate() {
        let (w, c) = ours[k].medians();
        let (pw, pc) = (med(&pol[k].wall), med(&pol[k].cpu));
        let (aw, ac) = (med(&pan[k].wall), med(&pan[k].cpu));
        let ct = med(&cat[k]);
        println!(
            "  {:<9} {:>7.0} {ct:>7.3} {:>15} {:>15} {:>15} {:>14} {:>6.2}",
            st.name,
            mb(*b),
            format!("{w:.2} ({c:.2})"),
            format!("{pw:.2} ({pc:.2})"),
            format!("{aw:.2} ({ac:.2})"),
            format!("{:.2}x ({:.2}x)", pw / w, pc / c),
            w / ct
        );
    }
    let (w, c) = pq_s.medians();
    let (pw, pc) = (med(&pol_pq.wall), med(&pol_pq.cpu));
    println!(
        "  {:<9} {:>7.0} {:>7} {:>15} {:>15} {:>15} {:>14}",
        "Parquet",
        mb(tree_bytes(&archive)),
        "-",
        format!("{w:.2} ({c:.2})"),
        format!("{pw:.2} ({pc:.2})"),
        "-",
        format!("{:.2}x ({:.2}x)", pw / w, pc / c)
    );
    for (st, _, _) in &styled {
        println!("  {:<9} {}", st.name, st.what);
    }
    let range =
        |v: &[f64]| v.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
    for (k, (st, _, _)) in styled.iter().enumerate() {
        let (lo, hi) = range(&ours[k].wall);
        println!("  wtdaq {:<9} wall s min {lo:.3}, max {hi:.3} over {} runs", st.name, ours[k].wall.len());
    }
    println!(
        "  load average {load0} at the start of the timed runs, {} at the end; CPU time stolen by the host during them: {}",
        load_avg(),
        steal_since(ticks0)
    );
    for (name, series) in [
        ("polars, recorder", &pol[0]),
        ("pandas, recorder", &pan[0]),
        ("polars, repr", &pol[n - 1]),
        ("polars, Parquet", &pol_pq),
    ] {
        if series.out.is_empty() {
            continue;
        }
        for l in series.out.lines().filter(|l| l.starts_with("peak_rss")) {
            println!("  {name}: {l}");
        }
        compare_points(name, &series.out, &res);
    }
}

/// Compare a script's points with wtdaq's: same run, nearest q.
fn compare_points(name: &str, out: &str, res: &wtdaq::reduce::CampaignResult) {
    let mut worst = 0.0f64;
    let mut n = 0;
    for l in out.lines().filter(|l| l.starts_with("point ")) {
        let f: Vec<&str> = l.split_whitespace().collect();
        let (Some(run), Some(q), Some(cd)) = (
            f.get(1),
            f.get(2).and_then(|v| v.parse::<f64>().ok()),
            f.get(3).and_then(|v| v.parse::<f64>().ok()),
        ) else {
            continue;
        };
        let Some(p) = res
            .points
            .iter()
            .filter(|p| p.run_id == *run)
            .min_by(|a, b| (a.q_pa - q).abs().total_cmp(&(b.q_pa - q).abs()))
        else {
            println!("    {name}: {run} q {q:.2}: no wtdaq point");
            continue;
        };
        worst = worst.max(((cd - p.cd) / p.cd).abs());
        n += 1;
    }
    println!("  {name}: {n} points compared with wtdaq's, largest cd difference {:.2} %", 100.0 * worst);
}

/// The one-hour run: reduce once, report time and peak RSS.
fn hour(root: &Path) {
    let dir = root.join("hour");
    ensure_campaign(&dir, "hour", &hour_specs());
    let bytes = stream_bytes(&dir);
    println!("one-hour run: {} ({:.0} MB of stream CSV)", dir.display(), mb(bytes));
    let rss_reset = reset_peak_rss();
    let before = peak_rss_mb();
    let t0 = Instant::now();
    let c0 = cpu_s(true);
    let res = reduce_campaign(&dir, &ReduceOptions::default()).expect("reduce one-hour run");
    let el = secs(t0.elapsed());
    let cpu = cpu_s(true) - c0;
    let rss = peak_rss_mb();
    println!(
        "  {} points in {el:.2} s, {:.0} MB/s; CPU time {cpu:.2} s ({:.0} MB per CPU-second); load average {}",
        res.points.len(),
        mb(bytes) / el,
        mb(bytes) / cpu,
        load_avg()
    );
    if let Some(r) = rss {
        println!(
            "  peak RSS {r:.0} MB{} (before reducing: {:.0} MB)",
            if rss_reset { "" } else { " (not reset: whole process)" },
            before.unwrap_or(0.0)
        );
    }
    println!(
        "  duration {:.0} s, {} load-cell samples",
        res.runs[0].inventory.duration_s, res.runs[0].inventory.loadcell_samples
    );
    // The same run exported (timed), then reduced from Parquet.
    let archive = root.join("hour-parquet");
    let (ex_s, ex_csv, ex_pq) = export_archive(&dir, &archive);
    let ex_rss = peak_rss_mb();
    println!(
        "  export: {:.0} MB of CSV to {:.0} MB of Parquet in {ex_s:.1} s ({:.0} MB/s); peak RSS so far {:.0} MB",
        mb(ex_csv),
        mb(ex_pq),
        mb(ex_csv) / ex_s,
        ex_rss.unwrap_or(0.0)
    );
    let rss_reset = reset_peak_rss();
    let t0 = Instant::now();
    let c0 = cpu_s(true);
    let res_pq = reduce_campaign(&archive, &ReduceOptions::default()).expect("reduce one-hour archive");
    let el = secs(t0.elapsed());
    let cpu = cpu_s(true) - c0;
    // The same points bit for bit, but for the campaign's name (its folder's).
    let unnamed = |r: &wtdaq::reduce::CampaignResult| {
        let mut v = r.points.clone();
        v.iter_mut().for_each(|p| p.campaign.clear());
        v
    };
    assert_eq!(unnamed(&res_pq), unnamed(&res), "the archive reduces to other points");
    println!(
        "  Parquet: {} points (the same) in {el:.2} s; CPU time {cpu:.2} s; peak RSS {:.0} MB{}",
        res_pq.points.len(),
        peak_rss_mb().unwrap_or(0.0),
        if rss_reset { "" } else { " (not reset: whole process)" }
    );
}

/// Reduce once, write the outputs and fingerprint the bins.
fn check(root: &Path, bench_dir: &Path, bench_archive: &Path, styled: &[(String, PathBuf)]) {
    let closed = root.join("closed-loop");
    let marker = closed.join(".complete");
    if !marker.is_file() {
        let _ = std::fs::remove_dir_all(&closed);
        std::fs::create_dir_all(&closed).expect("create closed-loop campaign");
        support::standard_campaign(&closed);
        std::fs::write(&marker, "standard_campaign\n").expect("write marker");
    }
    let mut all = vec![
        ("closed-loop".to_owned(), closed.clone()),
        ("standard".to_owned(), bench_dir.to_owned()),
        ("standard-parquet".to_owned(), bench_archive.to_owned()),
    ];
    all.extend(styled.iter().cloned());
    for (name, dir) in &all {
        let dir = dir.as_path();
        let res = reduce_campaign(dir, &ReduceOptions::default()).expect("reduce");
        let out = root.join("check").join(name);
        wtdaq::reduce::write_all(&res, &out).expect("write outputs");
        for r in &res.runs {
            // The first 12 bytes of the SHA-256, as hex.
            let fp = |s: String| -> String { wtdaq::digest::sha256_hex(s.as_bytes())[..24].to_owned() };
            println!(
                "{name} {:<14} loadcell {} tunnel {} plateaus {} warnings {:?}",
                r.meta.run_id,
                // Of the bins, not of the bytes read (CSV and Parquet differ there).
                fp(format!("{:?}", wtdaq::reduce::Binned { bytes: 0, ..r.loadcell.clone() })),
                fp(format!("{:?}", wtdaq::reduce::Binned { bytes: 0, clock: None, ..r.tunnel.clone() })),
                fp(format!("{:?}", r.plateaus)),
                r.warnings.iter().map(ToString::to_string).collect::<Vec<_>>()
            );
        }
        println!("{name}: outputs in {}", out.display());
    }
}

fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_owned())
        })
        .unwrap_or_else(|| "unknown CPU".into())
}
