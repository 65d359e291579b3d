//! `wtdaq report` on a synthetic campaign with known physics.
//!
//! The campaign (tests/it/support's physics: first-order tunnel, turbulence,
//! shedding, hum, drift, quantisation): a sting tare run, the validation
//! sphere (drag from Clift, Grace & Weber's curve), the Box Kite and
//! TED I–III, each with a few steady q holds between wind-off windows, a gap
//! of lost samples, and notes, model names and events carrying markup. The report
//! must hold every figure as valid PNG and SVG, the HTML must inline them,
//! escape everything from the run files and load nothing from anywhere.

use crate::support;
use crate::support::cli::run as wtdaq;
use std::path::{Path, PathBuf};
use wtdaq::record::EventKind;

use crate::support::{BOX_KITE, RunSpec, SPHERE, Truth};
use wtdaq::record::{RunKind, RunMeta, RunWriter, TunnelSample, WriterOptions};

const HOSTILE_NOTE: &str = "<script>alert(1)</script> & \"quoted\"";
const HOSTILE_EVENT: &str = "<img src=x onerror=alert(2)>";

fn ted1_cd(_: f64) -> f64 {
    0.95
}
fn ted2_cd(_: f64) -> f64 {
    0.85
}
fn ted3_cd(_: f64) -> f64 {
    0.75
}

/// The runs of the synthetic campaign (tests/it/support's physics, at report-test rates).
fn specs() -> Vec<RunSpec> {
    let model_q = vec![40.0, 100.0, 180.0, 270.0];
    let mk = |id: &str, kind, model: &str, truth: Option<Truth>, seed| {
        let mut s = RunSpec::new(id, kind, model, truth);
        s.loadcell_hz = 1000.0;
        s.tunnel_hz = 100.0;
        s.setpoints_pa = model_q.clone();
        s.hold_s = 12.0;
        s.transition_s = 6.0;
        s.tare_run = (kind == RunKind::Model).then(|| "sting0".to_owned());
        s.notes = Some(format!("{HOSTILE_NOTE} run {id}"));
        s.seed = seed;
        s
    };
    let mut tare = mk("sting0", RunKind::Tare, "sting", None, 21);
    tare.setpoints_pa = vec![40.0, 80.0, 150.0, 230.0, 300.0];
    let mut kite = mk("boxkite1", RunKind::Model, "box-kite", Some(BOX_KITE), 23);
    kite.gap = Some((12.0 + 18.0 + 10.0, 200));
    vec![
        tare,
        mk("sphere1", RunKind::Model, "sphere", Some(SPHERE), 22),
        kite,
        mk("ted1-a", RunKind::Model, "ted1", Some(Truth { cd: ted1_cd, cx: 0.0, cz: 0.04 }), 24),
        mk("ted2-a", RunKind::Model, "ted2", Some(Truth { cd: ted2_cd, cx: -0.01, cz: 0.05 }), 25),
        mk("ted3-a", RunKind::Model, "ted3", Some(Truth { cd: ted3_cd, cx: 0.0, cz: 0.03 }), 26),
    ]
}

/// A short wind-off-only run whose strings are all hostile: a model named
/// with markup, events carrying markup. It yields no point, only a diagnostic.
fn write_hostile_run(campaign: &Path) {
    let mut meta = RunMeta::new("zz-hostile".parse().unwrap(), RunKind::Model, "ted<9>");
    meta.diameter_m = Some(0.08);
    meta.tunnel_rate_hz = 100.0;
    meta.loadcell_rate_hz = 100.0;
    meta.notes = Some(HOSTILE_NOTE.into());
    let mut w = RunWriter::create(&campaign.join("zz-hostile"), &meta, WriterOptions::default()).unwrap();
    for k in 0..2000u64 {
        let t = k as f64 / 100.0;
        w.tunnel(&TunnelSample { t_s: t, seq: Some(k), q_pa: 0.0, t_k: 293.0, rho_kgm3: 1.2, v_ms: 0.0 })
            .unwrap();
        let ft = [0.001 * ((k % 7) as f64 - 3.0), 0.0, 0.0, 0.0, 0.0, 0.0];
        w.loadcell(&wtdaq::record::LoadcellSample { t_s: t, seq: k, ft, status: None, gauges_v: None })
            .unwrap();
    }
    w.event(5.0, &EventKind::Mark, HOSTILE_EVENT).unwrap();
    w.event(6.0, &EventKind::from("error<b>"), "</table><script>alert(3)</script>").unwrap();
    w.finish().unwrap();
}

