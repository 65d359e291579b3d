//! LabVIEW files that lie about their timing or their channels, and imports
//! that would overwrite a recorded stream or shift one absurdly: each is
//! refused with its file and line (or the flag that allows it), and nothing
//! already recorded changes. The files are written here by hand.

use crate::support;
use wtdaq::import::lvm::{self, ImportOptions, Stream, parse_map};
use wtdaq::record::TunnelReader;

/// A one-segment tunnel recording: q (psf), T (°F), ρ at `dx` s per row, starting at `date time`.
fn tunnel_lvm(date: &str, time: &str, dx: &str, rows: usize) -> String {
    let mut s = format!(
        "LabVIEW Measurement\t\nWriter_Version\t2\nReader_Version\t2\nSeparator\tTab\nDecimal_Separator\t.\n\
         Multi_Headings\tYes\nX_Columns\tNo\nTime_Pref\tRelative\nDate\t{date}\nTime\t{time}\n\
         ***End_of_Header***\t\n\t\nChannels\t3\t\t\t\nSamples\t{rows}\t{rows}\t{rows}\t\n\
         Date\t{date}\t{date}\t{date}\t\nTime\t{time}\t{time}\t{time}\t\n\
         Y_Unit_Label\tpsf\tdeg F\tkg/m^3\t\nX_Dimension\tTime\tTime\tTime\t\n\
         X0\t0.0000000000000000E+0\t0.0000000000000000E+0\t0.0000000000000000E+0\t\n\
         Delta_X\t{dx}\t{dx}\t{dx}\t\n***End_of_Header***\t\t\t\t\t\nX_Value\tq\tT\trho\tComment\n"
    );
    for i in 0..rows {
        s += &format!("\t{:.6}\t72.000000\t1.190000\n", 1.0 + 0.01 * i as f64);
    }
    s
}

const MAP: &str = "q_psf=q,t_f=T,rho_kgm3=rho";

fn write(dir: &std::path::Path, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn delta_x_of_zero_negative_or_not_finite_is_refused_at_its_line() {
    let dir = tempfile::tempdir().unwrap();
    let good = tunnel_lvm("2019/03/14", "10:02:00.25", "1.000000E-2", 20);
    assert!(lvm::read_all(&write(dir.path(), "good.lvm", &good)).is_ok());
    for (i, bad) in ["0.000000E+0", "-1.000000E-2", "NaN", "Inf"].iter().enumerate() {
        let text = tunnel_lvm("2019/03/14", "10:02:00.25", bad, 20);
        let p = write(dir.path(), &format!("dx{i}.lvm"), &text);
        let e = lvm::read_all(&p).unwrap_err().to_string();
        assert!(
            e.contains(&format!("dx{i}.lvm"))
                && e.contains("line 20")
                && e.contains("`Delta_X` of channel 0"),
            "{bad}: {e}"
        );
        assert!(e.contains("positive, finite step"), "{bad}: {e}");
        // And nothing is imported: 20 rows at t_s = 0 was the old result of Delta_X 0.
        let run = dir.path().join(format!("run{i}"));
        assert!(
            lvm::import_lvm(&p, &run, &ImportOptions::new(Stream::Tunnel, parse_map(MAP).unwrap())).is_err()
        );
        assert!(!run.exists());
    }
    let text = good.replace("X0\t0.0000000000000000E+0", "X0\tNaN");
    let e = lvm::read_all(&write(dir.path(), "x0.lvm", &text)).unwrap_err().to_string();
    assert!(e.contains("line 19") && e.contains("`X0` of channel 0") && e.contains("finite"), "{e}");
}

#[test]
fn a_channels_count_that_disagrees_with_the_columns_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let good = tunnel_lvm("2019/03/14", "10:02:00.25", "1.000000E-2", 5);
    // The header says 2 channels; the heading and the rows have 3.
    let two = good.replace("Channels\t3", "Channels\t2");
    let e = lvm::read_all(&write(dir.path(), "two.lvm", &two)).unwrap_err().to_string();
    assert!(e.contains("two.lvm") && e.contains("line 22") && e.contains("`Channels` says 2"), "{e}");
    // Without a heading row the third column of numbers is caught in the first row.
    let no_heading = two.replace("X_Value\tq\tT\trho\tComment\n", "");
    let e = lvm::read_all(&write(dir.path(), "nohead.lvm", &no_heading)).unwrap_err().to_string();
    assert!(e.contains("line 22") && e.contains("column 4") && e.contains("the 2 channels"), "{e}");
    // The header says 4: the heading's Comment is not where a fourth channel's column ends.
    let four = good.replace("Channels\t3", "Channels\t4");
    let e = lvm::read_all(&write(dir.path(), "four.lvm", &four)).unwrap_err().to_string();
    assert!(e.contains("line 22") && e.contains("`Channels` says 4"), "{e}");
}

