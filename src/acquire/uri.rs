//! Instrument addresses (docs/contracts.md §2.5), parsed once into types.
//!
//! ```text
//! serial:///dev/ttyUSB0?baud=115200&format=ati-ascii&cpf=1000000&cpt=1000000
//! tcp://10.0.0.5:4001?format=gauge-frames&cal=calibration/sim-gamma-si-130-10.cal&bias=start
//! netft://192.168.1.1?mode=buffered            (counts per unit from READCALINFO)
//! netft://192.168.1.1:49152?cpf=1000000&cpt=1000000&force_unit=N&torque_unit=Nm
//! tcp://127.0.0.1:5000?format=tunnel-text
//! replay:runs/c1/sphere-a0?speed=2             (speed=max: as fast as it goes)
//! ```
//!
//! Why types: an address is read here, once, with the `url` crate (so a
//! value can be percent-encoded: `cal=my%20cals/a%26b.cal` is the file
//! `my cals/a&b.cal`), and becomes an [`Instrument`] whose variants carry
//! exactly what that kind of instrument needs, already checked: a gauge
//! stream holds its calibration path, bias mode and tool transform, an
//! `ati-ascii` stream its counts per unit. Nothing downstream looks at a
//! parameter string again.
//!
//! Parameters are checked: an unknown one (a typo) or one that does not
//! belong to the scheme or format is refused with the list of those that do,
//! and a bad value is refused naming the parameter and what was expected.
//! `sim:` names the built-in virtual rig, which `wtdaq demo` and `wtdaq sim`
//! start; `wtdaq acquire` refuses it here with that hint.

use std::fmt;
use std::path::PathBuf;

use crate::calibration::ToolTransform;
use crate::protocol::lines::shorten;
use crate::protocol::netft::{CALINFO_PORT, CountsPerUnit, RDT_PORT};

/// The fastest nominal sample rate accepted, Hz.
pub(super) const MAX_RATE_HZ: f64 = 1e6;

/// The largest reorder window an address may ask for (`window=`), samples.
pub(super) const MAX_WINDOW: usize = 1 << 20;

/// The wire format of a byte stream (`format=`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// ATI controller `QS` lines (§2.2).
    AtiAscii,
    /// `seq,g0..g5[,thermistor]` lines (§2.3).
    GaugeText,
    /// Binary gauge frames with CRC (§2.3).
    GaugeFrames,
    /// Tunnel lines with optional `*HH` checksum (§2.4).
    TunnelText,
}

/// Why an instrument address was refused: the address as given (cut to
/// [`crate::protocol::lines::MAX_QUOTE`] characters) and what is wrong
/// with which part of it.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("instrument address `{address}`: {problem}")]
pub struct UriError {
    /// The address as given, shortened.
    pub address: String,
    /// What is wrong, naming the parameter or part (`` `baud=` is required ``).
    pub problem: String,
}

/// What is wrong with one part of an address; [`Uri::parse`] adds the
/// address to make a [`UriError`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
struct Problem(String);

impl From<String> for Problem {
    fn from(s: String) -> Problem {
        Problem(s)
    }
}

impl From<&str> for Problem {
    fn from(s: &str) -> Problem {
        Problem(s.to_owned())
    }
}

impl Format {
    fn parse(s: &str) -> Result<Format, Problem> {
        Ok(match s {
            "ati-ascii" => Format::AtiAscii,
            "gauge-text" => Format::GaugeText,
            "gauge-frames" => Format::GaugeFrames,
            "tunnel-text" => Format::TunnelText,
            other => {
                return Err(Problem(format!(
                    "`format={}` is unknown (expected ati-ascii, gauge-text, gauge-frames or tunnel-text)",
                    shorten(other)
                )));
            }
        })
    }
    /// The name used in URIs.
    pub fn name(self) -> &'static str {
        match self {
            Format::AtiAscii => "ati-ascii",
            Format::GaugeText => "gauge-text",
            Format::GaugeFrames => "gauge-frames",
            Format::TunnelText => "tunnel-text",
        }
    }
}

