//! Which full-size body labels a report's top axis.
//!
//! The C_D figures carry a second x axis: the wind speed at which a
//! full-size body meets the same Reynolds number. The body is a fact of the
//! test plan, not of the report, so `wtdaq plan --out` writes it into the
//! schedule and a run recorded with `wtdaq acquire --schedule` keeps a copy
//! of that schedule. [`choose`] takes, in order: the body given on the
//! command line (`--full-scale`), else the one the runs' schedules agree on,
//! else the thesis's 6 m rover on Mars. Runs whose schedules name different
//! bodies are not guessed between: the default is drawn and a warning says
//! which runs disagree.

use std::collections::BTreeMap;
use std::path::PathBuf;

use super::analysis::FullScale;
use crate::plan::FullScaleBody;
use crate::reduce::RunReduction;

/// Where the top axis's body came from.
#[derive(Debug, Clone, PartialEq)]
pub enum FullScaleSource {
    /// `--full-scale` (or [`super::ReportOptions::full_scale`]).
    Given,
    /// The schedules of these runs (`campaign/run`), all naming the same body.
    Schedules(Vec<String>),
    /// No run's schedule names a body, or they disagree: the default.
    Default,
}

/// The body a report's top axis uses, why, and what to warn about.
#[derive(Debug, Clone, PartialEq)]
pub struct FullScaleChoice {
    /// The axis.
    pub full_scale: FullScale,
    /// Where it came from.
    pub source: FullScaleSource,
    /// Set when the runs' schedules name different bodies.
    pub warning: Option<super::ReportWarning>,
}

/// The axis a body in a schedule asks for (thesis Table 3.1 air of its planet).
pub(super) fn from_body(b: FullScaleBody) -> FullScale {
    FullScale::Body { planet: b.planet.key(), atm: b.planet.table_3_1(), diameter_m: b.length_m }
}

/// The schedule file a run keeps, if any: the one `run.toml` names
/// (`schedule = "schedule.toml"`), else a `schedule.toml` in its folder.
fn schedule_path(run: &RunReduction) -> Option<PathBuf> {
    if let Some(file) = run.meta.extra.get("schedule").and_then(|v| v.as_str()) {
        return Some(run.dir.join(file));
    }
    let copy = run.dir.join(crate::record::SCHEDULE_COPY);
    copy.is_file().then_some(copy)
}

/// The full-scale body each run's schedule names, by `campaign/run`. A
/// schedule that cannot be read names none (`wtdaq reduce` already warns
/// about it).
pub(super) fn bodies_of_runs(runs: &[RunReduction]) -> Vec<(String, FullScaleBody)> {
    runs.iter()
        .filter_map(|r| {
            let path = schedule_path(r)?;
            let body = crate::plan::load_schedule(&path).ok()?.full_scale?;
            Some((format!("{}/{}", r.campaign, r.meta.run_id), body))
        })
        .collect()
}

/// `mars:6`, as `--full-scale` spells it.
fn spelled(b: &FullScaleBody) -> String {
    format!("{}:{}", b.planet.key(), b.length_m)
}

/// Choose the top axis: `given`, else the body every run's schedule that
/// names one agrees on, else the default (with a warning if they disagree).
pub fn choose(given: Option<FullScale>, runs: &[RunReduction]) -> FullScaleChoice {
    if let Some(full_scale) = given {
        return FullScaleChoice { full_scale, source: FullScaleSource::Given, warning: None };
    }
    let bodies = bodies_of_runs(runs);
    let mut by_body: BTreeMap<String, Vec<String>> = BTreeMap::new();
    for (run, body) in &bodies {
        by_body.entry(spelled(body)).or_default().push(run.clone());
    }
    let default = FullScale::default();
    match (by_body.len(), bodies.first()) {
        (1, Some((_, body))) => FullScaleChoice {
            full_scale: from_body(*body),
            source: FullScaleSource::Schedules(bodies.iter().map(|(r, _)| r.clone()).collect()),
            warning: None,
        },
        (0, _) | (_, None) => {
            FullScaleChoice { full_scale: default, source: FullScaleSource::Default, warning: None }
        }
        _ => {
            let listed: Vec<String> =
                by_body.iter().map(|(body, runs)| format!("{body} ({})", runs.join(", "))).collect();
            FullScaleChoice {
                full_scale: default,
                source: FullScaleSource::Default,
                warning: Some(super::ReportWarning {
                    kind: super::ReportWarningKind::FullScaleBodies,
                    message: format!(
                        "the runs' schedules name different full-scale bodies: {}; none of them is used, \
                         the top axis shows the default ({}); give --full-scale to choose",
                        listed.join("; "),
                        default.spelled()
                    ),
                }),
            }
        }
    }
}
