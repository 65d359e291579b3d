//! The synthetic ATI calibration file of the virtual load cell.
//!
//! The gauge streams (docs/contracts.md §2.3) carry raw volts; the receiver turns them
//! into forces with an ATI `.cal` file (§4). For the simulator to exercise that
//! path, the file must hold exactly the matrix the simulator inverts to make
//! its volts ([`super::loadcell::SimCal`]). This module writes it, in ATI's
//! version-1.0 layout (six `Axis` rows of `values`, `max`, `scale`; a zero
//! `BasicTransform`, so the tool transform is the identity). The committed
//! copy, `calibration/sim-gamma-si-130-10.cal`, is this function's output;
//! a test keeps the two equal.

use quick_xml::Writer;
use quick_xml::events::{BytesDecl, BytesEnd, BytesStart, BytesText, Event};

use super::loadcell::{RANGE, SimCal};

/// The `values` attribute of one axis row, ATI style: five decimals, padded.
fn values_attr(row: &[f64; 6]) -> String {
    let mut s = String::from(" ");
    for v in row {
        s.push_str(&format!("{v:>9.5} "));
    }
    s
}

/// The synthetic `.cal` file's text.
pub fn sim_cal_xml() -> String {
    let mut w = Writer::new_with_indent(Vec::new(), b'\t', 1);
    let io = |r: std::io::Result<()>| r.expect("writing XML to memory cannot fail");
    io(w.write_event(Event::Decl(BytesDecl::new("1.0", Some("utf-8"), None))));
    io(w.write_event(Event::Comment(BytesText::from_escaped(
        " Synthetic calibration of the wtdaq virtual Gamma (SI-130-10-like), written by `wtdaq sim`. \
         Not a real sensor: see docs/sim.md. ",
    ))));
    let sensor = BytesStart::new("FTSensor").with_attributes([
        ("Serial", SimCal::SERIAL),
        ("BodyStyle", "Gamma"),
        ("Family", "DAQ"),
        ("NumGages", "6"),
        ("CalFileVersion", "1.0"),
    ]);
    io(w.write_event(Event::Start(sensor)));
    let cal = BytesStart::new("Calibration").with_attributes([
        ("PartNumber", "SI-130-10"),
        ("CalDate", "12/13/2026"),
        ("ForceUnits", "N"),
        ("TorqueUnits", "N-m"),
        ("DistUnits", "m"),
        ("OutputMode", "Ground Referenced Differential"),
        ("OutputRange", "20"),
        ("HWTempComp", "True"),
        ("GainMultiplier", "1"),
        ("CableLossDetection", "False"),
        ("OutputBipolar", "True"),
    ]);
    io(w.write_event(Event::Start(cal)));
    for i in 0..6 {
        let values = values_attr(&SimCal::VALUES[i]);
        let max = format!("{}", RANGE[i]);
        let scale = format!("{}", SimCal::SCALE[i]);
        let axis = BytesStart::new("Axis").with_attributes([
            ("Name", SimCal::AXES[i]),
            ("values", values.as_str()),
            ("max", max.as_str()),
            ("scale", scale.as_str()),
        ]);
        io(w.write_event(Event::Empty(axis)));
    }
    let bt = BytesStart::new("BasicTransform").with_attributes([
        ("Dx", "0"),
        ("Dy", "0"),
        ("Dz", "0"),
        ("Rx", "0"),
        ("Ry", "0"),
        ("Rz", "0"),
    ]);
    io(w.write_event(Event::Empty(bt)));
    io(w.write_event(Event::End(BytesEnd::new("Calibration"))));
    io(w.write_event(Event::End(BytesEnd::new("FTSensor"))));
    let mut s = String::from_utf8(w.into_inner()).expect("the writer wrote UTF-8");
    s.push('\n');
    s
}

/// Write the synthetic file to `path`.
///
/// Several rigs (the demo records two runs at a time) may write the same path
/// while an acquisition daemon reads it, so the file is never rewritten in
/// place: a file that already holds this text is left alone, and otherwise
/// the text goes to a temporary file beside it that is renamed over it, which
/// a reader sees as either the old file or the new one, whole.
pub fn write_sim_cal(path: &std::path::Path) -> std::io::Result<()> {
    let xml = sim_cal_xml();
    if std::fs::read(path).is_ok_and(|old| old == xml.as_bytes()) {
        return Ok(());
    }
    static N: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(format!(".{}-{n}.tmp", std::process::id()));
    let tmp = std::path::PathBuf::from(tmp);
    std::fs::write(&tmp, &xml)?;
    std::fs::rename(&tmp, path).inspect_err(|_| {
        let _ = std::fs::remove_file(&tmp);
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn concurrent_writers_never_show_a_reader_a_partial_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("sim.cal");
        std::fs::write(&p, "stale").unwrap();
        let xml = sim_cal_xml();
        std::thread::scope(|s| {
            for _ in 0..4 {
                s.spawn(|| {
                    for _ in 0..25 {
                        write_sim_cal(&p).unwrap();
                    }
                });
            }
            s.spawn(|| {
                for _ in 0..200 {
                    let got = std::fs::read_to_string(&p).unwrap();
                    assert!(
                        got == "stale" || got == xml,
                        "a reader saw a partial file ({} bytes)",
                        got.len()
                    );
                }
            });
        });
        assert_eq!(std::fs::read_to_string(&p).unwrap(), xml);
        let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
        assert_eq!(left.len(), 1, "no temporary file is left behind");
    }

    #[test]
    fn committed_file_is_what_the_generator_writes() {
        let committed = include_str!("../../calibration/sim-gamma-si-130-10.cal");
        assert_eq!(
            committed,
            sim_cal_xml(),
            "regenerate with `wtdaq sim --write-cal calibration/sim-gamma-si-130-10.cal`"
        );
    }

    #[test]
    fn file_read_by_wtdaq_calibration_gives_the_simulators_matrix() {
        let cal = crate::calibration::Calibration::parse(&sim_cal_xml(), "sim.cal").unwrap();
        let m = SimCal::matrix();
        for i in 0..6 {
            for j in 0..6 {
                let (got, want) = (cal.matrix_si()[(i, j)], m[(i, j)]);
                assert!((got - want).abs() <= 1e-12 * want.abs().max(1.0), "row {i} col {j}: {got}");
            }
        }
        assert_eq!(cal.max_si(), RANGE);
    }
}