/// How gauge streams are biased.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BiasMode {
    /// The mean of the first 0.5 s (wind off).
    Start,
    /// No bias.
    None,
}

impl BiasMode {
    /// The name used in URIs and `run.toml`.
    pub fn name(self) -> &'static str {
        match self {
            BiasMode::Start => "start",
            BiasMode::None => "none",
        }
    }
}

/// What a byte stream (`tcp://`, `serial://`) carries and what it needs.
#[derive(Debug, Clone, PartialEq)]
pub enum StreamSetup {
    /// ATI controller lines in counts, with their counts per unit.
    Ft {
        /// `cpf=`, `cpt=`, `force_unit=`, `torque_unit=`.
        counts: CountsPerUnit,
    },
    /// Raw gauge volts, calibrated with a `.cal` file.
    Gauge {
        /// `gauge-text` or `gauge-frames`.
        format: Format,
        /// `cal=`: the ATI calibration file.
        cal: PathBuf,
        /// `bias=` (default `start`).
        bias: BiasMode,
        /// `tool=dx,dy,dz,rx,ry,rz`, if given.
        tool: Option<ToolTransform>,
    },
    /// The tunnel's q, T, ρ, v lines.
    Tunnel,
}

impl StreamSetup {
    /// The `format=` this setup came from.
    pub fn format(&self) -> Format {
        match self {
            StreamSetup::Ft { .. } => Format::AtiAscii,
            StreamSetup::Gauge { format, .. } => *format,
            StreamSetup::Tunnel => Format::TunnelText,
        }
    }
}

/// What a `netft://` sensor is asked for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NetftSetup {
    /// Counts per unit from the address; `None`: asked over READCALINFO.
    pub counts: Option<CountsPerUnit>,
    /// `mode=buffered` (default `realtime`).
    pub buffered: bool,
    /// `bias=start`: send the software-bias command before streaming.
    pub bias_at_start: bool,
    /// `calport=`: the READCALINFO TCP port.
    pub calport: u16,
}

/// Where an instrument is and what it speaks.
#[derive(Debug, Clone, PartialEq)]
pub enum Instrument {
    /// A serial port.
    Serial {
        /// The device path (`/dev/ttyUSB0`).
        device: String,
        /// `baud=`.
        baud: u32,
        /// What the stream carries.
        stream: StreamSetup,
    },
    /// A TCP stream.
    Tcp {
        /// `HOST:PORT` to connect to.
        addr: String,
        /// What the stream carries.
        stream: StreamSetup,
    },
    /// An ATI Net F/T or Axia sensor.
    Netft {
        /// `HOST:PORT` of its UDP interface (port 49152 unless given).
        addr: String,
        /// The request and counts.
        setup: NetftSetup,
    },
    /// Analog inputs of an NI DAQ device, read through NI-DAQmx (§10).
    Daqmx(Box<super::daqmx::DaqmxAddress>),
    /// A recorded run folder played back.
    Replay {
        /// The run folder.
        dir: PathBuf,
        /// `speed=` (device seconds per second); `None`: `speed=max`.
        speed: Option<f64>,
    },
}

/// A parsed instrument address: the [`Instrument`] and the parameters every address takes.
#[derive(Debug, Clone, PartialEq)]
pub struct Uri {
    text: String,
    /// What and where the instrument is.
    pub instrument: Instrument,
    /// `rate=`: the nominal sample rate, Hz, if given.
    pub rate_hz: Option<f64>,
    /// `window=`: this stream's reorder window, samples, if given.
    pub window: Option<usize>,
}

/// The query of an address: decoded `key=value` pairs in order, each key once.
struct Params(Vec<(String, String)>);

