//! The mapping of source channels onto run columns, shared by every format.
//!
//! `--map fx_lbf=Fx,…` names run-format columns whose suffix is the unit
//! (`_lbf`/`_n`, `_lbfin`/`_nm`, `_psf`/`_pa`, `_f`/`_c`, `g0_v`…). This
//! module parses the map, resolves each column to a [`Target`] with its scale
//! to SI, and checks that a stream gets every quantity it needs exactly once.
//! It also reads the unit a source's own channel name carries (`Fx (N)`,
//! `fx [lbf]`, `q_psf`, `Tz (lbf-in)`), so a table whose names say what
//! they are maps itself; and when the channels cannot be matched it writes
//! the `--map` that would work, from the names it could place and the order
//! of those it could not.

use super::{ImportError, Stream};
use crate::units::{self, ForceUnit, TorqueUnit};

/// Parse `COLUMN=SOURCE,COLUMN=SOURCE,…`. A piece without `=` belongs to
/// the source name before it (names may contain commas).
pub fn parse_map(s: &str) -> Result<Vec<(String, String)>, ImportError> {
    let usage = |m: String| ImportError::Usage(m);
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
                None => return Err(usage(format!("`{piece}` is not COLUMN=CHANNEL"))),
            },
        }
    }
    for (_, ch) in &mut out {
        *ch = ch.trim().to_owned();
        if ch.is_empty() {
            return Err(usage("a mapping has an empty channel name".into()));
        }
    }
    if out.is_empty() {
        return Err(usage("no COLUMN=CHANNEL mappings".into()));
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

fn target(stream: Stream, column: &str) -> Result<Target, ImportError> {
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
    t.ok_or_else(|| {
        ImportError::Usage(match stream {
            Stream::Loadcell => format!(
                "`{column}` is not a load-cell column; expected fx_lbf|fx_n, fy_…, fz_…, tx_lbfin|tx_nm, ty_…, tz_…, status, g0_v … g5_v"
            ),
            Stream::Tunnel => {
                format!("`{column}` is not a tunnel column; expected q_psf|q_pa, t_f|t_c, rho_kgm3, v_ms")
            }
        })
    })
}

/// The resolved mapping: targets in map order.
#[derive(Debug, Clone)]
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

/// Resolve and check the map for `stream`; `calibrated` says the forces
/// come from `g0_v … g5_v` through a `.cal` (so the map names no forces).
pub(super) fn plan(stream: Stream, map: &[(String, String)], calibrated: bool) -> Result<Plan, ImportError> {
    let usage = |m: String| Err(ImportError::Usage(m));
    let mut targets: Vec<(String, Target)> = Vec::new();
    for (col, _) in map {
        let t = target(stream, col)?;
        if let Some((other, _)) = targets.iter().find(|(_, u)| same_quantity(u, &t)) {
            return usage(format!("`{col}` and `{other}` are the same quantity; map it once"));
        }
        targets.push((col.clone(), t));
    }
    let has = |f: &dyn Fn(&Target) -> bool| targets.iter().any(|(_, t)| f(t));
    let gauges = (0..6).filter(|g| has(&|t| *t == Target::Gauge(*g))).count();
    let forces = has(&|t| matches!(t, Target::Ft(..)));
    if calibrated {
        if stream != Stream::Loadcell {
            return usage("--cal converts gauge volts of the load cell; the tunnel stream has none".into());
        }
        if gauges != 6 {
            return usage("--cal needs all six gauge volts mapped: g0_v … g5_v".into());
        }
        if forces {
            return usage(
                "with --cal the forces come from the gauge volts: map g0_v … g5_v and no fx … tz".into(),
            );
        }
    }
    let need: Vec<&str> = match stream {
        Stream::Loadcell if calibrated => Vec::new(),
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
        let volts = if stream == Stream::Loadcell && gauges == 6 && !forces {
            "; these are gauge volts: pass --cal FILE.cal [--bias start|V,…] to compute the forces"
        } else {
            ""
        };
        return usage(format!(
            "--map has no channel for {} (a {} stream needs them){volts}",
            need.join(", "),
            stream.as_str()
        ));
    }
    if gauges != 0 && gauges != 6 {
        return usage("map all six gauge columns g0_v … g5_v, or none".into());
    }
    let imperial = targets.iter().any(|(_, t)| matches!(t, Target::Ft(0, k) if *k != 1.0));
    let status = has(&|t| *t == Target::Status);
    Ok(Plan { targets, imperial, status, gauges: gauges == 6 })
}

/// A channel of a source as the mapping sees it: its name and unit label.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ChannelInfo {
    /// The channel's name (a header cell, an LVM channel, `group/channel` for TDMS).
    pub name: String,
    /// Its unit label, if the format gives one apart from the name.
    pub unit: Option<String>,
}

