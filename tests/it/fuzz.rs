//! Property and fuzz tests of every decoder and reader, on stable Rust with
//! `proptest`: Net F/T RDT records and READCALINFO replies, gauge frames and
//! gauge text, tunnel text, ati-ascii, the line splitter and the byte-stream
//! decoders, the run CSVs, `run.toml`, `.cal`, `.lvm`, schedules
//! (`wtdaq-schedule/1`) and instrument URIs.
//!
//! Inputs start from valid encodings and are mutated (cut short, bytes
//! flipped, deleted, repeated, garbage and troublesome tokens such as `NaN`,
//! `1e999`, separators and line ends inserted) or are arbitrary bytes. Every
//! target checks that nothing panics and that an error names its place (the
//! file, line, field or what the bytes should have been); the last test
//! checks that large hostile inputs are read in time linear in their size.
//!
//! Cases per target: 64 by default (the whole file runs in seconds);
//! `PROPTEST_CASES=N cargo test --test it fuzz::` runs N per target.

use std::io::Write;
use std::path::Path;
use std::time::{Duration, Instant};
use wtdaq::record::EventKind;

use proptest::prelude::*;
use proptest::test_runner::Config as ProptestConfig;
use wtdaq::acquire::Uri;
use wtdaq::acquire::pipeline_parts::{
    AtiAsciiDecoder, Decoder, GaugeFrameDecoder, GaugeTextDecoder, TunnelTextDecoder,
};
use wtdaq::acquire::pipeline_parts::{Note, Reading};
use wtdaq::calibration::Calibration;
use wtdaq::import::lvm::LvmReader;
use wtdaq::plan::Schedule;
use wtdaq::protocol::lines::{Line, LineSplitter, MAX_LINE};
use wtdaq::protocol::netft::{self, CalInfo, CountsPerUnit, RdtRecord};
use wtdaq::protocol::tunnel_text::{self, TunnelLine};
use wtdaq::protocol::{ati_ascii, gauge};
use wtdaq::record::{
    LoadcellReader, LoadcellSample, LoadcellUnits, RunKind, RunMeta, RunWriter, TunnelReader, TunnelSample,
    WriterOptions, read_events,
};
use wtdaq::units::{ForceUnit, TorqueUnit};

fn config() -> ProptestConfig {
    let mut c = ProptestConfig::default(); // reads PROPTEST_CASES
    if std::env::var_os("PROPTEST_CASES").is_none() {
        c.cases = 64;
    }
    // No regression files written into the repository.
    c.failure_persistence = None;
    c
}

// ------------------------------------------------------------ mutations

/// Tokens that have broken parsers before.
const TOKENS: &[&str] = &[
    "NaN",
    "nan",
    "inf",
    "-inf",
    "Inf",
    "1e999",
    "-1e308",
    "1e308",
    "0",
    "-0",
    "-",
    "+",
    ".",
    ",",
    ";",
    "\t",
    "\n",
    "\r\n",
    "\r",
    "*",
    "*FF",
    "=",
    "&",
    "?",
    "<",
    ">",
    "\"",
    "'",
    "/>",
    "<!--",
    "]]>",
    "[",
    "]",
    "#",
    "\u{feff}",
    "é",
    "\u{0}",
    "0x",
    "99999999999999999999",
    "***End_of_Header***",
    "X_Value",
    "Comment",
    "\u{A5}\u{5A}",
];

#[derive(Debug, Clone)]
enum Mutation {
    Truncate(usize),
    Flip(usize, u8),
    Insert(usize, Vec<u8>),
    Token(usize, usize),
    Delete(usize, usize),
    Repeat(usize, usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        any::<usize>().prop_map(Mutation::Truncate),
        (any::<usize>(), 1u8..).prop_map(|(i, b)| Mutation::Flip(i, b)),
        (any::<usize>(), prop::collection::vec(any::<u8>(), 1..24)).prop_map(|(i, v)| Mutation::Insert(i, v)),
        (any::<usize>(), 0..TOKENS.len()).prop_map(|(i, t)| Mutation::Token(i, t)),
        (any::<usize>(), 1usize..80).prop_map(|(i, n)| Mutation::Delete(i, n)),
        (any::<usize>(), 1usize..80).prop_map(|(i, n)| Mutation::Repeat(i, n)),
    ]
}

