//! `wtdaq cal`: read an ATI calibration file and apply it to gauge volts.
//!
//! `show` prints what the file says (serial, body, part number, date, units,
//! rated loads and the working 6×6 matrix, gauge volts to F/T in the file's
//! units); `apply` turns six gauge voltages (minus an optional bias in volts)
//! into forces and torques and flags axes at or beyond their rated load.
//! The work is done by [`wtdaq::calibration`].

use super::out::outln;
use std::path::{Path, PathBuf};

use wtdaq::calibration::{AXES, Calibration, ToolTransform, parse_list};

use super::num;

/// `wtdaq cal` subcommands.
#[derive(Debug, clap::Subcommand)]
pub enum Command {
    /// Show a calibration file: serial, units, rated loads and the gauge-to-F/T matrix.
    #[command(
        long_about = "Show an ATI .cal calibration file (versions 1.0 and 1.1): serial, body style, \
part number, calibration date, units, the rated load (max) of each axis and the working 6x6 matrix \
that turns gauge volts into forces and torques in the file's units (for a 1.0 file: the BasicTransform \
tool transform times Axis values / scale; for 1.1: the UserAxis rows).",
        after_help = "Examples:\n  wtdaq cal show calibration/sim-gamma-si-130-10.cal\n  wtdaq cal show tests/data/ati/synthetic-gamma-si-65-5.cal --json | jq .matrix"
    )]
    Show {
        /// The `.cal` file.
        file: PathBuf,
        /// Print JSON: {serial, body_style, part_number, cal_date, force_unit, torque_unit, max, matrix}.
        #[arg(long)]
        json: bool,
    },
    /// Convert six gauge voltages to forces and torques in the file's units.
    #[command(
        long_about = "Convert six strain-gauge voltages to forces and torques with an ATI .cal file. \
The bias (the gauge volts at wind-off) is subtracted in gauge space before the matrix, as ATI's DAQ \
library does. A seventh value in --gauges and --bias is the thermistor voltage; with it, a file that \
has BiasSlope/GainSlope is temperature-compensated. Axes at or beyond their rated load are flagged.",
        after_help = "Examples:\n  wtdaq cal apply calibration/sim-gamma-si-130-10.cal --gauges 0.1,-0.02,0.3,0.01,-0.2,0.05 --bias 0.01,0,0,0,0,0\n  wtdaq cal apply calibration/sim-gamma-si-130-10.cal --gauges 0.1,0,0,0,0,0 --json"
    )]
    Apply {
        /// The `.cal` file.
        file: PathBuf,
        /// Gauge volts g0..g5 (and optionally the thermistor volts), comma-separated.
        #[arg(long, allow_hyphen_values = true)]
        gauges: String,
        /// Bias volts g0..g5 (and optionally the thermistor volts); default zeros.
        #[arg(long, allow_hyphen_values = true)]
        bias: Option<String>,
        /// A user tool transform `dx,dy,dz,rx,ry,rz` (metres, degrees).
        #[arg(long, allow_hyphen_values = true)]
        tool: Option<String>,
        /// Print JSON: {ft, force_unit, torque_unit, saturated}.
        #[arg(long)]
        json: bool,
    },
}

/// Six gauge values and an optional seventh (thermistor).
fn gauges_arg(name: &str, s: &str) -> anyhow::Result<([f64; 6], Option<f64>)> {
    let n = s.split(|c: char| c == ',' || c.is_whitespace()).filter(|t| !t.is_empty()).count();
    let expected = "six gauge volts, optionally a seventh thermistor volt";
    let mut v = parse_list(s, if n == 7 { 7 } else { 6 })
        .map_err(|e| anyhow::anyhow!("--{name}: {e} ({expected})"))?;
    if let Some((i, x)) = v.iter().enumerate().find(|(_, x)| !(x.is_finite() && x.abs() <= 1e3)) {
        anyhow::bail!(
            "--{name}: value {} is {}: expected gauge volts from -1000 to 1000",
            i + 1,
            num::show(*x)
        );
    }
    let thermistor_v = if v.len() == 7 { v.pop() } else { None };
    let gauges_v = <[f64; 6]>::try_from(v)
        .map_err(|v| anyhow::anyhow!("--{name}: {} values, expected {expected}", v.len()))?;
    Ok((gauges_v, thermistor_v))
}