#[test]
fn an_import_never_replaces_a_recorded_stream_unless_told_to() {
    let dir = tempfile::tempdir().unwrap();
    let a = write(dir.path(), "a.lvm", &tunnel_lvm("2019/03/14", "10:02:00.25", "1.000000E-2", 30));
    let b = write(dir.path(), "b.lvm", &tunnel_lvm("2019/03/14", "10:02:00.25", "2.000000E-2", 10));
    let run = dir.path().join("sphere-a0");
    let import = |file: &std::path::Path, extra: &[&str]| {
        support::cli::cmd()
            .args(["import", "lvm"])
            .arg(file)
            .arg("--out")
            .arg(&run)
            .args(["--stream", "tunnel", "--map", MAP])
            .args(extra)
            .output()
            .unwrap()
    };
    assert!(import(&a, &[]).status.success());
    let before = std::fs::read(run.join("tunnel.csv")).unwrap();
    let toml_before = std::fs::read(run.join("run.toml")).unwrap();
    let out = import(&b, &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("tunnel.csv already exists") && err.contains("--force"),
        "{err}"
    );
    assert_eq!(std::fs::read(run.join("tunnel.csv")).unwrap(), before, "the recorded stream is untouched");
    assert_eq!(std::fs::read(run.join("run.toml")).unwrap(), toml_before);
    let out = import(&b, &["--replace"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(TunnelReader::open(&run.join("tunnel.csv")).unwrap().count(), 10);
}

#[test]
fn an_alignment_of_more_than_a_day_is_refused_unless_asked_for() {
    let dir = tempfile::tempdir().unwrap();
    let lc = write(dir.path(), "t2019.lvm", &tunnel_lvm("2019/03/14", "10:02:00.25", "1.000000E-2", 10));
    let run = dir.path().join("r");
    lvm::import_lvm(&lc, &run, &ImportOptions::new(Stream::Tunnel, parse_map(MAP).unwrap())).unwrap();
    // A "load cell" file dated 2030, as a file with a wrong clock would be.
    let map = "fx_n=q,fy_n=q,fz_n=q,tx_nm=T,ty_nm=T,tz_nm=rho";
    let late = write(dir.path(), "f2030.lvm", &tunnel_lvm("2030/06/01", "10:02:00.25", "1.000000E-2", 10));
    let mut o = ImportOptions::new(Stream::Loadcell, parse_map(map).unwrap());
    let e = lvm::import_lvm(&late, &run, &o).unwrap_err().to_string();
    assert!(e.contains("f2030.lvm") && e.contains("days") && e.contains("--allow-long-shift"), "{e}");
    assert!(!run.join("loadcell.csv").exists(), "nothing written");
    // Within a day it aligns as before.
    let near = write(dir.path(), "f-near.lvm", &tunnel_lvm("2019/03/14", "13:02:00.25", "1.000000E-2", 10));
    let s = lvm::import_lvm(&near, &run, &o).unwrap();
    assert!((s.offset_s - 3.0 * 3600.0).abs() < 1e-6, "{}", s.offset_s);
    // Asked for, the long shift is made.
    o.allow_long_shift = true;
    o.replace = true;
    let s = lvm::import_lvm(&late, &run, &o).unwrap();
    assert!(s.offset_s > 3e8, "{}", s.offset_s);
}

#[test]
fn an_endless_line_is_an_error_not_a_memory_hog() {
    let dir = tempfile::tempdir().unwrap();
    let mut text = tunnel_lvm("2019/03/14", "10:02:00.25", "1.000000E-2", 2);
    text.push_str(&"9".repeat(lvm::MAX_LINE_BYTES + 10));
    let e = lvm::read_all(&write(dir.path(), "endless.lvm", &text)).unwrap_err().to_string();
    assert!(e.contains("endless.lvm") && e.contains("line 25") && e.contains("MiB"), "{e}");
}
