//! The first pass over a TDMS file: lead-ins and metadata, never the raw data.
//!
//! A TDMS file is a chain of segments. Each starts with a 28-byte lead-in
//! (tag `TDSm`, a table-of-contents mask, the version, the offset of the
//! next segment and of this segment's raw data), then optional metadata,
//! then optional raw data. Metadata is incremental: a segment lists only
//! the objects whose raw-data layout or properties changed, and the
//! segment's object list is the previous one with these changes unless the
//! "new object list" flag is set. An object's raw-data index is either new
//! (type, dimension, count), "same as before" (`0x00000000`), "no data in
//! this segment" (`0xFFFFFFFF`), or a DAQmx index (`0x1269` format-changing
//! scalers, `0x126A` digital-line scalers) that places each channel's
//! samples at a byte offset inside a card's interleaved raw buffer.
//!
//! This pass reads only the lead-ins and metadata, seeks over the raw data,
//! and turns every segment's layout into [`Extent`]s: where each channel's
//! values lie in the file (start, stride, how many, repeated per chunk).
//! Regular files (every segment alike) collapse into one extent per channel,
//! so memory stays small however long the recording.

use std::collections::HashMap;
use std::sync::Arc;

use super::error::{Problem, TdmsWarning};
use super::source::Source;
use super::types::{DataType, Timestamp, Value};

const LEAD_IN: u64 = 28;
const TOC_META_DATA: u32 = 1 << 1;
const TOC_NEW_OBJ_LIST: u32 = 1 << 2;
const TOC_RAW_DATA: u32 = 1 << 3;
const TOC_INTERLEAVED: u32 = 1 << 5;
const TOC_BIG_ENDIAN: u32 = 1 << 6;
const INDEX_NO_DATA: u32 = 0xFFFF_FFFF;
const INDEX_SAME_AS_PREVIOUS: u32 = 0;
const INDEX_DAQMX_FORMAT_CHANGING: u32 = 0x0000_1269;
const INDEX_DAQMX_DIGITAL_LINE: u32 = 0x0000_126A;
/// The digital-line index as NI's format description spells it (files use `0x126A`).
const INDEX_DAQMX_DIGITAL_LINE_DOC: u32 = 0x0000_1369;
/// The most metadata one segment may carry (real files carry kilobytes).
const MAX_METADATA_BYTES: u64 = 256 << 20;

/// The scale id of a channel's plain (non-DAQmx-scaler) raw values.
pub(crate) const RAW_SOURCE: u32 = 0xFFFF_FFFF;

/// How to turn the bytes of one value into a number.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Decode {
    pub(crate) ty: DataType,
    pub(crate) big_endian: bool,
    /// For a DAQmx digital line: the bit of the value that is the line.
    pub(crate) bit: Option<u8>,
}

/// Where a run of one channel's values lies in the file: `count` values
/// `stride` bytes apart from `offset`, and the same again every
/// `chunk_bytes` for `n_chunks` chunks. String extents hold `count`
/// end offsets (u32) and then `str_bytes` bytes of UTF-8.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Extent {
    pub(crate) offset: u64,
    pub(crate) count: u64,
    pub(crate) stride: u64,
    pub(crate) n_chunks: u64,
    pub(crate) chunk_bytes: u64,
    pub(crate) str_bytes: u64,
    pub(crate) decode: Decode,
}

impl Extent {
    pub(crate) fn total(&self) -> u64 {
        self.count.saturating_mul(self.n_chunks)
    }
}

/// One raw-value source of a channel (its plain values, or one DAQmx scaler's).
#[derive(Debug, Clone, Default)]
pub(crate) struct SourceData {
    pub(crate) extents: Vec<Extent>,
    pub(crate) total: u64,
}

impl SourceData {
    /// Appends an extent, folding it into the last one when it continues its
    /// pattern (same shape, at the next period), so regular files stay small.
    fn push(&mut self, e: Extent) {
        if e.count == 0 || e.n_chunks == 0 {
            return;
        }
        self.total = self.total.saturating_add(e.total());
        if let Some(last) = self.extents.last_mut()
            && last.count == e.count
            && last.stride == e.stride
            && last.str_bytes == e.str_bytes
            && last.decode == e.decode
            && e.offset > last.offset
        {
            if last.n_chunks == 1 {
                let period = e.offset - last.offset;
                if (e.n_chunks == 1 || e.chunk_bytes == period) && period >= span_of(last) {
                    last.chunk_bytes = period;
                    last.n_chunks += e.n_chunks;
                    return;
                }
            } else if Some(e.offset)
                == last.chunk_bytes.checked_mul(last.n_chunks).and_then(|b| b.checked_add(last.offset))
                && (e.n_chunks == 1 || e.chunk_bytes == last.chunk_bytes)
            {
                last.n_chunks += e.n_chunks;
                return;
            }
        }
        self.extents.push(e);
    }
}

