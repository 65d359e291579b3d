//! A TDMS file as one stream of a run: the adapter onto the import core.
//!
//! The core ([`RunImport`]) does the mapping, units, gauge volts and the
//! run; this adapter gives it the file's numeric channels (named
//! `group/channel`, with their `unit_string`), the start time, and the
//! mapped channels' values in chunks, timed by
//!
//! - the first mapped channel's `wf_start_offset + i · wf_increment`
//!   (started at its `wf_start_time`), or
//! - a time channel, `--map t_s=GROUP/CHANNEL`: float seconds (or ms, as its
//!   `unit_string` says), or a TDMS timestamp channel counted from its first
//!   value (which is then the start).
//!
//! Mapped channels of unequal length (a log stopped between channels, a
//! crash) import the samples every one of them has, with a warning naming
//! each channel and its length. Every property of the file (file, groups,
//! channels, with their TDMS types) is kept in the run as a JSON sidecar
//! ([`crate::record::TDMS_PROPERTIES`]), named in `run.toml`.

use std::path::Path;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use serde_json::{Value as J, json};

use super::{ChannelId, DataType, TdmsFile, Timestamp, Value};
use crate::import::{
    ChannelInfo, Format, ImportError, ImportOptions, ImportSummary, ImportWarning, Loc, RunImport, Source,
    Stream,
};

/// Values per channel read at a time.
const CHUNK: usize = 1 << 16;

/// The run column that names a time channel in `--map`.
pub(crate) const TIME_COLUMN: &str = "t_s";

/// `format` of the properties sidecar.
pub(crate) const PROPERTIES_FORMAT: &str = "wtdaq-tdms-properties/1";

/// Where each sample's time comes from.
#[derive(Clone, Copy)]
enum Clock {
    /// `wf_start_offset + i · wf_increment` of the first mapped channel.
    Waveform { offset_s: f64, increment_s: f64, start: Option<Timestamp> },
    /// A numeric channel in seconds (times `scale`); `start` is a mapped channel's `wf_start_time`.
    Seconds { id: ChannelId, scale: f64, start: Option<Timestamp> },
    /// A timestamp channel, counted from its first value.
    Stamps { id: ChannelId },
}

/// A channel's non-zero `wf_start_time` (with or without `wf_increment`).
fn wf_start(c: &super::Channel) -> Option<Timestamp> {
    match c.property("wf_start_time") {
        Some(Value::Timestamp(t)) if !t.is_zero() => Some(*t),
        _ => None,
    }
}

fn system_time(t: Timestamp) -> Option<SystemTime> {
    let s = t.unix_seconds();
    (s.is_finite() && s >= 0.0).then(|| UNIX_EPOCH + Duration::from_secs_f64(s))
}

/// `b − a` in seconds, exact to the f64 of the difference.
fn stamp_diff_s(a: Timestamp, b: Timestamp) -> f64 {
    let frac = (i128::from(b.fractions) - i128::from(a.fractions)) as f64 / 18_446_744_073_709_551_616.0;
    (b.seconds - a.seconds) as f64 + frac
}

