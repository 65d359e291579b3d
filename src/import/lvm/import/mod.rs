//! Import a `.lvm` recording as one stream of a `wtdaq-run/1` run: the LVM adapter of the import core.
//!
//! The user says which LVM channel feeds which run-format column
//! (`--map fx_lbf=Fx,fy_lbf=Fy,…` for the load cell, `q_psf=…,t_f=…,
//! rho_kgm3=…[,v_ms=…]` for the tunnel; the column names carry the units,
//! either set). Rows stream from [`LvmReader`] to [`RunWriter`]: `seq` is
//! 0, 1, 2, … per sample, `t_s` is the sample's X (its X column if the row
//! has one, else `X0 + i·Delta_X`) less the first sample's. Several
//! segments are joined in order; a segment whose X restarts is placed by
//! its header `Date`/`Time`. An empty field in a mapped channel is an
//! error naming the line and channel: the run format has no missing values.
//!
//! What happens to the samples then is the import core's
//! ([`crate::import::RunImport`]): units, gauge volts through a `.cal`,
//! the run's `run.toml` and events, alignment onto an existing run's clock,
//! `--force`. Here is only what is LVM's: segments, X columns, the
//! header's `Date`/`Time`, the `Comment` column (a `mark` event where it changes).

use std::io::BufRead;
use std::path::Path;

use super::{LvmError, LvmReader};
use crate::import::{Format, ImportError, ImportOptions, ImportSummary, ImportWarning, RunImport, Source};

mod clock;
mod map;

use clock::{SegmentClock, TimeBase};

/// What every step of one import is done with: the file and the options.
struct Cx<'a> {
    lvm: &'a Path,
    opts: &'a ImportOptions,
}

impl Cx<'_> {
    /// The data at `line` of the file cannot be imported: `message` says why.
    fn at(&self, line: u64, message: impl Into<String>) -> ImportError {
        ImportError::Lvm(LvmError::bad(self.lvm, line, message))
    }

    /// The file does not fit the options or the run: `message` says why.
    fn usage(&self, message: impl std::fmt::Display) -> ImportError {
        ImportError::Usage(format!("{}: {message}", self.lvm.display()))
    }
}

/// Import `lvm` as stream `opts.stream` of the run in `run_dir`.
pub fn import_lvm(lvm: &Path, run_dir: &Path, opts: &ImportOptions) -> Result<ImportSummary, ImportError> {
    let cx = Cx { lvm, opts };
    let mut run = RunImport::begin(Source::new(lvm, Format::Lvm), run_dir, opts)?;
    let mut rdr = LvmReader::open(lvm)?;
    let time = TimeBase::new(rdr.header().clone());
    let s = stream_rows(&cx, &mut rdr, &mut run, time)?;
    s.check(&cx)?;
    for w in rdr.warnings() {
        run.warn(ImportWarning::Reader { file: lvm.to_owned(), warning: w.clone() });
    }
    let mut unit_warnings = s.unit_warnings;
    unit_warnings.dedup();
    for w in unit_warnings {
        run.warn(w);
    }
    run.finish(s.segments)
}

/// What streaming the rows gave.
struct Streamed {
    /// Samples written.
    samples: u64,
    /// Segments imported.
    segments: usize,
    /// Segments in the file.
    seg_no: usize,
    /// Unit labels that contradict their columns.
    unit_warnings: Vec<ImportWarning>,
}

impl Streamed {
    /// Refuse an import that read nothing.
    fn check(&self, cx: &Cx) -> Result<(), ImportError> {
        if self.segments == 0 {
            return Err(match cx.opts.segment {
                Some(k) => cx.usage(format!("there is no segment {k}; the file has {}", self.seg_no)),
                None => cx.usage("the file has no segments after its header"),
            });
        }
        if self.samples == 0 {
            return Err(cx.usage("no data rows to import"));
        }
        Ok(())
    }
}

/// The channel list of a segment, as the core's mapping sees it.
fn channel_infos(seg: &super::SegmentHeader) -> Vec<crate::import::ChannelInfo> {
    seg.channels.iter().map(|c| crate::import::ChannelInfo::new(c.name.clone(), c.unit.clone())).collect()
}

/// Stream every chosen segment's rows from `rdr` into `run`.
fn stream_rows<R: BufRead>(
    cx: &Cx,
    rdr: &mut LvmReader<R>,
    run: &mut RunImport,
    mut time: TimeBase,
) -> Result<Streamed, ImportError> {
    let mut s = Streamed { samples: 0, segments: 0, seg_no: 0, unit_warnings: Vec::new() };
    let mut last_comment: Option<String> = None;
    let mut rate_known = false;
    let mut values: Vec<Option<f64>> = Vec::new();
    while let Some(seg) = rdr.next_segment()? {
        let this = s.seg_no;
        s.seg_no += 1;
        if cx.opts.segment.is_some_and(|k| k != this) {
            continue;
        }
        let seg = seg.clone();
        s.segments += 1;
        if run.map().is_empty() {
            // No --map: the channels' names and unit labels say what they are.
            run.resolve(&channel_infos(&seg), None)?;
        }
        let map = run.map().to_vec();
        let map::Mapped { time: tch, all: chans } = map::resolve(cx, &map, &seg, this, &mut s.unit_warnings)?;
        run.set_names(chans.iter().map(|&c| seg.channels[c].name.clone()).collect());
        if !rate_known && let Some(d) = seg.channels[tch].dx.filter(|d| *d > 0.0) {
            run.set_rate(1.0 / d);
            rate_known = true;
        }
        let mut clock = SegmentClock::new(&seg, this, tch);
        while let Some(row) = rdr.next_row()? {
            let t_s = time.t_s(cx, run, &mut clock, row)?;
            values.clear();
            values.extend(chans.iter().map(|&c| row.values[c]));
            run.push(crate::import::Loc::Line(row.line), t_s, &values)?;
            if row.comment.is_some() && row.comment != last_comment {
                run.mark(t_s, row.comment.clone().unwrap_or_default());
            }
            last_comment = row.comment.clone();
            s.samples += 1;
        }
    }
    Ok(s)
}