/// Bytes one chunk of an extent spans.
fn span_of(e: &Extent) -> u64 {
    if e.decode.ty == DataType::String {
        e.count * 4 + e.str_bytes
    } else {
        (e.count - 1) * e.stride + u64::from(e.decode.ty.size().unwrap_or(1))
    }
}

/// A DAQmx scaler: one sample of a channel inside a raw buffer's row.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Scaler {
    ty: DataType,
    buffer: u32,
    byte_offset: u32,
    bit: Option<u8>,
    scale_id: u32,
}

/// An object's raw-data index in a segment.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum RawIndex {
    Plain { ty: DataType, count: u64, bytes: u64 },
    Daqmx { ty: DataType, count: u64, scalers: Vec<Scaler>, widths: Vec<u32> },
}

impl RawIndex {
    fn ty(&self) -> DataType {
        match self {
            RawIndex::Plain { ty, .. } | RawIndex::Daqmx { ty, .. } => *ty,
        }
    }
}

/// What an object path names.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum Kind {
    Root,
    Group(String),
    Channel(String, String),
}

/// An object (root, group or channel) as the first pass knows it.
#[derive(Debug)]
pub(crate) struct Object {
    pub(crate) kind: Kind,
    pub(crate) properties: Vec<(String, Value)>,
    /// The TDMS type of each property as the file stores it, parallel to `properties`.
    pub(crate) property_types: Vec<DataType>,
    prop_index: HashMap<String, usize>,
    last_index: Option<Arc<RawIndex>>,
    /// Slot in the current segment's object list, valid while `slot_gen` matches.
    slot: usize,
    slot_gen: u64,
    pub(crate) data_type: Option<DataType>,
    pub(crate) sources: Vec<(u32, SourceData)>,
}

impl Object {
    fn set_property(&mut self, name: String, ty: DataType, value: Value) {
        match self.prop_index.get(&name) {
            Some(&i) => {
                self.properties[i].1 = value;
                self.property_types[i] = ty;
            }
            None => {
                self.prop_index.insert(name.clone(), self.properties.len());
                self.properties.push((name, value));
                self.property_types.push(ty);
            }
        }
    }

    fn source(&mut self, id: u32) -> &mut SourceData {
        let i = match self.sources.iter().position(|(s, _)| *s == id) {
            Some(i) => i,
            None => {
                self.sources.push((id, SourceData::default()));
                self.sources.len() - 1
            }
        };
        &mut self.sources[i].1
    }
}

#[derive(Debug, Clone)]
struct Entry {
    obj: usize,
    index: Option<Arc<RawIndex>>,
    has_data: bool,
}

/// Everything the first pass learnt.
#[derive(Debug, Default)]
pub(crate) struct Metadata {
    pub(crate) objects: Vec<Object>,
    pub(crate) by_path: HashMap<String, usize>,
    pub(crate) warnings: Vec<TdmsWarning>,
    /// Start offset of every segment, in file order.
    pub(crate) segment_starts: Vec<u64>,
    pub(crate) version: Option<u32>,
}

/// A format problem found at a place, before the file name is attached.
#[derive(Debug)]
pub(crate) struct Located {
    pub(crate) segment: usize,
    pub(crate) offset: u64,
    pub(crate) problem: Problem,
}

/// An I/O failure or a located format problem.
#[derive(Debug)]
pub(crate) enum PassError {
    Io(std::io::Error),
    Format(Located),
}

impl From<std::io::Error> for PassError {
    fn from(e: std::io::Error) -> Self {
        PassError::Io(e)
    }
}