fn apply(base: &[u8], ms: &[Mutation]) -> Vec<u8> {
    let mut v = base.to_vec();
    for m in ms {
        let at = |i: usize, v: &Vec<u8>| if v.is_empty() { 0 } else { i % (v.len() + 1) };
        match m {
            Mutation::Truncate(i) => {
                let k = at(*i, &v);
                v.truncate(k);
            }
            Mutation::Flip(i, b) if !v.is_empty() => {
                let k = i % v.len();
                v[k] ^= b;
            }
            Mutation::Flip(..) => {}
            Mutation::Insert(i, bytes) => {
                let k = at(*i, &v);
                v.splice(k..k, bytes.iter().copied());
            }
            Mutation::Token(i, t) => {
                let k = at(*i, &v);
                v.splice(k..k, TOKENS[*t].bytes());
            }
            Mutation::Delete(i, n) => {
                let k = at(*i, &v);
                let e = (k + n).min(v.len());
                v.drain(k..e);
            }
            Mutation::Repeat(i, n) => {
                let k = at(*i, &v);
                let e = (k + n).min(v.len());
                let piece: Vec<u8> = v[k..e].to_vec();
                v.splice(e..e, piece);
            }
        }
    }
    v
}

/// `base` mutated 1 to 6 times, or (one case in eight) arbitrary bytes.
fn mutated(base: Vec<u8>) -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        7 => prop::collection::vec(mutation(), 1..7).prop_map(move |ms| apply(&base, &ms)),
        1 => prop::collection::vec(any::<u8>(), 0..512),
    ]
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// An error message is a sentence about the input, not a dump, and short.
fn sentence(e: &str) -> bool {
    !e.is_empty() && !e.contains("Utf8 {") && !e.contains("Error {") && !e.contains("Some(")
}

// ------------------------------------------------------------ valid encodings

fn rdt_valid() -> Vec<u8> {
    (0..4u32)
        .flat_map(|k| {
            RdtRecord { rdt_sequence: k, ft_sequence: 1000 + k, status: 0, counts: [1, -2, 3, -4, 5, -6] }
                .encode()
        })
        .collect()
}

fn calinfo_valid() -> Vec<u8> {
    netft::encode_calinfo(&CalInfo {
        counts: CountsPerUnit { cpf: 1e6, cpt: 1e6, force_unit: ForceUnit::N, torque_unit: TorqueUnit::Nm },
        scale: [1, 2, 3, 4, 5, 6],
    })
    .to_vec()
}

fn frames_valid() -> Vec<u8> {
    let mut b = Vec::new();
    for f in 0..4u32 {
        let c = if f % 2 == 0 { 6 } else { 7 };
        let v: Vec<f32> = (0..c * 3).map(|i| (f * 100 + i) as f32 * 0.01).collect();
        b.extend(gauge::encode_frame(f * 3, c as u8, &v));
    }
    b
}

fn tunnel_valid() -> Vec<u8> {
    (0..5u64)
        .map(|s| {
            tunnel_text::format_line(&TunnelLine {
                seq: s,
                q_pa: 100.0 + s as f64,
                t_k: 295.0,
                rho_kgm3: 1.19,
                v_ms: 13.0,
            })
        })
        .collect::<String>()
        .into_bytes()
}

fn gauge_text_valid() -> Vec<u8> {
    b"1,0.1,-0.2,0.3,0.4,0.5,0.6\r\n2,0.1,-0.2,0.3,0.4,0.5,0.6,1.25\r\n3, 0, 0, 0, 0, 0, 0\n".to_vec()
}

fn ati_valid() -> Vec<u8> {
    b"0, 1000, -2000, 3000, 4, 5, -6\r\n0x8001,0,0,0,0,0,0\r\n0,1,2,3,4,5,6\r\n".to_vec()
}

