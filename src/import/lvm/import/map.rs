//! The channel-to-column mapping: which LVM channel feeds which run column, in which unit.
//!
//! `--map fx_lbf=Fx,…` names run-format columns whose suffix is the unit
//! (`_lbf`/`_n`, `_lbfin`/`_nm`, `_psf`/`_pa`, `_f`/`_c`). This module
//! parses the map, resolves each column to a [`Target`] with its scale to
//! SI, checks that a stream gets every quantity it needs exactly once, and,
//! per segment, finds the channels, warns where a channel's unit label
//! contradicts its column, and refuses channels that do not share one time base.

use super::{Cx, ImportError, ImportWarning, Stream};
use crate::import::lvm::SegmentHeader;
use crate::units;

/// Parse `COLUMN=CHANNEL,COLUMN=CHANNEL,…`. A piece without `=` belongs to
/// the channel name before it (names may contain commas).
pub fn parse_map(s: &str) -> Result<Vec<(String, String)>, String> {
    let mut out: Vec<(String, String)> = Vec::new();
    for piece in s.split(',') {
        match piece.split_once('=') {
            Some((c, ch)) if !c.trim().is_empty() && !c.contains(' ') => {
                out.push((c.trim().to_owned(), ch.to_owned()))
            }
            _ => match out.last_mut() {
                Some((_, ch)) => {
                    ch.push(',');
                    ch.push_str(piece);
                }
                None => return Err(format!("`{piece}` is not COLUMN=CHANNEL")),
            },
        }
    }
    for (_, ch) in &mut out {
        *ch = ch.trim().to_owned();
        if ch.is_empty() {
            return Err("a mapping has an empty channel name".into());
        }
    }
    if out.is_empty() {
        return Err("no COLUMN=CHANNEL mappings".into());
    }
    Ok(out)
}

/// Where a mapped channel goes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Target {
    /// Force/torque axis i, with its scale to SI.
    Ft(usize, f64),
    /// The status word.
    Status,
    /// Gauge voltage i.
    Gauge(usize),
    /// q with its scale to Pa.
    Q(f64),
    /// Temperature, true if °F.
    Temp(bool),
    /// Density.
    Rho,
    /// Speed.
    V,
}

/// The load-cell target of `column`, if it is one.
fn loadcell_target(column: &str) -> Option<Target> {
    const F: [&str; 3] = ["fx", "fy", "fz"];
    const T: [&str; 3] = ["tx", "ty", "tz"];
    let Some((axis, unit)) = column.split_once('_') else {
        return (column == "status").then_some(Target::Status);
    };
    if let Some(i) = F.iter().position(|a| *a == axis) {
        match unit {
            "n" => Some(Target::Ft(i, 1.0)),
            "lbf" => Some(Target::Ft(i, units::N_PER_LBF)),
            _ => None,
        }
    } else if let Some(i) = T.iter().position(|a| *a == axis) {
        match unit {
            "nm" => Some(Target::Ft(3 + i, 1.0)),
            "lbfin" => Some(Target::Ft(3 + i, units::NM_PER_LBFIN)),
            _ => None,
        }
    } else if column == "status" {
        Some(Target::Status)
    } else {
        (0..6).find(|g| column == format!("g{g}_v")).map(Target::Gauge)
    }
}

fn target(stream: Stream, column: &str) -> Result<Target, String> {
    let t = match stream {
        Stream::Loadcell => loadcell_target(column),
        Stream::Tunnel => match column {
            "q_pa" => Some(Target::Q(1.0)),
            "q_psf" => Some(Target::Q(units::PA_PER_PSF)),
            "t_c" => Some(Target::Temp(false)),
            "t_f" => Some(Target::Temp(true)),
            "rho_kgm3" => Some(Target::Rho),
            "v_ms" => Some(Target::V),
            _ => None,
        },
    };
    t.ok_or_else(|| match stream {
        Stream::Loadcell => format!(
            "`{column}` is not a load-cell column; expected fx_lbf|fx_n, fy_…, fz_…, tx_lbfin|tx_nm, ty_…, tz_…, status, g0_v … g5_v"
        ),
        Stream::Tunnel => {
            format!("`{column}` is not a tunnel column; expected q_psf|q_pa, t_f|t_c, rho_kgm3, v_ms")
        }
    })
}

