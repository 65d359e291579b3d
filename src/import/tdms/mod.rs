//! LabVIEW / NI-DAQmx TDMS files: properties, channels, and their values.
//!
//! LabVIEW logs fast data to TDMS, NI's binary format: a chain of segments,
//! each a lead-in, incremental metadata and raw data (see `meta` for the
//! layout). This reader reads what LabVIEW and NI-DAQmx really write:
//!
//! - incremental metadata: new objects, changed raw-data indices, "same as
//!   previous" and "no data in this segment" indices, new object lists;
//! - contiguous and interleaved raw data, little- and big-endian segments;
//! - DAQmx raw data (format-changing and digital-line scalers, several raw
//!   buffers), with NI linear / polynomial scaling to volts or engineering
//!   units from the `NI_Scale[n]_*` properties (module `scale`);
//! - every fixed-size numeric type, booleans, timestamps and strings;
//! - a last segment cut short by a crash: what is whole is read, and a
//!   [`TdmsWarning`] says what was not;
//! - `wf_start_time` / `wf_increment` / `wf_start_offset` waveform timing;
//! - properties on the file, each group and each channel.
//!
//! A `.tdms_index` file is never needed or read.
//!
//! # Use
//!
//! ```no_run
//! use wtdaq::import::tdms::TdmsFile;
//! # fn main() -> Result<(), wtdaq::import::tdms::TdmsError> {
//! let file = TdmsFile::open("run.tdms".as_ref())?;
//! for ch in file.channels() {
//!     println!("{}/{}: {} × {} [{}]", ch.group, ch.name, ch.len, ch.data_type, ch.unit.as_deref().unwrap_or(""));
//! }
//! let fx = file.find("Load cell", "Fx")?;
//! let fy = file.find("Load cell", "Fy")?;
//! let mut reader = file.read_f64(&[fx, fy], 65_536)?;
//! let mut cols = vec![Vec::new(); 2];
//! while reader.next_chunk(&mut cols)? > 0 {
//!     // cols[0], cols[1]: the next values of Fx and Fy (scaled, as f64)
//! }
//! # Ok(()) }
//! ```
//!
//! [`TdmsFile::open`] makes one pass over the lead-ins and metadata,
//! seeking over the raw data; memory is the metadata (regular files fold
//! into one extent per channel). [`TdmsFile::read_f64`] then decodes only
//! the channels asked for, a bounded chunk at a time, so a several-GB file
//! streams in linear time and bounded memory. [`TdmsFile::read_values`]
//! does the same for any channel as [`Value`]s (strings, timestamps).
//!
//! Every format error ([`TdmsError::Format`]) names the file, the segment
//! and the byte offset, and what was expected there.
//!
//! [`import_tdms`] is the adapter onto the import core: mapped channels
//! (`--map COLUMN=GROUP/CHANNEL`) become one stream of a run, timed by the
//! first mapped channel's waveform timing.

mod adapter;
mod error;
mod meta;
mod read;
mod scale;
mod source;
mod types;

use std::fs::File;
use std::path::{Path, PathBuf};

pub use adapter::import_tdms;
pub use error::{Problem, TdmsError, TdmsWarning};
pub use types::{DataType, LABVIEW_EPOCH_TO_UNIX_S, Timestamp, Value};

use meta::{Kind, Metadata, PassError, RAW_SOURCE, SourceData};
use read::{Cursor, ReadError};
use scale::{Found, Scaling};
use source::Source;

/// Waveform timing of a channel: sample `i` is at
/// `start + start_offset_s + i · increment_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WaveformTiming {
    /// `wf_start_time`, when the file gives a non-zero one.
    pub start: Option<Timestamp>,
    /// `wf_start_offset` in seconds (0 if absent).
    pub start_offset_s: f64,
    /// `wf_increment`: seconds between samples.
    pub increment_s: f64,
}

/// A group: its name and properties.
#[derive(Debug, Clone)]
pub struct Group {
    /// The group's name.
    pub name: String,
    /// Its properties, in file order (a later segment's value replaces an earlier one).
    pub properties: Vec<(String, Value)>,
    /// The TDMS type each property is stored as, parallel to `properties`.
    pub property_types: Vec<DataType>,
}

/// A channel: where it is, what it holds, and how many.
#[derive(Debug, Clone)]
pub struct Channel {
    /// The group's name.
    pub group: String,
    /// The channel's name.
    pub name: String,
    /// The type of the values in the file (`DaqmxRaw` for DAQmx scaler data).
    pub data_type: DataType,
    /// Number of values.
    pub len: u64,
    /// The `unit_string` property, if any.
    pub unit: Option<String>,
    /// Waveform timing, if the channel has `wf_increment`.
    pub timing: Option<WaveformTiming>,
    /// Whether NI scaling is applied when reading (values are then f64 in the scaled unit).
    pub scaled: bool,
    /// Its properties, in file order.
    pub properties: Vec<(String, Value)>,
    /// The TDMS type each property is stored as, parallel to `properties`.
    pub property_types: Vec<DataType>,
}

