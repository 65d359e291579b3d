//! The report's figures and page typeset for a thesis, checked in pixels.
//!
//! Campaigns from the tests' synthesiser (tests/it/support) (and hand-made runs with hundreds
//! of gaps, an event at the very end, a tare whose Fx and Fz coincide):
//! subscripts drawn smaller and lower, never as underscores; one colour per
//! model and attitude in the comparison; curves inside the axes; gaps and
//! event labels that stay readable and inside the frame; a folder that holds
//! only the current report; run figures that name their campaign when run
//! ids collide; labels capped in length; and (with Chromium, `--ignored`)
//! a page that fits a 1280 px window. A binary of its own, apart from
//! `tests/it`, like `tests/live_browser.rs`: CI runs its browser test alone
//! with `--ignored`.
//!
//! `WTDAQ_TYPESET_KEEP=DIR` keeps the campaigns and reports made here in DIR,
//! for a look at the figures.

use crate::support;

use std::path::{Path, PathBuf};

use ab_glyph::Font;
use support::{BOX_KITE, RunSpec, SPHERE};
use wtdaq::record::{EventKind, LoadcellSample, RunKind, RunMeta, RunWriter, TunnelSample, WriterOptions};
use wtdaq::report::{Figure, figure_list, write_report};

/// A temporary folder, or `$WTDAQ_TYPESET_KEEP/<name>` when set.
fn workdir(name: &str) -> (Option<tempfile::TempDir>, PathBuf) {
    match std::env::var_os("WTDAQ_TYPESET_KEEP") {
        Some(d) => {
            let p = PathBuf::from(d).join(name);
            let _ = std::fs::remove_dir_all(&p);
            std::fs::create_dir_all(&p).unwrap();
            (None, p)
        }
        None => {
            let t = tempfile::tempdir().unwrap();
            let p = t.path().to_owned();
            (Some(t), p)
        }
    }
}

/// A run at report-test rates (1 kHz load cell, 100 Hz tunnel).
fn spec(id: &str, kind: RunKind, model: &str, truth: Option<support::Truth>, seed: u64) -> RunSpec {
    let mut s = RunSpec::new(id, kind, model, truth);
    s.loadcell_hz = 1000.0;
    s.tunnel_hz = 100.0;
    s.setpoints_pa = vec![60.0, 150.0, 300.0];
    s.hold_s = 10.0;
    s.transition_s = 5.0;
    s.wind_off_s = 10.0;
    s.seed = seed;
    s
}

fn write_all(dir: &Path, specs: &[RunSpec]) {
    std::fs::create_dir_all(dir).unwrap();
    std::thread::scope(|sc| {
        for s in specs {
            sc.spawn(move || support::write_run(dir, s));
        }
    });
}

/// The Box Kite at α = β = 0 and at α = 15°, β = 10°, a TED, and the sphere.
fn models_campaign(dir: &Path) {
    let mut kite15 = spec("kite-a15b10", RunKind::Model, "box-kite", Some(BOX_KITE), 3);
    kite15.alpha_deg = 15.0;
    kite15.beta_deg = 10.0;
    let ted = support::Truth { cd: |_| 0.9, cx: 0.0, cz: 0.04 };
    write_all(
        dir,
        &[
            spec("kite-a0", RunKind::Model, "box-kite", Some(BOX_KITE), 2),
            kite15,
            spec("ted1-a0", RunKind::Model, "ted1", Some(ted), 4),
            spec("sphere-a0", RunKind::Model, "sphere", Some(SPHERE), 5),
        ],
    );
}

fn reduce(dir: &Path) -> wtdaq::reduce::CampaignResult {
    wtdaq::reduce::reduce_campaign(dir, &Default::default()).unwrap()
}

fn find<'a>(figs: &'a [Figure<'a>], stem: &str) -> &'a Figure<'a> {
    figs.iter().find(|f| f.stem() == stem).unwrap_or_else(|| panic!("no figure {stem}"))
}