/// Reads every lead-in and metadata block of `src`.
pub(crate) fn first_pass(src: &Source) -> Result<Metadata, PassError> {
    let mut pass = Pass { meta: Metadata::default(), list: None, gen_: 0 };
    let len = src.len();
    let mut pos = 0u64;
    let mut segment = 0usize;
    let mut lead = [0u8; LEAD_IN as usize];
    while pos < len {
        if len - pos < LEAD_IN {
            pass.warn(
                segment,
                pos,
                format!("the file ends {} bytes into a segment lead-in (cut short); ignored", len - pos),
            );
            break;
        }
        src.read_exact_at(pos, &mut lead)?;
        if &lead[0..4] != b"TDSm" {
            let found = [lead[0], lead[1], lead[2], lead[3]];
            return Err(located(segment, pos, Problem::BadTag { found }));
        }
        let toc = u32::from_le_bytes([lead[4], lead[5], lead[6], lead[7]]);
        let be = toc & TOC_BIG_ENDIAN != 0;
        let version = rd_u32(&lead[8..12], be);
        let next_off = rd_u64(&lead[12..20], be);
        let raw_off = rd_u64(&lead[20..28], be);
        match pass.meta.version {
            None => pass.meta.version = Some(version),
            Some(v) if v != version => {
                pass.warn(segment, pos, format!("version {version} differs from the first segment's {v}"))
            }
            _ => {}
        }
        let lead_end = pos + LEAD_IN;
        let mut incomplete = next_off == u64::MAX;
        let mut next_pos = if incomplete { len } else { lead_end.saturating_add(next_off) };
        if next_pos > len {
            incomplete = true;
            next_pos = len;
        }
        if next_off != u64::MAX && raw_off > next_off {
            return Err(located(
                segment,
                pos + 20,
                Problem::BadOffsets { next_segment: next_off, raw_data: raw_off },
            ));
        }
        let data_pos = lead_end.saturating_add(raw_off);
        if data_pos > next_pos {
            pass.warn(
                segment,
                pos,
                "the file ends inside this segment's metadata (cut short, e.g. by a crash); the segment is ignored"
                    .to_string(),
            );
            break;
        }
        if incomplete {
            pass.warn(
                segment,
                pos,
                format!(
                    "the last segment is cut short (the file ends {} bytes into its raw data{}); reading what is whole",
                    next_pos - data_pos,
                    if next_off == u64::MAX { ", its length was never written" } else { "" }
                ),
            );
        }
        pass.meta.segment_starts.push(pos);
        if toc & TOC_META_DATA != 0 {
            let n = data_pos - lead_end;
            if n > MAX_METADATA_BYTES {
                return Err(located(
                    segment,
                    pos + 20,
                    Problem::ImplausibleSize {
                        what: "the metadata length",
                        size: n,
                        limit: MAX_METADATA_BYTES,
                    },
                ));
            }
            let mut bytes = vec![0u8; n as usize];
            src.read_exact_at(lead_end, &mut bytes)?;
            let mut cur = Cur { b: &bytes, at: 0, base: lead_end, be, segment };
            pass.metadata(&mut cur, toc & TOC_NEW_OBJ_LIST != 0).map_err(PassError::Format)?;
        } else if pass.list.is_none() && toc & TOC_RAW_DATA != 0 && next_pos > data_pos {
            return Err(located(segment, pos, Problem::NoMetadata));
        }
        if toc & TOC_RAW_DATA != 0 && next_pos > data_pos {
            let region = Region {
                start: data_pos,
                len: next_pos - data_pos,
                be,
                interleaved: toc & TOC_INTERLEAVED != 0,
                incomplete,
                segment,
            };
            pass.layout(&region).map_err(PassError::Format)?;
        }
        pos = next_pos;
        segment += 1;
    }
    Ok(pass.meta)
}

fn located(segment: usize, offset: u64, problem: Problem) -> PassError {
    PassError::Format(Located { segment, offset, problem })
}

fn rd_u32(b: &[u8], be: bool) -> u32 {
    let a = [b[0], b[1], b[2], b[3]];
    if be { u32::from_be_bytes(a) } else { u32::from_le_bytes(a) }
}

fn rd_u64(b: &[u8], be: bool) -> u64 {
    let a = [b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]];
    if be { u64::from_be_bytes(a) } else { u64::from_le_bytes(a) }
}

/// A cursor over one segment's metadata bytes.
struct Cur<'a> {
    b: &'a [u8],
    at: usize,
    base: u64,
    be: bool,
    segment: usize,
}

