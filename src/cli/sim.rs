//! `wtdaq sim`: start the virtual tunnel and load cell and print their URIs.

use super::out::{errln, outln};
use std::path::PathBuf;
use std::time::Duration;

use anyhow::Context;

use super::num;
use wtdaq::sim::{ClockStart, Faults, LoadcellProtocol, Rig, RigConfig, SimSchedule, Transport};

/// Arguments of `wtdaq sim`.
#[derive(Debug, clap::Args)]
#[command(
    long_about = "Run a virtual wind tunnel and six-axis load cell on loopback.\n\n\
The tunnel steps q through a set-point schedule (a `wtdaq plan --out` file, or the built-in \
thesis range 1.2-13.42 psf in 8 log-spaced steps) with a first-order response, turbulence and a \
slow temperature drift. The load cell carries a model whose coefficients are known functions of \
Re_eff (see docs/sim.md), plus the sting's drag, and speaks the chosen protocol of docs/contracts.md \
section 2. The URIs to give `wtdaq acquire` are printed on stdout, one `key=value` per line; the \
rig runs to the end of the schedule or Ctrl-C, then prints what it injected on stderr.",
    after_help = "Examples:\n  \
wtdaq sim --model box-kite --speed 20\n  \
wtdaq plan --atmosphere mars --body-diameter-m 6 --wind 2:30 --out schedule.toml\n  \
wtdaq sim --schedule schedule.toml --model ted1 --alpha-deg 15 --loadcell netft --drop-rate 0.001\n  \
wtdaq sim --loadcell ati-ascii --tunnel pty --disconnect-at 60\n  \
wtdaq sim --write-cal calibration/sim-gamma-si-130-10.cal\n\n\
Output (stdout):\n  \
loadcell-uri=tcp://127.0.0.1:40211?format=gauge-frames&cal=TEMP_DIR/wtdaq-sim-812-1.cal\n  \
tunnel-uri=tcp://127.0.0.1:40213?format=tunnel-text\n  \
duration-s=315"
)]
pub struct Args {
    /// Set-point schedule (`wtdaq-schedule/1`, as `wtdaq plan --out` writes). Default: the thesis range.
    #[arg(long, value_name = "FILE")]
    schedule: Option<PathBuf>,
    /// What is on the sting: sphere, box-kite, ted1, ted2, ted3, or sting (a tare run).
    #[arg(long, default_value = "sphere")]
    model: String,
    /// Angle of attack α, degrees.
    #[arg(
        long = "alpha-deg",
        alias = "alpha",
        value_name = "DEG",
        default_value_t = 0.0,
        allow_negative_numbers = true
    )]
    alpha: f64,
    /// Side-slip angle β, degrees.
    #[arg(
        long = "beta-deg",
        alias = "beta",
        value_name = "DEG",
        default_value_t = 0.0,
        allow_negative_numbers = true
    )]
    beta: f64,
    /// Model diameter, m (default: the model catalogue's).
    #[arg(long, alias = "diameter", value_name = "M", allow_negative_numbers = true)]
    diameter_m: Option<f64>,
    /// Load-cell protocol: netft, gauge-frames, gauge-text or ati-ascii (ati-ascii is on a pty).
    #[arg(long, default_value = "gauge-frames")]
    loadcell: LoadcellProtocol,
    /// Tunnel transport: tcp or pty.
    #[arg(long, default_value = "tcp")]
    tunnel: Transport,
    /// Device seconds per real second (e.g. 40 runs a 40-minute campaign in a minute).
    #[arg(long, allow_negative_numbers = true, default_value_t = 1.0)]
    speed: f64,
    /// Seed of all noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Start device time at the first client connection instead of at once.
    #[arg(long)]
    wait_for_client: bool,
    /// Probability that a frame / line / record is lost (both streams).
    #[arg(long, allow_negative_numbers = true, default_value_t = 0.0)]
    drop_rate: f64,
    /// Probability that a frame / line / record is corrupted (both streams).
    #[arg(long, allow_negative_numbers = true, default_value_t = 0.0)]
    corrupt_rate: f64,
    /// Device time at which the load cell drops its connection, s.
    #[arg(long, allow_negative_numbers = true, value_name = "S")]
    disconnect_at: Option<f64>,
    /// How long the load cell stays away after the disconnect, device s.
    #[arg(long, allow_negative_numbers = true, value_name = "S", default_value_t = 1.0)]
    disconnect_for: f64,
    /// Where to write the synthetic calibration named in gauge URIs (default: the temp dir).
    #[arg(long, value_name = "PATH")]
    cal: Option<PathBuf>,
    /// Write the synthetic calibration file to PATH and exit.
    #[arg(long, value_name = "PATH")]
    write_cal: Option<PathBuf>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    if let Some(p) = &args.write_cal {
        wtdaq::sim::write_sim_cal(p).with_context(|| format!("writing {}", p.display()))?;
        outln!("wrote {}", p.display());
        return Ok(());
    }
    num::positive("--speed", args.speed, num::MAX_SPEED, "device seconds per second")?;
    num::angle("--alpha-deg", args.alpha)?;
    num::angle("--beta-deg", args.beta)?;
    if let Some(d) = args.diameter_m {
        num::diameter("--diameter-m", d)?;
    }
    num::probability("--drop-rate", args.drop_rate)?;
    num::probability("--corrupt-rate", args.corrupt_rate)?;
    if let Some(t) = args.disconnect_at {
        num::within("--disconnect-at", t, 0.0, num::MAX_SECONDS, "device seconds")?;
    }
    num::positive("--disconnect-for", args.disconnect_for, num::MAX_SECONDS, "device seconds")?;
    let schedule = match &args.schedule {
        Some(p) => sim_schedule(&wtdaq::plan::load_schedule(p)?),
        None => SimSchedule::default_thesis(),
    };
    let stream_faults =
        Faults { drop_rate: args.drop_rate, corrupt_rate: args.corrupt_rate, ..Faults::none() };
    let cfg = RigConfig {
        model: args.model,
        alpha_deg: args.alpha,
        beta_deg: args.beta,
        diameter_m: args.diameter_m,
        schedule,
        speed: args.speed,
        loadcell: args.loadcell,
        tunnel: args.tunnel,
        loadcell_faults: Faults {
            disconnect_at_s: args.disconnect_at,
            disconnect_for_s: args.disconnect_for,
            ..stream_faults
        },
        tunnel_faults: stream_faults,
        seed: args.seed,
        cal_path: args.cal,
        clock: if args.wait_for_client { ClockStart::FirstConnect } else { ClockStart::Immediate },
        ..RigConfig::default()
    };
    let rig = Rig::start(cfg)?;
    // The rig serves its clients whether or not anyone still reads stdout.
    let mut uris = format!("loadcell-uri={}\ntunnel-uri={}\n", rig.loadcell_uri, rig.tunnel_uri);
    if let Some(a) = rig.netft_calinfo_addr {
        uris.push_str(&format!("netft-calinfo={a}\n"));
    }
    uris.push_str(&format!("duration-s={}", rig.duration_s));
    if let Err(e) = super::out::stdout_line(format_args!("{uris}"))
        && !super::out::is_output_closed(&e)
    {
        return Err(e);
    }
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
    let interrupted = rt.block_on(async {
        loop {
            tokio::select! {
                _ = tokio::signal::ctrl_c() => return true,
                _ = tokio::time::sleep(Duration::from_millis(50)) => if rig.is_finished() { return false },
            }
        }
    });
    let r = rig.shutdown();
    errln!(
        "sim: {}; load cell: {} samples sent, {} dropped in {} units, {} corrupted units, {} disconnects, \
         {} samples lost offline; tunnel: {} sent, {} dropped, {} corrupted",
        if interrupted { "interrupted" } else { "schedule complete" },
        r.loadcell.samples_sent,
        r.loadcell.samples_dropped,
        r.loadcell.units_dropped,
        r.loadcell.units_corrupted,
        r.loadcell.disconnects,
        r.loadcell.samples_lost_offline,
        r.tunnel.samples_sent,
        r.tunnel.samples_dropped,
        r.tunnel.units_corrupted,
    );
    Ok(())
}

/// The simulator's form of a `wtdaq-schedule/1` file read by
/// [`wtdaq::plan::load_schedule`]. Made here, above both, because the
/// simulator and the planner sit side by side in the library's layers and
/// name neither the other.
pub(crate) fn sim_schedule(s: &wtdaq::plan::Schedule) -> SimSchedule {
    SimSchedule {
        wind_off_s: s.wind_off_s,
        transition_s: s.transition_s,
        setpoints: s.setpoints.iter().map(|p| (p.q_pa, p.hold_s)).collect(),
    }
}