/// One `<use>` of a glyph in an outlined SVG: (glyph href, x, y, scale).
#[derive(Debug, Clone)]
struct Placed {
    href: String,
    x: f64,
    y: f64,
    scale: f64,
}

/// The glyphs of each `<g>` group (one drawn string or run) of an SVG.
fn glyph_groups(svg: &str) -> Vec<Vec<Placed>> {
    let mut out = Vec::new();
    for g in svg.split("<g ").skip(1) {
        let g = g.split("</g>").next().unwrap();
        let mut v = Vec::new();
        for u in g.split("<use href=\"#").skip(1) {
            let href = u.split('"').next().unwrap().to_owned();
            let t = u.split("translate(").nth(1).unwrap();
            let mut nums = t.split([' ', ')', '(']).filter(|s| !s.is_empty() && *s != "scale");
            let x: f64 = nums.next().unwrap().parse().unwrap();
            let y: f64 = nums.next().unwrap().parse().unwrap();
            let scale: f64 = nums.next().unwrap().parse().unwrap();
            v.push(Placed { href, x, y, scale });
        }
        if !v.is_empty() {
            out.push(v);
        }
    }
    out
}

fn glyph(c: char) -> u16 {
    ab_glyph::FontRef::try_from_slice(dejavu::sans::regular()).unwrap().glyph_id(c).0
}

/// `Re_eff` and `C_D` are drawn as subscripts: "eff" and "D" smaller than
/// the letters before them and lower, and no underscore anywhere, in the
/// SVG (glyph outlines) of every coefficient figure.
#[test]
fn subscripts_are_smaller_and_lower_and_never_underscores() {
    let (_t, root) = workdir("subscripts");
    let camp = root.join("models");
    models_campaign(&camp);
    let res = reduce(&camp);
    let rep = write_report(&res, &root.join("out"), &Default::default()).unwrap();
    let under = format!("g0-{}\"", glyph('_'));
    let (e, f, r, c, d) = (glyph('e'), glyph('f'), glyph('R'), glyph('C'), glyph('D'));
    let id = |stem: &str, g: u16| format!("{stem}-g0-{g}");
    for fig in rep.figures.iter().filter(|f| f.kind != "run" && f.kind != "tare") {
        let svg = &fig.svg_text;
        assert!(!svg.contains(&under), "{}: an underscore is drawn", fig.stem);
        let groups = glyph_groups(svg);
        // "Re" then "eff": the subscript group follows a group ending in R, e.
        let mut found_re = false;
        for w in groups.windows(2) {
            let (base, sub) = (&w[0], &w[1]);
            let n = base.len();
            let ends_re =
                n >= 2 && base[n - 2].href == id(&fig.stem, r) && base[n - 1].href == id(&fig.stem, e);
            let is_eff = sub.len() == 3
                && sub[0].href == id(&fig.stem, e)
                && sub[1].href == id(&fig.stem, f)
                && sub[2].href == id(&fig.stem, f);
            if ends_re && is_eff {
                found_re = true;
                let (b, s) = (&base[n - 1], &sub[0]);
                let ratio = s.scale / b.scale;
                assert!((0.6..0.8).contains(&ratio), "{}: subscript scale {ratio}", fig.stem);
                let size = b.scale * 2048.0;
                assert!(s.y > b.y + 0.1 * size, "{}: subscript baseline {} not below {}", fig.stem, s.y, b.y);
                assert!(s.x > b.x, "{}: subscript before its base", fig.stem);
            }
        }
        assert!(found_re, "{}: no Re with a subscript eff", fig.stem);
        if fig.kind == "cd-re" || fig.kind == "comparison" || fig.kind == "sphere" {
            let has_cd = groups.windows(2).any(|w| {
                w[0].last().is_some_and(|p| p.href == id(&fig.stem, c))
                    && w[1].len() == 1
                    && w[1][0].href == id(&fig.stem, d)
                    && w[1][0].scale < 0.8 * w[0].last().unwrap().scale
            });
            assert!(has_cd, "{}: no C with a subscript D", fig.stem);
        }
    }
}