impl Cur<'_> {
    fn offset(&self) -> u64 {
        self.base + self.at as u64
    }

    fn err(&self, problem: Problem) -> Located {
        Located { segment: self.segment, offset: self.offset(), problem }
    }

    fn remaining(&self) -> u64 {
        (self.b.len() - self.at) as u64
    }

    fn take(&mut self, n: usize, reading: &'static str) -> Result<&[u8], Located> {
        if self.b.len() - self.at < n {
            return Err(self.err(Problem::MetadataCutShort { reading }));
        }
        let s = &self.b[self.at..self.at + n];
        self.at += n;
        Ok(s)
    }

    fn u8(&mut self, reading: &'static str) -> Result<u8, Located> {
        Ok(self.take(1, reading)?[0])
    }

    fn u32(&mut self, reading: &'static str) -> Result<u32, Located> {
        let be = self.be;
        Ok(rd_u32(self.take(4, reading)?, be))
    }

    fn u64(&mut self, reading: &'static str) -> Result<u64, Located> {
        let be = self.be;
        Ok(rd_u64(self.take(8, reading)?, be))
    }

    /// A count of items of at least `min_bytes` each, checked against the bytes left.
    fn count(&mut self, what: &'static str, min_bytes: u64) -> Result<u32, Located> {
        let at = self.offset();
        let n = self.u32(what)?;
        let limit = self.remaining() / min_bytes;
        if u64::from(n) > limit {
            return Err(Located {
                segment: self.segment,
                offset: at,
                problem: Problem::ImplausibleSize { what, size: u64::from(n), limit },
            });
        }
        Ok(n)
    }

    fn string(&mut self, what: &'static str) -> Result<String, Located> {
        let at = self.offset();
        let n = self.u32(what)?;
        if u64::from(n) > self.remaining() {
            return Err(Located {
                segment: self.segment,
                offset: at,
                problem: Problem::ImplausibleSize { what, size: u64::from(n), limit: self.remaining() },
            });
        }
        let bytes = self.take(n as usize, what)?;
        match std::str::from_utf8(bytes) {
            Ok(s) => Ok(s.to_string()),
            Err(_) => {
                Err(Located { segment: self.segment, offset: at + 4, problem: Problem::NotUtf8 { what } })
            }
        }
    }

    fn data_type(&mut self, reading: &'static str) -> Result<DataType, Located> {
        let at = self.offset();
        let code = self.u32(reading)?;
        DataType::from_code(code).ok_or(Located {
            segment: self.segment,
            offset: at,
            problem: Problem::UnknownType { code },
        })
    }

    fn value(&mut self, ty: DataType) -> Result<Value, Located> {
        const R: &str = "property value";
        let be = self.be;
        Ok(match ty {
            DataType::I8 => Value::Int(i64::from(self.u8(R)? as i8)),
            DataType::I16 => {
                let b = self.take(2, R)?;
                let a = [b[0], b[1]];
                Value::Int(i64::from(if be { i16::from_be_bytes(a) } else { i16::from_le_bytes(a) }))
            }
            DataType::I32 => Value::Int(i64::from(self.u32(R)? as i32)),
            DataType::I64 => Value::Int(self.u64(R)? as i64),
            DataType::U8 => Value::UInt(u64::from(self.u8(R)?)),
            DataType::U16 => {
                let b = self.take(2, R)?;
                let a = [b[0], b[1]];
                Value::UInt(u64::from(if be { u16::from_be_bytes(a) } else { u16::from_le_bytes(a) }))
            }
            DataType::U32 => Value::UInt(u64::from(self.u32(R)?)),
            DataType::U64 => Value::UInt(self.u64(R)?),
            DataType::F32 | DataType::F32Unit => Value::Float(f64::from(f32::from_bits(self.u32(R)?))),
            DataType::F64 | DataType::F64Unit => Value::Float(f64::from_bits(self.u64(R)?)),
            DataType::String => Value::String(self.string("property string")?),
            DataType::Bool => Value::Bool(self.u8(R)? != 0),
            DataType::Timestamp => {
                let (a, b) = (self.u64(R)?, self.u64(R)?);
                let (seconds, fractions) = if be { (a as i64, b) } else { (b as i64, a) };
                Value::Timestamp(Timestamp { seconds, fractions })
            }
            DataType::ComplexF32 => {
                let re = f32::from_bits(self.u32(R)?);
                let im = f32::from_bits(self.u32(R)?);
                Value::Complex(f64::from(re), f64::from(im))
            }
            DataType::ComplexF64 => {
                let re = f64::from_bits(self.u64(R)?);
                let im = f64::from_bits(self.u64(R)?);
                Value::Complex(re, im)
            }
            other => {
                return Err(self.err(Problem::UnsupportedType { data_type: other, context: "a property" }));
            }
        })
    }
}

/// A segment's raw-data region.
struct Region {
    start: u64,
    len: u64,
    be: bool,
    interleaved: bool,
    incomplete: bool,
    segment: usize,
}

struct Pass {
    meta: Metadata,
    /// The current segment's object list (`None` before the first metadata).
    list: Option<Vec<Entry>>,
    gen_: u64,
}

impl Pass {
    fn warn(&mut self, segment: usize, offset: u64, message: String) {
        self.meta.warnings.push(TdmsWarning { segment: Some(segment), offset: Some(offset), message });
    }