fn synth_campaign(root: &Path) -> PathBuf {
    let dir = root.join("synthetic<i>&camp");
    std::fs::create_dir_all(&dir).unwrap();
    let specs = specs();
    std::thread::scope(|sc| {
        for s in &specs {
            let dir = &dir;
            sc.spawn(move || support::write_run(dir, s));
        }
        sc.spawn(|| write_hostile_run(&dir));
    });
    dir
}

/// Walk a PNG's chunks, checking the signature and every chunk's CRC-32;
/// returns the IHDR width and height.
fn check_png(path: &Path) -> (u32, u32) {
    let b = std::fs::read(path).unwrap();
    assert_eq!(&b[..8], b"\x89PNG\r\n\x1a\n", "{}: not a PNG", path.display());
    let crc32 = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);
    let mut i = 8;
    let mut chunks = vec![];
    let mut size = (0, 0);
    while i + 12 <= b.len() {
        let len = u32::from_be_bytes(b[i..i + 4].try_into().unwrap()) as usize;
        let kind = &b[i + 4..i + 8];
        let data = &b[i + 8..i + 8 + len];
        let crc = u32::from_be_bytes(b[i + 8 + len..i + 12 + len].try_into().unwrap());
        assert_eq!(crc32.checksum(&b[i + 4..i + 8 + len]), crc, "{}: bad CRC", path.display());
        if kind == b"IHDR" {
            size = (
                u32::from_be_bytes(data[0..4].try_into().unwrap()),
                u32::from_be_bytes(data[4..8].try_into().unwrap()),
            );
        }
        chunks.push(String::from_utf8_lossy(kind).into_owned());
        i += 12 + len;
    }
    assert_eq!(i, b.len(), "{}: trailing bytes", path.display());
    assert_eq!(chunks.first().map(String::as_str), Some("IHDR"));
    assert_eq!(chunks.last().map(String::as_str), Some("IEND"));
    assert!(chunks.iter().any(|c| c == "IDAT"));
    size
}

/// Parse an SVG with quick-xml; returns (root element name, element counts of interest).
fn check_svg(path: &Path) -> (String, usize, usize, usize) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut r = quick_xml::Reader::from_str(&text);
    let mut root = None;
    let (mut uses, mut paths, mut texts) = (0, 0, 0);
    loop {
        match r.read_event() {
            Ok(quick_xml::events::Event::Start(e)) | Ok(quick_xml::events::Event::Empty(e)) => {
                let name = e.name().into_inner().to_owned();
                if root.is_none() {
                    root = Some(name.clone());
                }
                match name.as_str() {
                    "use" => uses += 1,
                    "path" => paths += 1,
                    "text" => texts += 1,
                    _ => {}
                }
            }
            Ok(quick_xml::events::Event::Eof) => break,
            Err(e) => panic!("{}: not well-formed XML: {e}", path.display()),
            _ => {}
        }
    }
    (root.unwrap_or_default(), uses, paths, texts)
}