/// Imports the mapped channels of the TDMS file `path` as stream
/// `opts.stream` of the run in `run_dir`.
pub fn import_tdms(path: &Path, run_dir: &Path, opts: &ImportOptions) -> Result<ImportSummary, ImportError> {
    let usage = |m: String| ImportError::Usage(format!("{}: {m}", path.display()));
    // `t_s=GROUP/CHANNEL` is this adapter's, not a run column of the core.
    let mut time_src = None;
    let mut core_opts = opts.clone();
    core_opts.map.retain(|(col, src)| {
        if col == TIME_COLUMN {
            time_src = Some(src.clone());
            false
        } else {
            true
        }
    });
    if opts.map.iter().filter(|(c, _)| c == TIME_COLUMN).count() > 1 {
        return Err(usage(format!("--map names {TIME_COLUMN} more than once; give one time channel")));
    }
    let mut run = RunImport::begin(Source::new(path, Format::Tdms), run_dir, &core_opts)?;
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
    let time_k = match &time_src {
        None => None,
        Some(src) => Some(crate::import::map::find_channel(&infos, src).map_err(|e| {
            usage(format!(
                "--map {TIME_COLUMN}={src}: {e}; the numeric and timestamp channels: {}",
                crate::import::map::found(&infos)
            ))
        })?),
    };
    let chans = run.resolve(&infos, time_k)?;
    if let Some(k) = time_k
        && chans.contains(&k)
    {
        return Err(usage(format!("the time channel {} is also mapped to a run column", infos[k].name)));
    }
    let ids: Vec<ChannelId> = chans.iter().map(|&k| ChannelId(numeric[k])).collect();
    let name = |id: ChannelId| {
        let c = file.channel(id);
        format!("{}/{}", c.group, c.name)
    };
    let first =
        ids.first().map(|id| file.channel(*id)).ok_or_else(|| usage("no channel is mapped".into()))?;
    for id in &ids {
        let c = file.channel(*id);
        if let (Some(t), Some(t0)) = (c.timing, first.timing)
            && t.increment_s != t0.increment_s
        {
            return Err(usage(format!(
                "channel {} is sampled every {} s, {}/{} every {} s: map channels of one rate",
                name(*id),
                t.increment_s,
                first.group,
                first.name,
                t0.increment_s
            )));
        }
    }
    let clock = match time_k.map(|k| ChannelId(numeric[k])) {
        None => {
            let timing = first.timing.ok_or_else(|| {
                usage(format!(
                    "channel {}/{} has no wf_increment, so its samples have no time; give a time channel with --map {TIME_COLUMN}=GROUP/CHANNEL",
                    first.group, first.name
                ))
            })?;
            if !(timing.increment_s.is_finite() && timing.increment_s > 0.0) {
                return Err(usage(format!(
                    "channel {}/{}: wf_increment is {}; expected a positive number of seconds",
                    first.group, first.name, timing.increment_s
                )));
            }
            run.set_rate(1.0 / timing.increment_s);
            Clock::Waveform {
                offset_s: timing.start_offset_s,
                increment_s: timing.increment_s,
                start: timing.start,
            }
        }
        Some(id) if file.channel(id).data_type == DataType::Timestamp => Clock::Stamps { id },
        Some(id) => {
            let c = file.channel(id);
            let scale = match c.unit.as_deref().map(str::trim) {
                None | Some("" | "s" | "sec" | "secs" | "second" | "seconds") => 1.0,
                Some("ms" | "msec") => 1e-3,
                Some(u) => {
                    return Err(usage(format!(
                        "the time channel {} has unit_string `{u}`; expected seconds (s) or milliseconds (ms)",
                        name(id)
                    )));
                }
            };
            let start = wf_start(c).or_else(|| wf_start(first));
            Clock::Seconds { id, scale, start }
        }
    };
    let time_id = match clock {
        Clock::Waveform { .. } => None,
        Clock::Seconds { id, .. } | Clock::Stamps { id } => Some(id),
    };

    // Unequal lengths: keep what every mapped channel has, and say so.
    let counted: Vec<ChannelId> = ids.iter().copied().chain(time_id).collect();
    let common = counted.iter().map(|id| file.channel(*id).len).min().unwrap_or(0);
    if let Some(empty) = counted.iter().find(|id| file.channel(**id).len == 0) {
        return Err(usage(format!("channel {} has no values", name(*empty))));
    }
    if counted.iter().any(|id| file.channel(*id).len != common) {
        let lens: Vec<String> =
            counted.iter().map(|id| format!("{} {} values", name(*id), file.channel(*id).len)).collect();
        let left: Vec<String> = counted
            .iter()
            .filter(|id| file.channel(**id).len > common)
            .map(|id| format!("the last {} of {}", file.channel(*id).len - common, name(*id)))
            .collect();
        run.warn(ImportWarning::Note {
            file: path.to_owned(),
            message: format!(
                "the mapped channels differ in length ({}): imported the {common} samples every one of them has; left out {}",
                lens.join(", "),
                left.join(", ")
            ),
        });
    }

    let sidecar = properties_json(path, &file, opts.stream, &run, &ids, time_id, common);
    let (key, file_name) = super::super::meta::stream_sidecar(opts.stream);
    let bytes = serde_json::to_vec_pretty(&sidecar).map_err(|e| usage(format!("properties: {e}")))?;
    run.keep_file(key, file_name, bytes);

    let mut reader = file.read_f64(&ids, CHUNK)?;
    let mut seconds = match clock {
        Clock::Seconds { id, .. } => Some(file.read_f64(&[id], CHUNK)?),
        _ => None,
    };
    let mut stamps = match clock {
        Clock::Stamps { id } => Some(file.read_values(id, CHUNK)?),
        _ => None,
    };
    let mut cols = vec![Vec::new(); ids.len()];
    let mut tcol = vec![Vec::new()];
    let mut tvals: Vec<Value> = Vec::new();
    let mut stamp0: Option<Timestamp> = None;
    let mut x = Vec::with_capacity(CHUNK);
    let mut last_x = f64::NEG_INFINITY;
    let mut done: u64 = 0;
    while done < common {
        let want = (common - done).min(CHUNK as u64) as usize;
        reader.next_chunk(&mut cols)?;
        if let Some((k, c)) = cols.iter().enumerate().find(|(_, c)| c.len() < want) {
            return Err(run.at(
                Loc::Sample(done + c.len() as u64),
                format!("channel {} ends here, before the other mapped channels", name(ids[k])),
            ));
        }
        cols.iter_mut().for_each(|c| c.truncate(want));
        x.clear();
        match clock {
            Clock::Waveform { offset_s, increment_s, .. } => {
                x.extend((0..want as u64).map(|i| offset_s + (done + i) as f64 * increment_s))
            }
            Clock::Seconds { scale, .. } => {
                seconds.as_mut().expect("a seconds reader").next_chunk(&mut tcol)?;
                x.extend(tcol[0].iter().take(want).map(|v| v * scale));
            }
            Clock::Stamps { .. } => {
                stamps.as_mut().expect("a timestamp reader").next_chunk(&mut tvals)?;
                for v in tvals.iter().take(want) {
                    let Value::Timestamp(t) = v else {
                        return Err(usage(format!(
                            "time channel {}: a value is not a timestamp",
                            name(time_id.expect("a time channel"))
                        )));
                    };
                    let t0 = *stamp0.get_or_insert(*t);
                    x.push(stamp_diff_s(t0, *t));
                }
            }
        }
        if let Some(id) = time_id {
            if x.len() < want {
                return Err(run.at(
                    Loc::Sample(done + x.len() as u64),
                    format!("the time channel {} ends here, before the mapped channels", name(id)),
                ));
            }
            for (i, &t) in x.iter().enumerate() {
                let at = Loc::Sample(done + i as u64);
                if !t.is_finite() {
                    return Err(run.at(
                        at,
                        format!("time channel {} is {t}; expected a finite number of seconds", name(id)),
                    ));
                }
                if t < last_x {
                    return Err(run.at(
                        at,
                        format!("time channel {} goes backwards: {t} s after {last_x} s (counted from its first value)", name(id)),
                    ));
                }
                last_x = t;
            }
        }
        if done == 0 {
            let start = match clock {
                Clock::Waveform { start, .. } => start.and_then(system_time),
                Clock::Seconds { start, .. } => start
                    .and_then(system_time)
                    .and_then(|s| s.checked_add(Duration::try_from_secs_f64(x[0].max(0.0)).ok()?)),
                Clock::Stamps { .. } => stamp0.filter(|t| !t.is_zero()).and_then(system_time),
            };
            run.align(start)?;
        }
        let slices: Vec<&[f64]> = cols.iter().map(Vec::as_slice).collect();
        run.push_columns(done, &x, &slices)?;
        done += want as u64;
    }
    run.finish(file.segment_count())
}