impl Channel {
    /// A property by name.
    pub fn property(&self, name: &str) -> Option<&Value> {
        self.properties.iter().find(|(n, _)| n == name).map(|(_, v)| v)
    }
}

/// A channel of a [`TdmsFile`], by its place in [`TdmsFile::channels`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ChannelId(pub usize);

/// How one channel's values are read: which raw sources, and the scaling.
#[derive(Debug)]
struct Plan {
    sources: Vec<(u32, SourceData)>,
    scaling: Option<Scaling>,
}

/// An open TDMS file: its metadata in memory, its raw data on disk.
#[derive(Debug)]
pub struct TdmsFile {
    path: PathBuf,
    src: Source,
    properties: Vec<(String, Value)>,
    property_types: Vec<DataType>,
    groups: Vec<Group>,
    channels: Vec<Channel>,
    plans: Vec<Plan>,
    warnings: Vec<TdmsWarning>,
    segment_starts: Vec<u64>,
    version: Option<u32>,
}

impl TdmsFile {
    /// Opens a file and reads its metadata (one pass, seeking over raw data).
    pub fn open(path: &Path) -> Result<TdmsFile, TdmsError> {
        let io = |source| TdmsError::Io { file: path.to_path_buf(), source };
        let file = File::open(path).map_err(io)?;
        let len = file.metadata().map_err(io)?.len();
        TdmsFile::from_source(path.to_path_buf(), Source::File { file, len })
    }

    /// Reads a TDMS file already in memory; `name` is what errors call it.
    pub fn from_bytes(name: impl Into<PathBuf>, bytes: Vec<u8>) -> Result<TdmsFile, TdmsError> {
        TdmsFile::from_source(name.into(), Source::Bytes(bytes))
    }

    fn from_source(path: PathBuf, src: Source) -> Result<TdmsFile, TdmsError> {
        let meta = match meta::first_pass(&src) {
            Ok(m) => m,
            Err(PassError::Io(source)) => return Err(TdmsError::Io { file: path, source }),
            Err(PassError::Format(l)) => {
                return Err(TdmsError::Format {
                    file: path,
                    segment: l.segment,
                    offset: l.offset,
                    problem: l.problem,
                });
            }
        };
        Ok(assemble(path, src, meta))
    }

    /// The file's path (or the name given to [`TdmsFile::from_bytes`]).
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The file's (root object's) properties.
    pub fn properties(&self) -> &[(String, Value)] {
        &self.properties
    }

    /// The TDMS type each file property is stored as, parallel to [`TdmsFile::properties`].
    pub fn property_types(&self) -> &[DataType] {
        &self.property_types
    }

    /// The groups, in the order they first appear.
    pub fn groups(&self) -> &[Group] {
        &self.groups
    }

    /// The channels, in the order they first appear.
    pub fn channels(&self) -> &[Channel] {
        &self.channels
    }

    /// What the reader read around (cut-short segments, unapplied scalings, …).
    pub fn warnings(&self) -> &[TdmsWarning] {
        &self.warnings
    }

    /// How many segments the file has.
    pub fn segment_count(&self) -> usize {
        self.segment_starts.len()
    }

    /// The TDMS version of the first segment (4712 or 4713).
    pub fn version(&self) -> Option<u32> {
        self.version
    }

    /// A channel by group and name.
    pub fn find(&self, group: &str, channel: &str) -> Result<ChannelId, TdmsError> {
        self.channels.iter().position(|c| c.group == group && c.name == channel).map(ChannelId).ok_or_else(
            || TdmsError::NoSuchChannel {
                file: self.path.clone(),
                group: group.to_string(),
                channel: channel.to_string(),
                available: self
                    .channels
                    .iter()
                    .map(|c| format!("{}/{}", c.group, c.name))
                    .collect::<Vec<_>>()
                    .join(", "),
            },
        )
    }

    /// A channel's description.
    pub fn channel(&self, id: ChannelId) -> &Channel {
        &self.channels[id.0]
    }

    /// Reads channels as doubles (scaled where NI scaling applies), up to
    /// `chunk_len` values of each at a time. Channels of strings or complex
    /// values are refused; timestamps read as Unix seconds, booleans as 0/1.
    pub fn read_f64(&self, ids: &[ChannelId], chunk_len: usize) -> Result<F64Reader<'_>, TdmsError> {
        for id in ids {
            let ch = &self.channels[id.0];
            if !ch.data_type.is_real() {
                return Err(TdmsError::WrongType {
                    file: self.path.clone(),
                    group: ch.group.clone(),
                    channel: ch.name.clone(),
                    data_type: ch.data_type,
                    wanted: "numbers",
                });
            }
        }
        Ok(F64Reader {
            file: self,
            ids: ids.to_vec(),
            cursors: ids.iter().map(|id| vec![Cursor::default(); self.plans[id.0].sources.len()]).collect(),
            chunk_len: chunk_len.max(1),
            buf: Vec::new(),
        })
    }

    /// Reads one channel's values as [`Value`]s, up to `chunk_len` at a time:
    /// strings, timestamps, booleans and complex values as themselves,
    /// numbers as `Value::Float` (scaled where NI scaling applies).
    pub fn read_values(&self, id: ChannelId, chunk_len: usize) -> Result<ValueReader<'_>, TdmsError> {
        let ch = &self.channels[id.0];
        let kind = match ch.data_type {
            DataType::String
            | DataType::Timestamp
            | DataType::ComplexF32
            | DataType::ComplexF64
            | DataType::Bool => ValueKind::Raw(Cursor::default()),
            t if t.is_real() => ValueKind::Numbers(Box::new(self.read_f64(&[id], chunk_len)?)),
            t => {
                return Err(TdmsError::WrongType {
                    file: self.path.clone(),
                    group: ch.group.clone(),
                    channel: ch.name.clone(),
                    data_type: t,
                    wanted: "values",
                });
            }
        };
        Ok(ValueReader { file: self, id, kind, chunk_len: chunk_len.max(1), buf: Vec::new() })
    }

    fn read_error(&self, e: ReadError) -> TdmsError {
        match e {
            ReadError::Io(source) => TdmsError::Io { file: self.path.clone(), source },
            ReadError::BadStrings { offset, why } => TdmsError::Format {
                file: self.path.clone(),
                segment: self.segment_starts.partition_point(|s| *s <= offset).saturating_sub(1),
                offset,
                problem: Problem::BadLayout { why },
            },
        }
    }
}