/// In the comparison, each (model, attitude) has its own colour: the Box
/// Kite at α = 0 and at α = 15°, β = 10° are told apart by colour, not
/// only by marker.
#[test]
fn comparison_colours_are_one_per_model_and_attitude() {
    let (_t, root) = workdir("comparison");
    let camp = root.join("models");
    models_campaign(&camp);
    let res = reduce(&camp);
    let figs = figure_list(&res);
    let bars = find(&figs, "cd_re_comparison").drawn().bars;
    let mut series: Vec<(String, (u8, u8, u8))> = Vec::new();
    for b in &bars {
        if !series.iter().any(|s| s.0 == b.series) {
            series.push((b.series.clone(), b.rgb));
        }
        let s = series.iter().find(|s| s.0 == b.series).unwrap();
        assert_eq!(s.1, b.rgb, "{}: one series, one colour", b.series);
    }
    assert_eq!(series.len(), 3, "{series:?}");
    for (i, a) in series.iter().enumerate() {
        for b in &series[i + 1..] {
            assert_ne!(a.1, b.1, "{} and {} share a colour", a.0, b.0);
        }
    }
}

/// The sphere's correlations are computed beyond the plotted Re range; the
/// figure shows them only inside the axes.
#[test]
fn the_sphere_curves_stay_inside_the_axes() {
    let (_t, root) = workdir("sphere");
    let camp = root.join("models");
    models_campaign(&camp);
    let res = reduce(&camp);
    let figs = figure_list(&res);
    let drawn = find(&figs, "sphere_validation").drawn();
    let ((x0, y0), (x1, y1)) = drawn.plots[0];
    // Morrison (2013) is the first correlation: the palette's first colour, 3 px wide.
    let morrison: Vec<_> =
        drawn.log.lines.iter().filter(|l| l.rgb == (0, 114, 178) && l.width == 3).collect();
    let n: usize = morrison.iter().map(|l| l.points.len()).sum();
    assert!(n > 50, "the Morrison curve is drawn ({n} points)");
    for l in &morrison {
        for &(x, y) in &l.points {
            assert!(
                x >= x0 - 1 && x <= x1 + 1 && y >= y0 - 1 && y <= y1 + 1,
                "Morrison point ({x}, {y}) outside the plot ({x0}, {y0})–({x1}, {y1})"
            );
        }
    }
}

/// A 60 s wind-off run at 100 Hz whose load cell lost one sample in every
/// `every` (500 gaps at 12, none at the end), with a disconnect event 0.2 s
/// before the end.
fn gappy_run(campaign: &Path, id: &str, every: u64) {
    let mut meta = RunMeta::new(id.parse().unwrap(), RunKind::Model, "box-kite");
    meta.diameter_m = Some(0.08);
    meta.tunnel_rate_hz = 100.0;
    meta.loadcell_rate_hz = 100.0;
    let mut w = RunWriter::create(&campaign.join(id), &meta, WriterOptions::default()).unwrap();
    for k in 0..6000u64 {
        let t = k as f64 / 100.0;
        let q = if (1000..5000).contains(&k) { 200.0 } else { 0.0 };
        w.tunnel(&TunnelSample { t_s: t, seq: Some(k), q_pa: q, t_k: 293.0, rho_kgm3: 1.2, v_ms: 0.0 })
            .unwrap();
        if every == 0 || k % every != every / 2 {
            let ft = [0.001 * ((k % 7) as f64 - 3.0), 0.002 * q, 0.0, 0.0, 0.0, 0.0];
            w.loadcell(&LoadcellSample { t_s: t, seq: k, ft, status: None, gauges_v: None }).unwrap();
        }
    }
    w.event(0.0, &EventKind::Start, "").unwrap();
    w.event(59.8, &EventKind::Disconnect, "load cell").unwrap();
    w.event(60.0, &EventKind::Stop, "").unwrap();
    w.finish().unwrap();
}

