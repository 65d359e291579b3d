//! `daqmx:` addresses (docs/contracts.md §10), parsed into a [`DaqmxAddress`].
//!
//! ```text
//! daqmx:Dev1/ai0:5?rate=10000&cal=calibration/FTNNNNN.cal&terminal=diff&range_v=10
//! daqmx:Dev1/ai6:7?rate=1000&q_pa_per_v=248.84&t_c_per_v=100&p_pa=101325
//! daqmx:Dev1/ai6?rate=1000&config=calibration/ncsu-subsonic.toml
//! ```
//!
//! A load cell (`cal=`) names six channels as NI writes a range, `aiA:B`,
//! in the `.cal`'s gauge order. A tunnel names one to three channels by
//! number, `aiC[:D[:E]]`: q first, then temperature, then static pressure;
//! a quantity without a channel takes its fixed value (`t_c=`, `p_pa=`).
//! The transducer constants come from the address or from the
//! `[transducers]` section of a tunnel file (`config=`); the address wins.

use std::path::PathBuf;

use super::convert::{Scaled, Terminal, TunnelScale, temperature_scale};
use crate::acquire::uri::BiasMode;
use crate::calibration::ToolTransform;
use crate::config::{Transducers, TunnelConfig};
use crate::protocol::lines::shorten;

/// What a `daqmx:` address reads.
#[derive(Debug, Clone, PartialEq)]
pub enum DaqmxRole {
    /// Six gauge channels of a load cell.
    Loadcell {
        /// `cal=`: the ATI calibration file.
        cal: PathBuf,
        /// `bias=` (default `start`).
        bias: BiasMode,
        /// `tool=`, if given.
        tool: Option<ToolTransform>,
    },
    /// The tunnel's transducers.
    Tunnel {
        /// The constants given in the address.
        given: Transducers,
        /// `config=`: a tunnel file whose `[transducers]` fill the rest.
        config: Option<PathBuf>,
    },
}

/// A parsed `daqmx:` address.
#[derive(Debug, Clone, PartialEq)]
pub struct DaqmxAddress {
    /// The device (`Dev1`).
    pub device: String,
    /// Its analog inputs in order (`ai0` … `ai5`, each with the device: `Dev1/ai0`).
    pub channels: Vec<String>,
    /// `terminal=` (default `diff`).
    pub terminal: Terminal,
    /// `range_v=`: ±this many volts (default 10).
    pub range_v: f64,
    /// Load cell or tunnel.
    pub role: DaqmxRole,
}

/// The shape of a `daqmx:` address, for errors.
const SHAPE: &str = "expected daqmx:DEV/aiA:B (a load cell, with cal=) or daqmx:DEV/aiC[:D[:E]] (the tunnel)";

/// Why a `daqmx:` address cannot be used: the part or parameter, and what
/// was expected.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum AddressError {
    /// No `/` between the device and its channels.
    #[error("no channels ({SHAPE})")]
    NoChannels,
    /// The device name is not one.
    #[error("device `{device}`: expected a name such as Dev1 ({SHAPE})")]
    Device {
        /// The device as given (shortened).
        device: String,
    },
    /// The channels are not `aiA[:B…]`, or not as many as the role reads.
    #[error("channels `{channels}`: {expected}")]
    Channels {
        /// The channels as given (shortened).
        channels: String,
        /// What was expected.
        expected: &'static str,
    },
    /// A parameter's value is not what it must be.
    #[error("`{key}={value}`: expected {expected}")]
    Value {
        /// The parameter.
        key: &'static str,
        /// Its value (shortened).
        value: String,
        /// What was expected.
        expected: &'static str,
    },
    /// `cal=` is empty.
    #[error("`cal=` names no file")]
    NoCalFile,
    /// A load-cell address with tunnel constants.
    #[error("a load-cell address (cal=) takes no tunnel transducer constants")]
    LoadcellWithTunnelKeys,
    /// `tool=` is not a tool transform.
    #[error("`tool=`: {0}")]
    Tool(#[source] crate::calibration::BadToolTransform),
    /// Neither a load cell nor a tunnel.
    #[error("a daqmx: address needs `cal=` (a load cell) or `q_pa_per_v=` or `config=` (the tunnel)")]
    NoRole,
    /// The tunnel's scale was asked of a load-cell address.
    #[error("not a tunnel address")]
    NotTunnel,
    /// A transducer constant the tunnel's channels need is missing (neither
    /// in the address nor in the tunnel file).
    #[error("{needed}")]
    Missing {
        /// What is needed, naming the parameter.
        needed: &'static str,
    },
}