    fn object(&mut self, path: String, cur: &Cur<'_>, at: u64) -> Result<usize, Located> {
        if let Some(&i) = self.meta.by_path.get(&path) {
            return Ok(i);
        }
        let kind = parse_path(&path).ok_or(Located {
            segment: cur.segment,
            offset: at,
            problem: Problem::BadPath { path: path.clone() },
        })?;
        let i = self.meta.objects.len();
        self.meta.objects.push(Object {
            kind,
            properties: Vec::new(),
            property_types: Vec::new(),
            prop_index: HashMap::new(),
            last_index: None,
            slot: 0,
            slot_gen: u64::MAX,
            data_type: None,
            sources: Vec::new(),
        });
        self.meta.by_path.insert(path, i);
        Ok(i)
    }

    fn metadata(&mut self, cur: &mut Cur<'_>, new_list: bool) -> Result<(), Located> {
        let mut list = match (new_list, self.list.take()) {
            (false, Some(prev)) => prev,
            _ => {
                self.gen_ += 1;
                Vec::new()
            }
        };
        let n = cur.count("the number of objects", 12)?;
        for _ in 0..n {
            let at = cur.offset();
            let path = cur.string("object path")?;
            let obj = self.object(path, cur, at)?;
            let index_at = cur.offset();
            let header = cur.u32("raw data index")?;
            let (index, has_data) = match header {
                INDEX_NO_DATA => (self.meta.objects[obj].last_index.clone(), false),
                INDEX_SAME_AS_PREVIOUS => match self.meta.objects[obj].last_index.clone() {
                    Some(ix) => (Some(ix), true),
                    None => {
                        return Err(Located {
                            segment: cur.segment,
                            offset: index_at,
                            problem: Problem::NoPreviousIndex { path: self.path_of(obj) },
                        });
                    }
                },
                INDEX_DAQMX_FORMAT_CHANGING | INDEX_DAQMX_DIGITAL_LINE | INDEX_DAQMX_DIGITAL_LINE_DOC => {
                    let ix = Arc::new(daqmx_index(cur, header != INDEX_DAQMX_FORMAT_CHANGING)?);
                    (Some(ix), true)
                }
                _ => (Some(Arc::new(plain_index(cur)?)), true),
            };
            let o = &mut self.meta.objects[obj];
            if has_data {
                o.last_index.clone_from(&index);
                if o.data_type.is_none() {
                    o.data_type = index.as_ref().map(|ix| ix.ty());
                }
            }
            let entry = Entry { obj, index, has_data };
            if o.slot_gen == self.gen_ && o.slot < list.len() && list[o.slot].obj == obj {
                list[o.slot] = entry;
            } else {
                o.slot = list.len();
                o.slot_gen = self.gen_;
                list.push(entry);
            }
            let np = cur.count("the number of properties", 9)?;
            for _ in 0..np {
                let name = cur.string("property name")?;
                let ty = cur.data_type("property type")?;
                let value = cur.value(ty)?;
                self.meta.objects[obj].set_property(name, ty, value);
            }
        }
        self.list = Some(list);
        Ok(())
    }

    fn path_of(&self, obj: usize) -> String {
        self.meta.by_path.iter().find(|(_, i)| **i == obj).map(|(p, _)| p.clone()).unwrap_or_default()
    }

    fn layout(&mut self, r: &Region) -> Result<(), Located> {
        let err = |why| Located { segment: r.segment, offset: r.start, problem: Problem::BadLayout { why } };
        let data: Vec<(usize, Arc<RawIndex>)> = self
            .list
            .as_ref()
            .map(|l| {
                l.iter()
                    .filter(|e| e.has_data)
                    .filter_map(|e| e.index.clone().map(|ix| (e.obj, ix)))
                    .collect()
            })
            .unwrap_or_default();
        if data.is_empty() {
            self.warn(
                r.segment,
                r.start,
                format!("{} bytes of raw data but no channel has data here; skipped", r.len),
            );
            return Ok(());
        }
        let n_daqmx = data.iter().filter(|(_, ix)| matches!(**ix, RawIndex::Daqmx { .. })).count();
        if n_daqmx > 0 && n_daqmx < data.len() {
            return Err(err("a mix of DAQmx and plain raw data in one segment"));
        }
        let mut placed: Vec<(usize, u32, Extent)> = Vec::new();
        let (chunk, rem) = if n_daqmx > 0 {
            self.layout_daqmx(r, &data, &mut placed).map_err(err)?
        } else {
            let has_strings =
                data.iter().any(|(_, ix)| matches!(**ix, RawIndex::Plain { ty: DataType::String, .. }));
            if r.interleaved && !(has_strings && data.len() == 1) {
                if has_strings {
                    return Err(err("interleaved data holding strings"));
                }
                layout_interleaved(r, &data, &mut placed).map_err(err)?
            } else {
                layout_contiguous(r, &data, &mut placed).map_err(err)?
            }
        };
        if chunk == 0 {
            self.warn(
                r.segment,
                r.start,
                format!("{} bytes of raw data but the channels hold 0 bytes; skipped", r.len),
            );
            return Ok(());
        }
        if rem != 0 && !r.incomplete {
            self.warn(
                r.segment,
                r.start,
                format!(
                    "the raw data ({} bytes) is not a whole number of {chunk}-byte chunks; read {} whole chunks and what is whole of the last",
                    r.len,
                    r.len / chunk
                ),
            );
        }
        for (obj, source, e) in placed {
            self.meta.objects[obj].source(source).push(e);
        }
        Ok(())
    }