impl Params {
    fn parse(query: Option<&str>) -> Result<Params, Problem> {
        let mut out: Vec<(String, String)> = Vec::new();
        let mut seen = std::collections::HashSet::new();
        for kv in query.unwrap_or("").split('&').filter(|kv| !kv.is_empty()) {
            let (k, v) =
                kv.split_once('=').ok_or_else(|| format!("parameter `{}` has no `=value`", shorten(kv)))?;
            let k = percent_decode(k).map_err(|e| format!("parameter `{}`: {e}", shorten(k)))?;
            let v = percent_decode(v).map_err(|e| format!("parameter `{}`: {e}", shorten(&k)))?;
            if !seen.insert(k.clone()) {
                return Err(Problem(format!("parameter `{}` is given twice", shorten(&k))));
            }
            out.push((k, v));
        }
        Ok(Params(out))
    }
    fn get(&self, key: &str) -> Option<&str> {
        self.0.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str())
    }
    /// Refuse a parameter that is not in `allowed`.
    fn only(&self, allowed: &[&str]) -> Result<(), Problem> {
        match self.0.iter().find(|(k, _)| !allowed.contains(&k.as_str())) {
            Some((k, _)) => Err(Problem(format!(
                "parameter `{}` does not apply here (expected one of: {})",
                shorten(k),
                allowed.join(", ")
            ))),
            None => Ok(()),
        }
    }
    /// A positive finite number, if given.
    fn positive(&self, key: &str, what: &str) -> Result<Option<f64>, Problem> {
        self.get(key)
            .map(|v| match v.parse::<f64>() {
                Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
                _ => Err(Problem(format!("`{key}={}` must be a positive number ({what})", shorten(v)))),
            })
            .transpose()
    }
}

/// Decode `%HH` escapes (a `+` stays a `+`: paths may hold one).
fn percent_decode(s: &str) -> Result<String, Problem> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = b.get(i + 1..i + 3).and_then(|h| std::str::from_utf8(h).ok());
            match hex.and_then(|h| u8::from_str_radix(h, 16).ok()) {
                Some(byte) => out.push(byte),
                None => return Err("`%` must start an escape of two hex digits (`%25` is a `%`)".into()),
            }
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8(out).map_err(|_| "not UTF-8 text once percent-decoded".into())
}

/// Parameters every address takes.
const COMMON: [&str; 2] = ["rate", "window"];

impl Uri {
    /// Parse and check an address.
    pub fn parse(s: &str) -> Result<Uri, UriError> {
        Uri::parse_inner(s).map_err(|Problem(problem)| UriError { address: shorten(s), problem })
    }

    fn parse_inner(s: &str) -> Result<Uri, Problem> {
        const SCHEMES: &str = "expected serial://, tcp://, netft://, daqmx:, replay: or sim:";
        if s.starts_with("sim:") {
            return Err("sim: is the built-in virtual rig: the `wtdaq acquire` command line starts it when \
                        both --loadcell and --tunnel are sim:, and `wtdaq sim` or `wtdaq demo` run it on \
                        their own"
                .into());
        }
        let scheme = s.split_once(':').map_or("", |(h, _)| h);
        if scheme == "daqmx" {
            return daqmx(s);
        }
        if !["serial", "tcp", "netft", "replay"].contains(&scheme) {
            return Err(Problem(format!("unknown scheme ({SCHEMES})")));
        }
        let url = url::Url::parse(s).map_err(|e| format!("{e} ({})", shape_of(scheme)))?;
        if url.fragment().is_some() {
            return Err("`#` starts no part of an address: write it as `%23`".into());
        }
        let params = Params::parse(url.query())?;
        let instrument = match scheme {
            "serial" => serial(&url, &params)?,
            "tcp" => tcp(&url, &params)?,
            "netft" => netft(&url, &params)?,
            _ => replay(&url, &params)?,
        };
        let (rate_hz, window) = common(&params)?;
        Ok(Uri { text: s.to_owned(), instrument, rate_hz, window })
    }
}