const CAL: &str = r#"<?xml version="1.0" encoding="utf-8"?>
<FTSensor Serial="FZ1" BodyStyle="Gamma" Family="DAQ" NumGages="6" CalFileVersion="1.0">
  <Calibration PartNumber="SI-65-5" CalDate="1/1/2020" ForceUnits="lbf" TorqueUnits="lbf-in" DistUnits="in" AngleUnits="degrees">
    <BasicTransform Dx="0" Dy="0" Dz="0.5" Rx="0" Ry="0" Rz="15"/>
    <Axis Name="Fx" values="1 0.1 0 0 0 0" max="65" scale="2"/>
    <Axis Name="Fy" values="0 1 0 0 0 0" max="65" scale="2"/>
    <Axis Name="Fz" values="0 0 1 0 0 0" max="200" scale="1"/>
    <Axis Name="Tx" values="0 0 0 1 0 0" max="45" scale="1"/>
    <Axis Name="Ty" values="0 0 0 0 1 0" max="45" scale="1"/>
    <Axis Name="Tz" values="0 0 0 0 0 1" max="45" scale="1"/>
    <BiasSlope values="0.01 -0.02 0.005 0 0.015 -0.01"/>
    <GainSlope values="0.002 0.001 -0.003 0.004 0 0.002"/>
    <Thermistor value="1.25"/>
  </Calibration>
</FTSensor>
"#;

const LVM: &str = "LabVIEW Measurement\t\nWriter_Version\t2\nReader_Version\t2\nSeparator\tTab\n\
Decimal_Separator\t.\nMulti_Headings\tYes\nX_Columns\tMulti\nTime_Pref\tRelative\nDate\t2019/03/14\n\
Time\t10:02:00.5\n***End_of_Header***\t\n\t\nChannels\t2\t\t\t\nSamples\t3\t\t3\t\n\
Date\t2019/03/14\t\t2019/03/14\t\nTime\t10:02:00.5\t\t10:02:00.5\t\nY_Unit_Label\tV\t\tg\t\n\
X_Dimension\tTime\t\tTime\t\nX0\t1.0000000000000000E+0\t\t2.0000000000000000E+0\t\n\
Delta_X\t0.500000\t\t0.250000\t\n***End_of_Header***\t\t\t\t\t\n\
X_Value\tVoltage\tX_Value\tAcceleration\tComment\n1.000000\t0.1\t2.000000\t-9.81\tstart\n\
1.500000\t0.2\t2.250000\t-9.80\n2.000000\t0.3\t2.500000\t-9.79\n\n***Start_Special***\nx\n***End_Special***\n\
\t0.4\t\t-9.7\n";

const SCHEDULE: &str = "format = \"wtdaq-schedule/1\"\nwind_off_s = 10.0\ntransition_s = 5.0\n\n\
[[setpoint]]\nq_pa = 57.5\nhold_s = 30.0\nq_psf = 1.2\nv_ms = 9.8\n\n[[setpoint]]\nq_pa = 641.6\nhold_s = 30.0\n";

const URIS: &[&str] = &[
    "tcp://127.0.0.1:5000?format=gauge-frames&cal=calibration/x.cal&rate=2000&bias=start",
    "serial:///dev/ttyUSB0?baud=115200&format=ati-ascii&cpf=1000000&cpt=1000000&force_unit=lbf",
    "netft://192.168.1.1:49152?mode=buffered&calport=49151&bias=start",
    "replay:runs/demo/sphere-a0?speed=max",
    "tcp://localhost:7000?format=tunnel-text&window=256",
    "sim:?speed=20",
];

/// A small valid run written by the run writer: (run.toml, loadcell.csv, tunnel.csv, events.csv).
fn run_files() -> [Vec<u8>; 4] {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("fz-a0");
    let mut meta = RunMeta::new("fz-a0".parse().unwrap(), RunKind::Model, "sphere");
    meta.diameter_m = Some(0.08);
    let opts = WriterOptions { units: LoadcellUnits::Si, status: true, gauges: true };
    let mut w = RunWriter::create(&run, &meta, opts).unwrap();
    for k in 0..6u64 {
        let t_s = k as f64 * 1e-3;
        w.loadcell(&LoadcellSample {
            t_s,
            seq: k,
            ft: [0.1 * k as f64, 1.0, -2.0, 0.01, 0.02, 0.03],
            status: Some(0),
            gauges_v: Some([0.1, 0.2, 0.3, 0.4, 0.5, 0.6]),
        })
        .unwrap();
        w.tunnel(&TunnelSample { t_s, seq: Some(k), q_pa: 95.8, t_k: 295.0, rho_kgm3: 1.19, v_ms: 12.7 })
            .unwrap();
    }
    w.event(0.0, &EventKind::Start, "fuzz").unwrap();
    w.event(0.002, &EventKind::Mark, "start hold, with \"quotes\"").unwrap();
    w.finish().unwrap();
    ["run.toml", "loadcell.csv", "tunnel.csv", "events.csv"].map(|f| std::fs::read(run.join(f)).unwrap())
}

