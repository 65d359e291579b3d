//! Instrument addresses (docs/contracts.md §2.5).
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
//! Parameters are checked: an unknown one (a typo) or one that does not
//! belong to the scheme or format is refused with the list of those that do.
//! `sim:` names the built-in virtual rig, which `wtdaq demo` and `wtdaq sim`
//! start; `wtdaq acquire` refuses it with that hint.

use std::fmt;

/// The scheme of an instrument address.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Scheme {
    /// A serial port: the device path.
    Serial(String),
    /// A TCP stream: `host:port`.
    Tcp(String),
    /// A Net F/T sensor: `host[:port]`.
    Netft(String),
    /// A recorded run folder.
    Replay(String),
}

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

impl Format {
    fn parse(s: &str) -> Result<Format, String> {
        Ok(match s {
            "ati-ascii" => Format::AtiAscii,
            "gauge-text" => Format::GaugeText,
            "gauge-frames" => Format::GaugeFrames,
            "tunnel-text" => Format::TunnelText,
            other => {
                return Err(format!(
                    "`format={other}` is unknown (expected ati-ascii, gauge-text, gauge-frames or tunnel-text)"
                ));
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

/// A parsed instrument address.
#[derive(Debug, Clone, PartialEq)]
pub struct Uri {
    text: String,
    /// Where to find the instrument.
    pub scheme: Scheme,
    /// `format=` for byte streams.
    pub format: Option<Format>,
    params: Vec<(String, String)>,
}

const COMMON: [&str; 2] = ["rate", "window"];

impl Uri {
    /// Parse and check an address.
    pub fn parse(s: &str) -> Result<Uri, String> {
        let shown = crate::protocol::lines::shorten(s);
        let err = |m: String| format!("instrument address `{shown}`: {m}");
        let (head, query) = match s.split_once('?') {
            Some((h, q)) => (h, Some(q)),
            None => (s, None),
        };
        let mut params = Vec::new();
        let mut seen = std::collections::HashSet::new();
        if let Some(q) = query {
            for kv in q.split('&').filter(|kv| !kv.is_empty()) {
                let (k, v) = kv.split_once('=').ok_or_else(|| {
                    err(format!("parameter `{}` has no `=value`", crate::protocol::lines::shorten(kv)))
                })?;
                if !seen.insert(k) {
                    return Err(err(format!(
                        "parameter `{}` is given twice",
                        crate::protocol::lines::shorten(k)
                    )));
                }
                params.push((k.to_owned(), v.to_owned()));
            }
        }
        let scheme = if let Some(p) = head.strip_prefix("serial://") {
            if p.is_empty() {
                return Err(err("no device path (expected serial:///dev/ttyX?baud=N&format=F)".into()));
            }
            Scheme::Serial(p.to_owned())
        } else if let Some(p) = head.strip_prefix("tcp://") {
            if !p.contains(':') {
                return Err(err("expected tcp://HOST:PORT".into()));
            }
            Scheme::Tcp(p.trim_end_matches('/').to_owned())
        } else if let Some(p) = head.strip_prefix("netft://") {
            if p.is_empty() {
                return Err(err("expected netft://HOST[:PORT]".into()));
            }
            Scheme::Netft(p.trim_end_matches('/').to_owned())
        } else if let Some(p) = head.strip_prefix("replay:") {
            let p = p.strip_prefix("//").unwrap_or(p);
            if p.is_empty() {
                return Err(err("expected replay:PATH_TO_RUN".into()));
            }
            Scheme::Replay(p.to_owned())
        } else if head.starts_with("sim:") {
            return Err(err(
                "sim: is the built-in virtual rig: the `wtdaq acquire` command line starts it when both \
                 --loadcell and --tunnel are sim:, and `wtdaq sim` or `wtdaq demo` run it on their own"
                    .into(),
            ));
        } else {
            return Err(err("unknown scheme (expected serial://, tcp://, netft://, replay: or sim:)".into()));
        };
        let get = |k: &str| params.iter().find(|(pk, _)| pk == k).map(|(_, v)| v.as_str());
        let format = match (&scheme, get("format")) {
            (Scheme::Serial(_) | Scheme::Tcp(_), Some(f)) => Some(Format::parse(f).map_err(err)?),
            (Scheme::Serial(_) | Scheme::Tcp(_), None) => {
                return Err(err(
                    "`format=` is required (ati-ascii, gauge-text, gauge-frames or tunnel-text)".into(),
                ));
            }
            (_, Some(_)) => return Err(err("`format=` applies only to serial:// and tcp://".into())),
            (_, None) => None,
        };
        let mut allowed: Vec<&str> = COMMON.to_vec();
        match &scheme {
            Scheme::Serial(_) => allowed.extend(["format", "baud"]),
            Scheme::Tcp(_) => allowed.push("format"),
            Scheme::Netft(_) => {
                allowed.extend(["cpf", "cpt", "force_unit", "torque_unit", "mode", "calport", "bias"])
            }
            Scheme::Replay(_) => allowed.push("speed"),
        }
        match format {
            Some(Format::AtiAscii) => allowed.extend(["cpf", "cpt", "force_unit", "torque_unit"]),
            Some(Format::GaugeText | Format::GaugeFrames) => allowed.extend(["cal", "bias", "tool"]),
            _ => {}
        }
        for (k, _) in &params {
            if !allowed.contains(&k.as_str()) {
                return Err(err(format!(
                    "parameter `{}` does not apply here (expected one of: {})",
                    crate::protocol::lines::shorten(k),
                    allowed.join(", ")
                )));
            }
        }
        if matches!(scheme, Scheme::Serial(_)) {
            match get("baud").map(str::parse::<u32>) {
                Some(Ok(b)) if b > 0 => {}
                Some(_) => return Err(err("`baud` must be a positive whole number".into())),
                None => return Err(err("`baud=` is required for serial ports".into())),
            }
        }
        if matches!(format, Some(Format::GaugeText | Format::GaugeFrames)) && get("cal").is_none() {
            return Err(err("gauge streams need `cal=PATH` (the ATI .cal file)".into()));
        }
        if matches!(format, Some(Format::AtiAscii)) && (get("cpf").is_none() || get("cpt").is_none()) {
            return Err(err("ati-ascii needs `cpf=` and `cpt=` (counts per force and torque unit)".into()));
        }
        let uri = Uri { text: s.to_owned(), scheme, format, params };
        if let Some(r) = uri.param("rate") {
            let hz = uri
                .positive("rate")
                .map_err(|_| err(format!("`rate={r}` must be a positive number of samples per second")))?;
            if hz.is_some_and(|hz| hz > super::daemon::MAX_RATE_HZ) {
                return Err(err(format!(
                    "`rate={r}`: expected a sample rate above 0 and at most {} Hz",
                    super::daemon::MAX_RATE_HZ
                )));
            }
        }
        if let Some(sp) = uri.param("speed")
            && sp != "max"
            && uri.positive("speed").is_err()
        {
            return Err(err(format!("`speed={sp}` must be a positive number or `max`")));
        }
        Ok(uri)
    }

    /// A parameter's value.
    pub fn param(&self, key: &str) -> Option<&str> {
        self.params.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str())
    }

    /// A parameter as a positive number.
    pub fn positive(&self, key: &str) -> Result<Option<f64>, String> {
        match self.param(key) {
            None => Ok(None),
            Some(v) => match v.parse::<f64>() {
                Ok(x) if x.is_finite() && x > 0.0 => Ok(Some(x)),
                _ => Err(format!("`{key}={v}` must be a positive number")),
            },
        }
    }

    /// `host:port` of a tcp:// or netft:// address, with a default port.
    pub fn host_port(&self, default_port: u16) -> Result<String, String> {
        match &self.scheme {
            Scheme::Tcp(h) => Ok(h.clone()),
            Scheme::Netft(h) => {
                let has_port =
                    h.rsplit_once(':').is_some_and(|(_, p)| p.parse::<u16>().is_ok()) && !h.ends_with(']');
                Ok(if has_port { h.clone() } else { format!("{h}:{default_port}") })
            }
            _ => Err(format!("`{}` has no host", self.text)),
        }
    }

    /// Whether this address can be a load-cell stream.
    pub fn is_loadcell(&self) -> bool {
        match (&self.scheme, self.format) {
            (Scheme::Netft(_) | Scheme::Replay(_), _) => true,
            (_, Some(f)) => f != Format::TunnelText,
            _ => false,
        }
    }

    /// Whether this address can be a tunnel stream.
    pub fn is_tunnel(&self) -> bool {
        matches!(self.scheme, Scheme::Replay(_)) || self.format == Some(Format::TunnelText)
    }
}

impl fmt::Display for Uri {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.text)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_contract_examples() {
        let u =
            Uri::parse("serial:///dev/ttyUSB0?baud=115200&format=ati-ascii&cpf=1000000&cpt=1000000").unwrap();
        assert_eq!(u.scheme, Scheme::Serial("/dev/ttyUSB0".into()));
        assert_eq!(u.format, Some(Format::AtiAscii));
        assert_eq!(u.param("baud"), Some("115200"));
        assert!(u.is_loadcell() && !u.is_tunnel());
        let u = Uri::parse("tcp://127.0.0.1:5000?format=tunnel-text").unwrap();
        assert_eq!(u.scheme, Scheme::Tcp("127.0.0.1:5000".into()));
        assert!(u.is_tunnel() && !u.is_loadcell());
        let u = Uri::parse("netft://192.168.1.1?mode=buffered").unwrap();
        assert_eq!(u.host_port(49152).unwrap(), "192.168.1.1:49152");
        let u = Uri::parse("netft://10.0.0.1:1234?cpf=1e6&cpt=1e6").unwrap();
        assert_eq!(u.host_port(49152).unwrap(), "10.0.0.1:1234");
        let u = Uri::parse("replay:runs/c1/r1?speed=max").unwrap();
        assert_eq!(u.scheme, Scheme::Replay("runs/c1/r1".into()));
        assert!(u.is_loadcell() && u.is_tunnel());
        assert!(Uri::parse("tcp://h:1?format=gauge-frames&cal=x.cal&bias=none").is_ok());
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
            ("netft://h?format=ati-ascii", "applies only to"),
            ("netft://h?cpf=1&cpf=2", "given twice"),
            ("netft://h?spede=2", "`spede` does not apply"),
            ("replay:r?speed=fast", "`speed=fast`"),
            ("tcp://h:1?format=tunnel-text&rate=-1", "`rate=-1`"),
            ("tcp://h:1?format", "no `=value`"),
        ] {
            let e = Uri::parse(s).unwrap_err();
            assert!(e.contains(want) && e.contains(s), "{s}: {e}");
        }
    }
}