/// `rate=` and `window=`, checked.
fn common(params: &Params) -> Result<(Option<f64>, Option<usize>), Problem> {
    let rate_hz = params.positive("rate", "samples per second")?;
    if let Some(hz) = rate_hz
        && hz > MAX_RATE_HZ
    {
        return Err(Problem(format!(
            "`rate={}`: expected a sample rate above 0 and at most {MAX_RATE_HZ} Hz",
            params.get("rate").unwrap_or_default()
        )));
    }
    let window = match params.get("window") {
        None => None,
        Some(w) => match w.parse::<usize>() {
            Ok(n) if (64..=MAX_WINDOW).contains(&n) => Some(n),
            _ => {
                return Err(Problem(format!(
                    "`window={}`: expected a reorder window of 64 to {MAX_WINDOW} samples",
                    shorten(w)
                )));
            }
        },
    };
    Ok((rate_hz, window))
}

/// A `daqmx:` address: the device and channels before `?`, the parameters after.
fn daqmx(s: &str) -> Result<Uri, Problem> {
    let rest = &s["daqmx:".len()..];
    let (path, query) = rest.split_once('?').map_or((rest, None), |(p, q)| (p, Some(q)));
    let path = percent_decode(path).map_err(|e| format!("the channels: {e}"))?;
    let params = Params::parse(query)?;
    let mut allowed: Vec<&str> = COMMON.to_vec();
    let keys: &[&str] =
        if params.get("cal").is_some() { &super::daqmx::LOADCELL_KEYS } else { &super::daqmx::TUNNEL_KEYS };
    allowed.extend(keys);
    params.only(&allowed)?;
    let addr = super::daqmx::parse_address(&path, &|k| params.get(k).map(str::to_owned))
        .map_err(|e| e.to_string())?;
    let (rate_hz, window) = common(&params)?;
    Ok(Uri { text: s.to_owned(), instrument: Instrument::Daqmx(Box::new(addr)), rate_hz, window })
}

impl Uri {
    /// Whether this address can be a load-cell stream.
    pub fn is_loadcell(&self) -> bool {
        match &self.instrument {
            Instrument::Netft { .. } | Instrument::Replay { .. } => true,
            Instrument::Daqmx(a) => a.is_loadcell(),
            Instrument::Serial { stream, .. } | Instrument::Tcp { stream, .. } => {
                !matches!(stream, StreamSetup::Tunnel)
            }
        }
    }

    /// Whether this address can be a tunnel stream.
    pub fn is_tunnel(&self) -> bool {
        match &self.instrument {
            Instrument::Replay { .. } => true,
            Instrument::Daqmx(a) => !a.is_loadcell(),
            Instrument::Serial { stream, .. } | Instrument::Tcp { stream, .. } => {
                matches!(stream, StreamSetup::Tunnel)
            }
            Instrument::Netft { .. } => false,
        }
    }

    /// What a byte stream carries; `None` for netft:// and replay:.
    pub fn stream(&self) -> Option<&StreamSetup> {
        match &self.instrument {
            Instrument::Serial { stream, .. } | Instrument::Tcp { stream, .. } => Some(stream),
            _ => None,
        }
    }
}

impl fmt::Display for Uri {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.text)
    }
}

/// The parameters of a `sim:` address (the built-in rig, which the command
/// line starts itself), decoded and each given once, in order.
pub fn sim_params(s: &str) -> Result<Vec<(String, String)>, UriError> {
    let query = s.strip_prefix("sim:").map(|r| r.strip_prefix('?').unwrap_or(r));
    let Some(query) = query else {
        return Err(UriError { address: shorten(s), problem: "not a sim: address".into() });
    };
    Params::parse(Some(query))
        .map(|p| p.0)
        .map_err(|Problem(problem)| UriError { address: shorten(s), problem })
}

/// The expected shape of an address of this scheme, for error messages.
fn shape_of(scheme: &str) -> &'static str {
    match scheme {
        "serial" => "expected serial:///dev/ttyX?baud=N&format=F",
        "tcp" => "expected tcp://HOST:PORT?format=F",
        "netft" => "expected netft://HOST[:PORT]",
        _ => "expected replay:PATH_TO_RUN",
    }
}

