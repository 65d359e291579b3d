//! The figure captions of the report: what each figure shows, in words.
//!
//! A caption is text built from the figure's kind, the campaigns, the
//! published data and the sphere's deviations, marked up for subscripts
//! (`C_{D}`, see `typeset`; names from files are escaped for that markup).
//! It is returned unescaped for HTML; the page template escapes it with
//! everything else it prints, and draws the subscripts as `<sub>`.

use super::super::analysis::{self, Deviation, FullScale};
use super::super::figures::FigureFile;
use super::super::reference::Reference;
use super::super::typeset::escape;
use crate::correlations::SPHERE_CORRELATIONS;
use crate::reduce::CampaignResult;

/// The full-scale sentence of the C_{D} figures, empty without a full-scale axis.
fn full_scale_text(fs: FullScale) -> String {
    match fs {
        FullScale::None => String::new(),
        FullScale::Body { planet, atm, diameter_m } => format!(
            "Top axis: the wind speed at which a {diameter_m} m body on {} (ρ = {} kg/m³, μ = {:.3e} Pa·s, thesis \
             Table 3.1) meets the same Reynolds number, v = Re_{{eff}} μ / (ρ d).",
            if planet == "mars" { "Mars" } else { "Earth" },
            atm.rho_kgm3,
            atm.mu_pas
        ),
    }
}

/// The turbulence factor of each campaign.
fn turbulence_text(res: &CampaignResult) -> String {
    if res.campaigns.len() > 1 {
        res.campaigns
            .iter()
            .map(|c| format!("{} TF = {}", escape(&c.name), c.turbulence_factor))
            .collect::<Vec<_>>()
            .join(", ")
    } else {
        format!("TF = {} ({})", res.tunnel.turbulence_factor, res.tunnel.name)
    }
}

/// How several campaigns are told apart on a figure, empty for one campaign.
fn families_text(res: &CampaignResult) -> String {
    if res.campaigns.len() > 1 {
        format!(
            " Campaigns: {}; each is a family with its own marker and line style (solid, dashed, dotted), series \
             moved apart along Re by 0.6 % of the axis where several share a point.",
            res.campaigns.iter().map(|c| escape(&c.name)).collect::<Vec<_>>().join(", ")
        )
    } else {
        String::new()
    }
}

/// The published data drawn on a figure, with their sources.
fn cited_text(f: &FigureFile, refs: &[Reference]) -> String {
    let model = f.stem.strip_prefix("cd_re_").map(str::to_owned);
    refs.iter()
        .filter(|r| match f.kind {
            "cd-re" => model.as_deref().is_some_and(|m| {
                r.points.iter().any(|p| p.model.as_deref().is_none_or(|x| analysis::file_stem(x) == m))
            }),
            "sphere" => !r.for_model("sphere").is_empty(),
            _ => false,
        })
        .map(|r| {
            format!(
                " Open markers: {} ({} points; those within the plotted Re range are drawn). Source: {}",
                escape(&r.labels().join("; ")),
                r.points.len(),
                if r.citation.is_empty() {
                    "no citation given in the file".into()
                } else {
                    escape(&r.citation)
                }
            )
        })
        .collect()
}

/// The sphere figure's caption: the deviation from each correlation.
fn sphere_text(devs: &[Option<Deviation>], cited: &str) -> String {
    let mut s = String::from(
        "The 80 mm validation sphere (thesis Fig. 3.6) against published smooth-sphere drag \
         correlations. Deviation of the measured C_{D} from each, at each point's Re_{eff}: ",
    );
    let parts: Vec<String> = SPHERE_CORRELATIONS
        .iter()
        .zip(devs)
        .map(|(c, d)| match d {
            Some(d) => format!(
                "{}: mean {} %, max |dev| {:.2} % over {} points",
                escape(c.label),
                analysis::signed(d.mean_pct, 2),
                d.max_abs_pct,
                d.n
            ),
            None => format!("{}: no point within its Re range (≤ {:.0})", escape(c.label), c.re_max),
        })
        .collect();
    s.push_str(&parts.join("; "));
    s.push_str(". Sources are listed under Sphere validation.");
    s.push_str(cited);
    s
}

const RUN_CAPTION: &str = "Top: dynamic pressure, 0.1 s means. Bottom: the load cell's Fx, Fy, Fz in its own \
    frame as recorded (biased before the run), with the zero line interpolated between the wind-off \
    means (dashed: the drift removed). Shaded: green, steady holds reduced to points; blue, \
    wind-off zero windows; grey, steady holds below the tunnel's minimum q. Red lines: gaps \
    (lost samples), gaps closer than 4 px merged into one mark (a band); with more than 20 gaps \
    they are a rug of short red ticks along the bottom edge instead, and the legend counts them. \
    Grey lines: recorded events, labelled with their kind (the start and stop events are the \
    frame's edges and are not drawn); red triangles: saturation.";

const TARE_CAPTION: &str = "The sting alone, body frame, against q: the reduced tare points with ± 2 standard \
    uncertainties, and the piecewise-linear interpolation in q the reduction subtracts (eq. \
    3.10; dashed where extrapolated). Fx, Fy and Fz often lie on one another, so each has its own \
    marker and line, drawn largest first: Fx large rings on a wide solid line, Fy triangles on a \
    dashed line, Fz small squares on a dotted line. Crosses: the tare taken at each model point. In a \
    report of several campaigns the first campaign's tare points are filled, the others' open.";

/// The caption of one figure, as plain (unescaped) text.
pub(super) fn caption(
    f: &FigureFile,
    res: &CampaignResult,
    devs: &[Option<Deviation>],
    refs: &[Reference],
    fs: FullScale,
) -> String {
    let mars = full_scale_text(fs);
    let bars = "Error bars: expanded uncertainty at 95 % coverage in both C_{D} and Re_{eff} (GUM, \
                Welch–Satterthwaite degrees of freedom), drawn over markers smaller than their caps.";
    let tfs = turbulence_text(res);
    let families = families_text(res);
    let cited = cited_text(f, refs);
    match f.kind {
        "cd-re" => format!(
            "One series per mounting attitude. {bars} Re_{{eff}} = TF · Re_{{test}} with {tfs}. {mars}{families}{cited}"
        ),
        "comparison" => format!(
            "The models on one chart (thesis Fig. 4.7), each attitude labelled. {bars} {mars}{families}"
        ),
        "cd-attitude" => format!(
            "C_{{D}} of every steady point against the mounting angles α (left) and β (right): the spread at one angle \
             is the Reynolds-number dependence. 95 % error bars.{families}"
        ),
        "sphere" => sphere_text(devs, &cited),
        "cx-cz" => format!(
            "Side (C_{{x}}, across the flow) and lift (C_{{z}}, up) coefficients in the tunnel frame, 95 % error \
             bars, one series per mounting attitude. A non-zero Cz of a symmetric model is the sting's wake acting \
             on it (the thesis saw the same).{families}"
        ),
        "run" => RUN_CAPTION.into(),
        "tare" => TARE_CAPTION.into(),
        _ => String::new(),
    }
}
