//! One reading path, every well-formed CSV: a campaign recorded by the
//! synthesiser, rewritten the ways other tools write CSV (a quoted header,
//! CR LF line ends, a UTF-8 BOM, pandas' shortest round trip in SI units,
//! up to 17 significant digits), reduces to the same points, bit for bit, with the same
//! warnings, as the recorder's own files; and so does its Parquet export.
//! The fast CSV path and the exact reader agree bit for bit on every style
//! (a property test inside `record::read::run`); this checks the whole
//! reduction end to end.

use crate::support;
use crate::support::styles;

use styles::{STYLES, restyle};
use support::{RunSpec, SPHERE, campaign_dir, write_run};
use wtdaq::record::RunKind;
use wtdaq::reduce::{CampaignResult, ReduceOptions, reduce_campaign};

/// A tare and a model, short holds at reduced rates (a few MB).
fn small_campaign(dir: &std::path::Path) {
    let mut tare = RunSpec::new("sting-a0", RunKind::Tare, "sting", None);
    let mut model = RunSpec::new("sphere-a0", RunKind::Model, "sphere", Some(SPHERE));
    model.tare_run = Some("sting-a0".into());
    model.gap = Some((30.0, 40));
    model.seed = 2;
    for s in [&mut tare, &mut model] {
        s.loadcell_hz = 1_000.0;
        s.tunnel_hz = 200.0;
    }
    write_run(dir, &tare);
    write_run(dir, &model);
}

/// Points and warnings, without the campaign's name (its folder's).
fn outcome(r: &CampaignResult) -> String {
    let mut points = r.points.clone();
    points.iter_mut().for_each(|p| p.campaign.clear());
    let warnings: Vec<String> =
        r.runs.iter().flat_map(|run| run.warnings.iter().map(ToString::to_string)).collect();
    let bins: Vec<String> = r
        .runs
        .iter()
        .map(|run| {
            format!(
                "{:?} {:?}",
                wtdaq::reduce::Binned { bytes: 0, ..run.loadcell.clone() },
                // (the clock report names the file it checked; an archive has none)
                wtdaq::reduce::Binned { bytes: 0, clock: None, ..run.tunnel.clone() }
            )
        })
        .collect();
    format!("{points:?}\n{warnings:?}\n{bins:?}")
}

#[test]
fn every_csv_style_and_the_archive_reduce_to_the_recorders_bits() {
    let (_tmp, dir) = campaign_dir("recorded");
    small_campaign(&dir);
    let want = reduce_campaign(&dir, &ReduceOptions::default()).unwrap();
    assert!(want.points.len() >= 3, "{} points", want.points.len());
    let want = outcome(&want);
    for style in &STYLES[1..] {
        let (_t, styled) = campaign_dir(style.name);
        for e in std::fs::read_dir(&dir).unwrap().flatten() {
            let to = styled.join(e.file_name());
            if !e.path().is_dir() {
                std::fs::copy(e.path(), &to).unwrap();
                continue;
            }
            std::fs::create_dir_all(&to).unwrap();
            for f in std::fs::read_dir(e.path()).unwrap().flatten() {
                let (from, into) = (f.path(), to.join(f.file_name()));
                match f.file_name().to_str() {
                    Some("loadcell.csv" | "tunnel.csv") => restyle(&from, &into, style),
                    _ => drop(std::fs::copy(&from, &into).unwrap()),
                }
            }
        }
        // The rewrite really is in the style.
        let lc = std::fs::read(styled.join("sphere-a0").join("loadcell.csv")).unwrap();
        assert_eq!(lc.starts_with("\u{feff}".as_bytes()), style.bom, "{}", style.name);
        assert_eq!(lc.windows(2).any(|w| w == b"\r\n"), style.crlf, "{}", style.name);
        assert_eq!(lc.contains(&b'"'), style.quoted_header, "{}", style.name);
        if style.repr_si {
            // SI values written in full: 16 and 17 significant digits (the
            // exponents of `1.5e-05` are left to the property test: this
            // campaign's loads are never that small).
            let long = lc.split(|&c| c == b',' || c == b'\n').filter(|f| f.len() >= 18).count();
            assert!(long > 1000, "only {long} long fields in the {} style", style.name);
        }
        let got = reduce_campaign(&styled, &ReduceOptions::default()).unwrap();
        assert!(outcome(&got) == want, "the {} style ({}) reduces to other bits", style.name, style.what);
    }
    // The Parquet export reads back through the same entry point to the same bits.
    let (_t, out) = campaign_dir("archive");
    let archive = out.join("parquet");
    wtdaq::archive::export_campaign(&dir, &archive, &Default::default()).unwrap();
    let got = reduce_campaign(&archive, &ReduceOptions::default()).unwrap();
    assert!(outcome(&got) == want, "the archive reduces to other bits");
}