/// Host and path together, decoded: a device path or a run folder.
fn host_and_path(url: &url::Url) -> Result<String, Problem> {
    let raw = format!("{}{}", url.host_str().unwrap_or(""), url.path());
    Ok(percent_decode(&raw).map_err(|e| format!("the path: {e}"))?)
}

/// `HOST:PORT` of an address with an authority; `what` names the expected shape.
fn host_port(url: &url::Url, default_port: Option<u16>, what: &str) -> Result<String, Problem> {
    let host = url.host().filter(|h| !h.to_string().is_empty()).ok_or_else(|| what.to_owned())?;
    if !matches!(url.path(), "" | "/") {
        return Err(Problem(format!(
            "`{}` after the port is not part of such an address ({what})",
            shorten(url.path())
        )));
    }
    let port = url.port().or(default_port).ok_or_else(|| what.to_owned())?;
    Ok(format!("{host}:{port}"))
}

fn serial(url: &url::Url, params: &Params) -> Result<Instrument, Problem> {
    let device = host_and_path(url)?;
    if device.is_empty() {
        return Err("no device path (expected serial:///dev/ttyX?baud=N&format=F)".into());
    }
    let stream = byte_stream(params, &["baud"])?;
    let baud = match params.get("baud").map(str::parse::<u32>) {
        Some(Ok(b)) if b > 0 => b,
        Some(_) => return Err("`baud` must be a positive whole number (bits per second)".into()),
        None => return Err("`baud=` is required for serial ports".into()),
    };
    Ok(Instrument::Serial { device, baud, stream })
}

fn tcp(url: &url::Url, params: &Params) -> Result<Instrument, Problem> {
    let addr = host_port(url, None, "expected tcp://HOST:PORT")?;
    Ok(Instrument::Tcp { addr, stream: byte_stream(params, &[])? })
}

/// `format=` and its parameters; `extra` are the scheme's own.
fn byte_stream(params: &Params, extra: &[&str]) -> Result<StreamSetup, Problem> {
    let format = match params.get("format") {
        Some(f) => Format::parse(f)?,
        None => {
            return Err("`format=` is required (ati-ascii, gauge-text, gauge-frames or tunnel-text)".into());
        }
    };
    let mut allowed: Vec<&str> = COMMON.to_vec();
    allowed.push("format");
    allowed.extend(extra);
    match format {
        Format::AtiAscii => allowed.extend(["cpf", "cpt", "force_unit", "torque_unit"]),
        Format::GaugeText | Format::GaugeFrames => allowed.extend(["cal", "bias", "tool"]),
        Format::TunnelText => {}
    }
    params.only(&allowed)?;
    Ok(match format {
        Format::AtiAscii => match counts(params)? {
            Some(counts) => StreamSetup::Ft { counts },
            None => {
                return Err("ati-ascii needs `cpf=` and `cpt=` (counts per force and torque unit)".into());
            }
        },
        Format::GaugeText | Format::GaugeFrames => {
            let cal = match params.get("cal") {
                Some(p) if !p.is_empty() => PathBuf::from(p),
                _ => return Err("gauge streams need `cal=PATH` (the ATI .cal file)".into()),
            };
            let bias = match params.get("bias").unwrap_or("start") {
                "start" => BiasMode::Start,
                "none" => BiasMode::None,
                other => return Err(Problem(format!("`bias={}`: expected start or none", shorten(other)))),
            };
            let tool =
                params.get("tool").map(|t| ToolTransform::parse(t).map_err(|e| format!("`tool=`: {e}")));
            StreamSetup::Gauge { format, cal, bias, tool: tool.transpose()? }
        }
        Format::TunnelText => StreamSetup::Tunnel,
    })
}

