//! What the reduction has to say about a campaign, typed.
//!
//! A reduction never drops a run, a hold or a mark silently: each one left
//! out, each flag raised on a point (a missing or extrapolated tare, no
//! drift correction) and each surprise in the files (samples lost, absurd
//! samples left out, a model not in the catalogue) is a [`Warning`]. Each
//! kind is its own variant carrying the data it is about (the run, the
//! file, the line, the q and the times), so a program (a test, the report)
//! can ask *which* warnings there are without matching text, while
//! [`Display`](std::fmt::Display) gives the sentence the console and the
//! report print.

use std::fmt;
use std::path::PathBuf;

use super::bins::Rejected;
use super::plateau::PlateauNote;
use crate::record::time_axis::ClockIssue;

/// The run a warning is about, as printed before it: `CAMPAIGN: RUN: `
/// (the campaign only when several are reduced together).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RunRef {
    /// The campaign's name, when several campaigns are reduced together.
    pub campaign: Option<String>,
    /// The run's id.
    pub run_id: String,
}

impl RunRef {
    /// A run of a single-campaign reduction (no campaign prefix).
    pub fn new(run_id: &str) -> RunRef {
        RunRef { campaign: None, run_id: run_id.to_owned() }
    }
}

impl fmt::Display for RunRef {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(c) = &self.campaign {
            write!(f, "{c}: ")?;
        }
        write!(f, "{}: ", self.run_id)
    }
}

/// Why a sub-folder of a campaign is not a run.
#[derive(Debug, Clone, PartialEq)]
pub enum NotARun {
    /// It has no `run.toml`.
    NoRunToml,
    /// Its `run.toml` is a special file (a FIFO, a device …), named in words.
    SpecialRunToml(String),
}

/// One of a run's two sample streams.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    /// `loadcell.csv`.
    Loadcell,
    /// `tunnel.csv`.
    Tunnel,
}

/// Which wind-off windows a run lacks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MissingZero {
    /// The closing one: zero from the opening one alone, no drift correction.
    Closing,
    /// The opening one: zero from the closing one alone.
    Opening,
    /// Both: no zero removed beyond the recorder's bias.
    Both,
}

/// Where a model run's tare run was named.
#[derive(Debug, Clone, PartialEq)]
pub enum TareSource {
    /// `--tare MODEL_RUN=TARE_RUN` on the command line.
    CommandLine,
    /// Key `tare_run` in this `run.toml`.
    RunToml(PathBuf),
}

