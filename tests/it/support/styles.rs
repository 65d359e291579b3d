//! The ways tools other than the recorder write the same CSV (a quoted
//! header, CR LF, a UTF-8 BOM, pandas' shortest round trip in SI), and a
//! rewrite of a recorded stream file in each: shared by the reduction
//! bench (benches/reduce.rs) and the reading-path tests (tests/read_paths.rs),
//! which both check that every style reduces to the same bins.
#![allow(dead_code)]

use std::path::Path;

/// A way of writing CSV that tools other than the recorder use: the same
/// campaign is rewritten in each, and each must reduce to the same bins.
#[derive(Clone, Copy)]
pub struct Style {
    pub name: &'static str,
    pub what: &'static str,
    pub bom: bool,
    pub quoted_header: bool,
    pub crlf: bool,
    /// Every value converted to SI and written as Python's `repr` writes
    /// a float (shortest round trip, up to 17 significant digits, exponent
    /// notation below 1e-4: what pandas' `to_csv` writes).
    pub repr_si: bool,
}

pub const STYLES: [Style; 5] = [
    Style {
        name: "recorder",
        what: "unquoted header, LF (the recorder)",
        bom: false,
        quoted_header: false,
        crlf: false,
        repr_si: false,
    },
    Style {
        name: "quoted",
        what: "quoted header (Python's csv module)",
        bom: false,
        quoted_header: true,
        crlf: false,
        repr_si: false,
    },
    Style {
        name: "crlf",
        what: "CR LF line ends (Windows tools)",
        bom: false,
        quoted_header: false,
        crlf: true,
        repr_si: false,
    },
    Style {
        name: "bom",
        what: "UTF-8 BOM, quoted header, CR LF (Excel)",
        bom: true,
        quoted_header: true,
        crlf: true,
        repr_si: false,
    },
    Style {
        name: "repr",
        what: "SI, shortest round trip, 1.5e-05 (pandas)",
        bom: false,
        quoted_header: false,
        crlf: false,
        repr_si: true,
    },
];

/// `x` as Python's `repr(float)` writes it: shortest round-trip digits,
/// exponent notation (two-digit exponent) below 1e-4 or from 1e16, and a
/// `.0` on whole numbers.
pub fn py_repr(x: f64) -> String {
    let a = x.abs();
    if a != 0.0 && !(1e-4..1e16).contains(&a) {
        let s = format!("{x:e}");
        let (m, e) = s.split_once('e').expect("exponent");
        let (sign, digits) = e.strip_prefix('-').map_or(("+", e), |d| ("-", d));
        return format!("{m}e{sign}{digits:0>2}");
    }
    let s = format!("{x}");
    if s.contains('.') { s } else { format!("{s}.0") }
}

/// The factor to SI and the SI name of a recorder column, for [`Style::repr_si`].
fn si_name(col: &str) -> (f64, String) {
    if let Some(axis) = col.strip_suffix("_lbf") {
        return (wtdaq::units::N_PER_LBF, format!("{axis}_n"));
    }
    if let Some(axis) = col.strip_suffix("_lbfin") {
        return (wtdaq::units::NM_PER_LBFIN, format!("{axis}_nm"));
    }
    (1.0, col.to_owned())
}

/// Rewrite one stream file of the recorder's style in `style`.
pub fn restyle(from: &Path, to: &Path, style: &Style) {
    use std::io::{BufRead, BufWriter, Write};
    let input = std::io::BufReader::with_capacity(1 << 20, std::fs::File::open(from).expect("open stream"));
    let mut out = BufWriter::with_capacity(1 << 20, std::fs::File::create(to).expect("create styled stream"));
    let end = if style.crlf { "\r\n" } else { "\n" };
    if style.bom {
        out.write_all("\u{feff}".as_bytes()).expect("write");
    }
    let mut lines = input.lines();
    let head = lines.next().expect("header").expect("read header");
    let cols: Vec<(f64, String)> = head.split(',').map(si_name).collect();
    let names: Vec<String> = cols
        .iter()
        .zip(head.split(','))
        .map(|((_, si), raw)| if style.repr_si { si.clone() } else { raw.to_owned() })
        .map(|n| if style.quoted_header { format!("\"{n}\"") } else { n })
        .collect();
    write!(out, "{}{end}", names.join(",")).expect("write");
    let integer = |name: &str| name == "seq" || name == "status";
    let mut row = String::new();
    for line in lines {
        let line = line.expect("read line");
        if !style.repr_si {
            write!(out, "{line}{end}").expect("write");
            continue;
        }
        row.clear();
        for (i, (field, (k, name))) in line.split(',').zip(&cols).enumerate() {
            if i > 0 {
                row.push(',');
            }
            match field.parse::<f64>() {
                Ok(x) if !integer(name) => row.push_str(&py_repr(x * k)),
                _ => row.push_str(field),
            }
        }
        write!(out, "{row}{end}").expect("write");
    }
    out.flush().expect("flush");
}