/// Write `bytes` as `name` in a fresh run folder beside the other valid files.
fn run_with(name: &str, bytes: &[u8]) -> (tempfile::TempDir, std::path::PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("fz-a0");
    std::fs::create_dir(&run).unwrap();
    let files = run_files_cached();
    for (n, b) in ["run.toml", "loadcell.csv", "tunnel.csv", "events.csv"].iter().zip(files.iter()) {
        std::fs::write(run.join(n), if *n == name { bytes } else { b }).unwrap();
    }
    (dir, run)
}

fn run_files_cached() -> &'static [Vec<u8>; 4] {
    static FILES: std::sync::OnceLock<[Vec<u8>; 4]> = std::sync::OnceLock::new();
    FILES.get_or_init(run_files)
}

fn feed_chunked(d: &mut impl Decoder, bytes: &[u8], chunk: usize) -> (Vec<Reading>, Vec<Note>) {
    let (mut out, mut notes) = (Vec::new(), Vec::new());
    for c in bytes.chunks(chunk.max(1)) {
        d.feed(c, &mut out, &mut notes);
    }
    (out, notes)
}

fn note_text(n: &Note) -> String {
    match n {
        Note::BadLine(s) | Note::Crc(s) | Note::BadRecord(s) | Note::Info(s) | Note::Error(s) => s.clone(),
        Note::Status(w) => format!("{w}"),
    }
}

// ------------------------------------------------------------ the targets