    fn layout_daqmx(
        &self,
        r: &Region,
        data: &[(usize, Arc<RawIndex>)],
        placed: &mut Vec<(usize, u32, Extent)>,
    ) -> Result<(u64, u64), &'static str> {
        let mut widths: Option<&[u32]> = None;
        let mut dims: Vec<u64> = Vec::new();
        for (_, ix) in data {
            let RawIndex::Daqmx { count, scalers, widths: w, .. } = &**ix else { unreachable!() };
            match widths {
                None => {
                    widths = Some(w);
                    dims = vec![0; w.len()];
                }
                Some(prev) if prev != &w[..] => {
                    return Err("DAQmx channels with different raw buffer widths");
                }
                _ => {}
            }
            for s in scalers {
                let b = s.buffer as usize;
                dims[b] = dims[b].max(*count);
            }
        }
        let widths = widths.unwrap_or(&[]);
        let mut starts = Vec::with_capacity(dims.len());
        let mut chunk: u128 = 0;
        for (d, w) in dims.iter().zip(widths) {
            starts.push(chunk as u64);
            chunk += u128::from(*d) * u128::from(*w);
        }
        if chunk > u128::from(u64::MAX) {
            return Err("the DAQmx chunk size overflows");
        }
        let chunk = chunk as u64;
        if chunk == 0 {
            return Ok((0, r.len));
        }
        let (n_full, rem) = (r.len / chunk, r.len % chunk);
        // The last, short chunk fills the buffers in order.
        let mut partial = vec![0u64; dims.len()];
        let mut left = rem;
        for (b, (d, w)) in dims.iter().zip(widths).enumerate() {
            let bytes = d * u64::from(*w);
            if left > bytes {
                partial[b] = *d;
                left -= bytes;
            } else {
                partial[b] = if *w == 0 { 0 } else { left / u64::from(*w) };
                break;
            }
        }
        for (obj, ix) in data {
            let RawIndex::Daqmx { ty, scalers, .. } = &**ix else { unreachable!() };
            for s in scalers {
                let b = s.buffer as usize;
                let source = if *ty == DataType::DaqmxRaw { s.scale_id } else { RAW_SOURCE };
                let decode = Decode { ty: s.ty, big_endian: r.be, bit: s.bit };
                let base = Extent {
                    offset: r.start + starts[b] + u64::from(s.byte_offset),
                    count: dims[b],
                    stride: u64::from(widths[b]),
                    n_chunks: n_full,
                    chunk_bytes: chunk,
                    str_bytes: 0,
                    decode,
                };
                placed.push((*obj, source, base));
                if partial[b] > 0 {
                    let e = Extent {
                        offset: base.offset + n_full * chunk,
                        count: partial[b],
                        n_chunks: 1,
                        ..base
                    };
                    placed.push((*obj, source, e));
                }
            }
        }
        Ok((chunk, rem))
    }
}

fn layout_interleaved(
    r: &Region,
    data: &[(usize, Arc<RawIndex>)],
    placed: &mut Vec<(usize, u32, Extent)>,
) -> Result<(u64, u64), &'static str> {
    let mut count = None;
    let mut row = 0u64;
    for (_, ix) in data {
        let RawIndex::Plain { ty, count: c, .. } = &**ix else { unreachable!() };
        if *count.get_or_insert(*c) != *c {
            return Err("interleaved channels with different numbers of values");
        }
        row += u64::from(ty.size().unwrap_or(0));
    }
    let count = count.unwrap_or(0);
    let Some(chunk) = count.checked_mul(row) else { return Err("the chunk size overflows") };
    if chunk == 0 {
        return Ok((0, r.len));
    }
    let (n_full, rem) = (r.len / chunk, r.len % chunk);
    let rows = rem / row;
    let mut col = 0u64;
    for (obj, ix) in data {
        let RawIndex::Plain { ty, .. } = &**ix else { unreachable!() };
        let decode = Decode { ty: *ty, big_endian: r.be, bit: None };
        let base = Extent {
            offset: r.start + col,
            count,
            stride: row,
            n_chunks: n_full,
            chunk_bytes: chunk,
            str_bytes: 0,
            decode,
        };
        placed.push((*obj, RAW_SOURCE, base));
        if rows > 0 {
            placed.push((
                *obj,
                RAW_SOURCE,
                Extent { offset: base.offset + n_full * chunk, count: rows, n_chunks: 1, ..base },
            ));
        }
        col += u64::from(ty.size().unwrap_or(0));
    }
    Ok((chunk, rem))
}

