//! A small TDMS writer for tests: what LabVIEW's "TDMS Write" leaves on
//! disk for float64 and timestamp channels, written from the format's
//! description (docs/tdms.md), not from the reader.
//!
//! Each segment carries a new object list with every channel that has
//! values left (the first segment also the file's, the groups' and the
//! channels' properties); a channel that has run out gets "no data in this
//! segment". Raw data is contiguous, little-endian.

use std::path::Path;

/// Seconds from 1904-01-01 (LabVIEW's epoch) to 1970-01-01.
pub const LV_EPOCH_S: i64 = 2_082_844_800;

/// A property value, with the TDMS type it is written as.
#[derive(Debug, Clone)]
pub enum P {
    Str(String),
    I32(i32),
    U64(u64),
    F64(f64),
    Bool(bool),
    /// Seconds since 1904-01-01 UTC and 2⁻⁶⁴ fractions.
    Time(i64, u64),
}

/// A TDMS timestamp for a time given as whole Unix seconds plus a fraction in [0, 1).
pub fn stamp(unix_s: i64, frac: f64) -> (i64, u64) {
    (unix_s + LV_EPOCH_S, (frac * 18_446_744_073_709_551_616.0) as u64)
}

/// A channel's values.
#[derive(Debug, Clone)]
pub enum Data {
    F64(Vec<f64>),
    /// Timestamps as (seconds since 1904, 2⁻⁶⁴ fractions).
    Time(Vec<(i64, u64)>),
}

impl Data {
    fn len(&self) -> usize {
        match self {
            Data::F64(v) => v.len(),
            Data::Time(v) => v.len(),
        }
    }
}

/// One channel.
#[derive(Debug, Clone)]
pub struct Chan {
    pub group: String,
    pub name: String,
    pub props: Vec<(String, P)>,
    pub data: Data,
}

impl Chan {
    pub fn f64(group: &str, name: &str, props: Vec<(String, P)>, v: Vec<f64>) -> Chan {
        Chan { group: group.into(), name: name.into(), props, data: Data::F64(v) }
    }
}

/// `wf_increment`, `wf_start_time` (Unix seconds, whole), `wf_start_offset` and `unit_string`.
pub fn waveform(increment_s: f64, start_unix_s: i64, unit: &str) -> Vec<(String, P)> {
    vec![
        ("unit_string".into(), P::Str(unit.into())),
        ("wf_increment".into(), P::F64(increment_s)),
        ("wf_start_time".into(), P::Time(start_unix_s + LV_EPOCH_S, 0)),
        ("wf_start_offset".into(), P::F64(0.0)),
    ]
}

/// A whole file.
#[derive(Debug, Clone, Default)]
pub struct Tdms {
    pub props: Vec<(String, P)>,
    pub groups: Vec<(String, Vec<(String, P)>)>,
    pub channels: Vec<Chan>,
    /// Values per channel per segment (0: one segment).
    pub segment_len: usize,
}

fn s(out: &mut Vec<u8>, text: &str) {
    out.extend_from_slice(&(text.len() as u32).to_le_bytes());
    out.extend_from_slice(text.as_bytes());
}

fn props(out: &mut Vec<u8>, list: &[(String, P)]) {
    out.extend_from_slice(&(list.len() as u32).to_le_bytes());
    for (name, v) in list {
        s(out, name);
        let (ty, bytes): (u32, Vec<u8>) = match v {
            P::Str(x) => {
                let mut b = Vec::new();
                s(&mut b, x);
                (0x20, b)
            }
            P::I32(x) => (3, x.to_le_bytes().to_vec()),
            P::U64(x) => (8, x.to_le_bytes().to_vec()),
            P::F64(x) => (10, x.to_le_bytes().to_vec()),
            P::Bool(x) => (0x21, vec![u8::from(*x)]),
            P::Time(sec, frac) => (0x44, [frac.to_le_bytes(), sec.to_le_bytes()].concat()),
        };
        out.extend_from_slice(&ty.to_le_bytes());
        out.extend_from_slice(&bytes);
    }
}

fn path(parts: &[&str]) -> String {
    parts.iter().map(|p| format!("/'{}'", p.replace('\'', "''"))).collect()
}

impl Tdms {
    pub fn bytes(&self) -> Vec<u8> {
        let longest = self.channels.iter().map(|c| c.data.len()).max().unwrap_or(0);
        let per = if self.segment_len == 0 { longest.max(1) } else { self.segment_len };
        let mut out = Vec::new();
        let mut seg = 0usize;
        loop {
            let (a, first) = (seg * per, seg == 0);
            if !first && a >= longest {
                break;
            }
            let mut meta = Vec::new();
            let mut data = Vec::new();
            let mut objects = 0u32;
            if first {
                s(&mut meta, "/");
                meta.extend_from_slice(&u32::MAX.to_le_bytes());
                props(&mut meta, &self.props);
                objects += 1;
                for (g, p) in &self.groups {
                    s(&mut meta, &path(&[g]));
                    meta.extend_from_slice(&u32::MAX.to_le_bytes());
                    props(&mut meta, p);
                    objects += 1;
                }
            }
            for c in &self.channels {
                let n = c.data.len().saturating_sub(a).min(per);
                s(&mut meta, &path(&[&c.group, &c.name]));
                objects += 1;
                if n == 0 {
                    meta.extend_from_slice(&u32::MAX.to_le_bytes());
                } else {
                    let ty: u32 = match c.data {
                        Data::F64(_) => 10,
                        Data::Time(_) => 0x44,
                    };
                    meta.extend_from_slice(&20u32.to_le_bytes());
                    meta.extend_from_slice(&ty.to_le_bytes());
                    meta.extend_from_slice(&1u32.to_le_bytes());
                    meta.extend_from_slice(&(n as u64).to_le_bytes());
                    match &c.data {
                        Data::F64(v) => {
                            v[a..a + n].iter().for_each(|x| data.extend_from_slice(&x.to_le_bytes()))
                        }
                        Data::Time(v) => v[a..a + n].iter().for_each(|(sec, frac)| {
                            data.extend_from_slice(&frac.to_le_bytes());
                            data.extend_from_slice(&sec.to_le_bytes());
                        }),
                    }
                }
                props(&mut meta, if first { &c.props } else { &[] });
            }
            let mut m = objects.to_le_bytes().to_vec();
            m.extend_from_slice(&meta);
            let toc: u32 = 2 | 4 | if data.is_empty() { 0 } else { 8 };
            out.extend_from_slice(b"TDSm");
            out.extend_from_slice(&toc.to_le_bytes());
            out.extend_from_slice(&4713u32.to_le_bytes());
            out.extend_from_slice(&((m.len() + data.len()) as u64).to_le_bytes());
            out.extend_from_slice(&(m.len() as u64).to_le_bytes());
            out.extend_from_slice(&m);
            out.extend_from_slice(&data);
            seg += 1;
        }
        out
    }

    pub fn write(&self, to: &Path) {
        std::fs::write(to, self.bytes()).unwrap();
    }
}
