//! The one writer of runs: [`RunWriter`].
//!
//! It writes `run.toml` first (so a run that dies at once still says what it
//! was), then the streams. Rows go through a buffer that the owner flushes
//! (the acquisition recorder does so at least once a second) and syncs on
//! close, so a writer killed with SIGKILL leaves whole lines up to its last
//! flush and at most one partial line, which the readers skip and report.
//! `run.toml` is replaced atomically (write, sync, rename) when it changes.
//!
//! Numbers are written to a fixed number of decimals chosen far below any
//! instrument's resolution ([`PRECISION`]): forces to 1 µN (the Net F/T's
//! count), torques to 0.1 µN·m, gauges as the f32 they are on the wire
//! (exactly), q to 0.1 mPa, temperatures
//! to 0.1 mK, density to 1 µg/m³, speed to 10 µm/s. Shortest round-trip
//! formatting would write 17–20 digits of floating-point noise per value and
//! double the size of a run for nothing.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use super::fixed::{push_fixed, push_whole};
use super::read::{LoadcellSample, TunnelSample};
use super::{EVENTS_CSV, LOADCELL_CSV, RUN_TOML, RecordError, RunMeta, TUNNEL_CSV};
use crate::units;

/// Decimals written per quantity (see the module documentation).
pub struct Precision {
    /// Forces in N (lbf get one more).
    pub force_n: usize,
    /// Torques in N·m (lbf·in get one fewer).
    pub torque_nm: usize,
    /// q in Pa (psf get three more).
    pub q_pa: usize,
    /// Temperatures in °C and °F.
    pub temp: usize,
    /// Density in kg/m³.
    pub rho_kgm3: usize,
    /// Speed in m/s.
    pub v_ms: usize,
}

/// The decimals [`RunWriter`] writes.
pub const PRECISION: Precision =
    Precision { force_n: 6, torque_nm: 7, q_pa: 4, temp: 4, rho_kgm3: 6, v_ms: 5 };

/// The units a `loadcell.csv` is written in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LoadcellUnits {
    /// `fx_n … tz_nm`.
    #[default]
    Si,
    /// `fx_lbf … tz_lbfin`, as the thesis's LabVIEW VI recorded.
    Imperial,
}

/// What a [`RunWriter`] writes besides the required columns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct WriterOptions {
    /// Units of the force and torque columns.
    pub units: LoadcellUnits,
    /// Write the device `status` column.
    pub status: bool,
    /// Write raw gauge volts `g0_v … g5_v`.
    pub gauges: bool,
}

/// Writes one run folder.
pub struct RunWriter {
    dir: PathBuf,
    opts: WriterOptions,
    loadcell: BufWriter<File>,
    tunnel: BufWriter<File>,
    events: csv::Writer<File>,
    line: Vec<u8>,
    tunnel_seq: u64,
    samples: [u64; 2],
    /// Bytes [`RunWriter::append_lines`] handed on per stream since it last
    /// started the disk writing them ([`start_writeback`]).
    unstarted: [u64; 2],
    /// Bytes handed on per stream since its last background flush began.
    unflushed: [u64; 2],
    /// Bytes after which a stream's background flush begins ([`FLUSH_BYTES`]).
    flush_bytes: u64,
    /// Each stream's background flush ([`RunWriter::append_lines`]), if one was begun.
    flushing: [Option<Flush>; 2],
}

/// Bytes of bulk lines after which [`RunWriter::append_lines`] has the
/// kernel start writing a stream out (8 MiB).
const WRITEBACK_BYTES: u64 = 8 << 20;

/// Bytes of bulk lines after which [`RunWriter::append_lines`] has a
/// stream flushed to disk in the background (16 MiB).
///
/// Why: the writing started every [`WRITEBACK_BYTES`] gets the data to the
/// disk, but not past its cache: the closing sync then commits the file
/// system's journal and flushes the disk's cache for the whole file, which
/// took 0.31–0.35 s of a 1.5 s import of 400 MB, every core idle. Flushed
/// as it comes, on a thread of its own, that is done while the cores
/// parse, and the closing sync waits for the last part only. How long
/// that is depends on how much is left: from the closing `fsync` to the
/// end, 86–94 ms with a flush every 64 MiB, 13–30 ms every 16 MiB, 11–17 ms
/// every 8 MiB (`strace`, three imports each, 22 Dec 2026); 16 MiB takes
/// most of it with half the flushes of 8. A background flush's error is
/// not lost: it is the error of the next flush, or of the closing sync
/// ([`RunWriter::sync`]).
const FLUSH_BYTES: u64 = 16 << 20;