impl ChannelInfo {
    /// A channel called `name` with unit label `unit`.
    pub fn new(name: impl Into<String>, unit: Option<String>) -> ChannelInfo {
        ChannelInfo { name: name.into(), unit }
    }
}

/// Is `label` (a unit label) a known unit other than the one `column` names?
/// Returns the label's unit, in words.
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

/// A channel name split into its base and the unit it carries:
/// `Fx (N)` and `fx [lbf]` by the bracket, `q_psf` by a known unit suffix.
pub(super) fn split_unit(name: &str) -> (String, Option<String>) {
    let n = name.trim();
    for (open, close) in [('(', ')'), ('[', ']'), ('{', '}')] {
        if let Some(stripped) = n.strip_suffix(close)
            && let Some(i) = stripped.rfind(open)
        {
            return (stripped[..i].trim().to_owned(), Some(stripped[i + 1..].trim().to_owned()));
        }
    }
    if let Some((base, unit)) = n.rsplit_once(['_', ' '])
        && !base.is_empty()
        && unit_kind(unit).is_some()
    {
        return (base.trim().to_owned(), Some(unit.to_owned()));
    }
    (n.to_owned(), None)
}

/// What a unit label measures, with the run column suffix it maps to.
#[derive(Debug, Clone, Copy, PartialEq)]
enum UnitKind {
    Force(&'static str),
    Torque(&'static str),
    Pressure(&'static str),
    Temp(&'static str),
    Density,
    Speed,
    Volts,
    /// Time, with its scale to seconds.
    Time(f64),
}

fn unit_kind(label: &str) -> Option<UnitKind> {
    let l = label.trim().to_ascii_lowercase().replace(['·', ' ', '.', '*'], "-");
    if let Ok(f) = l.parse::<ForceUnit>() {
        return f.column_suffix().map(UnitKind::Force);
    }
    if let Ok(t) = l.parse::<TorqueUnit>() {
        return t.column_suffix().map(UnitKind::Torque);
    }
    Some(match l.as_str() {
        "nm" | "n-m" => UnitKind::Torque("nm"),
        "lbfin" | "lbf-in" | "in-lb" | "in-lbf" | "lb-in" => UnitKind::Torque("lbfin"),
        "pa" | "pascal" | "pascals" => UnitKind::Pressure("pa"),
        "psf" | "lb/ft^2" | "lbf/ft^2" | "lb/ft2" => UnitKind::Pressure("psf"),
        "c" | "°c" | "degc" | "deg-c" | "celsius" => UnitKind::Temp("c"),
        "f" | "°f" | "degf" | "deg-f" | "fahrenheit" => UnitKind::Temp("f"),
        "kg/m^3" | "kg/m3" | "kgm3" | "kg/m³" | "kg-m^-3" => UnitKind::Density,
        "m/s" | "m-s^-1" | "mps" => UnitKind::Speed,
        "v" | "volt" | "volts" => UnitKind::Volts,
        "s" | "sec" | "secs" | "second" | "seconds" => UnitKind::Time(1.0),
        "ms" | "msec" => UnitKind::Time(1e-3),
        _ => return None,
    })
}

/// The time channel names a source's time column may have: `t_s`, `time`, `Time (s)`, `t [ms]`, …;
/// gives the scale to seconds.
pub(super) fn time_scale(ch: &ChannelInfo) -> Option<f64> {
    let (base, unit) = split_unit(&ch.name);
    let unit = unit.or_else(|| ch.unit.clone());
    let b = base.to_ascii_lowercase().replace([' ', '_', '-'], "");
    let timeish =
        matches!(b.as_str(), "t" | "time" | "ts" | "timestamp" | "xvalue" | "elapsed" | "elapsedtime");
    match unit.as_deref().map(unit_kind) {
        Some(Some(UnitKind::Time(k))) if timeish => Some(k),
        None if timeish && b != "t" || b == "ts" => Some(1.0),
        _ => None,
    }
}

/// The run column a channel's own name and unit say it is, for `stream`: `Fx (N)` → `fx_n`.
pub(super) fn auto_column(stream: Stream, ch: &ChannelInfo) -> Option<String> {
    let lower = ch.name.trim().to_ascii_lowercase();
    if target(stream, &lower).is_ok() {
        return Some(lower);
    }
    let (base, unit) = split_unit(&ch.name);
    let unit = unit.or_else(|| ch.unit.clone())?;
    let b = base.to_ascii_lowercase().replace([' ', '_', '-'], "");
    let kind = unit_kind(&unit)?;
    let axis = |names: [&str; 3]| names.iter().position(|n| *n == b);
    let col = match (stream, kind) {
        (Stream::Loadcell, UnitKind::Force(u)) => {
            axis(["fx", "fy", "fz"]).map(|i| format!("{}_{u}", ["fx", "fy", "fz"][i]))
        }
        (Stream::Loadcell, UnitKind::Torque(u)) => axis(["tx", "ty", "tz"])
            .or_else(|| axis(["mx", "my", "mz"]))
            .map(|i| format!("{}_{u}", ["tx", "ty", "tz"][i])),
        (Stream::Loadcell, UnitKind::Volts) => (0..6)
            .find(|g| {
                [format!("g{g}"), format!("gage{g}"), format!("gauge{g}"), format!("sg{g}")].contains(&b)
            })
            .map(|g| format!("g{g}_v")),
        (Stream::Tunnel, UnitKind::Pressure(u)) => {
            matches!(b.as_str(), "q" | "qinf" | "dynamicpressure").then(|| format!("q_{u}"))
        }
        (Stream::Tunnel, UnitKind::Temp(u)) => {
            matches!(b.as_str(), "t" | "temp" | "temperature").then(|| format!("t_{u}"))
        }
        (Stream::Tunnel, UnitKind::Density) => {
            matches!(b.as_str(), "rho" | "density").then(|| "rho_kgm3".to_owned())
        }
        (Stream::Tunnel, UnitKind::Speed) => {
            matches!(b.as_str(), "v" | "u" | "speed" | "velocity").then(|| "v_ms".to_owned())
        }
        _ => None,
    };
    col.filter(|c| target(stream, c).is_ok())
}

/// The map the channels' own names give (each run column once); empty if none.
pub(super) fn auto_map(
    stream: Stream,
    channels: &[ChannelInfo],
    skip: Option<usize>,
) -> Vec<(String, String)> {
    let mut out: Vec<(String, String)> = Vec::new();
    for (k, ch) in channels.iter().enumerate() {
        if Some(k) == skip {
            continue;
        }
        if let Some(col) = auto_column(stream, ch)
            && !out.iter().any(|(c, _)| same_quantity_col(stream, c, &col))
        {
            out.push((col, ch.name.clone()));
        }
    }
    out
}

fn same_quantity_col(stream: Stream, a: &str, b: &str) -> bool {
    match (target(stream, a), target(stream, b)) {
        (Ok(x), Ok(y)) => same_quantity(&x, &y),
        _ => a == b,
    }
}

/// A channel name (`--map`, `--time-column`) that names no one channel of the source.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub(crate) enum NoChannel {
    /// `#k` beyond the last channel.
    #[error("there is no channel {name}; the source has {count} (#0 … #{})", .count.saturating_sub(1))]
    Index {
        /// The name as given (`#k`).
        name: String,
        /// How many channels there are.
        count: usize,
    },
    /// No channel of that name.
    #[error("there is no channel `{name}`")]
    Name {
        /// The name as given.
        name: String,
    },
    /// Several channels of that name (without units, in any case).
    #[error("`{name}` could be any of {candidates}; name one exactly or by #k")]
    Ambiguous {
        /// The name as given.
        name: String,
        /// The channels it could be, listed.
        candidates: String,
    },
}

/// Find the channel `source` names among `channels`: `#k`, the exact name,
/// or the name without its unit (`Fx` for `Fx (N)`, any case) if that is one channel.
pub(super) fn find_channel(channels: &[ChannelInfo], source: &str) -> Result<usize, NoChannel> {
    if let Some(k) = source.strip_prefix('#').and_then(|k| k.parse::<usize>().ok()) {
        return if k < channels.len() {
            Ok(k)
        } else {
            Err(NoChannel::Index { name: source.to_owned(), count: channels.len() })
        };
    }
    if let Some(k) = channels.iter().position(|c| c.name == source) {
        return Ok(k);
    }
    let want = source.trim().to_ascii_lowercase();
    let hits: Vec<usize> = channels
        .iter()
        .enumerate()
        .filter(|(_, c)| {
            c.name.trim().to_ascii_lowercase() == want || split_unit(&c.name).0.to_ascii_lowercase() == want
        })
        .map(|(k, _)| k)
        .collect();
    match hits.as_slice() {
        [k] => Ok(*k),
        [] => Err(NoChannel::Name { name: source.to_owned() }),
        _ => Err(NoChannel::Ambiguous { name: source.to_owned(), candidates: list(channels, &hits) }),
    }
}

fn list(channels: &[ChannelInfo], ks: &[usize]) -> String {
    ks.iter().map(|&k| format!("`{}` (#{k})", channels[k].name)).collect::<Vec<_>>().join(", ")
}

/// The channels, as a list for an error: `` `a` (#0), `b` (#1), … ``.
pub(super) fn found(channels: &[ChannelInfo]) -> String {
    if channels.is_empty() {
        return "no channels".into();
    }
    list(channels, &(0..channels.len()).collect::<Vec<_>>())
}

/// A `--map` for `stream` that would work on `channels`: the columns their
/// names give, and the others filled from the unplaced channels in order
/// (`skip` is the time channel). `None` if there are too few channels.
pub(super) fn suggest(
    stream: Stream,
    channels: &[ChannelInfo],
    skip: Option<usize>,
    calibrated: bool,
) -> Option<String> {
    let auto = auto_map(stream, channels, skip);
    let imperial =
        auto.iter().any(|(c, _)| c.ends_with("_lbf") || c.ends_with("_lbfin") || c.ends_with("_psf"));
    let need: Vec<String> = match stream {
        Stream::Loadcell
            if calibrated
                || (auto.iter().any(|(c, _)| c.ends_with("_v"))
                    && !auto.iter().any(|(c, _)| c.starts_with('f'))) =>
        {
            (0..6).map(|g| format!("g{g}_v")).collect()
        }
        Stream::Loadcell => {
            let (f, t) = if imperial { ("lbf", "lbfin") } else { ("n", "nm") };
            ["fx", "fy", "fz"]
                .iter()
                .map(|a| format!("{a}_{f}"))
                .chain(["tx", "ty", "tz"].iter().map(|a| format!("{a}_{t}")))
                .collect()
        }
        Stream::Tunnel => {
            let (q, t) = if imperial { ("q_psf", "t_f") } else { ("q_pa", "t_c") };
            vec![q.into(), t.into(), "rho_kgm3".into()]
        }
    };
    let mut used: Vec<usize> = skip.into_iter().collect();
    let mut pairs: Vec<(String, Option<usize>)> = Vec::new();
    for col in &need {
        let hit = auto.iter().find(|(c, _)| same_quantity_col(stream, c, col));
        let k = hit.and_then(|(_, name)| channels.iter().position(|c| &c.name == name));
        if let Some(k) = k {
            used.push(k);
        }
        pairs.push((hit.map_or(col.clone(), |(c, _)| c.clone()), k));
    }
    let mut free = (0..channels.len()).filter(|k| !used.contains(k));
    let mut parts = Vec::new();
    for (col, k) in pairs {
        let k = match k {
            Some(k) => k,
            None => free.next()?,
        };
        let name = &channels[k].name;
        let plain = !name.is_empty()
            && !name.contains([',', '=', '#', '\'', '"'])
            && !name.contains(char::is_whitespace);
        parts.push(if plain { format!("{col}={name}") } else { format!("{col}=#{k}") });
    }
    Some(parts.join(","))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ch(n: &str) -> ChannelInfo {
        ChannelInfo::new(n, None)
    }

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
        assert!(plan(Stream::Loadcell, &m("fx_n=a,fy_n=b,fz_n=c,tx_nm=d,ty_nm=e"), false).is_err());
        let p = plan(
            Stream::Loadcell,
            &m("fx_lbf=a,fy_lbf=b,fz_lbf=c,tx_lbfin=d,ty_lbfin=e,tz_lbfin=f,status=g"),
            false,
        )
        .unwrap();
        assert!(p.imperial && p.status && !p.gauges);
        let e = plan(Stream::Tunnel, &m("q_psf=a,q_pa=b,t_c=c,rho_kgm3=d"), false).err().unwrap().to_string();
        assert!(e.contains("same quantity"), "{e}");
        let e = plan(Stream::Loadcell, &m("fx_n=a,fy_n=b,fz_n=c,tx_nm=d,ty_nm=e,tz_nm=f,g0_v=g"), false)
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("all six gauge"), "{e}");
        let volts = m("g0_v=a,g1_v=b,g2_v=c,g3_v=d,g4_v=e,g5_v=f");
        let e = plan(Stream::Loadcell, &volts, false).err().unwrap().to_string();
        assert!(e.contains("--cal"), "{e}");
        assert!(plan(Stream::Loadcell, &volts, true).unwrap().gauges);
        let e = plan(Stream::Tunnel, &m("q_pa=a,t_c=b,rho_kgm3=c"), true).err().unwrap().to_string();
        assert!(e.contains("tunnel"), "{e}");
    }

    #[test]
    fn names_carry_their_units() {
        assert_eq!(split_unit("Fx (N)"), ("Fx".into(), Some("N".into())));
        assert_eq!(split_unit("fx [lbf]"), ("fx".into(), Some("lbf".into())));
        assert_eq!(split_unit("q_psf"), ("q".into(), Some("psf".into())));
        assert_eq!(split_unit("Fx"), ("Fx".into(), None));
        let lc = |n: &str| auto_column(Stream::Loadcell, &ch(n));
        let tu = |n: &str| auto_column(Stream::Tunnel, &ch(n));
        assert_eq!(lc("Fx (N)").as_deref(), Some("fx_n"));
        assert_eq!(lc("fx [lbf]").as_deref(), Some("fx_lbf"));
        assert_eq!(lc("Tz (N·m)").as_deref(), Some("tz_nm"));
        assert_eq!(lc("Mx (lbf-in)").as_deref(), Some("tx_lbfin"));
        assert_eq!(lc("G3 (V)").as_deref(), Some("g3_v"));
        assert_eq!(lc("fx_n").as_deref(), Some("fx_n"));
        assert_eq!(tu("q_psf").as_deref(), Some("q_psf"));
        assert_eq!(tu("T (°F)").as_deref(), Some("t_f"));
        assert_eq!(tu("rho (kg/m^3)").as_deref(), Some("rho_kgm3"));
        assert_eq!(lc("Fx"), None);
        assert_eq!(lc("Fx (kN)"), None, "only the run format's units map themselves");
        assert_eq!(
            auto_column(Stream::Loadcell, &ChannelInfo::new("Fx", Some("N".into()))).as_deref(),
            Some("fx_n")
        );
        assert_eq!(time_scale(&ch("Time (s)")), Some(1.0));
        assert_eq!(time_scale(&ch("t [ms]")), Some(1e-3));
        assert_eq!(time_scale(&ch("t_s")), Some(1.0));
        assert_eq!(time_scale(&ch("time")), Some(1.0));
        assert_eq!(time_scale(&ch("T (°F)")), None);
    }

    #[test]
    fn finds_channels_and_suggests_a_map() {
        let chans: Vec<_> = ["t", "Fx (N)", "A", "B", "C", "D", "E"].iter().map(|n| ch(n)).collect();
        assert_eq!(find_channel(&chans, "Fx"), Ok(1));
        assert_eq!(find_channel(&chans, "#3"), Ok(3));
        assert!(find_channel(&chans, "#9").unwrap_err().to_string().contains("#0 … #6"));
        assert!(find_channel(&chans, "Fy").is_err());
        let s = suggest(Stream::Loadcell, &chans, Some(0), false).unwrap();
        assert_eq!(s, "fx_n=#1,fy_n=A,fz_n=B,tx_nm=C,ty_nm=D,tz_nm=E", "a name with spaces by its index");
        assert!(suggest(Stream::Loadcell, &chans[..3], Some(0), false).is_none());
        let m = parse_map(&s).unwrap();
        assert!(plan(Stream::Loadcell, &m, false).is_ok());
    }
}
