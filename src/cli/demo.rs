//! `wtdaq demo`: a whole campaign recorded, reduced and reported on one machine.

use super::out::{errln, outln};
use super::progress;
use std::path::PathBuf;

use wtdaq::demo::{self, DemoOptions};

use super::num;

const AFTER_HELP: &str = "\
Starts a virtual tunnel and load cell (the simulator of `wtdaq sim`) on loopback
sockets and records the thesis's campaign through the real acquisition daemon: the
sting alone, the sphere, the Box Kite, TED I, II and III at alpha = beta = 0, and the
Box Kite with its own tare at alpha = 15, beta = 10 degrees. Time runs 20 times
faster than in the tunnel. The campaign is then reduced and reported.

Writes runs/demo/ (the recorded campaign, named demo) and reports/demo/ (report.html,
figures/, results.csv, diagnostics.csv, runs.csv); with --out DIR, DIR/demo and DIR/report.
The last lines say what was lost (samples, gaps, overrun); a planned set-point that
yields no point is an error (exit status 1).

Examples:
  cargo run --release -- demo
  wtdaq demo --out runs/demo-fast --speed 40 --hold-s 8";

/// Arguments of `wtdaq demo`.
#[derive(Debug, clap::Args)]
#[command(after_help = AFTER_HELP)]
pub struct Args {
    /// Output folder [default: runs/demo and reports/demo].
    #[arg(long)]
    out: Option<PathBuf>,
    /// Device seconds per host second.
    #[arg(long, allow_negative_numbers = true, default_value_t = 20.0)]
    speed: f64,
    /// Hold of each set-point, s of tunnel time.
    #[arg(
        long = "hold-s",
        alias = "hold",
        value_name = "S",
        allow_negative_numbers = true,
        default_value_t = 12.0
    )]
    hold: f64,
    /// Set-points per run, log-spaced over 1.2 to 13.42 psf.
    #[arg(long, default_value_t = 6)]
    setpoints: usize,
    /// Runs recorded at once.
    #[arg(long, default_value_t = 2)]
    parallel: usize,
    /// No progress bars.
    #[arg(long, short)]
    quiet: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let base = DemoOptions::default();
    let (runs_dir, report_dir) = match &args.out {
        Some(d) => (d.join(demo::CAMPAIGN), d.join("report")),
        None => (base.runs_dir.clone(), base.report_dir.clone()),
    };
    num::positive("--speed", args.speed, num::MAX_SPEED, "device seconds per second")?;
    // The reduction keeps holds of 5 s or more after settling.
    num::within("--hold-s", args.hold, 6.0, 3600.0, "seconds of tunnel time per set-point")?;
    num::count("--setpoints", args.setpoints, 2, 50, "set-points per run")?;
    num::count("--parallel", args.parallel, 1, 16, "runs recorded at once")?;
    let opts = DemoOptions {
        runs_dir,
        report_dir,
        speed: args.speed,
        hold_s: args.hold,
        setpoints: args.setpoints,
        parallel: args.parallel,
        progress: progress::bars(!args.quiet),
    };
    let started = std::time::Instant::now();
    let s = demo::run_demo(&opts)?;
    outln!("{}", wtdaq::reduce::summary_table(&s.result));
    for (run, a) in &s.runs {
        let (l, t) = (&a.recorder.loadcell, &a.recorder.tunnel);
        outln!(
            "recorded {run:<16} load cell {} samples ({} lost, {} overrun, {} CRC errors), tunnel {} samples ({} lost, {} overrun, {} bad lines); stopped: {}",
            l.samples,
            l.lost,
            l.overrun,
            l.crc_errors,
            t.samples,
            t.lost,
            t.overrun,
            t.bad_lines,
            a.recorder.stop_reason
        );
    }
    for w in &s.result.warnings {
        errln!("{}", wtdaq::warning::line(w));
    }
    let l = s.losses;
    let lost = if l.is_none() {
        "nothing lost".to_owned()
    } else {
        format!("LOST {} samples in {} gaps, {} overrun, {} bad", l.lost, l.gaps, l.overrun, l.bad)
    };
    let planned = opts.setpoints * s.runs.len();
    outln!(
        "demo: {} runs recorded into {}, {} points, {} of {planned} planned set-points taken, {lost}, {} figures, in {:.1} s",
        s.runs.len(),
        opts.runs_dir.display(),
        s.result.points.len(),
        planned - s.missing.len(),
        s.report.figures.len(),
        started.elapsed().as_secs_f64()
    );
    outln!("report: {}", s.report.html.display());
    if !s.missing.is_empty() {
        let which: Vec<String> =
            s.missing.iter().map(|(run, i, q)| format!("{run} set-point {i} ({q:.1} Pa)")).collect();
        anyhow::bail!(
            "the demo is not whole: {} planned set-points yielded no point: {}",
            s.missing.len(),
            which.join(", ")
        );
    }
    Ok(())
}