proptest! {
    #![proptest_config(config())]

    #[test]
    fn netft_rdt_datagrams(b in mutated(rdt_valid())) {
        match netft::decode_datagram(&b).map_err(|e| e.to_string()) {
            Ok(records) => prop_assert_eq!(records.count(), b.len() / netft::RECORD),
            Err(e) => prop_assert!(e.contains("36-byte records") && e.contains(&b.len().to_string()), "{}", e),
        }
        if let Err(e) = netft::decode_request(&b).map_err(|e| e.to_string()) {
            prop_assert!(e.contains("RDT request"), "{}", e);
        }
    }

    #[test]
    fn netft_readcalinfo_replies(b in mutated(calinfo_valid())) {
        match netft::decode_calinfo(&b).map_err(|e| e.to_string()) {
            Ok(ci) => prop_assert!(ci.counts.cpf > 0.0 && ci.counts.cpt > 0.0),
            Err(e) => prop_assert!(e.contains("READCALINFO") && sentence(&e), "{}", e),
        }
    }

    #[test]
    fn gauge_frames_any_corruption_any_chunking(b in mutated(frames_valid()), chunk in 1usize..300) {
        // Chunking never changes what is decoded, and every sample has 6 or 7 channels.
        let decode = |chunk: usize| {
            let mut d = gauge::FrameDecoder::new();
            let mut got = Vec::new();
            let mut errors = 0u64;
            for c in b.chunks(chunk) {
                d.feed(c, &mut |s, v| got.push((s, v.iter().map(|x| x.to_bits()).collect::<Vec<_>>())), &mut |_| errors += 1);
            }
            (got, errors, d.stats)
        };
        let (whole, _, stats) = decode(b.len().max(1));
        let (chunked, _, _) = decode(chunk);
        prop_assert_eq!(&whole, &chunked);
        prop_assert!(whole.iter().all(|(_, v)| v.len() == 6 || v.len() == 7));
        prop_assert!(stats.skipped_bytes <= b.len() as u64);
        // Through the stream decoder too (sequence unwrapping, notes).
        let (_, notes) = feed_chunked(&mut GaugeFrameDecoder::default(), &b, chunk);
        prop_assert!(notes.iter().all(|n| note_text(n).len() < 200));
    }

    #[test]
    fn gauge_text_lines(b in mutated(gauge_text_valid())) {
        for line in text(&b).lines() {
            match gauge::parse_text(line).map_err(|e| e.to_string()) {
                Ok(g) => prop_assert!(g.gauges_v.iter().all(|v| v.is_finite())),
                Err(e) => prop_assert!(
                    (e.contains("field `") || e.contains("unexpected field")) && e.len() < 300,
                    "{}", e
                ),
            }
        }
    }

    #[test]
    fn tunnel_text_lines(b in mutated(tunnel_valid())) {
        for line in text(&b).lines() {
            match tunnel_text::parse_line(line).map_err(|e| e.to_string()) {
                Ok(t) => prop_assert!(
                    [t.q_pa, t.t_k, t.rho_kgm3, t.v_ms].iter().all(|v| v.is_finite()) && t.t_k > 0.0 && t.rho_kgm3 > 0.0
                ),
                Err(e) => prop_assert!(
                    (e.contains("field `") || e.contains("checksum") || e.contains("unexpected field")) && e.len() < 300,
                    "{}", e
                ),
            }
        }
    }

    #[test]
    fn ati_ascii_lines(b in mutated(ati_valid())) {
        for line in text(&b).lines() {
            if let Err(e) = ati_ascii::parse_line(line).map_err(|e| e.to_string()) {
                prop_assert!((e.contains("field `") || e.contains("unexpected field")) && e.len() < 300, "{}", e);
            }
        }
    }

    #[test]
    fn line_splitter_is_chunking_invariant_and_capped(
        b in prop_oneof![
            mutated([tunnel_valid(), vec![b'x'; MAX_LINE + 5], b"\n".to_vec()].concat()),
            prop::collection::vec(prop_oneof![Just(b'\n'), Just(b'\r'), any::<u8>()], 0..4000),
        ],
        chunk in 1usize..700,
    ) {
        let split = |chunk: usize| {
            let mut s = LineSplitter::new();
            let mut out = Vec::new();
            for c in b.chunks(chunk) {
                s.feed(c, &mut |l| out.push(match l {
                    Line::Text(t) => Ok(t.to_vec()),
                    Line::TooLong(n) => Err(n),
                }));
            }
            out
        };
        let whole = split(b.len().max(1));
        prop_assert_eq!(&whole, &split(chunk));
        prop_assert!(whole.iter().all(|l| l.as_ref().map_or(true, |t| t.len() <= MAX_LINE)));
    }

    #[test]
    fn byte_stream_decoders_never_copy_garbage_whole(
        b in mutated([tunnel_valid(), gauge_text_valid(), ati_valid(), vec![b'z'; 3000], b"\r\n".to_vec()].concat()),
        chunk in 1usize..500,
    ) {
        let cpu = CountsPerUnit { cpf: 1e6, cpt: 1e6, force_unit: ForceUnit::N, torque_unit: TorqueUnit::Nm };
        let mut decoders: Vec<Box<dyn Decoder>> = vec![
            Box::new(TunnelTextDecoder::default()),
            Box::new(GaugeTextDecoder::default()),
            Box::new(AtiAsciiDecoder::new(cpu)),
        ];
        for d in decoders.iter_mut() {
            let (out, notes) = feed_chunked(d, &b, chunk);
            for n in &notes {
                let t = note_text(n);
                prop_assert!(t.len() < 400, "a note copies {} bytes of input", t.len());
            }
            for r in &out {
                let finite = match r {
                    Reading::Ft { ft_si, .. } => ft_si.iter().all(|v| v.is_finite()),
                    Reading::Gauge(g) => g.gauges_v.iter().all(|v| v.is_finite()),
                    Reading::Tunnel(t) => [t.q_pa, t.t_k, t.rho_kgm3, t.v_ms].iter().all(|v| v.is_finite()),
                };
                prop_assert!(finite, "{:?}", r);
            }
        }
    }

    #[test]
    fn run_csvs(which in 1usize..4, b in prop_oneof![
        mutated(run_files_cached()[1].clone()),
        mutated(run_files_cached()[2].clone()),
        mutated(run_files_cached()[3].clone()),
    ]) {
        let name = ["run.toml", "loadcell.csv", "tunnel.csv", "events.csv"][which];
        let (_dir, run) = run_with(name, &b);
        let path = run.join(name);
        let e = match which {
            1 => LoadcellReader::open(&path).and_then(|mut r| {
                while let Some(s) = r.next_sample()? {
                    assert!(s.t_s.is_finite() && s.ft.iter().all(|v| v.is_finite()), "{s:?}");
                }
                Ok(())
            }),
            2 => TunnelReader::open(&path).and_then(|mut r| {
                while r.next_sample()?.is_some() {}
                Ok(())
            }),
            _ => read_events(&path).map(|_| ()),
        };
        if let Err(e) = e {
            // The file and line are named; that the message is also a
            // sentence (not the csv crate's Utf8 dump) is checked on the
            // reduction side.
            let e = e.to_string();
            prop_assert!(e.contains(name) && e.contains("line"), "{}", e);
        }
    }

    #[test]
    fn run_toml(b in mutated(run_files_cached()[0].clone())) {
        let (_dir, run) = run_with("run.toml", &b);
        if let Err(e) = RunMeta::load(&run) {
            let e = e.to_string();
            prop_assert!(e.contains("run.toml") && sentence(&e), "{}", e);
        }
    }

    #[test]
    fn cal_files(b in mutated(CAL.as_bytes().to_vec())) {
        match Calibration::parse(&text(&b), "fuzz.cal") {
            Ok(c) => prop_assert!(c.matrix_si().iter().all(|v| v.is_finite())),
            Err(e) => {
                let e = e.to_string();
                prop_assert!(e.starts_with("fuzz.cal: ") && sentence(&e), "{}", e);
            }
        }
    }

    #[test]
    fn lvm_files(b in mutated(LVM.as_bytes().to_vec())) {
        let r = (|| {
            let mut r = LvmReader::new(&b[..], "fuzz.lvm")?;
            while r.next_segment()?.is_some() {
                while let Some(row) = r.next_row()? {
                    assert!(row.line >= 1);
                }
            }
            Ok::<_, wtdaq::import::lvm::LvmError>(())
        })();
        if let Err(e) = r {
            let e = e.to_string();
            prop_assert!(e.starts_with("fuzz.lvm: line ") && sentence(&e), "{}", e);
        }
    }

    #[test]
    fn schedules(b in mutated(SCHEDULE.as_bytes().to_vec())) {
        match Schedule::parse(&text(&b), Path::new("fuzz.toml")) {
            Ok(s) => prop_assert!(
                s.setpoints.iter().all(|p| p.q_pa.is_finite() && p.q_pa > 0.0 && p.hold_s.is_finite())
                    && s.wind_off_s.is_finite() && s.transition_s.is_finite()
            ),
            Err(e) => {
                let e = e.to_string();
                prop_assert!(e.starts_with("fuzz.toml") && sentence(&e), "{}", e);
            }
        }
    }

    #[test]
    fn instrument_uris(i in 0..URIS.len(), b in prop::collection::vec(mutation(), 0..5), raw in ".{0,80}") {
        for s in [text(&apply(URIS[i].as_bytes(), &b)), raw] {
            match Uri::parse(&s).map_err(|e| e.to_string()) {
                Ok(u) => { let _ = u.to_string(); }
                Err(e) => prop_assert!(e.starts_with("instrument address `") && sentence(&e), "{}", e),
            }
        }
    }
}

