//! TDMS data types, property values and timestamps.
//!
//! A TDMS file names every value's type by a 32-bit code (the same codes for
//! properties and raw data); DAQmx raw data uses a second, smaller set of
//! codes for the samples a card writes. Timestamps count seconds and
//! 2⁻⁶⁴ fractions of a second from 1904-01-01 00:00:00 UTC, LabVIEW's epoch.

use std::fmt;

/// The type of a TDMS value (property or raw data), by its code in the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum DataType {
    /// No value (code 0).
    Void,
    /// Signed 8-bit integer.
    I8,
    /// Signed 16-bit integer.
    I16,
    /// Signed 32-bit integer.
    I32,
    /// Signed 64-bit integer.
    I64,
    /// Unsigned 8-bit integer.
    U8,
    /// Unsigned 16-bit integer.
    U16,
    /// Unsigned 32-bit integer.
    U32,
    /// Unsigned 64-bit integer.
    U64,
    /// IEEE 754 single.
    F32,
    /// IEEE 754 double.
    F64,
    /// LabVIEW extended float (not readable: no fixed layout across platforms).
    Extended,
    /// Single with a unit (the unit is a property).
    F32Unit,
    /// Double with a unit (the unit is a property).
    F64Unit,
    /// Extended with a unit (not readable).
    ExtendedUnit,
    /// UTF-8 string.
    String,
    /// Boolean, one byte.
    Bool,
    /// Timestamp: seconds and 2⁻⁶⁴ fractions since 1904-01-01 UTC.
    Timestamp,
    /// Fixed-point (not readable).
    FixedPoint,
    /// Complex of two singles.
    ComplexF32,
    /// Complex of two doubles.
    ComplexF64,
    /// DAQmx raw data: the samples are described by the channel's scalers.
    DaqmxRaw,
}

impl DataType {
    /// The type named by a TDMS type code, if the code is known.
    pub fn from_code(code: u32) -> Option<DataType> {
        Some(match code {
            0 => DataType::Void,
            1 => DataType::I8,
            2 => DataType::I16,
            3 => DataType::I32,
            4 => DataType::I64,
            5 => DataType::U8,
            6 => DataType::U16,
            7 => DataType::U32,
            8 => DataType::U64,
            9 => DataType::F32,
            10 => DataType::F64,
            11 => DataType::Extended,
            0x19 => DataType::F32Unit,
            0x1A => DataType::F64Unit,
            0x1B => DataType::ExtendedUnit,
            0x20 => DataType::String,
            0x21 => DataType::Bool,
            0x44 => DataType::Timestamp,
            0x4F => DataType::FixedPoint,
            0x0008_000C => DataType::ComplexF32,
            0x0010_000D => DataType::ComplexF64,
            0xFFFF_FFFF => DataType::DaqmxRaw,
            _ => return None,
        })
    }

    /// The type of a DAQmx scaler's samples, by its (DAQmx-specific) code.
    pub fn from_daqmx_code(code: u32) -> Option<DataType> {
        Some(match code {
            0 => DataType::U8,
            1 => DataType::I8,
            2 => DataType::U16,
            3 => DataType::I16,
            4 => DataType::U32,
            5 => DataType::I32,
            6 => DataType::U64,
            7 => DataType::I64,
            8 => DataType::F32,
            9 => DataType::F64,
            0xFFFF_FFFF => DataType::Timestamp,
            _ => return None,
        })
    }

    /// Bytes per value in raw data; `None` for strings and unreadable types.
    pub fn size(self) -> Option<u32> {
        Some(match self {
            DataType::I8 | DataType::U8 | DataType::Bool => 1,
            DataType::I16 | DataType::U16 => 2,
            DataType::I32 | DataType::U32 | DataType::F32 | DataType::F32Unit => 4,
            DataType::I64 | DataType::U64 | DataType::F64 | DataType::F64Unit | DataType::ComplexF32 => 8,
            DataType::Timestamp | DataType::ComplexF64 => 16,
            _ => return None,
        })
    }

    /// Whether values of this type read as one real number each (integers,
    /// floats, booleans as 0/1, timestamps as Unix seconds).
    pub fn is_real(self) -> bool {
        matches!(
            self,
            DataType::I8
                | DataType::I16
                | DataType::I32
                | DataType::I64
                | DataType::U8
                | DataType::U16
                | DataType::U32
                | DataType::U64
                | DataType::F32
                | DataType::F64
                | DataType::F32Unit
                | DataType::F64Unit
                | DataType::Bool
                | DataType::Timestamp
                | DataType::DaqmxRaw
        )
    }

