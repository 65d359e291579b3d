//! `wtdaq plan`: from full-scale conditions to a tunnel set-point schedule
//! (thesis §3.1.1–3.1.6). Parses the arguments, builds a
//! [`wtdaq::plan::PlanInput`], calls [`wtdaq::plan::plan`] and prints the
//! plan as a table or JSON; `--out` writes the `wtdaq-schedule/1` file.

use super::out::{errln, out, outln};
use std::path::PathBuf;

use anyhow::Context as _;
use wtdaq::air::Atmosphere;
use wtdaq::config::{ModelCatalogue, TunnelConfig};
use wtdaq::plan::{self, LoadCell, PlanInput};

/// Which planet's near-surface atmosphere the full-size body is in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Planet {
    /// Mars: CO2, thesis Table 3.1 (rho 0.0155 kg/m3, mu 1.24e-5 Pa s).
    Mars,
    /// Earth: air, thesis Table 3.1 (rho 1.225 kg/m3, mu 1.7885e-5 Pa s).
    Earth,
}

/// Arguments of `wtdaq plan`.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Plan a wind-tunnel test from full-scale conditions, as thesis sections 3.1.1-3.1.6 do: \
the full-scale Reynolds range of the body in its winds, the tunnel Reynolds range after the turbulence \
factor (TF x Re_test = Re_full), the tunnel speeds and dynamic pressures of N log-spaced set-points, the \
blockage ratio with a Maskell estimate of its effect on C_D, and the expected drag at a guessed C_D \
against the load cell's range and resolution (the resolution-limited uncertainty of C_D at each \
set-point). Set-points below the tunnel's minimum q are flagged.\n\n\
Full-scale air is thesis Table 3.1 unless --temp-k and --pressure-pa are given (ideal gas; Sutherland's \
law: air, or CO2 with mu_ref 1.370e-5 Pa s at 273 K, S 222 K). Tunnel air is Earth Table 3.1, as in \
the thesis, unless --tunnel-temp-k and --tunnel-pressure-pa are given.\n\n\
Examples:\n  \
# the thesis's case: a 6 m rover on Mars in 2-30 m/s winds, the 80 mm model in the NCSU tunnel\n  \
wtdaq plan --atmosphere mars --body-diameter-m 6 --wind 2:30\n  \
# the same as JSON, and write the schedule for `wtdaq sim` and the run sheet\n  \
wtdaq plan --atmosphere mars --body-diameter-m 6 --wind 2:30 --points 10 --json --out schedule.toml\n  \
# Mars at 210 K and 610 Pa, a 100 mm model, 45 s holds\n  \
wtdaq plan --atmosphere mars --temp-k 210 --pressure-pa 610 --body-diameter-m 5 --wind 5:10 \\\n      \
--model-diameter-m 0.1 --hold-s 45"
)]
pub struct Args {
    // Boxed: keeps the subcommand enum's variants of similar size.
    #[command(flatten)]
    opts: Box<Opts>,
}

