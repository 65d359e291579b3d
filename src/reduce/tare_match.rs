//! Which tare run serves each model run.
//!
//! A model run takes, in order: the tare run `--tare MODEL_RUN=TARE_RUN`
//! names, the one its `run.toml` names (`tare_run`), or the campaign's one
//! tare run at the same α, β. A name is looked up in the model run's own
//! campaign first, then in all; `CAMPAIGN/RUN` picks the campaign. A tare
//! that cannot be found, is ambiguous, or has no steady point leaves the
//! model run untared (every point flagged `missing`), with a warning: a
//! model run is never tared by a guess.

use crate::record::{self, RunKind};

use super::campaign::Loaded;
use super::error::ReduceError;
use super::run_reduction::RunReduction;
use super::warning::{RunRef, TareSource, Warning};

/// A `--tare MODEL_RUN=TARE_RUN` resolved to the campaign it applies in.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Override {
    /// Index of the campaign of the model run.
    campaign: usize,
    /// The model run's id.
    run_id: String,
    /// The tare run, as written (`RUN` or `CAMPAIGN/RUN`).
    tare: String,
}

/// A run named on the command line or in run.toml: `RUN` or `CAMPAIGN/RUN`.
fn split_ref(s: &str) -> (Option<&str>, &str) {
    match s.rsplit_once('/') {
        Some((c, r)) if !c.is_empty() => (Some(c), r),
        _ => (None, s),
    }
}

fn tares_of(l: &Loaded) -> impl Iterator<Item = &RunReduction> {
    l.runs.iter().filter(|r| r.meta.kind == RunKind::Tare)
}

/// The `--tare` pairs resolved: every MODEL_RUN must be a model run of the campaigns.
pub(super) fn overrides(loaded: &[Loaded], tares: &[(String, String)]) -> Result<Vec<Override>, ReduceError> {
    let multi = loaded.len() > 1;
    let mut out = Vec::new();
    for (model_ref, tare_ref) in tares {
        let (camp, id) = split_ref(model_ref);
        let hits: Vec<usize> = loaded
            .iter()
            .enumerate()
            .filter(|(_, l)| camp.is_none_or(|c| c == l.source.name))
            .filter(|(_, l)| l.runs.iter().any(|r| r.meta.kind == RunKind::Model && r.meta.run_id == id))
            .map(|(i, _)| i)
            .collect();
        if hits.is_empty() {
            let known: Vec<String> = loaded
                .iter()
                .flat_map(|l| {
                    l.runs.iter().filter(|r| r.meta.kind == RunKind::Model).map(|r| {
                        if multi {
                            format!("{}/{}", l.source.name, r.meta.run_id)
                        } else {
                            r.meta.run_id.to_string()
                        }
                    })
                })
                .collect();
            return Err(ReduceError::TareNotAModelRun {
                model_ref: model_ref.clone(),
                tare_ref: tare_ref.clone(),
                known: if known.is_empty() { "none".to_owned() } else { known.join(", ") },
            });
        }
        for campaign in hits {
            let o = Override { campaign, run_id: id.to_owned(), tare: tare_ref.clone() };
            // The same pair twice is one; two tares for one model run is a contradiction.
            match out.iter().find(|p: &&Override| p.campaign == o.campaign && p.run_id == o.run_id) {
                Some(p) if p.tare == o.tare => {}
                Some(p) => {
                    return Err(ReduceError::TwoTares {
                        model_ref: model_ref.clone(),
                        tare_ref: tare_ref.clone(),
                        model_run: if multi {
                            format!("{}/{}", loaded[campaign].source.name, id)
                        } else {
                            id.to_owned()
                        },
                        run_id: id.to_owned(),
                        other_tare: p.tare.clone(),
                    });
                }
                None => out.push(o),
            }
        }
    }
    Ok(out)
}

/// The tare run of model run `run` of campaign `ci`, with a warning for
/// anything that leaves it untared or tared at another attitude.
pub(super) fn tare_of<'a>(
    loaded: &'a [Loaded],
    ci: usize,
    run: &RunReduction,
    overrides: &[Override],
    warnings: &mut Vec<Warning>,
) -> Option<&'a RunReduction> {
    let m = &run.meta;
    let at = RunRef::new(&m.run_id);
    let ov =
        overrides.iter().rev().find(|o| o.campaign == ci && o.run_id == m.run_id).map(|o| o.tare.clone());
    let source = if ov.is_some() {
        TareSource::CommandLine
    } else {
        TareSource::RunToml(run.dir.join(record::RUN_TOML))
    };
    let tare = match ov.or_else(|| m.tare_run.clone()) {
        Some(named) => named_tare(loaded, ci, &named).map_err(|ambiguous| {
            let tares = tares_of(&loaded[ci]).map(|t| t.meta.run_id.to_string()).collect();
            warnings.push(Warning::TareNotFound { run: at.clone(), source, named, ambiguous, tares });
        }),
        None => {
            let same: Vec<&RunReduction> = tares_of(&loaded[ci])
                .filter(|t| t.meta.alpha_deg == m.alpha_deg && t.meta.beta_deg == m.beta_deg)
                .collect();
            match same[..] {
                [one] => Ok(one),
                _ => {
                    warnings.push(Warning::NoTareAtAttitude {
                        run: at.clone(),
                        count: same.len(),
                        alpha_deg: m.alpha_deg,
                        beta_deg: m.beta_deg,
                    });
                    Err(())
                }
            }
        }
    }
    .ok()?;
    if tare.tare_curve.as_ref().is_none_or(|c| c.points.is_empty()) {
        warnings.push(Warning::MissingTare { run: at, tare_run: tare.meta.run_id.to_string() });
        return None;
    }
    if tare.meta.alpha_deg != m.alpha_deg || tare.meta.beta_deg != m.beta_deg {
        warnings.push(Warning::TareAtOtherAttitude {
            run: at,
            tare_run: tare.meta.run_id.to_string(),
            tare_deg: (tare.meta.alpha_deg, tare.meta.beta_deg),
            model_deg: (m.alpha_deg, m.beta_deg),
        });
    }
    Some(tare)
}

/// The one tare run `named` (`RUN` or `CAMPAIGN/RUN`) names, looked up in
/// campaign `ci` first; `Err(true)` if it names tare runs of several
/// campaigns, `Err(false)` if none.
fn named_tare<'a>(loaded: &'a [Loaded], ci: usize, named: &str) -> Result<&'a RunReduction, bool> {
    let (camp, id) = split_ref(named);
    let everywhere = || -> Vec<&'a RunReduction> {
        loaded
            .iter()
            .filter(|x| camp.is_none_or(|c| x.source.name == c))
            .flat_map(tares_of)
            .filter(|t| t.meta.run_id == id)
            .collect()
    };
    let found: Vec<&RunReduction> = match camp {
        Some(_) => everywhere(),
        None => {
            let own: Vec<&RunReduction> = tares_of(&loaded[ci]).filter(|t| t.meta.run_id == id).collect();
            if own.is_empty() { everywhere() } else { own }
        }
    };
    match found[..] {
        [one] => Ok(one),
        _ => Err(!found.is_empty()),
    }
}