/// Red ink of a run figure's marks: the area of red rectangles and lines, px².
fn red_area(log: &wtdaq::report::DrawLog) -> f64 {
    let red = (200, 0, 0);
    let rects: f64 = log
        .rects
        .iter()
        .filter(|r| r.0 == red && r.1)
        .map(|r| ((r.3.0 - r.2.0).abs() as f64 + 1.0) * ((r.3.1 - r.2.1).abs() as f64 + 1.0))
        .sum();
    let lines: f64 = log
        .lines
        .iter()
        .filter(|l| l.rgb == red)
        .map(|l| {
            l.points
                .windows(2)
                .map(|w| ((w[1].0 - w[0].0) as f64).hypot((w[1].1 - w[0].1) as f64))
                .sum::<f64>()
                * l.width as f64
        })
        .sum();
    rects + lines
}

/// 500 gaps draw a bounded number of marks that cover a small share of the
/// plot (not a red wall), the legend counts them, and the event label at
/// the right edge lies inside the plot.
#[test]
fn hundreds_of_gaps_stay_readable_and_labels_stay_inside() {
    let (_t, root) = workdir("gaps");
    let camp = root.join("gappy");
    std::fs::create_dir_all(&camp).unwrap();
    gappy_run(&camp, "many-gaps", 12);
    gappy_run(&camp, "no-gaps", 0);
    let res = reduce(&camp);
    let many = res.runs.iter().find(|r| &*r.meta.run_id == "many-gaps").unwrap();
    assert_eq!(many.loadcell.gaps.len(), 500, "the run has 500 gaps");
    let figs = figure_list(&res);
    let with = find(&figs, "run_many-gaps").drawn();
    let without = find(&figs, "run_no-gaps").drawn();
    let extra = with.log.shapes as i64 - without.log.shapes as i64;
    assert!(extra < 200, "500 gaps drew {extra} more shapes");
    let ((x0, y0), (x1, y1)) = with.plots[0];
    let plot_area = ((x1 - x0) * (y1 - y0)) as f64;
    let red = red_area(&with.log) / 2.0; // two panels
    assert!(red < 0.1 * plot_area, "gaps cover {red} px² of a {plot_area} px² plot");
    assert!(
        with.log.texts.iter().any(|t| t.text.starts_with("500 gaps (")),
        "the legend counts the gaps: {:?}",
        with.log.texts.iter().map(|t| &t.text).collect::<Vec<_>>()
    );
    // Every string inside the figure; the event's label inside the plot.
    for d in [&with, &without] {
        let (w, h) = (d.size.0 as i32, d.size.1 as i32);
        for t in &d.log.texts {
            let ((a, b), (c, e)) = t.extent;
            assert!(a >= 0 && b >= 0 && c <= w && e <= h, "{:?} leaves the {w}×{h} figure", t);
        }
        let label = d.log.texts.iter().find(|t| t.text == "disconnect").expect("the event is labelled");
        let ((a, _), (c, _)) = label.extent;
        assert!(a >= x0 && c <= x1, "the event label {:?} leaves the plot {x0}–{x1}", label.extent);
    }
}