/// Start writing `file`'s dirty pages to disk without waiting for them
/// (Linux `sync_file_range(SYNC_FILE_RANGE_WRITE)`; nothing elsewhere).
///
/// An importer writes hundreds of MB in a second or two and then syncs;
/// without this the whole file is still in memory at the sync, which then
/// waits for all of it (0.40 s of a 1.4 s import of 500 MB). Started as
/// the lines come, the writing overlaps the parsing, and the closing sync
/// waits only for the last few MB. It never makes the data any less safe:
/// the closing `fdatasync` is what makes it durable, as before.
fn start_writeback(file: &File) {
    #[cfg(target_os = "linux")]
    {
        use std::os::fd::AsRawFd;
        // SAFETY: a plain system call on a descriptor `file` owns; offset 0
        // and length 0 mean the whole file. An error (an old kernel, a file
        // system without it) only means the closing sync does all the work.
        unsafe {
            libc::sync_file_range(file.as_raw_fd(), 0, 0, libc::SYNC_FILE_RANGE_WRITE);
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = file;
}

/// A stream's background flush: a thread syncing the file, with its result.
type Flush = std::thread::JoinHandle<std::io::Result<()>>;

/// Wait for a stream's background flush, if one was begun, and give its result.
fn join_flush(h: &mut Option<Flush>) -> std::io::Result<()> {
    match h.take().map(|h| h.join()) {
        None | Some(Ok(Ok(()))) => Ok(()),
        Some(Ok(Err(e))) => Err(e),
        Some(Err(_)) => Err(std::io::Error::other("the background flush of the file panicked")),
    }
}

fn create(path: &Path) -> Result<File, RecordError> {
    File::create(path).map_err(|e| RecordError::io(path, e))
}

/// Write `run.toml` atomically: a temporary file, synced, renamed over.
pub(crate) fn write_meta(dir: &Path, meta: &RunMeta) -> Result<(), RecordError> {
    let path = dir.join(RUN_TOML);
    let tmp = dir.join(".run.toml.tmp");
    let text = meta.to_toml_string().map_err(|e| RecordError::Meta {
        path: path.clone(),
        message: format!("cannot be written as TOML: {e}"),
    })?;
    let mut f = create(&tmp)?;
    f.write_all(text.as_bytes()).map_err(|e| RecordError::io(&tmp, e))?;
    f.sync_all().map_err(|e| RecordError::io(&tmp, e))?;
    std::fs::rename(&tmp, &path).map_err(|e| RecordError::io(&path, e))
}

impl RunWriter {
    /// Create the run folder (and its parents), write `run.toml` and the stream headers.
    pub fn create(dir: &Path, meta: &RunMeta, opts: WriterOptions) -> Result<RunWriter, RecordError> {
        std::fs::create_dir_all(dir).map_err(|e| RecordError::io(dir, e))?;
        write_meta(dir, meta)?;
        let lpath = dir.join(LOADCELL_CSV);
        let mut loadcell = BufWriter::with_capacity(1 << 16, create(&lpath)?);
        let (f, t) = match opts.units {
            LoadcellUnits::Si => ("n", "nm"),
            LoadcellUnits::Imperial => ("lbf", "lbfin"),
        };
        let mut head = format!("t_s,seq,fx_{f},fy_{f},fz_{f},tx_{t},ty_{t},tz_{t}");
        if opts.status {
            head.push_str(",status");
        }
        if opts.gauges {
            head.push_str(",g0_v,g1_v,g2_v,g3_v,g4_v,g5_v");
        }
        writeln!(loadcell, "{head}").map_err(|e| RecordError::io(&lpath, e))?;
        let tpath = dir.join(TUNNEL_CSV);
        let mut tunnel = BufWriter::with_capacity(1 << 14, create(&tpath)?);
        writeln!(tunnel, "t_s,seq,q_psf,q_pa,t_f,t_c,rho_kgm3,v_ms")
            .map_err(|e| RecordError::io(&tpath, e))?;
        let epath = dir.join(EVENTS_CSV);
        let mut events = csv::Writer::from_writer(create(&epath)?);
        events.write_record(["t_s", "kind", "detail"]).map_err(|e| RecordError::io(&epath, e.into()))?;
        Ok(RunWriter {
            dir: dir.to_owned(),
            opts,
            loadcell,
            tunnel,
            events,
            line: Vec::with_capacity(256),
            tunnel_seq: 0,
            samples: [0; 2],
            unstarted: [0; 2],
            unflushed: [0; 2],
            flush_bytes: FLUSH_BYTES,
            flushing: [None, None],
        })
    }

    /// The run folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Rewrite `run.toml` (e.g. once the bias is known).
    pub fn update_meta(&mut self, meta: &RunMeta) -> Result<(), RecordError> {
        write_meta(&self.dir, meta)
    }

    /// Append a load-cell sample (SI in, the file's units out).
    pub fn loadcell(&mut self, s: &LoadcellSample) -> Result<(), RecordError> {
        self.line.clear();
        format_loadcell(&mut self.line, s, &self.opts);
        self.samples[0] += 1;
        self.loadcell.write_all(&self.line).map_err(|e| RecordError::io(self.dir.join(LOADCELL_CSV), e))
    }

    /// Append a tunnel sample (SI in; both unit sets written, as the thesis's VI did).
    pub fn tunnel(&mut self, s: &TunnelSample) -> Result<(), RecordError> {
        let seq = s.seq.unwrap_or(self.tunnel_seq);
        self.tunnel_seq = seq + 1;
        self.line.clear();
        format_tunnel(&mut self.line, s, seq);
        self.samples[1] += 1;
        self.tunnel.write_all(&self.line).map_err(|e| RecordError::io(self.dir.join(TUNNEL_CSV), e))
    }

    /// Append `n` whole lines of one stream, formatted elsewhere by
    /// [`format_loadcell`] (with this writer's options) or [`format_tunnel`]:
    /// an importer formats chunks of a large file on several threads and
    /// hands them over in file order. `tunnel` picks the stream.
    pub(crate) fn append_lines(&mut self, tunnel: bool, lines: &[u8], n: u64) -> Result<(), RecordError> {
        let (w, name) =
            if tunnel { (&mut self.tunnel, TUNNEL_CSV) } else { (&mut self.loadcell, LOADCELL_CSV) };
        w.write_all(lines).map_err(|e| RecordError::io(self.dir.join(name), e))?;
        let k = usize::from(tunnel);
        self.unstarted[k] += lines.len() as u64;
        if self.unstarted[k] >= WRITEBACK_BYTES {
            w.flush().map_err(|e| RecordError::io(self.dir.join(name), e))?;
            start_writeback(w.get_ref());
            self.unflushed[k] += self.unstarted[k];
            self.unstarted[k] = 0;
            if self.unflushed[k] >= self.flush_bytes
                && self.flushing[k].as_ref().is_none_or(|h| h.is_finished())
            {
                // The one before has ended: its error, if any, is this call's.
                join_flush(&mut self.flushing[k]).map_err(|e| RecordError::io(self.dir.join(name), e))?;
                let f = w.get_ref().try_clone().map_err(|e| RecordError::io(self.dir.join(name), e))?;
                self.flushing[k] = Some(std::thread::spawn(move || f.sync_data()));
                self.unflushed[k] = 0;
            }
        }
        self.samples[usize::from(tunnel)] += n;
        if tunnel {
            self.tunnel_seq += n;
        }
        Ok(())
    }

    /// The writer's options (what [`format_loadcell`] needs to make its lines).
    pub(crate) fn options(&self) -> WriterOptions {
        self.opts
    }

    /// Append an event.
    pub fn event(&mut self, t_s: f64, kind: &super::EventKind, detail: &str) -> Result<(), RecordError> {
        self.events
            .write_record([format!("{t_s:.6}").as_str(), kind.as_str(), detail])
            .map_err(|e| RecordError::io(self.dir.join(EVENTS_CSV), e.into()))
    }

    /// Samples written so far: (load cell, tunnel).
    pub fn samples(&self) -> (u64, u64) {
        (self.samples[0], self.samples[1])
    }

    /// Hand everything buffered to the operating system.
    pub fn flush(&mut self) -> Result<(), RecordError> {
        self.loadcell.flush().map_err(|e| RecordError::io(self.dir.join(LOADCELL_CSV), e))?;
        self.tunnel.flush().map_err(|e| RecordError::io(self.dir.join(TUNNEL_CSV), e))?;
        self.events.flush().map_err(|e| RecordError::io(self.dir.join(EVENTS_CSV), e))
    }

    /// Flush and ask the OS to put everything on disk.
    pub fn sync(&mut self) -> Result<(), RecordError> {
        self.flush()?;
        // A background flush shares the file's descriptor state: an error it
        // saw would not be seen again, so it is this sync's error.
        for (k, name) in [(0, LOADCELL_CSV), (1, TUNNEL_CSV)] {
            join_flush(&mut self.flushing[k]).map_err(|e| RecordError::io(self.dir.join(name), e))?;
        }
        for (f, name) in [
            (self.loadcell.get_ref(), LOADCELL_CSV),
            (self.tunnel.get_ref(), TUNNEL_CSV),
            (self.events.get_ref(), EVENTS_CSV),
        ] {
            f.sync_data().map_err(|e| RecordError::io(self.dir.join(name), e))?;
        }
        Ok(())
    }

    /// Flush, sync and close.
    pub fn finish(mut self) -> Result<(), RecordError> {
        self.sync()
    }
}

/// One `loadcell.csv` line of `s` (SI in, the file's units out, ending in
/// `\n`), appended to `l`: the one place a load-cell line is formatted.
pub(crate) fn format_loadcell(l: &mut Vec<u8>, s: &LoadcellSample, opts: &WriterOptions) {
    push_fixed(l, s.t_s, 6);
    l.push(b',');
    push_whole(l, s.seq);
    let p = &PRECISION;
    let (fs, ts, fd, td) = match opts.units {
        LoadcellUnits::Si => (1.0, 1.0, p.force_n, p.torque_nm),
        LoadcellUnits::Imperial => {
            (1.0 / units::N_PER_LBF, 1.0 / units::NM_PER_LBFIN, p.force_n + 1, p.torque_nm - 1)
        }
    };
    for (i, v) in s.ft.iter().enumerate() {
        let (k, d) = if i < 3 { (fs, fd) } else { (ts, td) };
        l.push(b',');
        push_fixed(l, v * k, d);
    }
    if opts.status {
        let _ = write!(l, ",{}", s.status.unwrap_or(0));
    }
    if opts.gauges {
        let g = s.gauges_v.unwrap_or([f64::NAN; 6]);
        // Gauge volts arrive as f32 (frames) or short text: the shortest f32
        // form round-trips them exactly.
        for v in g {
            let _ = write!(l, ",{}", v as f32);
        }
    }
    l.push(b'\n');
}

/// One `tunnel.csv` line of `s` with sequence number `seq` (SI in; both
/// unit sets written, as the thesis's VI did), appended to `l`.
pub(crate) fn format_tunnel(l: &mut Vec<u8>, s: &TunnelSample, seq: u64) {
    let t_c = units::k_to_degc(s.t_k);
    let p = &PRECISION;
    push_fixed(l, s.t_s, 6);
    l.push(b',');
    push_whole(l, seq);
    for (v, d) in [
        (units::pa_to_psf(s.q_pa), p.q_pa + 3),
        (s.q_pa, p.q_pa),
        (units::degc_to_degf(t_c), p.temp),
        (t_c, p.temp),
        (s.rho_kgm3, p.rho_kgm3),
        (s.v_ms, p.v_ms),
    ] {
        l.push(b',');
        push_fixed(l, v, d);
    }
    l.push(b'\n');
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::{LoadcellReader, RunKind, TunnelReader, read_events};

    #[test]
    fn bulk_lines_past_the_writeback_step_are_all_in_the_file_in_order() {
        // An importer's path: lines formatted elsewhere, handed on in pieces;
        // past every WRITEBACK_BYTES the writer flushes and starts the disk
        // writing, and flushes the file on a thread of its own. The file
        // must hold every byte once, in order.
        let dir = tempfile::tempdir().unwrap();
        let run = dir.path().join("r1");
        let meta = RunMeta::new("r1".parse().unwrap(), RunKind::Model, "sphere");
        let mut w = RunWriter::create(&run, &meta, WriterOptions::default()).unwrap();
        // Background flushes from the first writeback step on (16 MiB in use).
        w.flush_bytes = WRITEBACK_BYTES;
        let mut all = Vec::new();
        let (mut seq, mut piece) = (0u64, Vec::new());
        while (all.len() as u64) < 3 * WRITEBACK_BYTES + 12_345 {
            piece.clear();
            let n = 1 + seq % 5_000;
            for _ in 0..n {
                let s = LoadcellSample {
                    t_s: seq as f64 * 1e-4,
                    seq,
                    ft: [seq as f64 * 1e-3; 6],
                    status: None,
                    gauges_v: None,
                };
                format_loadcell(&mut piece, &s, &w.options());
                seq += 1;
            }
            w.append_lines(false, &piece, n).unwrap();
            all.extend_from_slice(&piece);
        }
        assert!(w.flushing[0].is_some(), "no background flush was begun");
        assert_eq!(w.samples().0, seq);
        w.finish().unwrap();
        let text = std::fs::read(run.join(LOADCELL_CSV)).unwrap();
        let body = &text[text.iter().position(|&b| b == b'\n').unwrap() + 1..];
        assert!(body == all.as_slice(), "{} bytes written, {} in the file", all.len(), body.len());
        let read: Vec<u64> =
            LoadcellReader::open(&run.join(LOADCELL_CSV)).unwrap().map(|s| s.unwrap().seq).collect();
        assert_eq!(read, (0..seq).collect::<Vec<_>>());
    }

    #[test]
    fn a_background_flush_hands_on_its_error() {
        // Its error would not be seen again by the closing sync (the two
        // share the file's state), so joining it must give it.
        let mut none = None;
        assert!(join_flush(&mut none).is_ok());
        let mut ok = Some(std::thread::spawn(|| Ok(())));
        assert!(join_flush(&mut ok).is_ok() && ok.is_none());
        let mut failed = Some(std::thread::spawn(|| Err(std::io::Error::other("EIO from the disk"))));
        assert_eq!(join_flush(&mut failed).unwrap_err().to_string(), "EIO from the disk");
        let mut panicked: Option<Flush> = Some(std::thread::spawn(|| panic!("a flush that panics")));
        assert!(join_flush(&mut panicked).unwrap_err().to_string().contains("panicked"));
    }

    #[test]
    fn writes_what_the_readers_read() {
        let dir = tempfile::tempdir().unwrap();
        let run = dir.path().join("r1");
        let mut meta = RunMeta::new("r1".parse().unwrap(), RunKind::Model, "sphere");
        meta.diameter_m = Some(0.08);
        meta.notes = Some("a \"quoted\", comma'd note".into());
        let opts = WriterOptions { units: LoadcellUnits::Imperial, status: true, gauges: true };
        let mut w = RunWriter::create(&run, &meta, opts).unwrap();
        let s = LoadcellSample {
            t_s: 0.0001,
            seq: 7,
            ft: [1.0, -2.5, 3.25, 0.1, -0.2, 0.3],
            status: Some(0x8000_0000),
            gauges_v: Some([0.1, 0.2, 0.3, 0.4, 0.5, -0.6]),
        };
        w.loadcell(&s).unwrap();
        let t =
            TunnelSample { t_s: 0.001, seq: Some(3), q_pa: 100.0, t_k: 295.0, rho_kgm3: 1.18, v_ms: 13.0 };
        w.tunnel(&t).unwrap();
        w.event(1.5, &crate::record::EventKind::Mark, "hold, q = 2 psf").unwrap();
        w.finish().unwrap();

        assert_eq!(RunMeta::load(&run).unwrap(), meta);
        let mut r = LoadcellReader::open(&run.join(LOADCELL_CSV)).unwrap();
        let back = r.next_sample().unwrap().unwrap();
        assert_eq!(back.seq, 7);
        assert_eq!(back.status, s.status);
        assert_eq!(back.gauges_v, s.gauges_v.map(|g| g.map(|v| v as f32 as f64)));
        // Written to 1e-7 lbf and 1e-6 lbf·in.
        for i in 0..3 {
            assert!((back.ft[i] - s.ft[i]).abs() < 0.6e-7 * units::N_PER_LBF, "{i}");
            assert!((back.ft[3 + i] - s.ft[3 + i]).abs() < 0.6e-6 * units::NM_PER_LBFIN, "{i}");
        }
        let tb = TunnelReader::open(&run.join(TUNNEL_CSV)).unwrap().next_sample().unwrap().unwrap();
        assert!((tb.q_pa - 100.0).abs() < 1e-12 && (tb.t_k - 295.0).abs() < 1e-9);
        let text = std::fs::read_to_string(run.join(LOADCELL_CSV)).unwrap();
        assert_eq!(
            text.lines().nth(1).unwrap(),
            "0.000100,7,0.2248089,-0.5620224,0.7306291,0.885075,-1.770149,2.655224,2147483648,0.1,0.2,0.3,0.4,0.5,-0.6"
        );
        let (ev, _) = read_events(&run.join(EVENTS_CSV)).unwrap();
        assert_eq!(ev[0].detail, "hold, q = 2 psf");
    }
}