/// The options of `wtdaq plan`.
#[derive(Debug, clap::Args)]
struct Opts {
    /// Full-scale atmosphere.
    #[arg(long, value_enum)]
    atmosphere: Planet,
    /// Full-scale temperature, K (with --pressure-pa: ideal gas + Sutherland instead of Table 3.1).
    #[arg(long, value_name = "K", requires = "pressure_pa", allow_negative_numbers = true)]
    temp_k: Option<f64>,
    /// Full-scale pressure, Pa (with --temp-k).
    #[arg(long, value_name = "PA", requires = "temp_k", allow_negative_numbers = true)]
    pressure_pa: Option<f64>,
    /// Full-scale body diameter, m.
    #[arg(
        long = "body-diameter-m",
        alias = "body-diameter",
        value_name = "M",
        allow_negative_numbers = true
    )]
    body_diameter: f64,
    /// Full-scale wind range, m/s, as MIN:MAX.
    #[arg(long, value_name = "MIN:MAX", allow_hyphen_values = true)]
    wind: String,
    /// Model diameter, m [default: the catalogue's sphere, 0.080].
    #[arg(
        long = "model-diameter-m",
        alias = "model-diameter",
        value_name = "M",
        allow_negative_numbers = true
    )]
    model_diameter: Option<f64>,
    /// Tunnel configuration file [default: the built-in NCSU subsonic tunnel].
    #[arg(long, value_name = "FILE")]
    tunnel: Option<PathBuf>,
    /// Tunnel air temperature, K (with --tunnel-pressure-pa; default Earth Table 3.1 air).
    #[arg(long, value_name = "K", requires = "tunnel_pressure_pa", allow_negative_numbers = true)]
    tunnel_temp_k: Option<f64>,
    /// Tunnel air pressure, Pa (with --tunnel-temp-k).
    #[arg(long, value_name = "PA", requires = "tunnel_temp_k", allow_negative_numbers = true)]
    tunnel_pressure_pa: Option<f64>,
    /// ATI .cal file of the load cell: its per-axis `max` are the ranges [default: thesis Table 3.2].
    #[arg(long, value_name = "FILE")]
    calibration: Option<PathBuf>,
    /// Guessed drag coefficient for the expected forces.
    #[arg(long, value_name = "X", default_value_t = plan::DEFAULT_CD_GUESS, allow_negative_numbers = true)]
    cd_guess: f64,
    /// Number of log-spaced set-points.
    #[arg(long, value_name = "N", default_value_t = plan::DEFAULT_POINTS)]
    points: usize,
    /// Hold at each set-point, s.
    #[arg(long = "hold-s", alias = "hold", value_name = "S", default_value_t = plan::DEFAULT_HOLD_S, allow_negative_numbers = true)]
    hold: f64,
    /// Wind-off time at the start and end of the run, s (written to the schedule).
    #[arg(long = "wind-off-s", alias = "wind-off", value_name = "S", default_value_t = plan::DEFAULT_WIND_OFF_S, allow_negative_numbers = true)]
    wind_off: f64,
    /// Transition time before each hold, s (written to the schedule).
    #[arg(long = "transition-s", alias = "transition", value_name = "S", default_value_t = plan::DEFAULT_TRANSITION_S, allow_negative_numbers = true)]
    transition: f64,
    /// Print the plan as a JSON object instead of a table.
    #[arg(long)]
    json: bool,
    /// Write the set-point schedule (wtdaq-schedule/1) here, with the full-scale body
    /// (--atmosphere, --body-diameter-m) that `wtdaq report` labels its top axis with.
    #[arg(long, value_name = "SCHEDULE.toml")]
    out: Option<PathBuf>,
    /// Replace the --out file if it exists (refused otherwise).
    #[arg(long, requires = "out")]
    force: bool,
}

/// Write the schedule to `out`: refused if something is there and `force`
/// is not given, or if it is not a regular file (a FIFO would wait for a
/// reader); written under a temporary name and renamed, so a failed write
/// leaves the old file whole.
fn write_schedule(out: &std::path::Path, text: &str, force: bool) -> anyhow::Result<()> {
    if let Some(what) = wtdaq::record::special_file_kind(out) {
        anyhow::bail!("{}: is {what}, not a regular file; the schedule is not written there", out.display());
    }
    if std::fs::symlink_metadata(out).is_ok() && !force {
        anyhow::bail!("{}: already exists; nothing was written (pass --force to replace it)", out.display());
    }
    let name = out.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = out.with_file_name(format!(".{name}.partial"));
    std::fs::write(&tmp, text).with_context(|| format!("{}: cannot write the schedule", tmp.display()))?;
    std::fs::rename(&tmp, out).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        anyhow::anyhow!("{}: cannot write the schedule: {e}", out.display())
    })
}

/// Warn about holds the reduction cannot turn into points, with the
/// shortest hold that makes one (asked of the reduction's own plateau rules).
fn short_holds(schedule: &plan::Schedule, tunnel: &TunnelConfig) {
    let mut short: Vec<(usize, f64, f64)> = Vec::new();
    for (i, s) in schedule.setpoints.iter().enumerate() {
        if s.below_min_q == Some(true) {
            continue;
        }
        if let Some(need) = wtdaq::reduce::shortest_hold_s(tunnel, s.q_pa, schedule.transition_s)
            && s.hold_s < need
        {
            short.push((i + 1, s.hold_s, need));
        }
    }
    if short.is_empty() {
        return;
    }
    let need = short.iter().map(|s| s.2).fold(0.0, f64::max);
    let which: Vec<String> = short.iter().map(|(k, h, _)| format!("{k} ({h} s)")).collect();
    errln!(
        "{}",
        wtdaq::warning::line(&format_args!(
            "{} of {} holds are shorter than the reduction needs and can never make a point: set-point{} {}; \
             the shortest hold that makes a point is {need:.1} s (the tunnel's settle_s = {} s at each end, \
             min_hold_s = {} s, the steady-q window and the batch means); give --hold-s {} or more",
            short.len(),
            schedule.setpoints.len(),
            if short.len() == 1 { "" } else { "s" },
            which.join(", "),
            tunnel.settle_s,
            tunnel.min_hold_s,
            need.ceil()
        ))
    );
}