/// The resolved mapping: targets in map order.
pub(super) struct Plan {
    /// Column and target, in map order.
    pub targets: Vec<(String, Target)>,
    /// Forces in pounds (so the run is written in imperial units).
    pub imperial: bool,
    /// A status column is mapped.
    pub status: bool,
    /// All six gauge columns are mapped.
    pub gauges: bool,
}

/// Whether two targets are the same quantity (whatever their units).
fn same_quantity(a: &Target, b: &Target) -> bool {
    match (a, b) {
        (Target::Ft(i, _), Target::Ft(j, _)) => i == j,
        (Target::Gauge(i), Target::Gauge(j)) => i == j,
        (Target::Q(_), Target::Q(_)) | (Target::Temp(_), Target::Temp(_)) => true,
        (a, b) => a == b,
    }
}

/// Resolve and check the map for `stream`.
pub(super) fn plan(stream: Stream, map: &[(String, String)]) -> Result<Plan, ImportError> {
    let mut targets: Vec<(String, Target)> = Vec::new();
    for (col, _) in map {
        let t = target(stream, col).map_err(ImportError::Usage)?;
        if let Some((other, _)) = targets.iter().find(|(_, u)| same_quantity(u, &t)) {
            return Err(ImportError::Usage(format!(
                "`{col}` and `{other}` are the same quantity; map it once"
            )));
        }
        targets.push((col.clone(), t));
    }
    let has = |f: &dyn Fn(&Target) -> bool| targets.iter().any(|(_, t)| f(t));
    let need: Vec<&str> = match stream {
        Stream::Loadcell => ["fx", "fy", "fz", "tx", "ty", "tz"]
            .iter()
            .enumerate()
            .filter(|(i, _)| !has(&|t| matches!(t, Target::Ft(j, _) if j == i)))
            .map(|(_, a)| *a)
            .collect(),
        Stream::Tunnel => [
            ("q_psf or q_pa", has(&|t| matches!(t, Target::Q(_)))),
            ("t_f or t_c", has(&|t| matches!(t, Target::Temp(_)))),
            ("rho_kgm3", has(&|t| matches!(t, Target::Rho))),
        ]
        .iter()
        .filter(|(_, ok)| !ok)
        .map(|(n, _)| *n)
        .collect(),
    };
    if !need.is_empty() {
        return Err(ImportError::Usage(format!(
            "--map has no channel for {} (a {} stream needs them)",
            need.join(", "),
            stream.as_str()
        )));
    }
    let gauges = (0..6).filter(|g| has(&|t| *t == Target::Gauge(*g))).count();
    if gauges != 0 && gauges != 6 {
        return Err(ImportError::Usage("map all six gauge columns g0_v … g5_v, or none".into()));
    }
    let imperial = targets.iter().any(|(_, t)| matches!(t, Target::Ft(0, k) if *k != 1.0));
    let status = has(&|t| *t == Target::Status);
    Ok(Plan { targets, imperial, status, gauges: gauges == 6 })
}