/// Builds the public description from what the first pass found.
fn assemble(path: PathBuf, src: Source, meta: Metadata) -> TdmsFile {
    let Metadata { objects, warnings: mut warns, segment_starts, version, .. } = meta;
    let mut properties = Vec::new();
    let mut property_types = Vec::new();
    let mut groups: Vec<Group> = Vec::new();
    let group_index = |groups: &mut Vec<Group>, name: &str| match groups.iter().position(|g| g.name == name) {
        Some(i) => i,
        None => {
            groups.push(Group { name: name.to_string(), properties: Vec::new(), property_types: Vec::new() });
            groups.len() - 1
        }
    };
    for o in &objects {
        match &o.kind {
            Kind::Root => {
                properties = o.properties.clone();
                property_types = o.property_types.clone();
            }
            Kind::Group(g) => {
                let i = group_index(&mut groups, g);
                groups[i].properties = o.properties.clone();
                groups[i].property_types = o.property_types.clone();
            }
            Kind::Channel(g, _) => {
                group_index(&mut groups, g);
            }
        }
    }
    let mut channels = Vec::new();
    let mut plans = Vec::new();
    for o in objects {
        let Kind::Channel(g, c) = o.kind else { continue };
        let group_props = groups.iter().find(|x| x.name == g).map(|x| x.properties.as_slice()).unwrap_or(&[]);
        let data_type = o.data_type.unwrap_or(DataType::Void);
        let mut scaling = None;
        if data_type.is_real() && data_type != DataType::Timestamp {
            match scale::find(&[&o.properties, group_props, &properties]) {
                Found::None => {}
                Found::Some(s) => scaling = Some(s),
                Found::Unsupported(why) => warns.push(TdmsWarning {
                    segment: None,
                    offset: None,
                    message: format!("channel {g}/{c}: {why}; its values are read unscaled"),
                }),
            }
        }
        let mut sources = o.sources;
        // Keep the sources the values need, in the order they are evaluated.
        let needed: Vec<u32> = match &scaling {
            Some(s) => s.sources(),
            None if sources.iter().any(|(id, _)| *id == RAW_SOURCE) => vec![RAW_SOURCE],
            // DAQmx data without scaling: the first scaler's samples, raw.
            None => sources.iter().map(|(id, _)| *id).min().into_iter().collect(),
        };
        sources.retain(|(id, _)| needed.contains(id));
        for id in &needed {
            if !sources.iter().any(|(s, _)| s == id) {
                sources.push((*id, SourceData::default()));
            }
        }
        let len = match &scaling {
            None => sources.iter().find(|(id, _)| Some(id) == needed.first()).map_or(0, |(_, s)| s.total),
            Some(_) => sources.iter().map(|(_, s)| s.total).min().unwrap_or(0),
        };
        let prop = |n: &str| o.properties.iter().find(|(k, _)| k == n).map(|(_, v)| v);
        let timing = prop("wf_increment").and_then(Value::as_f64).map(|increment_s| WaveformTiming {
            start: match prop("wf_start_time") {
                Some(Value::Timestamp(t)) if !t.is_zero() => Some(*t),
                _ => None,
            },
            start_offset_s: prop("wf_start_offset").and_then(Value::as_f64).unwrap_or(0.0),
            increment_s,
        });
        let unit = prop("unit_string").and_then(Value::as_str).map(str::to_string);
        channels.push(Channel {
            group: g,
            name: c,
            data_type,
            len,
            unit,
            timing,
            scaled: scaling.is_some(),
            properties: o.properties,
            property_types: o.property_types,
        });
        plans.push(Plan { sources, scaling });
    }
    TdmsFile {
        path,
        src,
        properties,
        property_types,
        groups,
        channels,
        plans,
        warnings: warns,
        segment_starts,
        version,
    }
}