    /// A short lower-case name (`"f64"`, `"string"`, `"daqmx_raw"`, …).
    pub fn name(self) -> &'static str {
        match self {
            DataType::Void => "void",
            DataType::I8 => "i8",
            DataType::I16 => "i16",
            DataType::I32 => "i32",
            DataType::I64 => "i64",
            DataType::U8 => "u8",
            DataType::U16 => "u16",
            DataType::U32 => "u32",
            DataType::U64 => "u64",
            DataType::F32 => "f32",
            DataType::F64 => "f64",
            DataType::Extended => "extended",
            DataType::F32Unit => "f32_unit",
            DataType::F64Unit => "f64_unit",
            DataType::ExtendedUnit => "extended_unit",
            DataType::String => "string",
            DataType::Bool => "bool",
            DataType::Timestamp => "timestamp",
            DataType::FixedPoint => "fixed_point",
            DataType::ComplexF32 => "complex_f32",
            DataType::ComplexF64 => "complex_f64",
            DataType::DaqmxRaw => "daqmx_raw",
        }
    }
}

impl fmt::Display for DataType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Seconds from LabVIEW's epoch (1904-01-01 UTC) to the Unix epoch.
pub const LABVIEW_EPOCH_TO_UNIX_S: i64 = 2_082_844_800;

/// A TDMS timestamp: whole seconds since 1904-01-01 00:00:00 UTC and
/// 2⁻⁶⁴ fractions of a second.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Timestamp {
    /// Seconds since 1904-01-01 00:00:00 UTC (leap seconds ignored).
    pub seconds: i64,
    /// Fractions of a second, in units of 2⁻⁶⁴ s.
    pub fractions: u64,
}

impl Timestamp {
    /// Seconds since the Unix epoch, as a double (µs-exact for present dates).
    pub fn unix_seconds(self) -> f64 {
        (self.seconds - LABVIEW_EPOCH_TO_UNIX_S) as f64 + self.fractions as f64 / 18_446_744_073_709_551_616.0
    }

    /// Whether this is LabVIEW's "no time" value (the epoch itself).
    pub fn is_zero(self) -> bool {
        self.seconds == 0 && self.fractions == 0
    }

    /// The time as RFC 3339 UTC with microseconds (`1970-01-01T00:00:00.000000Z`),
    /// for dates from 1970 on; earlier dates as `unix:SECONDS`.
    pub fn to_rfc3339(self) -> String {
        let unix = self.seconds - LABVIEW_EPOCH_TO_UNIX_S;
        let micros = ((self.fractions as u128 * 1_000_000) >> 64) as u64;
        if unix >= 0 {
            let t = std::time::UNIX_EPOCH + std::time::Duration::new(unix as u64, (micros * 1000) as u32);
            humantime::format_rfc3339_micros(t).to_string()
        } else {
            format!("unix:{}", self.unix_seconds())
        }
    }
}

/// A property's value, with the type it had in the file.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum Value {
    /// A signed integer (i8 … i64).
    Int(i64),
    /// An unsigned integer (u8 … u64).
    UInt(u64),
    /// A float (single or double, with or without unit).
    Float(f64),
    /// A boolean.
    Bool(bool),
    /// A string.
    String(String),
    /// A timestamp.
    Timestamp(Timestamp),
    /// A complex number (real, imaginary).
    Complex(f64, f64),
}

impl Value {
    /// The value as a double where it is a number (integers, floats, bools).
    pub fn as_f64(&self) -> Option<f64> {
        match *self {
            Value::Int(v) => Some(v as f64),
            Value::UInt(v) => Some(v as f64),
            Value::Float(v) => Some(v),
            Value::Bool(v) => Some(if v { 1.0 } else { 0.0 }),
            _ => None,
        }
    }

    /// The value as a string slice where it is a string.
    pub fn as_str(&self) -> Option<&str> {
        match self {
            Value::String(s) => Some(s),
            _ => None,
        }
    }

    /// The value as JSON: numbers as numbers (non-finite as `null`),
    /// timestamps as RFC 3339 strings, complex as `[re, im]`.
    pub fn to_json(&self) -> serde_json::Value {
        use serde_json::Value as J;
        match self {
            Value::Int(v) => J::from(*v),
            Value::UInt(v) => J::from(*v),
            Value::Float(v) => serde_json::Number::from_f64(*v).map_or(J::Null, J::Number),
            Value::Bool(v) => J::Bool(*v),
            Value::String(s) => J::String(s.clone()),
            Value::Timestamp(t) => J::String(t.to_rfc3339()),
            Value::Complex(re, im) => J::Array(vec![
                serde_json::Number::from_f64(*re).map_or(J::Null, J::Number),
                serde_json::Number::from_f64(*im).map_or(J::Null, J::Number),
            ]),
        }
    }
}

impl fmt::Display for Value {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Value::Int(v) => write!(f, "{v}"),
            Value::UInt(v) => write!(f, "{v}"),
            Value::Float(v) => write!(f, "{v}"),
            Value::Bool(v) => write!(f, "{v}"),
            Value::String(s) => f.write_str(s),
            Value::Timestamp(t) => f.write_str(&t.to_rfc3339()),
            Value::Complex(re, im) => write!(f, "{re}{im:+}i"),
        }
    }
}