/// A tare whose Fx and Fz coincide (the sting at α = atan(−1/6): its lift
/// in the body frame cancels): every component stays visible, in pixels.
#[test]
fn coinciding_tare_components_are_all_visible() {
    let (_t, root) = workdir("tare");
    let camp = root.join("tare");
    let mut tare = spec("sting-fxfz", RunKind::Tare, "sting", None, 7);
    tare.alpha_deg = (-1.0f64 / 6.0).atan().to_degrees();
    tare.setpoints_pa = vec![60.0, 120.0, 200.0, 300.0];
    write_all(&camp, &[tare]);
    let res = reduce(&camp);
    let figs = figure_list(&res);
    let fig = find(&figs, "tare_sting-fxfz");
    let drawn = fig.drawn();
    let of = |name: &str| drawn.bars.iter().filter(|b| b.series == name).collect::<Vec<_>>();
    let (fx, fz) = (of("Fx"), of("Fz"));
    assert_eq!(fx.len(), 4, "{:?}", drawn.bars);
    let (w, _, px) = fig.pixels();
    let count = |c: (i32, i32), rgb: (u8, u8, u8), r: i32| {
        let mut n = 0;
        for y in c.1 - r..=c.1 + r {
            for x in c.0 - r..=c.0 + r {
                let i = (y as usize * w as usize + x as usize) * 3;
                if (px[i], px[i + 1], px[i + 2]) == rgb {
                    n += 1;
                }
            }
        }
        n
    };
    let mut coincident = 0;
    for (a, b) in fx.iter().zip(&fz) {
        let d = ((a.centre_px.0 - b.centre_px.0).pow(2) + (a.centre_px.1 - b.centre_px.1).pow(2)) as f64;
        if d.sqrt() <= 4.0 {
            coincident += 1;
            // Both colours show around the point: Fx's ring around Fz's square.
            let nx = count(a.centre_px, a.rgb, 16);
            let nz = count(b.centre_px, b.rgb, 16);
            assert!(nx >= 100 && nz >= 40, "at {:?}: {nx} Fx pixels, {nz} Fz pixels", a.centre_px);
        }
    }
    assert!(coincident >= 2, "the test's Fx and Fz coincide at {coincident} points only");
    let legend: Vec<&str> =
        drawn.log.texts.iter().map(|t| t.text.as_str()).filter(|t| t.starts_with('F')).collect();
    assert!(legend.iter().any(|t| t.contains("rings") && t.contains("solid")), "{legend:?}");
    assert!(legend.iter().any(|t| t.contains("squares") && t.contains("dotted")), "{legend:?}");
}

