//! The ATI F/T controller's serial ASCII stream (docs/contracts.md §2.2).
//!
//! After `QS` the controller sends one line per sample:
//! `status, Fx, Fy, Fz, Tx, Ty, Tz` as integer counts, separated by commas
//! and optional spaces, ended by CR LF. The lines carry no sequence number,
//! so the stream numbers them itself: every line that arrives, good or bad,
//! takes the next number, and a bad line therefore shows as a one-sample gap
//! beside its `bad_line` event. Counts become forces and torques with the
//! counts-per-unit of the URI (`cpf`, `cpt`, `force_unit`, `torque_unit`).
//!
//! Why here: the acquisition daemon parses these lines with [`parse_line`],
//! the simulator writes them with [`format_line`].

use super::lines::{LineError, fields, shorten};
use super::netft::CountsPerUnit;

/// One parsed line: the status word and the six counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AsciiRecord {
    /// Controller status word (0 is healthy).
    pub status: u32,
    /// Fx, Fy, Fz, Tx, Ty, Tz in counts.
    pub counts: [i32; 6],
}

impl AsciiRecord {
    /// Forces and torques in N and N·m.
    pub fn ft_si(&self, cpu: &CountsPerUnit) -> [f64; 6] {
        cpu.to_si(&self.counts)
    }
}

/// Parse one line (without its CR LF).
pub fn parse_line(line: &str) -> Result<AsciiRecord, LineError> {
    const NAMES: [&str; 6] = ["Fx", "Fy", "Fz", "Tx", "Ty", "Tz"];
    let mut f = fields(line);
    let s = f.next().unwrap_or("");
    let status = parse_status(s).ok_or_else(|| LineError::Bad {
        field: "status".into(),
        value: shorten(s),
        expected: "an integer",
    })?;
    let mut counts = [0i32; 6];
    for (i, c) in counts.iter_mut().enumerate() {
        let v = f
            .next()
            .ok_or_else(|| LineError::Missing { field: NAMES[i].into(), note: " (expected 7 fields)" })?;
        *c = v.parse::<i32>().map_err(|_| LineError::Bad {
            field: NAMES[i].into(),
            value: shorten(v),
            expected: "integer counts",
        })?;
    }
    if let Some(extra) = f.next() {
        return Err(LineError::Extra { value: shorten(extra), after: "Tz", expected: "7" });
    }
    Ok(AsciiRecord { status, counts })
}

fn parse_status(s: &str) -> Option<u32> {
    match s.strip_prefix("0x").or_else(|| s.strip_prefix("0X")) {
        Some(hex) => u32::from_str_radix(hex, 16).ok(),
        None => s.parse::<u32>().ok(),
    }
}

/// Format a record as the controller does (the simulator, test peers).
pub fn format_line(r: &AsciiRecord) -> String {
    let c = r.counts;
    format!("{}, {}, {}, {}, {}, {}, {}\r\n", r.status, c[0], c[1], c[2], c[3], c[4], c[5])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_with_and_without_spaces() {
        let r = parse_line("0, 1000,-2000, 3000 ,4,5,-6").unwrap();
        assert_eq!(r, AsciiRecord { status: 0, counts: [1000, -2000, 3000, 4, 5, -6] });
        assert_eq!(parse_line("0x8001,0,0,0,0,0,0").unwrap().status, 0x8001);
        // Written by hand from docs/contracts.md §2.2: comma and one space, CR LF.
        assert_eq!(format_line(&r), "0, 1000, -2000, 3000, 4, 5, -6\r\n");
        let back = parse_line(format_line(&r).trim_end()).unwrap();
        assert_eq!(back, r);
    }

    #[test]
    fn malformed_lines_name_the_field() {
        for (line, want) in [
            ("", "`status`"),
            ("ok,1,2,3,4,5,6", "`status` is `ok`"),
            ("0,1,2,3,4,5", "`Tz` is missing"),
            ("0,1,2,3.5,4,5,6", "`Fz` is `3.5`"),
            ("0,1,2,3,4,5,6,7", "unexpected field `7`"),
            ("0,1,2,99999999999,4,5,6", "`Fz`"),
        ] {
            let e = parse_line(line).unwrap_err().to_string();
            assert!(e.contains(want), "{line}: {e}");
        }
    }
}