fn layout_contiguous(
    r: &Region,
    data: &[(usize, Arc<RawIndex>)],
    placed: &mut Vec<(usize, u32, Extent)>,
) -> Result<(u64, u64), &'static str> {
    let mut chunk: u64 = 0;
    for (_, ix) in data {
        let RawIndex::Plain { bytes, .. } = &**ix else { unreachable!() };
        chunk = chunk.checked_add(*bytes).ok_or("the chunk size overflows")?;
    }
    if chunk == 0 {
        return Ok((0, r.len));
    }
    let (n_full, rem) = (r.len / chunk, r.len % chunk);
    let any_string = data.iter().any(|(_, ix)| matches!(**ix, RawIndex::Plain { ty: DataType::String, .. }));
    // Values of the last, short chunk: a crash cut the channels off in
    // order; otherwise each channel holds its share of what is there.
    let mut left = rem;
    let mut offset = 0u64;
    let mut partial_offset = 0u64;
    for (obj, ix) in data {
        let RawIndex::Plain { ty, count, bytes } = &**ix else { unreachable!() };
        let decode = Decode { ty: *ty, big_endian: r.be, bit: None };
        let is_string = *ty == DataType::String;
        let size = u64::from(ty.size().unwrap_or(0));
        let base = Extent {
            offset: r.start + offset,
            count: *count,
            stride: size,
            n_chunks: n_full,
            chunk_bytes: chunk,
            str_bytes: if is_string { bytes.saturating_sub(count.saturating_mul(4)) } else { 0 },
            decode,
        };
        placed.push((*obj, RAW_SOURCE, base));
        offset += bytes;
        if rem > 0 && !any_string && size > 0 {
            let n = if r.incomplete {
                let n = if left > *bytes { *count } else { left / size };
                left = left.saturating_sub(*bytes);
                n
            } else {
                ((u128::from(*count) * u128::from(rem)) / u128::from(chunk)) as u64
            };
            if n > 0 {
                let e = Extent {
                    offset: r.start + n_full * chunk + partial_offset,
                    count: n,
                    n_chunks: 1,
                    ..base
                };
                placed.push((*obj, RAW_SOURCE, e));
            }
            partial_offset += n * size;
        }
    }
    Ok((chunk, rem))
}

fn plain_index(cur: &mut Cur<'_>) -> Result<RawIndex, Located> {
    let ty_at = cur.offset();
    let ty = cur.data_type("raw data type")?;
    let dimension = cur.u32("raw data dimension")?;
    if dimension != 1 {
        return Err(cur.err(Problem::BadDimension { dimension }));
    }
    let count = cur.u64("number of values")?;
    let bytes = match ty {
        DataType::String => {
            let b = cur.u64("string data size")?;
            if count.checked_mul(4).is_none_or(|min| b < min) {
                return Err(Located {
                    segment: cur.segment,
                    offset: ty_at,
                    problem: Problem::BadLayout { why: "string data smaller than its offsets" },
                });
            }
            b
        }
        DataType::Void if count == 0 => 0,
        _ => match ty.size() {
            Some(s) => count.checked_mul(u64::from(s)).ok_or(Located {
                segment: cur.segment,
                offset: ty_at,
                problem: Problem::ImplausibleSize {
                    what: "the number of values",
                    size: count,
                    limit: u64::MAX / u64::from(s),
                },
            })?,
            None => {
                return Err(Located {
                    segment: cur.segment,
                    offset: ty_at,
                    problem: Problem::UnsupportedType { data_type: ty, context: "raw data" },
                });
            }
        },
    };
    Ok(RawIndex::Plain { ty, count, bytes })
}