// ------------------------------------------------------------ linear time

/// Runs `f` on `input` and fails if it takes longer than `limit`: a
/// quadratic reader takes minutes on these sizes, a linear one milliseconds.
fn within(what: &str, limit: Duration, f: impl FnOnce()) {
    let t = Instant::now();
    f();
    let took = t.elapsed();
    eprintln!("{what}: {took:?}");
    assert!(took < limit, "{what} took {took:?} (limit {limit:?}): not linear in its input");
}

#[test]
fn every_reader_is_linear_in_its_input() {
    const MB: usize = 1 << 20;
    let limit = Duration::from_secs(5);
    // Text decoders: 4 MB without a line end, and 4 MB of one-byte lines.
    for bytes in [[vec![b'7'; 4 * MB], b"\n".to_vec()].concat(), b"1,\n".repeat(MB / 3)] {
        within("tunnel-text decoder", limit, || {
            let (_, notes) = feed_chunked(&mut TunnelTextDecoder::default(), &bytes, 65536);
            assert!(!notes.is_empty());
        });
    }
    // Gauge frames: 4 MB of false syncs with impossible headers.
    let storm = [0xA5u8, 0x5A, 9, 6].repeat(MB);
    within("gauge frame decoder", limit, || {
        let mut d = gauge::FrameDecoder::new();
        for c in storm.chunks(4096) {
            d.feed(c, &mut |_, _| {}, &mut |_| {});
        }
        assert!(d.stats.bad_headers > 0);
    });
    // .cal: 2 MB of empty elements, and elements nested 100,000 deep.
    let mut cal = String::from("<FTSensor>");
    cal.push_str(&"<x/>".repeat(MB / 2));
    cal.push_str("</FTSensor>");
    within(".cal, empty elements", limit, || {
        let e = Calibration::parse(&cal, "big.cal").unwrap_err().to_string();
        assert!(e.contains("no <Calibration>"), "{e}");
    });
    let deep = format!("<FTSensor>{}", "<a>".repeat(100_000));
    within(".cal, deep nesting", limit, || {
        let e = Calibration::parse(&deep, "deep.cal").unwrap_err().to_string();
        assert!(e.contains("truncated"), "{e}");
    });
    // .lvm: 4 MB of rows.
    let rows_at = LVM.find("1.000000\t0.1").unwrap();
    let lvm = format!("{}{}", &LVM[..rows_at], "1.000000\t0.1\t2.000000\t-9.81\n".repeat(4 * MB / 30));
    within(".lvm rows", limit, || {
        let mut r = LvmReader::new(lvm.as_bytes(), "big.lvm").unwrap();
        r.next_segment().unwrap();
        let mut n = 0;
        while r.next_row().unwrap().is_some() {
            n += 1;
        }
        assert!(n > 100_000);
    });
    // Run CSVs: 4 MB of rows, and one 4 MB field.
    let lc = &run_files_cached()[1];
    let header_end = lc.iter().position(|&b| b == b'\n').unwrap() + 1;
    let row_end = header_end + lc[header_end..].iter().position(|&b| b == b'\n').unwrap() + 1;
    let row = &lc[header_end..row_end];
    let mut big = lc[..header_end].to_vec();
    let rows = 4 * MB / row.len();
    for k in 0..rows {
        // Same row, increasing seq and t_s.
        let r = text(row);
        let mut cells: Vec<String> = r.trim_end().split(',').map(str::to_owned).collect();
        cells[0] = format!("{:.6}", k as f64 * 1e-3);
        cells[1] = k.to_string();
        writeln!(big, "{}", cells.join(",")).unwrap();
    }
    let (_d, run) = run_with("loadcell.csv", &big);
    within("loadcell.csv rows", limit, || {
        let mut r = LoadcellReader::open(&run.join("loadcell.csv")).unwrap();
        let mut n = 0;
        while r.next_sample().unwrap().is_some() {
            n += 1;
        }
        assert_eq!(n, rows);
    });
    let mut one_field = lc[..header_end].to_vec();
    one_field.extend(vec![b'1'; 4 * MB]);
    one_field.push(b'\n');
    let (_d2, run2) = run_with("loadcell.csv", &one_field);
    within("loadcell.csv, one huge field", limit, || {
        let e =
            LoadcellReader::open(&run2.join("loadcell.csv")).and_then(|mut r| r.next_sample().map(|_| ()));
        assert!(e.is_err());
    });
    // run.toml and schedules: a long array, and deep nesting (refused, not a stack overflow).
    let long = format!("format = \"wtdaq-schedule/1\"\nx = [{}0]\n", "0,".repeat(MB / 2));
    within("schedule, long array", limit, || {
        assert!(Schedule::parse(&long, Path::new("long.toml")).is_err());
    });
    let nested = format!("format = \"wtdaq-schedule/1\"\nx = {}\n", "[".repeat(10_000));
    within("schedule, deep nesting", limit, || {
        let e = Schedule::parse(&nested, Path::new("nested.toml")).unwrap_err().to_string();
        assert!(e.starts_with("nested.toml"), "{e}");
    });
    // URIs: 1 MB of parameters.
    let mut uri = String::from("tcp://127.0.0.1:1?format=tunnel-text");
    for k in 0..MB / 8 {
        uri.push_str(&format!("&p{k}=1"));
    }
    within("instrument URI", limit, || {
        let e = Uri::parse(&uri).unwrap_err().to_string();
        assert!(e.len() < 400 && e.contains("does not apply here"), "{}", &e[..e.len().min(400)]);
    });
}