fn state(what: &str, t_k: f64, p_pa: f64) -> anyhow::Result<()> {
    if !(t_k.is_finite() && t_k > 0.0) {
        anyhow::bail!("{what} temperature must be a positive number of kelvin, found {t_k}");
    }
    if t_k > 1000.0 {
        anyhow::bail!(
            "{what} temperature must be at most 1000 K (no planet's air is hotter), found {t_k:e} K"
        );
    }
    if !(p_pa.is_finite() && p_pa > 0.0) {
        anyhow::bail!("{what} pressure must be a positive number of pascals, found {p_pa}");
    }
    if p_pa > 1e7 {
        anyhow::bail!("{what} pressure must be at most 1e7 Pa (100 bar), found {p_pa:e} Pa");
    }
    Ok(())
}

fn load_cell(path: &std::path::Path) -> anyhow::Result<LoadCell> {
    let cal = wtdaq::calibration::Calibration::load(path)?;
    Ok(LoadCell::from_calibration(&cal)?)
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let a = *args.opts;
    let (wind_min_ms, wind_max_ms) = plan::parse_wind_range(&a.wind).context("--wind")?;
    let (atmosphere_name, full_scale_air) = match (a.atmosphere, a.temp_k, a.pressure_pa) {
        (Planet::Mars, None, _) => ("Mars (thesis Table 3.1)".to_string(), Atmosphere::MARS_TABLE_3_1),
        (Planet::Earth, None, _) => ("Earth (thesis Table 3.1)".to_string(), Atmosphere::EARTH_TABLE_3_1),
        (planet, Some(t), Some(p)) => {
            state("the full-scale", t, p)?;
            match planet {
                Planet::Mars => (format!("Mars CO2 at {t} K, {p} Pa"), Atmosphere::mars_at(t, p)),
                Planet::Earth => (format!("Earth air at {t} K, {p} Pa"), Atmosphere::earth_at(t, p)),
            }
        }
        (_, Some(_), None) => anyhow::bail!("--temp-k needs --pressure-pa"),
    };
    let tunnel_air = match (a.tunnel_temp_k, a.tunnel_pressure_pa) {
        (Some(t), Some(p)) => {
            state("the tunnel air", t, p)?;
            Atmosphere::earth_at(t, p)
        }
        _ => Atmosphere::EARTH_TABLE_3_1,
    };
    let tunnel = match &a.tunnel {
        Some(path) => TunnelConfig::load(path)?,
        None => TunnelConfig::ncsu(),
    };
    let load_cell = match &a.calibration {
        Some(path) => load_cell(path)?,
        None => LoadCell::gamma_ip65_table_3_2(),
    };
    let model_diameter_m = match a.model_diameter {
        Some(d) => d,
        None => ModelCatalogue::builtin().get("sphere").map(|m| m.diameter_m).unwrap_or(0.080),
    };
    if !(a.wind_off.is_finite() && (0.0..=86_400.0).contains(&a.wind_off)) {
        anyhow::bail!(
            "--wind-off-s must be a number of seconds from 0 to 86400 (a day), found {}",
            a.wind_off
        );
    }
    if !(a.transition.is_finite() && (0.0..=86_400.0).contains(&a.transition)) {
        anyhow::bail!(
            "--transition-s must be a number of seconds from 0 to 86400 (a day), found {}",
            a.transition
        );
    }
    let input = PlanInput {
        planet: match a.atmosphere {
            Planet::Mars => plan::Planet::Mars,
            Planet::Earth => plan::Planet::Earth,
        },
        atmosphere_name,
        full_scale_air,
        body_diameter_m: a.body_diameter,
        wind_min_ms,
        wind_max_ms,
        model_diameter_m,
        tunnel_air,
        tunnel: tunnel.clone(),
        load_cell,
        cd_guess: a.cd_guess,
        points: a.points,
        hold_s: a.hold,
    };
    let p = plan::plan(&input)?;
    let mut schedule = p.schedule();
    schedule.wind_off_s = a.wind_off;
    schedule.transition_s = a.transition;
    short_holds(&schedule, &tunnel);
    if let Some(out) = &a.out {
        write_schedule(out, &schedule.to_toml_string(), a.force)?;
        errln!(
            "wrote {} ({} set-points, run time {:.0} s)",
            out.display(),
            schedule.setpoints.len(),
            schedule.duration_s()
        );
    }
    if a.json {
        outln!("{}", serde_json::to_string_pretty(&p)?);
    } else {
        out!("{}", p.to_text());
    }
    Ok(())
}
