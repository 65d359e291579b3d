//! Instrument addresses end to end: a percent-encoded `cal=` path reaches the
//! file it names, and malformed addresses are refused before anything is
//! recorded, naming the parameter and what was expected.

use std::time::Duration;

use crate::support::acquire::*;
use wtdaq::acquire::acquire;
use wtdaq::calibration::Calibration;

/// A path holding a space and an `&`, written percent-encoded in the address,
/// is the calibration recorded from: its rows are calibrated with it and the
/// run keeps a copy with the original's path and sha256.
#[test]
fn a_cal_path_with_a_space_and_an_ampersand_is_recorded_from() {
    let dir = tempfile::tempdir().unwrap();
    let cal_dir = dir.path().join("my cals");
    std::fs::create_dir(&cal_dir).unwrap();
    let cal_path = cal_dir.join("a&b.cal");
    std::fs::copy(FT11712, &cal_path).unwrap();
    let cal = Calibration::load(&cal_path).unwrap();
    let bias = [0.1; 6];
    let (a, h) = gauge_frame_peer(&cal, bias, Duration::from_millis(900));
    let (lines, _) = tunnel_lines(800, &[]);
    let (taddr, tt) = tunnel_peer(lines, Duration::from_millis(900));
    let encoded = cal_path.to_str().unwrap().replace('%', "%25").replace(' ', "%20").replace('&', "%26");
    assert!(encoded.contains("my%20cals/a%26b.cal"), "{encoded}");
    let lc = format!("tcp://{a}?format=gauge-frames&cal={encoded}&bias=start&rate=1000");
    let out = dir.path().join("c").join("sphere-a0");
    runtime()
        .block_on(acquire(config(&lc, &format!("tcp://{taddr}?format=tunnel-text"), &out, 0.6), None))
        .unwrap();
    h.join().unwrap();
    tt.join().unwrap();

    let (rows, r) = read_loadcell(&out);
    assert!(r.has_gauges());
    assert_eq!(rows.len(), 1000, "{:#?}", events(&out));
    // Loads come back through the calibration (bias taken on the wind-off start).
    for s in rows.iter().filter(|s| s.seq >= 600) {
        let want = load_at(s.seq, 500);
        for i in 0..6 {
            assert!(
                (s.ft[i] - want[i]).abs() < 1e-2 * (1.0 + want[i].abs()),
                "seq {}: {:?} vs {want:?}",
                s.seq,
                s.ft
            );
        }
    }
    let meta: toml::Table = std::fs::read_to_string(out.join("run.toml")).unwrap().parse().unwrap();
    assert_eq!(meta["calibration_source"].as_str(), Some(cal_path.to_str().unwrap()));
    let sha: String = wtdaq::digest::sha256_hex(&std::fs::read(&cal_path).unwrap());
    assert_eq!(meta["calibration_sha256"].as_str(), Some(sha.as_str()));
    assert_eq!(std::fs::read(out.join("calibration.cal")).unwrap(), std::fs::read(&cal_path).unwrap());
}

/// Malformed addresses: refused by `wtdaq acquire` before anything is
/// written, the message naming the parameter and what it expects.
#[test]
fn malformed_addresses_name_the_parameter_and_what_was_expected() {
    let dir = tempfile::tempdir().unwrap();
    let tunnel = "tcp://127.0.0.1:9?format=tunnel-text";
    for (lc, want) in [
        (
            "tcp://127.0.0.1:9?format=gauge-frames&cal=x%zz.cal",
            "parameter `cal`: `%` must start an escape of two hex digits",
        ),
        (
            "tcp://127.0.0.1:9?format=gauge-frames&cal=x.cal&bias=middle",
            "`bias=middle`: expected start or none",
        ),
        ("tcp://127.0.0.1:9?format=gauge-frames", "gauge streams need `cal=PATH`"),
        ("tcp://127.0.0.1:9?format=ati-ascii&cpf=1e6&cpt=-3", "`cpt=-3` must be a positive number"),
        ("tcp://127.0.0.1:9?format=ati-ascii&cpf=1&cpt=1&torque_unit=Nft", "`torque_unit`"),
        ("tcp://127.0.0.1:9?format=gauge-text&cal=x.cal&tool=1,2,3", "`tool=`"),
        (
            "tcp://127.0.0.1:9?format=gauge-text&cal=x.cal&window=10",
            "`window=10`: expected a reorder window of 64",
        ),
        ("tcp://127.0.0.1?format=gauge-text&cal=x.cal", "expected tcp://HOST:PORT"),
        ("netft://192.168.1.1?mode=burst", "`mode=burst`: expected realtime or buffered"),
        ("netft://192.168.1.1?calport=70000", "`calport=70000`: expected a TCP port"),
        ("serial:///dev/ttyUSB0?format=tunnel-text&baud=-9600", "`baud` must be a positive whole number"),
        ("replay:runs/x?speed=0", "`speed=0` must be a positive number or `max`"),
        ("tcp://127.0.0.1:9?format=gauge-text&cal=a#b.cal", "write it as `%23`"),
    ] {
        let out = dir.path().join("r");
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_wtdaq"))
            .args(["acquire", "--loadcell", lc, "--tunnel", tunnel, "--out", out.to_str().unwrap()])
            .args(["--kind", "tare", "--model", "sting", "--quiet", "--live", "off"])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{lc}: accepted");
        assert!(err.contains("--loadcell") && err.contains(want), "{lc}: {err}");
        assert!(!out.join("run.toml").exists(), "{lc}: a run was written");
    }
}

/// The same address spelt with and without percent-encoding of plain
/// characters names the same file.
#[test]
fn plain_characters_may_be_percent_encoded_too() {
    use wtdaq::acquire::{StreamSetup, Uri};
    let a = Uri::parse("tcp://h:1?format=gauge-text&cal=calibration/sim.cal").unwrap();
    let b = Uri::parse("tcp://h:1?format=gauge-text&cal=calibration%2Fsim%2Ecal").unwrap();
    let cal = |u: &Uri| match u.stream() {
        Some(StreamSetup::Gauge { cal, .. }) => cal.clone(),
        other => panic!("{other:?}"),
    };
    assert_eq!(cal(&a), cal(&b));
    assert_eq!(cal(&a), std::path::PathBuf::from("calibration/sim.cal"));
}