/// `cpf`, `cpt`, `force_unit`, `torque_unit`, if `cpf` and `cpt` are there.
fn counts(params: &Params) -> Result<Option<CountsPerUnit>, Problem> {
    let (cpf, cpt) = match (params.get("cpf"), params.get("cpt")) {
        (Some(_), Some(_)) => {
            let what = "counts per unit";
            (params.positive("cpf", what)?.unwrap_or(1.0), params.positive("cpt", what)?.unwrap_or(1.0))
        }
        (None, None) => return Ok(None),
        _ => return Err("give both `cpf=` and `cpt=` (counts per force and per torque unit)".into()),
    };
    let force_unit =
        params.get("force_unit").unwrap_or("N").parse().map_err(|e| format!("`force_unit`: {e}"))?;
    let torque_unit =
        params.get("torque_unit").unwrap_or("Nm").parse().map_err(|e| format!("`torque_unit`: {e}"))?;
    Ok(Some(CountsPerUnit { cpf, cpt, force_unit, torque_unit }))
}

fn netft(url: &url::Url, params: &Params) -> Result<Instrument, Problem> {
    let addr = host_port(url, Some(RDT_PORT), "expected netft://HOST[:PORT]")?;
    if params.get("format").is_some() {
        return Err("`format=` applies only to serial:// and tcp://".into());
    }
    let mut allowed: Vec<&str> = COMMON.to_vec();
    allowed.extend(["cpf", "cpt", "force_unit", "torque_unit", "mode", "calport", "bias"]);
    params.only(&allowed)?;
    let calport = match params.get("calport") {
        Some(p) => p.parse::<u16>().map_err(|_| format!("`calport={}`: expected a TCP port", shorten(p)))?,
        None => CALINFO_PORT,
    };
    let buffered = match params.get("mode").unwrap_or("realtime") {
        "realtime" | "rt" => false,
        "buffered" => true,
        other => return Err(Problem(format!("`mode={}`: expected realtime or buffered", shorten(other)))),
    };
    let bias_at_start = match params.get("bias").unwrap_or("none") {
        "none" => false,
        "start" | "sensor" => true,
        other => {
            return Err(Problem(format!(
                "`bias={}`: expected none or start (a software bias command)",
                shorten(other)
            )));
        }
    };
    Ok(Instrument::Netft {
        addr,
        setup: NetftSetup { counts: counts(params)?, buffered, bias_at_start, calport },
    })
}