/// The most analog inputs an address may name.
const MAX_CHANNELS: u32 = 256;

/// The parameters of a `daqmx:` address besides `rate` and `window`.
pub(in crate::acquire) const LOADCELL_KEYS: [&str; 5] = ["cal", "bias", "tool", "terminal", "range_v"];
/// The tunnel's.
pub(in crate::acquire) const TUNNEL_KEYS: [&str; 11] = [
    "q_pa_per_v",
    "q_offset_v",
    "t_c_per_v",
    "t_offset_c",
    "p_pa_per_v",
    "p_offset_v",
    "t_c",
    "p_pa",
    "config",
    "terminal",
    "range_v",
];

/// Parse the part after `daqmx:` (path decoded) with a getter for the parameters.
pub(in crate::acquire) fn parse(
    path: &str,
    get: &dyn Fn(&str) -> Option<String>,
) -> Result<DaqmxAddress, AddressError> {
    let path = path.trim_start_matches("//");
    let (device, chans) = path.split_once('/').ok_or(AddressError::NoChannels)?;
    if device.is_empty() || !device.chars().all(|c| c.is_ascii_alphanumeric() || "_-".contains(c)) {
        return Err(AddressError::Device { device: shorten(device) });
    }
    let bad_channels = |expected| AddressError::Channels { channels: shorten(chans), expected };
    let value = |key, value: &str, expected| AddressError::Value { key, value: shorten(value), expected };
    let nums = chans
        .strip_prefix("ai")
        .map(|r| {
            r.split(':').map(|n| n.parse::<u32>().ok().filter(|&n| n < MAX_CHANNELS)).collect::<Vec<_>>()
        })
        .filter(|v| !v.is_empty() && v.iter().all(Option::is_some))
        .ok_or_else(|| bad_channels(SHAPE))?;
    let nums: Vec<u32> = nums.into_iter().flatten().collect();
    let terminal = match get("terminal") {
        None => Terminal::Diff,
        Some(t) => {
            Terminal::parse(&t).ok_or_else(|| value("terminal", &t, "diff, rse, nrse or pseudodiff"))?
        }
    };
    let range_v = match get("range_v") {
        None => 10.0,
        Some(r) => match r.parse::<f64>() {
            Ok(x) if x.is_finite() && x > 0.0 && x <= 100.0 => x,
            _ => return Err(value("range_v", &r, "volts above 0 and at most 100")),
        },
    };
    let name = |n: u32| format!("{device}/ai{n}");
    if let Some(cal) = get("cal") {
        if cal.is_empty() {
            return Err(AddressError::NoCalFile);
        }
        if TUNNEL_KEYS.iter().any(|k| !["terminal", "range_v"].contains(k) && get(k).is_some()) {
            return Err(AddressError::LoadcellWithTunnelKeys);
        }
        let channels = match nums[..] {
            [a, b] if b >= a => (a..=b).map(name).collect(),
            [a] => vec![name(a)],
            _ => return Err(bad_channels("a load cell names a range aiA:B")),
        };
        let bias = match get("bias").as_deref().unwrap_or("start") {
            "start" => BiasMode::Start,
            "none" => BiasMode::None,
            other => return Err(value("bias", other, "start or none")),
        };
        let tool = get("tool").map(|t| ToolTransform::parse(&t).map_err(AddressError::Tool));
        let role = DaqmxRole::Loadcell { cal: PathBuf::from(cal), bias, tool: tool.transpose()? };
        return Ok(DaqmxAddress { device: device.to_owned(), channels, terminal, range_v, role });
    }
    if nums.len() > 3 {
        return Err(bad_channels("the tunnel reads at most three (q, T, p)"));
    }
    let num = |k: &'static str| -> Result<Option<f64>, AddressError> {
        get(k)
            .map(|v| match v.parse::<f64>() {
                Ok(x) if x.is_finite() => Ok(x),
                _ => Err(value(k, &v, "a number")),
            })
            .transpose()
    };
    let given = Transducers {
        q_pa_per_v: num("q_pa_per_v")?,
        q_offset_v: num("q_offset_v")?,
        t_c_per_v: num("t_c_per_v")?,
        t_offset_c: num("t_offset_c")?,
        p_pa_per_v: num("p_pa_per_v")?,
        p_offset_v: num("p_offset_v")?,
        t_c: num("t_c")?,
        p_pa: num("p_pa")?,
    };
    let config = get("config").map(PathBuf::from);
    if given.q_pa_per_v.is_none() && config.is_none() {
        return Err(AddressError::NoRole);
    }
    let channels = nums.into_iter().map(name).collect::<Vec<_>>();
    let addr = DaqmxAddress {
        device: device.to_owned(),
        channels,
        terminal,
        range_v,
        role: DaqmxRole::Tunnel { given, config },
    };
    if let DaqmxRole::Tunnel { config: None, .. } = &addr.role {
        addr.tunnel_scale(None)?;
    }
    Ok(addr)
}

