//! A TDMS file as one stream of a run: the adapter onto the import core.
//!
//! The core ([`RunImport`]) does the mapping, units, gauge volts and the
//! run; this adapter gives it the file's numeric channels (named
//! `group/channel`, with their `unit_string`), the start time
//! (`wf_start_time`), and the mapped channels' values in chunks, timed by
//! the first mapped channel's `wf_start_offset + i · wf_increment`.

use std::path::Path;
use std::time::{Duration, UNIX_EPOCH};

use super::{ChannelId, TdmsFile};
use crate::import::{
    ChannelInfo, Format, ImportError, ImportOptions, ImportSummary, ImportWarning, Loc, RunImport, Source,
};

/// Values per channel read at a time.
const CHUNK: usize = 1 << 16;

/// Imports the mapped channels of the TDMS file `path` as stream
/// `opts.stream` of the run in `run_dir`.
pub fn import_tdms(path: &Path, run_dir: &Path, opts: &ImportOptions) -> Result<ImportSummary, ImportError> {
    let mut run = RunImport::begin(Source::new(path, Format::Tdms), run_dir, opts)?;
    let file = TdmsFile::open(path)?;
    for w in file.warnings() {
        run.warn(ImportWarning::Note { file: path.to_owned(), message: w.to_string() });
    }
    let numeric: Vec<usize> =
        file.channels().iter().enumerate().filter(|(_, c)| c.data_type.is_real()).map(|(i, _)| i).collect();
    let infos: Vec<ChannelInfo> = numeric
        .iter()
        .map(|&i| {
            let c = &file.channels()[i];
            ChannelInfo::new(format!("{}/{}", c.group, c.name), c.unit.clone())
        })
        .collect();
    let chans = run.resolve(&infos, None)?;
    let ids: Vec<ChannelId> = chans.iter().map(|&k| ChannelId(numeric[k])).collect();
    let usage = |m: String| ImportError::Usage(format!("{}: {m}", path.display()));
    let first =
        ids.first().map(|id| file.channel(*id)).ok_or_else(|| usage("no channel is mapped".into()))?;
    let timing = first.timing.ok_or_else(|| {
        usage(format!(
            "channel {}/{} has no wf_increment, so its samples have no time",
            first.group, first.name
        ))
    })?;
    if !(timing.increment_s.is_finite() && timing.increment_s > 0.0) {
        return Err(usage(format!(
            "wf_increment is {}; expected a positive number of seconds",
            timing.increment_s
        )));
    }
    for id in &ids {
        let c = file.channel(*id);
        if c.timing.is_some_and(|t| t.increment_s != timing.increment_s) {
            return Err(usage(format!(
                "channel {}/{} is sampled every {} s, {}/{} every {} s: map channels of one rate",
                c.group,
                c.name,
                c.timing.map_or(0.0, |t| t.increment_s),
                first.group,
                first.name,
                timing.increment_s
            )));
        }
    }
    let started = timing.start.map(|t| {
        let s = t.unix_seconds();
        if s >= 0.0 { UNIX_EPOCH + Duration::from_secs_f64(s) } else { UNIX_EPOCH }
    });
    run.align(started)?;
    let mut reader = file.read_f64(&ids, CHUNK)?;
    let mut cols = vec![Vec::new(); ids.len()];
    let mut x = Vec::with_capacity(CHUNK);
    let mut done: u64 = 0;
    loop {
        let n = reader.next_chunk(&mut cols)?;
        if n == 0 {
            break;
        }
        if let Some((k, c)) = cols.iter().enumerate().find(|(_, c)| c.len() < n) {
            let ch = file.channel(ids[k]);
            return Err(run.at(
                Loc::Sample(done + c.len() as u64),
                format!("channel {}/{} ends here, before the other mapped channels", ch.group, ch.name),
            ));
        }
        x.clear();
        x.extend((0..n as u64).map(|i| timing.start_offset_s + (done + i) as f64 * timing.increment_s));
        let slices: Vec<&[f64]> = cols.iter().map(Vec::as_slice).collect();
        run.push_columns(done, &x, &slices)?;
        done += n as u64;
    }
    run.finish(file.segment_count())
}