fn daqmx_index(cur: &mut Cur<'_>, digital: bool) -> Result<RawIndex, Located> {
    let ty = cur.data_type("DAQmx channel data type")?;
    let dimension = cur.u32("raw data dimension")?;
    if dimension != 1 {
        return Err(cur.err(Problem::BadDimension { dimension }));
    }
    let count = cur.u64("DAQmx chunk size")?;
    let n = cur.count("the number of DAQmx scalers", 17)?;
    let mut scalers = Vec::with_capacity(n as usize);
    for _ in 0..n {
        let at = cur.offset();
        let code = cur.u32("DAQmx scaler data type")?;
        let sty = DataType::from_daqmx_code(code).ok_or(Located {
            segment: cur.segment,
            offset: at,
            problem: Problem::UnknownType { code },
        })?;
        let buffer = cur.u32("DAQmx raw buffer index")?;
        let offset = cur.u32("DAQmx raw byte offset")?;
        if digital {
            cur.u8("DAQmx sample format bitmap")?;
        } else {
            cur.u32("DAQmx sample format bitmap")?;
        }
        let scale_id = cur.u32("DAQmx scale id")?;
        let (byte_offset, bit) =
            if digital { (offset / 8, Some((offset % 8) as u8)) } else { (offset, None) };
        scalers.push((at, Scaler { ty: sty, buffer, byte_offset, bit, scale_id }));
    }
    let nw = cur.count("the number of DAQmx raw data widths", 4)?;
    let mut widths = Vec::with_capacity(nw as usize);
    for _ in 0..nw {
        widths.push(cur.u32("DAQmx raw data width")?);
    }
    for (at, s) in &scalers {
        let fits = widths
            .get(s.buffer as usize)
            .is_some_and(|w| u64::from(s.byte_offset) + u64::from(s.ty.size().unwrap_or(0)) <= u64::from(*w));
        if !fits {
            return Err(Located {
                segment: cur.segment,
                offset: *at,
                problem: Problem::BadLayout { why: "a DAQmx scaler outside its raw buffer's width" },
            });
        }
    }
    if ty != DataType::DaqmxRaw && scalers.len() != 1 {
        return Err(cur.err(Problem::BadLayout { why: "a typed DAQmx channel needs exactly one scaler" }));
    }
    Ok(RawIndex::Daqmx { ty, count, scalers: scalers.into_iter().map(|(_, s)| s).collect(), widths })
}

/// Parses `/`, `/'group'`, `/'group'/'channel'` (a `'` inside a name is `''`).
pub(crate) fn parse_path(path: &str) -> Option<Kind> {
    if path == "/" {
        return Some(Kind::Root);
    }
    let mut parts = Vec::new();
    let mut chars = path.chars().peekable();
    while chars.peek().is_some() {
        if chars.next()? != '/' || chars.next()? != '\'' {
            return None;
        }
        let mut name = String::new();
        loop {
            match chars.next()? {
                '\'' if chars.peek() == Some(&'\'') => {
                    chars.next();
                    name.push('\'');
                }
                '\'' => break,
                c => name.push(c),
            }
        }
        parts.push(name);
    }
    let mut it = parts.into_iter();
    match (it.next(), it.next(), it.next()) {
        (Some(g), None, None) => Some(Kind::Group(g)),
        (Some(g), Some(c), None) => Some(Kind::Channel(g, c)),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_parse_with_escaped_quotes() {
        assert_eq!(parse_path("/"), Some(Kind::Root));
        assert_eq!(parse_path("/'g'"), Some(Kind::Group("g".into())));
        assert_eq!(parse_path("/'it''s'/'c/h'"), Some(Kind::Channel("it's".into(), "c/h".into())));
        assert_eq!(parse_path("/'a'/'b'/'c'"), None);
        assert_eq!(parse_path("/'open"), None);
        assert_eq!(parse_path("g"), None);
        assert_eq!(parse_path(""), None);
    }

    fn ext(offset: u64) -> Extent {
        Extent {
            offset,
            count: 10,
            stride: 8,
            n_chunks: 1,
            chunk_bytes: 80,
            str_bytes: 0,
            decode: Decode { ty: DataType::F64, big_endian: false, bit: None },
        }
    }

    #[test]
    fn regular_segments_fold_into_one_extent() {
        let mut s = SourceData::default();
        for k in 0..1000 {
            s.push(ext(100 + k * 200));
        }
        assert_eq!(s.extents.len(), 1);
        assert_eq!(s.extents[0].n_chunks, 1000);
        assert_eq!(s.extents[0].chunk_bytes, 200);
        assert_eq!(s.total, 10_000);
        // A break in the pattern starts a new extent.
        s.push(ext(100 + 1000 * 200 + 5));
        assert_eq!(s.extents.len(), 2);
        // Overlapping periods never fold.
        let mut t = SourceData::default();
        t.push(ext(0));
        t.push(ext(40));
        assert_eq!(t.extents.len(), 2);
    }
}