impl DaqmxAddress {
    /// The tunnel's scale from the address and, under it, the tunnel file's
    /// `[transducers]`; the error names what is missing.
    pub fn tunnel_scale(&self, file: Option<&TunnelConfig>) -> Result<TunnelScale, AddressError> {
        let DaqmxRole::Tunnel { given, .. } = &self.role else {
            return Err(AddressError::NotTunnel);
        };
        let missing = |needed| AddressError::Missing { needed };
        let base = file.and_then(|f| f.transducers.clone()).unwrap_or_default();
        let pick = |a: Option<f64>, b: Option<f64>| a.or(b);
        let n = self.channels.len();
        let q_pa_per_v = pick(given.q_pa_per_v, base.q_pa_per_v)
            .filter(|k| *k != 0.0)
            .ok_or(missing("`q_pa_per_v=` (Pa per volt of the q transducer) is needed and may not be 0"))?;
        let q_offset_v = pick(given.q_offset_v, base.q_offset_v).unwrap_or(0.0);
        let t_c = if n >= 2 {
            let k = pick(given.t_c_per_v, base.t_c_per_v)
                .filter(|k| *k != 0.0)
                .ok_or(missing("a temperature channel needs `t_c_per_v=` (°C per volt, not 0)"))?;
            temperature_scale(k, pick(given.t_offset_c, base.t_offset_c).unwrap_or(0.0))
        } else {
            let t = pick(given.t_c, base.t_c).ok_or(missing(
                "no temperature channel: give `t_c=` (a fixed temperature, °C) or a second channel",
            ))?;
            if !(-100.0..=200.0).contains(&t) {
                return Err(AddressError::Value {
                    key: "t_c",
                    value: t.to_string(),
                    expected: "°C from -100 to 200",
                });
            }
            Scaled::Fixed(t)
        };
        let p_pa = if n >= 3 {
            let k = pick(given.p_pa_per_v, base.p_pa_per_v)
                .filter(|k| *k != 0.0)
                .ok_or(missing("a static-pressure channel needs `p_pa_per_v=` (Pa per volt, not 0)"))?;
            Scaled::Channel { per_v: k, offset_v: pick(given.p_offset_v, base.p_offset_v).unwrap_or(0.0) }
        } else {
            let p = pick(given.p_pa, base.p_pa).ok_or(missing(
                "no static-pressure channel: give `p_pa=` (a fixed pressure, Pa) or a third channel",
            ))?;
            if !(p > 0.0 && p <= 1e6) {
                return Err(AddressError::Value {
                    key: "p_pa",
                    value: p.to_string(),
                    expected: "Pa above 0 and at most 1000000",
                });
            }
            Scaled::Fixed(p)
        };
        Ok(TunnelScale { q_pa_per_v, q_offset_v, t_c, p_pa })
    }