pub fn run(c: Command) -> anyhow::Result<()> {
    match c {
        Command::Show { file, json } => show(&file, json),
        Command::Apply { file, gauges, bias, tool, json } => {
            apply(&file, &gauges, bias.as_deref(), tool.as_deref(), json)
        }
    }
}

/// `wtdaq cal show`.
fn show(file: &Path, json: bool) -> anyhow::Result<()> {
    let cal = Calibration::load(file)?;
    if json {
        let v = serde_json::json!({
            "serial": cal.serial,
            "body_style": cal.body_style,
            "part_number": cal.part_number,
            "cal_date": cal.cal_date,
            "version": cal.version,
            "force_unit": cal.force_unit.ati_name(),
            "torque_unit": cal.torque_unit.ati_name(),
            "max": cal.max(),
            "matrix": cal.matrix().row_iter().map(|r| r.iter().copied().collect()).collect::<Vec<Vec<f64>>>(),
            "temperature_compensation": cal.temp_comp.is_some(),
        });
        outln!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    outln!("file:         {}", file.display());
    outln!("serial:       {}", cal.serial);
    outln!("body style:   {}", cal.body_style);
    outln!("part number:  {}", cal.part_number);
    outln!("date:         {}", cal.cal_date);
    outln!("version:      {}", cal.version);
    outln!("units:        {}, {}", cal.force_unit, cal.torque_unit);
    outln!("temp. comp.:  {}", if cal.temp_comp.is_some() { "yes" } else { "no" });
    outln!("rated loads:");
    for (i, m) in cal.max().iter().enumerate() {
        let u = if i < 3 { cal.force_unit.ati_name() } else { cal.torque_unit.ati_name() };
        outln!("  {}: {m} {u}", AXES[i]);
    }
    outln!("matrix (gauge volts -> F/T in file units):");
    outln!("      {}", (0..6).map(|j| format!("{:>13}", format!("G{j}"))).collect::<String>());
    for (i, row) in cal.matrix().row_iter().enumerate() {
        outln!("  {}: {}", AXES[i], row.iter().map(|v| format!("{v:>13.5e}")).collect::<String>());
    }
    Ok(())
}

/// `wtdaq cal apply`.
fn apply(
    file: &Path,
    gauges: &str,
    bias: Option<&str>,
    tool: Option<&str>,
    json: bool,
) -> anyhow::Result<()> {
    let mut cal = Calibration::load(file)?;
    if let Some(t) = tool {
        let t = ToolTransform::parse(t).map_err(|e| anyhow::anyhow!("--tool: {e}"))?;
        let v = [t.dx_m, t.dy_m, t.dz_m, t.rx_deg, t.ry_deg, t.rz_deg];
        if let Some((i, x)) = v.iter().enumerate().find(|(_, x)| !(x.is_finite() && x.abs() <= 1e3)) {
            anyhow::bail!("--tool: value {} is {x}: expected metres or degrees from -1000 to 1000", i + 1);
        }
        cal = cal.with_tool_transform(t);
    }
    let (g, gt) = gauges_arg("gauges", gauges)?;
    let b = match bias {
        Some(b) => {
            let (bv, bt) = gauges_arg("bias", b)?;
            cal.bias_from(bv, bt)
        }
        None => wtdaq::calibration::Bias::zero(),
    };
    let ft_si = cal.convert(&g, gt, &b);
    let ft = cal.to_file_units(&ft_si);
    let sat = cal.saturated(&ft_si);
    if json {
        let v = serde_json::json!({
            "ft": ft,
            "force_unit": cal.force_unit.ati_name(),
            "torque_unit": cal.torque_unit.ati_name(),
            "saturated": sat,
        });
        outln!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    for i in 0..6 {
        let u = if i < 3 { cal.force_unit.ati_name() } else { cal.torque_unit.ati_name() };
        let flag = if sat[i] { "  SATURATED (at or beyond rated load)" } else { "" };
        outln!("{}: {:>12.6} {u}{flag}", AXES[i], ft[i]);
    }
    Ok(())
}