/// Something the reduction says about the campaign (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub enum Warning {
    /// A campaign given twice (another spelling of the folder, or a link to
    /// it): reduced once.
    SameCampaign(crate::record::SameCampaign),
    /// A sub-folder of the campaign that is not reduced, and why.
    FolderNotReduced {
        /// The folder.
        folder: PathBuf,
        /// Why it is not a run.
        reason: NotARun,
    },
    /// A file held samples no instrument could have measured; they were left out.
    NonPhysicalSamples {
        /// The run.
        run: RunRef,
        /// The file's name (`loadcell.csv`, `tunnel.csv`).
        file: String,
        /// How many were left out.
        count: u64,
        /// The first few, with their lines and why.
        first: Vec<Rejected>,
    },
    /// The load-cell limits came from the tunnel file (no readable calibration file).
    LimitsFromTunnelFile {
        /// The run.
        run: RunRef,
    },
    /// A steady stretch or a mark that made no plateau, or a bad mark
    /// ([`PlateauNote`] says which).
    Plateau {
        /// The run.
        run: RunRef,
        /// What happened to the stretch or the marks.
        note: PlateauNote,
    },
    /// A wind-off window is missing.
    MissingZero {
        /// The run.
        run: RunRef,
        /// Which.
        missing: MissingZero,
    },
    /// A stream ends in a partial line.
    PartialLastLine {
        /// The run.
        run: RunRef,
    },
    /// Samples lost in gaps of a stream.
    SamplesLost {
        /// The run.
        run: RunRef,
        /// The stream.
        stream: Stream,
        /// Samples lost.
        lost: u64,
        /// Gaps they were lost in.
        gaps: usize,
    },
    /// The run's model is not in the model catalogue.
    UnknownModel {
        /// The run.
        run: RunRef,
        /// The model named in run.toml.
        model: String,
        /// The catalogue's models.
        known: Vec<String>,
        /// The diameter run.toml gives a model run, m (then used with no uncertainty).
        run_toml_diameter_m: Option<f64>,
    },
    /// Bins reached the load cell's range.
    Saturation {
        /// The run.
        run: RunRef,
        /// How many bins.
        bins: usize,
    },
    /// A tare run without a steady point gives no tare curve.
    TareWithoutPlateaus {
        /// The tare run.
        run: RunRef,
    },
    /// The model blocks more than 1 % of the test section.
    Blockage {
        /// The run.
        run: RunRef,
        /// The blockage ratio, %.
        blockage_pct: f64,
    },
    /// A point plateau whose window holds too few load-cell samples.
    TooFewSamples {
        /// The run.
        run: RunRef,
        /// Mean q of the hold, Pa.
        q_pa: f64,
        /// Window start, s.
        t_start_s: f64,
        /// Window end, s.
        t_end_s: f64,
    },
    /// A hold below the tunnel's minimum q.
    BelowMinQ {
        /// The run.
        run: RunRef,
        /// Mean q of the hold, Pa.
        q_pa: f64,
        /// Window start, s.
        t_start_s: f64,
        /// Window end, s.
        t_end_s: f64,
        /// The tunnel's minimum q, psf.
        min_q_psf: f64,
    },
    /// The tare run named for a model run is not one tare run of the campaigns.
    TareNotFound {
        /// The model run.
        run: RunRef,
        /// Where it was named.
        source: TareSource,
        /// The name as written.
        named: String,
        /// It names a tare run of several campaigns (else of none).
        ambiguous: bool,
        /// The tare runs of the model run's campaign.
        tares: Vec<String>,
    },
    /// No `tare_run` and not exactly one tare run at the model's α, β.
    NoTareAtAttitude {
        /// The model run.
        run: RunRef,
        /// Tare runs at that attitude.
        count: usize,
        /// α, degrees.
        alpha_deg: f64,
        /// β, degrees.
        beta_deg: f64,
    },
    /// The model run's tare run has no steady point to subtract.
    MissingTare {
        /// The model run.
        run: RunRef,
        /// The tare run.
        tare_run: String,
    },
    /// The tare run is at another attitude than the model.
    TareAtOtherAttitude {
        /// The model run.
        run: RunRef,
        /// The tare run.
        tare_run: String,
        /// The tare's α, β, degrees.
        tare_deg: (f64, f64),
        /// The model's α, β, degrees.
        model_deg: (f64, f64),
    },
    /// A model run without a steady point at or above the minimum q.
    NoPoint {
        /// The model run.
        run: RunRef,
        /// The tunnel's minimum q, psf.
        min_q_psf: f64,
    },
    /// A model run without a steady point whose tunnel clock is wrong: the
    /// clock is named as the likely reason.
    NoPointBadClock {
        /// The model run.
        run: RunRef,
        /// The tunnel's minimum q, psf.
        min_q_psf: f64,
        /// The tunnel stream's file name.
        file: String,
        /// What is wrong with its clock.
        issues: Vec<ClockIssue>,
    },
    /// A stream's clock is wrong: stuck, going back, jumping, or beyond the
    /// span a run can have; the samples it cannot place are left out.
    Clock {
        /// The run.
        run: RunRef,
        /// The stream's file name (`tunnel.csv`).
        file: String,
        /// What is wrong, with its line.
        issue: ClockIssue,
    },
    /// Points outside the tare's q range (tare extrapolated).
    ExtrapolatedTare {
        /// The model run.
        run: RunRef,
        /// How many points.
        points: usize,
    },
    /// The run's schedule cannot be read.
    ScheduleUnreadable {
        /// The run.
        run: RunRef,
        /// Why, in words.
        error: String,
    },
    /// A planned set-point has no reduced point.
    SetpointWithoutPoint {
        /// The run.
        run: RunRef,
        /// The set-point, 1-based.
        setpoint: usize,
        /// Its q, Pa.
        q_pa: f64,
        /// Its hold, s.
        hold_s: f64,
    },
}