/// If an LVM unit label is a recognised unit other than the one `column`
/// names, what it is. Labels are free text, so this is a warning only.
pub(super) fn unit_mismatch(column: &str, label: &str) -> Option<&'static str> {
    let l = label.trim().to_ascii_lowercase().replace(['·', ' ', '.'], "-");
    let sets: [(&[&str], &'static str, &[&str]); 5] = [
        (&["n", "newton", "newtons"], "newtons", &["_n"]),
        (&["lbf", "lb", "lbs", "pound", "pounds"], "pounds-force", &["_lbf"]),
        (&["n-m", "nm", "n*m"], "newton-metres", &["_nm"]),
        (&["lbf-in", "lb-in", "in-lb", "in-lbf", "lbfin"], "pound-force inches", &["_lbfin"]),
        (&["pa", "pascal", "pascals"], "pascals", &["_pa"]),
    ];
    let more: [(&[&str], &'static str, &[&str]); 3] = [
        (&["psf", "lb/ft^2", "lbf/ft^2", "lb/ft2"], "psf", &["_psf"]),
        (&["c", "°c", "degc", "deg-c", "celsius"], "degrees Celsius", &["_c"]),
        (&["f", "°f", "degf", "deg-f", "fahrenheit"], "degrees Fahrenheit", &["_f"]),
    ];
    let (_, what, suffixes) =
        sets.iter().chain(more.iter()).find(|(names, _, _)| names.contains(&l.as_str()))?;
    let known = ["_n", "_lbf", "_nm", "_lbfin", "_pa", "_psf", "_c", "_f"];
    let col_suffix = known.iter().filter(|k| column.ends_with(*k)).max_by_key(|k| k.len())?;
    (!suffixes.contains(col_suffix)).then_some(*what)
}

/// The channels of one segment that the map names.
pub(super) struct Mapped {
    /// The channel whose X is the time: the first mapped.
    pub time: usize,
    /// Every mapped channel, in map order.
    pub all: Vec<usize>,
}

/// The channels of segment `seg` (number `this`) that the map names, in map
/// order; warns of contradicting unit labels into `warnings`; refuses
/// channels whose `X0`/`Delta_X` differ (they cannot be rows of one stream).
pub(super) fn resolve(
    cx: &Cx,
    seg: &SegmentHeader,
    this: usize,
    warnings: &mut Vec<ImportWarning>,
) -> Result<Mapped, ImportError> {
    let mut chans = Vec::with_capacity(cx.opts.map.len());
    for (col, name) in &cx.opts.map {
        let i = seg
            .find(name)
            .map_err(|m| cx.at(seg.line, format!("segment {this}: --map {col}={name}: {m}")))?;
        chans.push(i);
    }
    for ((col, _), &c) in cx.opts.map.iter().zip(&chans) {
        if let Some(label) = &seg.channels[c].unit
            && let Some(m) = unit_mismatch(col, label)
        {
            warnings.push(ImportWarning::UnitLabel {
                file: cx.lvm.to_owned(),
                segment: this,
                channel: seg.channels[c].name.clone(),
                label: label.clone(),
                label_unit: m,
                column: col.clone(),
            });
        }
    }
    let Some((&tch, rest)) = chans.split_first() else {
        return Err(ImportError::Usage("no COLUMN=CHANNEL mappings".into()));
    };
    for &c in rest {
        let (a, b) = (&seg.channels[tch], &seg.channels[c]);
        if a.dx.zip(b.dx).is_some_and(|(p, q)| (p - q).abs() > 1e-12 * p.abs().max(q.abs()))
            || a.x0.zip(b.x0).is_some_and(|(p, q)| (p - q).abs() > 1e-9 * p.abs().max(q.abs()).max(1.0))
        {
            return Err(cx.at(
                seg.line,
                format!(
                    "segment {this}: channels `{}` and `{}` have different X0/Delta_X; they cannot be rows of one stream",
                    a.name, b.name
                ),
            ));
        }
    }
    Ok(Mapped { time: tch, all: chans })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_labels_that_contradict_the_column() {
        assert_eq!(unit_mismatch("fx_n", "lbf"), Some("pounds-force"));
        assert_eq!(unit_mismatch("fx_lbf", "Newtons"), Some("newtons"));
        assert_eq!(unit_mismatch("tx_lbfin", "N·m"), Some("newton-metres"));
        assert_eq!(unit_mismatch("t_c", "deg F"), Some("degrees Fahrenheit"));
        assert_eq!(unit_mismatch("q_psf", "Pa"), Some("pascals"));
        for (col, label) in [("fx_lbf", "lbf"), ("tx_lbfin", "in-lb"), ("t_f", "°F"), ("q_pa", "Pa")] {
            assert_eq!(unit_mismatch(col, label), None, "{col} {label}");
        }
        assert_eq!(unit_mismatch("rho_kgm3", "psf"), None, "no unit in the column name to contradict");
        assert_eq!(unit_mismatch("fx_n", "Volts"), None, "an unknown label says nothing");
    }

    #[test]
    fn plans_check_the_columns() {
        let m = |s: &str| parse_map(s).unwrap();
        assert!(plan(Stream::Loadcell, &m("fx_n=a,fy_n=b,fz_n=c,tx_nm=d,ty_nm=e")).is_err());
        let p = plan(
            Stream::Loadcell,
            &m("fx_lbf=a,fy_lbf=b,fz_lbf=c,tx_lbfin=d,ty_lbfin=e,tz_lbfin=f,status=g"),
        )
        .unwrap();
        assert!(p.imperial && p.status && !p.gauges);
        let e = plan(Stream::Tunnel, &m("q_psf=a,q_pa=b,t_c=c,rho_kgm3=d")).err().unwrap().to_string();
        assert!(e.contains("same quantity"), "{e}");
        let e = plan(Stream::Loadcell, &m("fx_n=a,fy_n=b,fz_n=c,tx_nm=d,ty_nm=e,tz_nm=f,g0_v=g"))
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("all six gauge"), "{e}");
    }
}