/// A second report into a folder removes the first one's files (a run that
/// is gone takes its figures with it) and keeps the user's own files; a
/// folder holding files of no wtdaq report is refused and left untouched.
#[test]
fn a_report_folder_holds_only_the_current_report() {
    let (_t, root) = workdir("folder");
    let camp = root.join("two-runs");
    write_all(
        &camp,
        &[
            spec("kite-a0", RunKind::Model, "box-kite", Some(BOX_KITE), 2),
            spec("sphere-a0", RunKind::Model, "sphere", Some(SPHERE), 5),
        ],
    );
    let out = root.join("out");
    write_report(&reduce(&camp), &out, &Default::default()).unwrap();
    assert!(out.join("figures/run_sphere-a0.png").is_file());
    std::fs::write(out.join("my-notes.txt"), "mine").unwrap();
    std::fs::remove_dir_all(camp.join("sphere-a0")).unwrap();
    let rep = write_report(&reduce(&camp), &out, &Default::default()).unwrap();
    let mut listed: Vec<String> = std::fs::read_dir(out.join("figures"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    listed.sort();
    let mut expected: Vec<String> =
        rep.figures.iter().flat_map(|f| [format!("{}.png", f.stem), format!("{}.svg", f.stem)]).collect();
    expected.sort();
    assert_eq!(listed, expected, "figures/ holds exactly the second report's figures");
    assert!(!out.join("figures/run_sphere-a0.png").exists());
    assert_eq!(std::fs::read_to_string(out.join("my-notes.txt")).unwrap(), "mine");
    let manifest = std::fs::read_to_string(out.join(wtdaq::report::MANIFEST)).unwrap();
    assert!(manifest.contains("report.html") && manifest.contains("figures/run_kite-a0.png"));
    assert!(!manifest.contains("sphere") && !manifest.contains("my-notes"));

    // A folder with an old report (no manifest): refused, nothing touched.
    let old = root.join("old");
    std::fs::create_dir_all(old.join("figures")).unwrap();
    std::fs::write(old.join("report.html"), "old page").unwrap();
    std::fs::write(old.join("figures/run_gone.png"), "old figure").unwrap();
    let e = write_report(&reduce(&camp), &old, &Default::default()).unwrap_err();
    let msg = format!("{e:#}");
    assert!(msg.contains("report.html") && msg.contains("figures/run_gone.png"), "{msg}");
    assert_eq!(std::fs::read_to_string(old.join("report.html")).unwrap(), "old page");
    assert!(!old.join("results.csv").exists(), "nothing written into a refused folder");
}

/// Two campaigns with a run of the same id: each run's figure names its
/// campaign, and neither overwrites the other.
#[test]
fn colliding_run_ids_give_file_names_with_the_campaign() {
    let (_t, root) = workdir("collide");
    let (a, b) = (root.join("monday"), root.join("tuesday"));
    write_all(&a, &[spec("kite1", RunKind::Model, "box-kite", Some(BOX_KITE), 2)]);
    write_all(&b, &[spec("kite1", RunKind::Model, "box-kite", Some(BOX_KITE), 9)]);
    let res = wtdaq::reduce::reduce_campaigns(&[a, b], &Default::default()).unwrap();
    let out = root.join("out");
    let rep = write_report(&res, &out, &Default::default()).unwrap();
    let runs: Vec<&str> = rep.figures.iter().filter(|f| f.kind == "run").map(|f| f.stem.as_str()).collect();
    assert_eq!(runs, ["run_monday_kite1", "run_tuesday_kite1"]);
    let (pa, pb) = (
        std::fs::read(out.join("figures/run_monday_kite1.svg")).unwrap(),
        std::fs::read(out.join("figures/run_tuesday_kite1.svg")).unwrap(),
    );
    assert_ne!(pa, pb, "two different runs, two different figures");
    assert!(!out.join("figures/run_kite1.png").exists());
}

/// A megabyte-long reference label is cut on the figures and the page,
/// with a warning; the page stays small.
#[test]
fn a_megabyte_label_is_capped_with_a_warning() {
    let (_t, root) = workdir("label");
    let camp = root.join("sphere");
    write_all(&camp, &[spec("sphere-a0", RunKind::Model, "sphere", Some(SPHERE), 5)]);
    let label = "L".repeat(1 << 20);
    let cite = "C".repeat(100_000);
    let file = root.join("long.csv");
    std::fs::write(&file, format!("# {cite}\nre,cd,label\n30000,0.47,{label}\n50000,0.46,{label}\n"))
        .unwrap();
    let reference = wtdaq::report::load_reference(&file).unwrap();
    let opts = wtdaq::report::ReportOptions { references: vec![reference], ..Default::default() };
    let rep = write_report(&reduce(&camp), &root.join("out"), &opts).unwrap();
    let html = std::fs::metadata(&rep.html).unwrap().len();
    assert!(html < 3_000_000, "report.html is {html} bytes");
    assert!(
        rep.warnings.iter().any(|w| w.message.contains("1048576 characters") && w.message.contains("cut")),
        "{:?}",
        rep.warnings
    );
    assert!(
        rep.warnings.iter().any(|w| w.message.contains("citation of 100000 characters")),
        "{:?}",
        rep.warnings
    );
    let page = std::fs::read_to_string(&rep.html).unwrap();
    assert!(page.contains(&format!("{}…", "L".repeat(wtdaq::report::MAX_LABEL_CHARS - 1))));
    assert!(!page.contains(&"L".repeat(wtdaq::report::MAX_LABEL_CHARS)));
    for f in &rep.figures {
        assert!(f.svg_text.len() < 2_000_000, "{}: {} bytes", f.stem, f.svg_text.len());
    }
}

/// Chromium on PATH, as Debian (`chromium`) or others (`chromium-browser`) name it.
fn find_chromium() -> PathBuf {
    let path = std::env::var_os("PATH").unwrap_or_default();
    for dir in std::env::split_paths(&path) {
        for name in ["chromium", "chromium-browser"] {
            let p = dir.join(name);
            if p.is_file() {
                return p;
            }
        }
    }
    panic!("Chromium is not on PATH; run scripts/install-chromium.sh first")
}

/// Run headless Chromium on a file, killed if it takes longer than 60 s;
/// returns what it printed (into files: a dumped page is megabytes, more
/// than a pipe holds while nobody reads it).
fn chromium(exe: &Path, profile: &Path, width: u32, args: &[&str], url: &str) -> (String, String) {
    let (out_path, err_path) = (profile.join("stdout.txt"), profile.join("stderr.txt"));
    let mut child = std::process::Command::new(exe)
        .args(["--headless=new", "--no-sandbox", "--disable-gpu", "--no-first-run", "--hide-scrollbars"])
        .args(["--disable-background-networking", "--disable-component-update", "--disable-sync"])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg(format!("--window-size={width},1000"))
        .args(args)
        .arg(url)
        .stdin(std::process::Stdio::null())
        .stdout(std::fs::File::create(&out_path).unwrap())
        .stderr(std::fs::File::create(&err_path).unwrap())
        .spawn()
        .unwrap();
    let t0 = std::time::Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        if t0.elapsed() > std::time::Duration::from_secs(60) {
            let _ = child.kill();
            panic!("chromium did not finish within 60 s");
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let read = |p: &Path| String::from_utf8_lossy(&std::fs::read(p).unwrap_or_default()).into_owned();
    (read(&out_path), read(&err_path))
}

/// The report page in a real browser: at 1280 px (and 1400 px) nothing
/// scrolls sideways, with the widest tables of a campaign with long names.
/// Screenshots are kept in the target folder for a person to look at.
#[test]
#[ignore = "needs Chromium: run scripts/install-chromium.sh, then cargo test --test it report_typeset:: -- --ignored (.ci/run does both)"]
fn the_page_fits_1280_px_in_headless_chromium() {
    let exe = find_chromium();
    let (_t, root) = workdir("page");
    let camp = root.join("a-campaign-with-a-rather-long-name-that-goes-on-and-on-and-on-without-a-break");
    models_campaign(&camp);
    let mut long = spec("kite-notes", RunKind::Model, "box-kite", Some(BOX_KITE), 8);
    long.notes = Some(format!("{} and some words", "unbreakable".repeat(30)));
    write_all(&camp, &[long]);
    let rep = write_report(&reduce(&camp), &root.join("out"), &Default::default()).unwrap();
    // The page has no script; a copy with one that writes the widths into the DOM.
    let page = std::fs::read_to_string(&rep.html).unwrap();
    let probe = page.replace(
        "</body>",
        "<script>document.body.setAttribute('data-scroll-width', document.documentElement.scrollWidth);\
         document.body.setAttribute('data-client-width', document.documentElement.clientWidth);</script></body>",
    );
    let probe_path = root.join("out").join("probe.html");
    std::fs::write(&probe_path, probe).unwrap();
    let url = format!("file://{}", probe_path.display());
    let shots = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    for width in [1280u32, 1400] {
        let profile = tempfile::tempdir().unwrap();
        let (dom, err) = chromium(&exe, profile.path(), width, &["--dump-dom"], &url);
        let attr = |name: &str| -> u32 {
            let at = dom.find(&format!("{name}=\"")).unwrap_or_else(|| panic!("no {name} in the DOM: {err}"))
                + name.len()
                + 2;
            dom[at..].split('"').next().unwrap().parse().unwrap()
        };
        let (scroll, client) = (attr("data-scroll-width"), attr("data-client-width"));
        assert!(client <= width && client + 20 >= width, "the window is {client} px wide, asked for {width}");
        assert!(scroll <= client, "at {width} px the page is {scroll} px wide: it scrolls sideways");
        let png = shots.join(format!("report-page-{width}.png"));
        let _ = std::fs::remove_file(&png);
        let url_page = format!("file://{}", rep.html.display());
        chromium(&exe, profile.path(), width, &[&format!("--screenshot={}", png.display())], &url_page);
        let bytes = std::fs::read(&png).expect("chromium wrote no screenshot");
        assert!(bytes.starts_with(b"\x89PNG"), "the screenshot is not a PNG");
        eprintln!("screenshot: {}", png.display());
    }
}