/// Every variant about a run, for the one match that finds its [`RunRef`].
macro_rules! run_of {
    ($w:expr) => {
        match $w {
            Warning::FolderNotReduced { .. } | Warning::SameCampaign(_) => None,
            Warning::NonPhysicalSamples { run, .. }
            | Warning::LimitsFromTunnelFile { run }
            | Warning::Plateau { run, .. }
            | Warning::MissingZero { run, .. }
            | Warning::PartialLastLine { run }
            | Warning::SamplesLost { run, .. }
            | Warning::UnknownModel { run, .. }
            | Warning::Saturation { run, .. }
            | Warning::TareWithoutPlateaus { run }
            | Warning::Blockage { run, .. }
            | Warning::TooFewSamples { run, .. }
            | Warning::BelowMinQ { run, .. }
            | Warning::TareNotFound { run, .. }
            | Warning::NoTareAtAttitude { run, .. }
            | Warning::MissingTare { run, .. }
            | Warning::TareAtOtherAttitude { run, .. }
            | Warning::NoPoint { run, .. }
            | Warning::NoPointBadClock { run, .. }
            | Warning::Clock { run, .. }
            | Warning::ExtrapolatedTare { run, .. }
            | Warning::ScheduleUnreadable { run, .. }
            | Warning::SetpointWithoutPoint { run, .. } => Some(run),
        }
    };
}

impl Warning {
    /// The run the warning is about (`None` for a folder that is not a run).
    pub fn run(&self) -> Option<&RunRef> {
        run_of!(self)
    }

    /// The warning, tagged with the campaign it came from (a reduction of
    /// several campaigns prints it before the run).
    pub fn in_campaign(mut self, campaign: &str) -> Warning {
        if let Some(r) = run_of!(&mut self) {
            r.campaign = Some(campaign.to_owned());
        }
        self
    }
}

impl MissingZero {
    fn as_text(self) -> &'static str {
        match self {
            MissingZero::Closing => {
                "no closing wind-off window: zero taken from the opening one alone, not drift-corrected"
            }
            MissingZero::Opening => "no opening wind-off window: zero from the closing one alone",
            MissingZero::Both => {
                "no wind-off window at either end: no zero removed beyond the recorder's bias"
            }
        }
    }
}

/// The text of [`Warning::NonPhysicalSamples`]: the first three named.
fn fmt_rejected(f: &mut fmt::Formatter<'_>, file: &str, count: u64, first: &[Rejected]) -> fmt::Result {
    let shown: Vec<String> =
        first.iter().take(3).map(|r| format!("line {} (t = {:.4} s): {}", r.line, r.t_s, r.reason)).collect();
    let more = count - shown.len() as u64;
    write!(
        f,
        "{file}: {count} non-physical sample{} left out of the reduction: {}",
        if count == 1 { "" } else { "s" },
        shown.join("; ")
    )?;
    if more > 0 {
        write!(f, "; and {more} more")?;
    }
    Ok(())
}

/// The text of [`Warning::TareNotFound`].
fn fmt_tare_not_found(
    f: &mut fmt::Formatter<'_>,
    source: &TareSource,
    named: &str,
    ambiguous: bool,
    tares: &[String],
) -> fmt::Result {
    match source {
        TareSource::CommandLine => f.write_str("--tare")?,
        TareSource::RunToml(p) => write!(f, "key `tare_run` in {}", p.display())?,
    }
    write!(
        f,
        " names `{named}`, which is {} (tare runs of this campaign: {}); reduced without a tare, every point flagged `missing`",
        if ambiguous {
            "a tare run in several campaigns: write CAMPAIGN/RUN"
        } else {
            "not a tare run of the campaigns given"
        },
        if tares.is_empty() { "none".to_owned() } else { tares.join(", ") }
    )
}