/// Streams channels as doubles, a bounded chunk at a time ([`TdmsFile::read_f64`]).
#[derive(Debug)]
pub struct F64Reader<'a> {
    file: &'a TdmsFile,
    ids: Vec<ChannelId>,
    cursors: Vec<Vec<Cursor>>,
    chunk_len: usize,
    buf: Vec<u8>,
}

impl F64Reader<'_> {
    /// Clears each `out[i]` and fills it with the next values of the i-th
    /// channel asked for (at most the chunk length; fewer at a channel's
    /// end). Returns the most values any channel gave: 0 when all are done.
    pub fn next_chunk(&mut self, out: &mut [Vec<f64>]) -> Result<usize, TdmsError> {
        let mut most = 0;
        for (k, id) in self.ids.iter().enumerate() {
            let Some(col) = out.get_mut(k) else { break };
            col.clear();
            let plan = &self.file.plans[id.0];
            let n = match &plan.scaling {
                None => {
                    let Some((_, s)) = plan.sources.first() else { continue };
                    self.cursors[k][0]
                        .read_f64(&self.file.src, &s.extents, self.chunk_len, &mut self.buf, col)
                        .map_err(|e| self.file.read_error(e))?
                }
                Some(scaling) => {
                    let mut raw: Vec<(u32, Vec<f64>)> = Vec::with_capacity(plan.sources.len());
                    for (j, (sid, s)) in plan.sources.iter().enumerate() {
                        let mut v = Vec::with_capacity(self.chunk_len.min(1 << 16));
                        self.cursors[k][j]
                            .read_f64(&self.file.src, &s.extents, self.chunk_len, &mut self.buf, &mut v)
                            .map_err(|e| self.file.read_error(e))?;
                        raw.push((*sid, v));
                    }
                    let n = raw.iter().map(|(_, v)| v.len()).min().unwrap_or(0);
                    let get = |id: u32| {
                        raw.iter()
                            .find(|(s, _)| *s == id)
                            .map(|(_, v)| v[..n].to_vec())
                            .unwrap_or_else(|| vec![0.0; n])
                    };
                    col.extend(scaling.apply(&get));
                    n
                }
            };
            most = most.max(n);
        }
        Ok(most)
    }
}

#[derive(Debug)]
enum ValueKind<'a> {
    Raw(Cursor),
    Numbers(Box<F64Reader<'a>>),
}

/// Streams one channel as [`Value`]s ([`TdmsFile::read_values`]).
#[derive(Debug)]
pub struct ValueReader<'a> {
    file: &'a TdmsFile,
    id: ChannelId,
    kind: ValueKind<'a>,
    chunk_len: usize,
    buf: Vec<u8>,
}

impl ValueReader<'_> {
    /// Clears `out` and fills it with the next values (at most the chunk
    /// length). Returns how many: 0 at the end.
    pub fn next_chunk(&mut self, out: &mut Vec<Value>) -> Result<usize, TdmsError> {
        out.clear();
        match &mut self.kind {
            ValueKind::Raw(cursor) => {
                let plan = &self.file.plans[self.id.0];
                let Some((_, s)) = plan.sources.first() else { return Ok(0) };
                cursor
                    .read_values(&self.file.src, &s.extents, self.chunk_len, &mut self.buf, out)
                    .map_err(|e| self.file.read_error(e))
            }
            ValueKind::Numbers(r) => {
                let mut col = vec![Vec::new()];
                let n = r.next_chunk(&mut col)?;
                out.extend(col.swap_remove(0).into_iter().map(Value::Float));
                Ok(n)
            }
        }
    }
}