    /// Whether this is a load-cell address.
    pub fn is_loadcell(&self) -> bool {
        matches!(self.role, DaqmxRole::Loadcell { .. })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(path: &str, q: &[(&str, &str)]) -> Result<DaqmxAddress, AddressError> {
        let q: Vec<(String, String)> = q.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect();
        parse(path, &|k| q.iter().find(|(kk, _)| kk == k).map(|(_, v)| v.clone()))
    }

    #[test]
    fn load_cell_and_tunnel_addresses() {
        let a = p("Dev1/ai0:5", &[("cal", "x.cal"), ("terminal", "rse"), ("range_v", "5")]).unwrap();
        assert_eq!(a.channels, ["Dev1/ai0", "Dev1/ai1", "Dev1/ai2", "Dev1/ai3", "Dev1/ai4", "Dev1/ai5"]);
        assert_eq!((a.terminal, a.range_v), (Terminal::Rse, 5.0));
        assert!(a.is_loadcell());
        let t = p(
            "Dev1/ai6:9",
            &[("q_pa_per_v", "250"), ("t_c_per_v", "10"), ("t_offset_c", "20"), ("p_pa", "1e5")],
        )
        .unwrap();
        assert_eq!(t.channels, ["Dev1/ai6", "Dev1/ai9"]);
        let s = t.tunnel_scale(None).unwrap();
        assert_eq!(s.channels(), 2);
        assert_eq!(s.p_pa, Scaled::Fixed(1e5));
    }

    #[test]
    fn the_tunnel_file_fills_what_the_address_leaves_out() {
        let text = format!(
            "{}\n[transducers]\nq_pa_per_v = 100.0\nq_offset_v = 0.5\nt_c = 21.0\np_pa = 100000.0\n",
            crate::config::NCSU_TUNNEL_TOML
        );
        let cfg = TunnelConfig::parse(&text, std::path::Path::new("t.toml")).unwrap();
        let t = p("Dev2/ai0", &[("config", "t.toml"), ("q_pa_per_v", "200")]).unwrap();
        let s = t.tunnel_scale(Some(&cfg)).unwrap();
        assert_eq!(
            (s.q_pa_per_v, s.q_offset_v, s.t_c, s.p_pa),
            (200.0, 0.5, Scaled::Fixed(21.0), Scaled::Fixed(1e5))
        );
        let e = t.tunnel_scale(Some(&TunnelConfig::ncsu())).unwrap_err().to_string();
        assert!(e.contains("`t_c=`"), "{e}");
    }

    #[test]
    fn refusals_name_the_problem() {
        for (path, q, want) in [
            ("Dev1", vec![("cal", "x.cal")], "no channels"),
            ("Dev1/ao0", vec![("cal", "x.cal")], "channels `ao0`"),
            ("Dev1/ai0:x", vec![("cal", "x.cal")], "channels `ai0:x`"),
            ("Dev1/ai0:1:2", vec![("cal", "x.cal")], "a range aiA:B"),
            ("De v/ai0", vec![("cal", "x.cal")], "device `De v`"),
            ("Dev1/ai0:5", vec![("cal", "x.cal"), ("terminal", "differential")], "`terminal=differential`"),
            ("Dev1/ai0:5", vec![("cal", "x.cal"), ("range_v", "0")], "`range_v=0`"),
            ("Dev1/ai0:5", vec![("cal", "x.cal"), ("q_pa_per_v", "1")], "no tunnel transducer"),
            ("Dev1/ai0", vec![], "needs `cal=`"),
            ("Dev1/ai0:1:2:3", vec![("q_pa_per_v", "1")], "at most three"),
            ("Dev1/ai0", vec![("q_pa_per_v", "1"), ("p_pa", "1e5")], "`t_c=`"),
            ("Dev1/ai0:1", vec![("q_pa_per_v", "1"), ("p_pa", "1e5")], "`t_c_per_v=`"),
            ("Dev1/ai0", vec![("q_pa_per_v", "1"), ("t_c", "20")], "`p_pa=`"),
            ("Dev1/ai0", vec![("q_pa_per_v", "x")], "`q_pa_per_v=x`"),
            ("Dev1/ai0", vec![("q_pa_per_v", "0"), ("t_c", "20"), ("p_pa", "1")], "may not be 0"),
        ] {
            let e = p(path, &q).unwrap_err().to_string();
            assert!(e.contains(want), "{path} {q:?}: {e}");
        }
    }
}