#[test]
fn report_of_a_synthetic_campaign() {
    let tmp = tempfile::tempdir().unwrap();
    // WTDAQ_TEST_REPORT_DIR=... keeps the campaign and its report for a look at the figures.
    let root = std::env::var_os("WTDAQ_TEST_REPORT_DIR").map_or_else(|| tmp.path().to_owned(), PathBuf::from);
    let campaign = synth_campaign(&root);
    let out = root.join("out");
    let status = std::process::Command::new(support::cli::bin())
        .args(["report", "--quiet", "--out"])
        .arg(&out)
        .arg(&campaign)
        .status()
        .unwrap();
    assert!(status.success());

    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(out.join("results.csv").is_file());

    // Every figure the report promises (docs/report.md), as PNG and SVG.
    let mut stems: Vec<String> =
        vec!["cd_re_comparison".into(), "sphere_validation".into(), "tare_sting0".into()];
    for m in ["sphere", "box-kite", "ted1", "ted2", "ted3"] {
        stems.push(format!("cd_re_{m}"));
        stems.push(format!("cx_cz_{m}"));
    }
    for r in ["sting0", "sphere1", "boxkite1", "ted1-a", "ted2-a", "ted3-a", "zz-hostile"] {
        stems.push(format!("run_{r}"));
    }
    let listed = std::fs::read_dir(out.join("figures")).unwrap().count();
    assert_eq!(listed, 2 * stems.len(), "figures/ holds exactly the expected files");
    for s in &stems {
        let png = out.join("figures").join(format!("{s}.png"));
        let (w, h) = check_png(&png);
        assert_eq!(w, 1600, "{s}");
        assert!(h == 1000 || h == 1300, "{s}: {h}");
        let (root, uses, paths, texts) = check_svg(&out.join("figures").join(format!("{s}.svg")));
        assert_eq!(root, "svg", "{s}");
        let svg_text = std::fs::read_to_string(out.join("figures").join(format!("{s}.svg"))).unwrap();
        assert!(svg_text.contains("<title>"), "{s}: accessible title");
        assert_eq!(texts, 0, "{s}: text must be outlines");
        assert!(uses > 50 && paths > 10, "{s}: glyphs placed {uses}, defined {paths}");
        assert!(html.contains(&format!("id=\"fig-{s}\"")), "{s} not in the report");
    }
    // Inline: one <svg per figure, nothing loaded from elsewhere, no scripts.
    assert_eq!(html.matches("<svg ").count(), stems.len());
    let lower = html.to_ascii_lowercase();
    assert!(!lower.contains("<script"), "no script element, and notes escaped");
    for bad in
        ["src=\"http", "href=\"http", "src='http", "href='http", "url(http", "@import", "<link", "<img"]
    {
        assert!(!lower.contains(bad), "remote resource {bad}");
    }
    // Run-file strings escaped.
    assert!(html.contains("&lt;script&gt;alert(1)&lt;/script&gt; &amp; &quot;quoted&quot; run sphere1"));
    assert!(html.contains("&lt;img src=x onerror=alert(2)&gt;"));
    assert!(html.contains("&lt;/table&gt;&lt;script&gt;alert(3)&lt;/script&gt;"));
    assert!(html.contains("ted&lt;9&gt;") && !html.contains("ted<9>"));
    assert!(html.contains("synthetic&lt;i&gt;&amp;camp"));
    assert!(!html.contains("<i>&camp"));
    // Citations, deviation, Mars column, blockage, provenance.
    for c in wtdaq::correlations::SPHERE_CORRELATIONS.iter() {
        assert!(html.contains(&*quick_xml::escape::escape(c.citation)), "{}", c.label);
    }
    assert!(html.contains("Mars v, 6 m body (m/s)"));
    assert!(html.contains("Blockage ratio"));
    assert!(html.contains(concat!("wtdaq ", env!("CARGO_PKG_VERSION"))));
    for r in ["sting0", "sphere1", "boxkite1", "ted1-a", "ted2-a", "ted3-a", "zz-hostile"] {
        for f in ["run.toml", "loadcell.csv", "tunnel.csv", "events.csv"] {
            let p = campaign.join(r).join(f);
            let sha = wtdaq::digest::sha256_hex(&std::fs::read(&p).unwrap());
            assert!(html.contains(&sha), "sha256 of {} in provenance", p.display());
        }
    }
    // The gap is in the inventory.
    assert!(html.contains("200 (1)"), "box-kite run lost 200 load-cell samples in one gap");
}

/// The library path: the numbers the report states follow from the physics.
#[test]
fn sphere_deviation_and_mars_speeds_follow_the_physics() {
    let tmp = tempfile::tempdir().unwrap();
    let campaign = synth_campaign(tmp.path());
    let res = wtdaq::reduce::reduce_campaign(&campaign, &Default::default()).unwrap();
    let sphere = wtdaq::report::sphere_points(&res);
    assert_eq!(sphere.len(), 3, "three holds above 1.2 psf");
    let cgw = &wtdaq::correlations::SPHERE_CORRELATIONS[1];
    assert!(cgw.label.starts_with("Clift"));
    let dev = wtdaq::report::deviation(&sphere, cgw).unwrap();
    // The sphere was made from Clift, Grace & Weber's curve: what remains is noise.
    assert_eq!(dev.n, 3);
    assert!(dev.max_abs_pct < 2.0, "{dev:?}");
    for p in &sphere {
        // Independent: Re of the 6 m rover in Mars air (0.0155 kg/m³, 1.24e-5 Pa s) at that speed.
        let v = wtdaq::report::mars_speed_ms(p.re_eff);
        assert!((0.0155 * v * 6.0 / 1.24e-5 - p.re_eff).abs() < 1e-6 * p.re_eff);
    }
    let out = tmp.path().join("lib-out");
    let rep = wtdaq::report::write_report(&res, &out, &Default::default()).unwrap();
    let kinds: std::collections::BTreeSet<&str> = rep.figures.iter().map(|f| f.kind).collect();
    assert_eq!(
        kinds.into_iter().collect::<Vec<_>>(),
        ["cd-re", "comparison", "cx-cz", "run", "sphere", "tare"]
    );
    // Same inputs, same bytes.
    let again = tmp.path().join("lib-out2");
    wtdaq::report::write_report(&res, &again, &Default::default()).unwrap();
    assert_eq!(
        std::fs::read(out.join("report.html")).unwrap(),
        std::fs::read(again.join("report.html")).unwrap()
    );
}