impl crate::warning::Warn for Warning {
    fn kind(&self) -> &'static str {
        match self {
            Warning::SameCampaign(..) => "same-campaign",
            Warning::FolderNotReduced { .. } => "folder-not-reduced",
            Warning::NonPhysicalSamples { .. } => "non-physical-samples",
            Warning::LimitsFromTunnelFile { .. } => "limits-from-tunnel-file",
            Warning::Plateau { .. } => "plateau",
            Warning::MissingZero { .. } => "missing-zero",
            Warning::PartialLastLine { .. } => "partial-last-line",
            Warning::SamplesLost { .. } => "samples-lost",
            Warning::UnknownModel { .. } => "unknown-model",
            Warning::Saturation { .. } => "saturation",
            Warning::TareWithoutPlateaus { .. } => "tare-without-plateaus",
            Warning::Blockage { .. } => "blockage",
            Warning::TooFewSamples { .. } => "too-few-samples",
            Warning::BelowMinQ { .. } => "below-min-q",
            Warning::TareNotFound { .. } => "tare-not-found",
            Warning::NoTareAtAttitude { .. } => "no-tare-at-attitude",
            Warning::MissingTare { .. } => "missing-tare",
            Warning::TareAtOtherAttitude { .. } => "tare-at-other-attitude",
            Warning::NoPoint { .. } => "no-point",
            Warning::NoPointBadClock { .. } => "no-point-bad-clock",
            Warning::Clock { .. } => "clock",
            Warning::ExtrapolatedTare { .. } => "extrapolated-tare",
            Warning::ScheduleUnreadable { .. } => "schedule-unreadable",
            Warning::SetpointWithoutPoint { .. } => "setpoint-without-point",
        }
    }
}