fn replay(url: &url::Url, params: &Params) -> Result<Instrument, Problem> {
    let dir = host_and_path(url)?;
    if dir.is_empty() {
        return Err("expected replay:PATH_TO_RUN".into());
    }
    if params.get("format").is_some() {
        return Err("`format=` applies only to serial:// and tcp://".into());
    }
    let mut allowed: Vec<&str> = COMMON.to_vec();
    allowed.push("speed");
    params.only(&allowed)?;
    let speed = match params.get("speed") {
        Some("max") => None,
        Some(sp) => match sp.parse::<f64>() {
            Ok(x) if x.is_finite() && x > 0.0 => Some(x),
            _ => return Err(Problem(format!("`speed={}` must be a positive number or `max`", shorten(sp)))),
        },
        None => Some(1.0),
    };
    Ok(Instrument::Replay { dir: PathBuf::from(dir), speed })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::units::{ForceUnit, TorqueUnit};

    #[test]
    fn parses_the_contract_examples() {
        let u =
            Uri::parse("serial:///dev/ttyUSB0?baud=115200&format=ati-ascii&cpf=1000000&cpt=1000000").unwrap();
        let counts =
            CountsPerUnit { cpf: 1e6, cpt: 1e6, force_unit: ForceUnit::N, torque_unit: TorqueUnit::Nm };
        assert_eq!(
            u.instrument,
            Instrument::Serial {
                device: "/dev/ttyUSB0".into(),
                baud: 115200,
                stream: StreamSetup::Ft { counts }
            }
        );
        assert!(u.is_loadcell() && !u.is_tunnel());
        let u = Uri::parse("tcp://127.0.0.1:5000?format=tunnel-text").unwrap();
        assert_eq!(
            u.instrument,
            Instrument::Tcp { addr: "127.0.0.1:5000".into(), stream: StreamSetup::Tunnel }
        );
        assert!(u.is_tunnel() && !u.is_loadcell());
        let u = Uri::parse("netft://192.168.1.1?mode=buffered").unwrap();
        let Instrument::Netft { addr, setup } = &u.instrument else { panic!("{u:?}") };
        assert_eq!(addr, "192.168.1.1:49152");
        assert!(setup.buffered && setup.counts.is_none() && setup.calport == 49151);
        let u = Uri::parse("netft://10.0.0.1:1234?cpf=1e6&cpt=1e6").unwrap();
        assert!(matches!(&u.instrument, Instrument::Netft { addr, .. } if addr == "10.0.0.1:1234"));
        let u = Uri::parse("replay:runs/c1/r1?speed=max").unwrap();
        assert_eq!(u.instrument, Instrument::Replay { dir: "runs/c1/r1".into(), speed: None });
        assert!(u.is_loadcell() && u.is_tunnel());
        let u = Uri::parse("replay://runs/c1/r1?speed=4").unwrap();
        assert_eq!(u.instrument, Instrument::Replay { dir: "runs/c1/r1".into(), speed: Some(4.0) });
        let u = Uri::parse("tcp://h:1?format=gauge-frames&cal=x.cal&bias=none&rate=2000&window=512").unwrap();
        assert_eq!((u.rate_hz, u.window), (Some(2000.0), Some(512)));
        let Some(StreamSetup::Gauge { format, cal, bias, tool }) = u.stream() else { panic!("{u:?}") };
        assert_eq!(
            (*format, cal, *bias, tool),
            (Format::GaugeFrames, &PathBuf::from("x.cal"), BiasMode::None, &None)
        );
        let u = Uri::parse("tcp://[::1]:7/?format=tunnel-text").unwrap();
        assert!(matches!(&u.instrument, Instrument::Tcp { addr, .. } if addr == "[::1]:7"), "{u:?}");
    }

    #[test]
    fn percent_encoded_values_are_decoded() {
        let u =
            Uri::parse("tcp://h:1?format=gauge-text&cal=my%20cals/a%26b+c.cal&tool=0,0,0.1,0,0,90").unwrap();
        let Some(StreamSetup::Gauge { cal, tool, .. }) = u.stream() else { panic!("{u:?}") };
        assert_eq!(cal, &PathBuf::from("my cals/a&b+c.cal"));
        assert!(tool.is_some());
        let u = Uri::parse("replay:my%20runs/r%231").unwrap();
        assert_eq!(u.instrument, Instrument::Replay { dir: "my runs/r#1".into(), speed: Some(1.0) });
        let u = Uri::parse("serial:///dev/serial/by-id/usb%20x?baud=9600&format=tunnel-text").unwrap();
        assert!(
            matches!(&u.instrument, Instrument::Serial { device, .. } if device == "/dev/serial/by-id/usb x")
        );
    }

    #[test]
    fn sim_parameters_are_decoded_and_checked() {
        let p = sim_params("sim:?speed=10&schedule=my%20plans/a%26b.toml").unwrap();
        assert_eq!(p, vec![("speed".into(), "10".into()), ("schedule".into(), "my plans/a&b.toml".into())]);
        assert_eq!(sim_params("sim:").unwrap(), vec![]);
        assert!(sim_params("sim:?seed=1&seed=2").unwrap_err().to_string().contains("`seed` is given twice"));
        assert!(sim_params("sim:?speed").unwrap_err().to_string().contains("`speed` has no `=value`"));
    }

    #[test]
    fn daqmx_addresses_are_load_cells_or_tunnels() {
        let u = Uri::parse("daqmx:Dev1/ai0:5?rate=10000&cal=my%20cals/x.cal&terminal=pseudodiff").unwrap();
        assert!(u.is_loadcell() && !u.is_tunnel() && u.rate_hz == Some(10000.0));
        let Instrument::Daqmx(a) = &u.instrument else { panic!("{u:?}") };
        assert_eq!(a.channels.len(), 6);
        assert!(
            matches!(&a.role, super::super::daqmx::DaqmxRole::Loadcell { cal, .. } if cal == &PathBuf::from("my cals/x.cal"))
        );
        let u = Uri::parse("daqmx:Dev1/ai6:7?q_pa_per_v=250&t_c_per_v=10&p_pa=101325&window=128").unwrap();
        assert!(u.is_tunnel() && !u.is_loadcell() && u.window == Some(128));
        for (s, want) in [
            ("daqmx:Dev1/ai0:5?cal=x.cal&q_pa_per_v=1", "`q_pa_per_v` does not apply"),
            ("daqmx:Dev1/ai0?q_pa_per_v=1&t_c=20&p_pa=1e5&bias=none", "`bias` does not apply"),
            ("daqmx:Dev1/ai0:5?cal=x.cal&rate=0", "`rate=0`"),
            ("daqmx:Dev1?cal=x.cal", "no channels"),
        ] {
            let e = Uri::parse(s).unwrap_err().to_string();
            assert!(e.contains(want) && e.contains(s), "{s}: {e}");
        }
    }

    #[test]
    fn refuses_with_reasons() {
        for (s, want) in [
            ("sim:", "wtdaq sim"),
            ("http://x", "unknown scheme"),
            ("tcp://host", "HOST:PORT"),
            ("tcp://h:1", "`format=` is required"),
            ("tcp://h:1?format=csv", "`format=csv` is unknown"),
            ("tcp://h:1?format=tunnel-text&baud=9600", "`baud` does not apply"),
            ("serial:///dev/x?format=tunnel-text", "`baud=` is required"),
            ("serial:///dev/x?format=tunnel-text&baud=fast", "`baud` must be"),
            ("tcp://h:1?format=gauge-text", "need `cal=PATH`"),
            ("tcp://h:1?format=ati-ascii&cpf=1", "`cpf=` and `cpt=`"),
            ("tcp://h:1?format=ati-ascii&cpf=1&cpt=0", "`cpt=0` must be a positive number"),
            ("tcp://h:1?format=ati-ascii&cpf=1&cpt=1&force_unit=stone", "`force_unit`"),
            ("tcp://h:1?format=gauge-text&cal=x.cal&bias=later", "`bias=later`: expected start or none"),
            ("tcp://h:1?format=gauge-text&cal=x.cal&tool=1,2", "`tool=`"),
            ("tcp://h:1?format=gauge-text&cal=x%2.cal", "`cal`: `%` must start an escape"),
            ("tcp://h:1?format=tunnel-text#x", "`%23`"),
            ("tcp://h:1/extra?format=tunnel-text", "`/extra` after the port"),
            ("tcp://h:99999?format=tunnel-text", "invalid port"),
            ("netft://h?format=ati-ascii", "applies only to"),
            ("netft://h?cpf=1&cpf=2", "given twice"),
            ("netft://h?spede=2", "`spede` does not apply"),
            ("netft://h?mode=fast", "`mode=fast`: expected realtime or buffered"),
            ("netft://h?calport=x", "`calport=x`: expected a TCP port"),
            ("replay:r?speed=fast", "`speed=fast`"),
            ("replay:", "expected replay:PATH_TO_RUN"),
            ("tcp://h:1?format=tunnel-text&rate=-1", "`rate=-1`"),
            ("tcp://h:1?format=tunnel-text&rate=2e6", "at most"),
            ("tcp://h:1?format=tunnel-text&window=8", "`window=8`: expected a reorder window"),
            ("tcp://h:1?format", "no `=value`"),
        ] {
            let e = Uri::parse(s).unwrap_err().to_string();
            assert!(e.contains(want) && e.contains(s), "{s}: {e}");
        }
    }
}