/// A campaign with no steady point (one wind-off-only run) still gets its
/// diagnostic figure and a page that says what is missing.
#[test]
fn a_campaign_without_points_still_reports() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("empty");
    write_hostile_run(&dir);
    let res = wtdaq::reduce::reduce_campaign(&dir, &Default::default()).unwrap();
    assert!(res.points.is_empty());
    let rep = wtdaq::report::write_report(&res, &tmp.path().join("out"), &Default::default()).unwrap();
    let stems: Vec<&str> = rep.figures.iter().map(|f| f.stem.as_str()).collect();
    assert_eq!(stems, ["run_zz-hostile"]);
    check_png(&rep.figures[0].png);
    let html = std::fs::read_to_string(&rep.html).unwrap();
    assert!(html.contains("No sphere run in this campaign."));
    assert!(html.contains("no steady point at or above"));
    assert!(!html.to_ascii_lowercase().contains("<script"));
}

/// Strings a user wrote into run files and reference files reach the page
/// as text: the template escapes the run's model name, notes and events,
/// the reference's label, model name, citation and file name, and the
/// campaign's folder name, wherever they are printed.
#[test]
fn hostile_strings_from_run_and_reference_files_are_escaped() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("camp<b>&x");
    write_hostile_run(&dir);
    let ref_path = tmp.path().join("ref<i>.csv");
    std::fs::write(
        &ref_path,
        "# Cited <script>alert(4)</script> & \"Co\"\n\
         re,cd,u_cd,model,label\n1e5,0.5,0.01,<b>kite</b>,<u>law</u> & more\n2e5,0.4,0.01,,\"<em>x</em>\"\n",
    )
    .unwrap();
    let reference = wtdaq::report::load_reference(&ref_path).unwrap();
    let res = wtdaq::reduce::reduce_campaign(&dir, &Default::default()).unwrap();
    let opts = wtdaq::report::ReportOptions { references: vec![reference], ..Default::default() };
    let rep = wtdaq::report::write_report(&res, &tmp.path().join("out"), &opts).unwrap();
    let html = std::fs::read_to_string(&rep.html).unwrap();
    for raw in
        ["<script", "<b>kite", "camp<b>", "<u>", "<em>", "<i>", "<img", "error<b>", "ted<9>", "alert(3)<"]
    {
        assert!(!html.contains(raw), "raw {raw:?} on the page");
    }
    for escaped in [
        "Cited &lt;script&gt;alert(4)&lt;/script&gt; &amp; &quot;Co&quot;",
        "&lt;u&gt;law&lt;/u&gt; &amp; more",
        "&lt;em&gt;x&lt;/em&gt;",
        "&lt;b&gt;kite&lt;/b&gt;",
        "ref&lt;i&gt;.csv",
        "camp&lt;b&gt;&amp;x",
        "ted&lt;9&gt;",
        "&lt;script&gt;alert(1)&lt;/script&gt; &amp; &quot;quoted&quot;",
        "&lt;img src=x onerror=alert(2)&gt;",
        "error&lt;b&gt;",
        "&lt;/table&gt;&lt;script&gt;alert(3)&lt;/script&gt;",
    ] {
        assert!(html.contains(escaped), "{escaped:?} not on the page");
    }
}

/// Give a run the schedule a `wtdaq acquire --schedule FILE` run keeps: the
/// file copied in as `schedule.toml` and named in `run.toml`.
fn attach_schedule(run_dir: &Path, schedule_text: &str) {
    std::fs::write(run_dir.join("schedule.toml"), schedule_text).unwrap();
    let mut meta = RunMeta::load(run_dir).unwrap();
    meta.extra.insert("schedule".into(), "schedule.toml".into());
    std::fs::write(run_dir.join("run.toml"), meta.to_toml_string().unwrap()).unwrap();
}