impl fmt::Display for Warning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(run) = self.run() {
            write!(f, "{run}")?;
        }
        match self {
            Warning::SameCampaign(same) => write!(f, "{same}"),
            Warning::FolderNotReduced { folder, reason } => {
                write!(f, "folder {} is not reduced: ", folder.display())?;
                match reason {
                    NotARun::NoRunToml => write!(f, "it has no run.toml"),
                    NotARun::SpecialRunToml(what) => write!(f, "its run.toml is {what}, not a regular file"),
                }
            }
            Warning::NonPhysicalSamples { file, count, first, .. } => fmt_rejected(f, file, *count, first),
            Warning::LimitsFromTunnelFile { .. } => f.write_str(
                "load-cell limits are twice the tunnel file's `loadcell_range_n`/`loadcell_range_nm` (run.toml names no readable calibration file)",
            ),
            Warning::Plateau { note, .. } => write!(f, "{note}"),
            Warning::MissingZero { missing, .. } => f.write_str(missing.as_text()),
            Warning::PartialLastLine { .. } => f.write_str(
                "a stream ends in a partial line (recorder stopped mid-write); read up to the last whole line",
            ),
            Warning::SamplesLost { stream, lost, gaps, .. } => {
                let what = match stream {
                    Stream::Loadcell => "load-cell",
                    Stream::Tunnel => "tunnel",
                };
                write!(f, "{lost} {what} samples lost in {gaps} gaps")
            }
            Warning::UnknownModel { model, known, run_toml_diameter_m, .. } => {
                write!(f, "model `{model}` is not in the model catalogue (known: {})", known.join(", "))?;
                if let Some(d) = run_toml_diameter_m {
                    write!(f, "; its diameter {d} m comes from run.toml alone, with no uncertainty")?;
                }
                Ok(())
            }
            Warning::Saturation { bins, .. } => write!(f, "{bins} bins reach the load cell's range (saturation)"),
            Warning::TareWithoutPlateaus { .. } => f.write_str(
                "tare run without a steady point: it gives no tare curve, and the model runs it serves are not tared",
            ),
            Warning::Blockage { blockage_pct, .. } => {
                write!(f, "blockage ratio {blockage_pct:.2} % is above 1 %: a blockage correction is needed")
            }
            Warning::TooFewSamples { q_pa, t_start_s, t_end_s, .. } => write!(
                f,
                "the hold at q = {q_pa:.1} Pa from {t_start_s:.1} s to {t_end_s:.1} s makes no point: too few load-cell samples in it"
            ),
            Warning::BelowMinQ { q_pa, t_start_s, t_end_s, min_q_psf, .. } => write!(
                f,
                "the hold at q = {q_pa:.1} Pa ({:.3} psf) from {t_start_s:.1} s to {t_end_s:.1} s makes no point: below the tunnel's minimum q of {min_q_psf} psf",
                crate::units::pa_to_psf(*q_pa)
            ),
            Warning::TareNotFound { source, named, ambiguous, tares, .. } => {
                fmt_tare_not_found(f, source, named, *ambiguous, tares)
            }
            Warning::NoTareAtAttitude { count, alpha_deg, beta_deg, .. } => write!(
                f,
                "no `tare_run` and {count} tare runs at alpha {alpha_deg} beta {beta_deg}: sting load not subtracted"
            ),
            Warning::MissingTare { tare_run, .. } => write!(
                f,
                "tare run {tare_run} has no steady point to subtract; reduced without a tare, every point flagged `missing`"
            ),
            Warning::TareAtOtherAttitude { tare_run, tare_deg, model_deg, .. } => write!(
                f,
                "tare run {tare_run} is at alpha {} beta {}, the model at alpha {} beta {}",
                tare_deg.0, tare_deg.1, model_deg.0, model_deg.1
            ),
            Warning::NoPoint { min_q_psf, .. } => write!(f, "no steady point at or above {min_q_psf} psf"),
            Warning::NoPointBadClock { min_q_psf, file, issues, .. } => {
                let why: Vec<String> = issues.iter().map(ToString::to_string).collect();
                write!(
                    f,
                    "no steady point at or above {min_q_psf} psf, and the tunnel clock is bad, the likely reason ({file}: {})",
                    why.join("; ")
                )
            }
            Warning::Clock { file, issue, .. } => write!(f, "{file}: {issue}"),
            Warning::ExtrapolatedTare { points, .. } => {
                write!(f, "{points} points outside the tare's q range (tare extrapolated, flagged)")
            }
            Warning::ScheduleUnreadable { error, .. } => {
                write!(f, "its schedule cannot be read, so planned points are not checked: {error}")
            }
            Warning::SetpointWithoutPoint { setpoint, q_pa, hold_s, .. } => write!(
                f,
                "planned set-point {setpoint} (q {q_pa:.1} Pa, {:.2} psf, hold {hold_s} s) has no reduced point",
                crate::units::pa_to_psf(*q_pa)
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_campaign_and_the_run_come_first() {
        let w = Warning::NoPoint { run: RunRef::new("kite"), min_q_psf: 1.2 };
        assert_eq!(w.to_string(), "kite: no steady point at or above 1.2 psf");
        let w = w.in_campaign("ted");
        assert_eq!(w.run().and_then(|r| r.campaign.as_deref()), Some("ted"));
        assert_eq!(w.to_string(), "ted: kite: no steady point at or above 1.2 psf");
        let folder =
            Warning::FolderNotReduced { folder: PathBuf::from("c/stray"), reason: NotARun::NoRunToml };
        assert_eq!(folder.clone().in_campaign("ted"), folder, "a folder is not a run: no campaign tag");
        assert_eq!(folder.to_string(), "folder c/stray is not reduced: it has no run.toml");
    }

    #[test]
    fn rejected_samples_name_three_and_count_the_rest() {
        let r = |line| Rejected { line, t_s: 1.5, reason: "T is NaN, not a number".into() };
        let w = Warning::NonPhysicalSamples {
            run: RunRef::new("m1"),
            file: "tunnel.csv".into(),
            count: 5,
            first: vec![r(2), r(3), r(4), r(5)],
        };
        assert_eq!(
            w.to_string(),
            "m1: tunnel.csv: 5 non-physical samples left out of the reduction: line 2 (t = 1.5000 s): T is NaN, not a number; \
             line 3 (t = 1.5000 s): T is NaN, not a number; line 4 (t = 1.5000 s): T is NaN, not a number; and 2 more"
        );
    }

    #[test]
    fn a_tare_not_found_says_where_it_was_named() {
        let w = Warning::TareNotFound {
            run: RunRef::new("kite"),
            source: TareSource::CommandLine,
            named: "ghost".into(),
            ambiguous: false,
            tares: vec![],
        };
        assert_eq!(
            w.to_string(),
            "kite: --tare names `ghost`, which is not a tare run of the campaigns given (tare runs of this campaign: none); \
             reduced without a tare, every point flagged `missing`"
        );
    }
}