/// A property list as JSON: `[{"name", "type", "value"}]` in file order.
/// Timestamps are RFC 3339 (µs) with their exact `lv_seconds` (since
/// 1904-01-01 UTC) and `lv_fractions` (2⁻⁶⁴ s); non-finite floats are the
/// strings `NaN`, `inf`, `-inf`.
fn props_json(props: &[(String, Value)], types: &[DataType]) -> J {
    J::Array(
        props
            .iter()
            .enumerate()
            .map(|(i, (name, v))| {
                let ty = types.get(i).map_or("unknown", |t| t.name());
                let value = match v {
                    Value::Float(f) if !f.is_finite() => J::String(format!("{f}")),
                    other => other.to_json(),
                };
                let mut o = json!({ "name": name, "type": ty, "value": value });
                if let Value::Timestamp(t) = v {
                    o["lv_seconds"] = J::from(t.seconds);
                    o["lv_fractions"] = J::from(t.fractions);
                }
                o
            })
            .collect(),
    )
}

/// The sidecar: every property of the file, its groups and channels, and what was imported.
fn properties_json(
    path: &Path,
    file: &TdmsFile,
    stream: Stream,
    run: &RunImport,
    ids: &[ChannelId],
    time: Option<ChannelId>,
    samples: u64,
) -> J {
    let name = |id: ChannelId| {
        let c = file.channel(id);
        format!("{}/{}", c.group, c.name)
    };
    let columns: Vec<J> = run
        .columns()
        .zip(ids)
        .map(|(col, id)| json!({ "column": col, "channel": name(*id), "len": file.channel(*id).len }))
        .chain(
            time.map(|id| json!({ "column": TIME_COLUMN, "channel": name(id), "len": file.channel(id).len })),
        )
        .collect();
    json!({
        "format": PROPERTIES_FORMAT,
        "source": path.file_name().map(|s| s.to_string_lossy().into_owned()),
        "stream": stream.as_str(),
        "imported": { "samples": samples, "columns": columns },
        "file": props_json(file.properties(), file.property_types()),
        "groups": file.groups().iter().map(|g| json!({
            "name": g.name,
            "properties": props_json(&g.properties, &g.property_types),
        })).collect::<Vec<_>>(),
        "channels": file.channels().iter().map(|c| json!({
            "group": c.group,
            "name": c.name,
            "type": c.data_type.name(),
            "len": c.len,
            "properties": props_json(&c.properties, &c.property_types),
        })).collect::<Vec<_>>(),
    })
}