/// A tare and a sphere run, each recorded with `schedule_text`.
fn scheduled_campaign(dir: &Path, schedule_text: &str) {
    let specs: Vec<RunSpec> =
        specs().into_iter().filter(|s| ["sting0", "sphere1"].contains(&s.run_id.as_str())).collect();
    std::fs::create_dir_all(dir).unwrap();
    for s in &specs {
        support::write_run(dir, s);
        attach_schedule(&dir.join(&s.run_id), schedule_text);
    }
}

/// `wtdaq plan --out` names the full-scale body; a run recorded with that
/// schedule keeps it, and `wtdaq report` without `--full-scale` labels the
/// top axis with it: the figure is the one `--full-scale earth:2` draws, not
/// the default Mars rover's, and the tables' column names the Earth body.
#[test]
fn the_top_axis_comes_from_the_runs_schedule() {
    let tmp = tempfile::tempdir().unwrap();
    let sched = tmp.path().join("schedule.toml");
    let out = wtdaq(&[
        "plan",
        "--atmosphere",
        "earth",
        "--body-diameter",
        "2",
        "--wind",
        "20:60",
        "--points",
        "4",
        "--out",
        sched.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(&sched).unwrap();
    assert!(text.contains("full_scale_atmosphere = \"earth\""), "{text}");
    assert!(text.contains("full_scale_length_m = 2.0"), "{text}");

    let camp = tmp.path().join("camp");
    scheduled_campaign(&camp, &text);
    let report = |extra: &[&str], name: &str| {
        let dir = tmp.path().join(name);
        let mut args = vec!["report", camp.to_str().unwrap(), "--out", dir.to_str().unwrap()];
        args.extend(extra);
        let o = wtdaq(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let svg = std::fs::read(dir.join("figures/cd_re_sphere.svg")).unwrap();
        let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
        (svg, html, String::from_utf8_lossy(&o.stderr).into_owned())
    };
    let (svg_sched, html_sched, err) = report(&[], "from-schedule");
    assert!(!err.contains("different full-scale bodies"), "{err}");
    assert!(html_sched.contains("Earth v, 2 m body (m/s)"), "the table's full-scale column");
    assert!(!html_sched.contains("Mars v, 6 m body"));
    let (svg_earth, _, _) = report(&["--full-scale", "earth:2"], "given-earth");
    assert!(svg_sched == svg_earth, "the figure differs from --full-scale earth:2's");
    let (svg_mars, html_mars, _) = report(&["--full-scale", "mars:6"], "given-mars");
    assert!(svg_sched != svg_mars, "the figure is the default's");
    assert!(html_mars.contains("Mars v, 6 m body (m/s)"));

    // One run planned for another body: the runs disagree, neither is used.
    let other = text.replace("full_scale_atmosphere = \"earth\"", "full_scale_atmosphere = \"mars\"");
    attach_schedule(&camp.join("sphere1"), &other);
    let (svg_split, html_split, err) = report(&[], "disagree");
    assert!(err.contains("different full-scale bodies"), "{err}");
    assert!(err.contains("earth:2 (camp/sting0)") && err.contains("mars:2 (camp/sphere1)"), "{err}");
    assert!(svg_split == svg_mars, "disagreeing schedules give the default axis");
    assert!(html_split.contains("Mars v, 6 m body (m/s)"));
    // The page lists the warning too, not only stderr.
    assert!(!html_sched.contains("different full-scale bodies"));
    let listed = html_split.split("id=\"warnings\"").nth(1).unwrap_or_default();
    assert!(listed.contains("different full-scale bodies") && listed.contains("camp/sphere1"), "{listed}");
}

/// A schedule written before the full-scale keys existed names no body: the
/// default axis, no warning.
#[test]
fn an_old_schedule_gives_the_default_axis() {
    let tmp = tempfile::tempdir().unwrap();
    let camp = tmp.path().join("old");
    scheduled_campaign(&camp, "format = \"wtdaq-schedule/1\"\n[[setpoint]]\nq_pa = 100.0\nhold_s = 12.0\n");
    let res = wtdaq::reduce::reduce_campaign(&camp, &Default::default()).unwrap();
    let choice = wtdaq::report::choose_full_scale(None, &res.runs);
    assert_eq!(choice.full_scale, wtdaq::report::FullScale::default());
    assert_eq!(choice.source, wtdaq::report::FullScaleSource::Default);
    assert!(choice.warning.is_none());
}
