//! One steady point: forces to coefficients, with their uncertainty.
//!
//! For a plateau of a model run (thesis §3.1.8):
//! - the load-cell mean over the window, less the zero interpolated at the
//!   window's mean time ([`super::drift`]), less the sting's load at the
//!   window's q ([`super::tare`]): {F}_B (eq. 3.10);
//! - rotated to the tunnel frame, {F}_O = ᴼC_B {F}_B (eqs. 3.7–3.9);
//! - C = {F}_O / (q S) (eq. 3.11); C_D = C_y (docs/contracts.md §3);
//! - μ by Sutherland at the mean temperature, Re_test = ρ v d / μ (eq. 3.1),
//!   Re_eff = TF · Re_test (eq. 3.4).
//!
//! Uncertainty (GUM, first order): the coefficient is formed batch by batch
//! (c_j = ᴼC_B(F_j − tare(q_j))/(q_j S)), so the standard error of its mean
//! by batch means carries the turbulence that moves F and q together. To it
//! are added in quadrature: the load cell's resolution (rectangular, once
//! for the model reading and once for the tare), the zero's and the tare's
//! standard uncertainties, the q transducer's stated accuracy (relative,
//! u_q/q) and the model diameter's (2 u_d/d on S). Body-frame components
//! are rotated with the squares of the direction cosines. The sum is
//! expanded to 95 % with Student's t at the Welch–Satterthwaite degrees of
//! freedom: that is `u_cd`.

use crate::air;
use crate::config::TunnelConfig;
use crate::frames;
use crate::units;

use super::bins::{LoadcellBin, TunnelBin};
use super::drift::DriftLine;
use super::plateau::Plateau;
use super::stats;
pub(super) use super::tare::TareStatus;
use super::tare::{TareCurve, TarePoint, TareValue};

/// One row of `results.csv`, with the diagnostics behind it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PointResult {
    /// Campaign the point came from (its folder's name).
    pub campaign: String,
    /// Model name.
    pub model: String,
    /// Run the point belongs to.
    pub run_id: String,
    /// 1-based index of the point among the run's points.
    pub point: usize,
    /// Mounting angle α, degrees.
    pub alpha_deg: f64,
    /// Mounting angle β, degrees.
    pub beta_deg: f64,
    /// Window start, s.
    pub t_start_s: f64,
    /// Window end, s.
    pub t_end_s: f64,
    /// Mean dynamic pressure, Pa.
    pub q_pa: f64,
    /// Mean density, kg/m³.
    pub rho_kgm3: f64,
    /// Mean temperature, °C.
    pub t_c: f64,
    /// Mean speed, m/s.
    pub v_ms: f64,
    /// Viscosity by Sutherland's law, Pa·s.
    pub mu_pas: f64,
    /// Reynolds number in the tunnel (eq. 3.1).
    pub re_test: f64,
    /// Effective Reynolds number TF·Re_test (eq. 3.4).
    pub re_eff: f64,
    /// Expanded (95 %) uncertainty of re_eff.
    pub u_re_eff: f64,
    /// Tunnel-frame coefficients (eq. 3.11).
    pub cx: f64,
    /// C_y, along the free stream.
    pub cy: f64,
    /// C_z, up.
    pub cz: f64,
    /// Drag coefficient (= cy).
    pub cd: f64,
    /// Expanded (95 %) uncertainty of cx.
    pub u_cx: f64,
    /// Expanded (95 %) uncertainty of cd.
    pub u_cd: f64,
    /// Expanded (95 %) uncertainty of cz.
    pub u_cz: f64,
    /// Moment coefficients about the moment centre, tunnel frame (x across
    /// the flow, y along it, z up): C_m = {M}_O / (q S d).
    pub cmx: f64,
    /// … about y (rolling about the free-stream direction).
    pub cmy: f64,
    /// … about z (yawing).
    pub cmz: f64,
    /// Expanded (95 %) uncertainty of cmx.
    pub u_cmx: f64,
    /// Expanded (95 %) uncertainty of cmy.
    pub u_cmy: f64,
    /// Expanded (95 %) uncertainty of cmz.
    pub u_cmz: f64,
    /// Moment centre: distance along the load cell's z axis from the
    /// balance's moment centre (its origin), m (run.toml `moment_centre_m`).
    pub moment_centre_m: f64,
    /// Net body-frame moment about the moment centre after zero and tare, N·m.
    pub m_body_nm: [f64; 3],
    /// Coverage factor used for u_cd.
    pub k95: f64,
    /// Effective degrees of freedom of u_cd.
    pub dof_eff: f64,
    /// Standard uncertainty contributions to cd: statistical (batch means).
    pub u_cd_stat: f64,
    /// … q transducer accuracy.
    pub u_cd_q: f64,
    /// … load-cell resolution.
    pub u_cd_res: f64,
    /// … zero (drift) interpolation.
    pub u_cd_zero: f64,
    /// … tare interpolation.
    pub u_cd_tare: f64,
    /// … model diameter.
    pub u_cd_area: f64,
    /// Net body-frame force Fx, Fy, Fz after zero and tare, N.
    pub f_body_n: [f64; 3],
    /// Net tunnel-frame force, N.
    pub f_tunnel_n: [f64; 3],
    /// Zero removed at the point, Fx, Fy, Fz, N.
    pub zero_removed_n: [f64; 3],
    /// Tare removed, Fx, Fy, Fz, N.
    pub tare_removed_n: [f64; 3],
    /// How the tare was obtained.
    pub tare: TareStatus,
    /// The tare run used.
    pub tare_run: Option<String>,
    /// Both zeros present, so drift was removed.
    pub drift_corrected: bool,
    /// How the point's window was found: detected on the q trace, or marked
    /// by the operator (and whether q was steady over the marked window).
    pub window: super::plateau::PlateauSource,
    /// Load-cell samples averaged.
    pub samples_loadcell: u64,
    /// Tunnel samples averaged.
    pub samples_tunnel: u64,
    /// Load-cell samples lost inside the window.
    pub lost_loadcell: u64,
    /// Batch length used, s.
    pub batch_s: f64,
    /// Batches.
    pub n_batches: usize,
    /// Effective number of independent samples of cd.
    pub n_eff: f64,
    /// Blockage ratio, %.
    pub blockage_pct: f64,
    /// Reference diameter, m.
    pub diameter_m: f64,
    /// Reference area, m².
    pub area_m2: f64,
}

impl PointResult {
    /// Moment coefficient `i` (0: cmx, 1: cmy, 2: cmz).
    pub fn cm(&self, i: usize) -> f64 {
        [self.cmx, self.cmy, self.cmz][i]
    }
}

/// What a point is computed from.
pub(super) struct PointInputs<'a> {
    /// The run's load-cell bins.
    pub loadcell: &'a [LoadcellBin],
    /// The run's tunnel bins.
    pub tunnel: &'a [TunnelBin],
    /// Bin width, s.
    pub bin_s: f64,
    /// The window.
    pub plateau: &'a Plateau,
    /// The run's zero.
    pub drift: &'a DriftLine,
    /// The tare curve, if the run has one.
    pub tare: Option<&'a TareCurve>,
    /// α, degrees.
    pub alpha_deg: f64,
    /// β, degrees.
    pub beta_deg: f64,
    /// Reference diameter, m.
    pub d_m: f64,
    /// Its standard uncertainty, m.
    pub u_d_m: f64,
    /// Reference area, m².
    pub area_m2: f64,
    /// Moment centre along the load cell's z axis from its origin, m.
    pub moment_centre_m: f64,
    /// The tunnel.
    pub cfg: &'a TunnelConfig,
}

/// Moments about a centre `h` metres along the load cell's z axis from its
/// origin: M_c = M − r × F with r = (0, 0, h), in the body frame.
pub(super) fn transfer_moment(m: [f64; 3], f: [f64; 3], h: f64) -> [f64; 3] {
    [m[0] + h * f[1], m[1] - h * f[0], m[2]]
}

#[derive(Default)]
/// Per-bin aligned series of a window: weight, time, drift-corrected
/// body-frame loads, q.
struct Window {
    w: Vec<f64>,
    t: Vec<f64>,
    f: Vec<[f64; 6]>,
    q: Vec<f64>,
    n_lc: u64,
    n_tn: u64,
    sum_t_lc: f64,
    sum_lc: [f64; 6],
    sum_sq_lc: [f64; 6],
    tn_sums: [f64; 4],
}

fn window(lc: &[LoadcellBin], tn: &[TunnelBin], p: &Plateau, drift: &DriftLine) -> Window {
    let mut win = Window::default();
    for k in p.bin_start..p.bin_end {
        let (Some(l), Some(t)) = (lc.get(k), tn.get(k)) else { continue };
        if l.n > 0 {
            win.n_lc += l.n as u64;
            win.sum_t_lc += l.sum_t;
            for i in 0..6 {
                win.sum_lc[i] += l.sum[i];
                win.sum_sq_lc[i] += l.sum_sq[i];
            }
        }
        if t.n > 0 {
            win.n_tn += t.n as u64;
            win.tn_sums[0] += t.sum_q_pa;
            win.tn_sums[1] += t.sum_t_k;
            win.tn_sums[2] += t.sum_rho_kgm3;
            win.tn_sums[3] += t.sum_v_ms;
        }
        if l.n == 0 || t.n == 0 {
            continue;
        }
        let tm = l.t_mean();
        let z = drift.offset_at(tm);
        let m = l.mean();
        win.w.push(l.n as f64);
        win.t.push(tm);
        win.f.push(std::array::from_fn(|i| m[i] - z[i]));
        win.q.push(t.q_pa());
    }
    win
}

/// Batch-mean series of a window for `m` bins per batch: (q_j, f_j).
fn batch_series(win: &Window, m: usize) -> Vec<(f64, [f64; 6])> {
    let mut out = Vec::new();
    for start in (0..win.w.len()).step_by(m) {
        let end = (start + m).min(win.w.len());
        let sw: f64 = win.w[start..end].iter().sum();
        let q = (start..end).map(|i| win.q[i] * win.w[i]).sum::<f64>() / sw;
        let f = std::array::from_fn(|c| (start..end).map(|i| win.f[i][c] * win.w[i]).sum::<f64>() / sw);
        out.push((q, f));
    }
    out
}

/// A tare run's point: drift-corrected body-frame means with their uncertainty.
pub(super) fn tare_point(
    lc: &[LoadcellBin],
    tn: &[TunnelBin],
    p: &Plateau,
    drift: &DriftLine,
    cfg: &TunnelConfig,
) -> Option<TarePoint> {
    let win = window(lc, tn, p, drift);
    if win.n_lc == 0 || win.n_tn == 0 || win.w.len() < 3 {
        return None;
    }
    let t_mean = win.sum_t_lc / win.n_lc as f64;
    let z = drift.offset_at(t_mean);
    let ft = std::array::from_fn(|i| win.sum_lc[i] / win.n_lc as f64 - z[i]);
    let q_pa = win.tn_sums[0] / win.n_tn as f64;
    let n = win.n_lc as f64;
    let r6 = cfg.resolution6();
    let res: [f64; 6] = std::array::from_fn(|i| {
        stats::quantisation_u(r6[i], stats::variance_from_sums(n, win.sum_lc[i], win.sum_sq_lc[i]).sqrt())
    });
    let (uz, zdof) = drift.u_offset_at(t_mean);
    let mut u = [0.0; 6];
    let mut dof = f64::INFINITY;
    for ch in 0..6 {
        let vals: Vec<f64> = win.f.iter().map(|f| f[ch]).collect();
        let m = stats::choose_batch(&vals, &win.w);
        let est = stats::batch_estimate(&vals, &win.w, m);
        let se = if est.se.is_finite() { est.se } else { 0.0 };
        u[ch] = (se * se + res[ch] * res[ch] + uz[ch] * uz[ch]).sqrt();
        dof = dof.min(stats::welch_satterthwaite(&[(se, est.dof), (res[ch], f64::INFINITY), (uz[ch], zdof)]));
    }
    Some(TarePoint { q_pa, ft, u, dof })
}

/// Reduce one plateau of a model run to a [`PointResult`] (model, run id and
/// point index are filled in by the caller). `None` if the window holds no
/// usable samples.
pub(super) fn reduce_point(inp: &PointInputs) -> Option<PointResult> {
    let win = window(inp.loadcell, inp.tunnel, inp.plateau, inp.drift);
    if win.n_lc == 0 || win.n_tn == 0 || win.w.len() < 3 {
        return None;
    }
    let cfg = inp.cfg;
    let n_tn = win.n_tn as f64;
    let q_pa = win.tn_sums[0] / n_tn;
    let t_k = win.tn_sums[1] / n_tn;
    let rho_kgm3 = win.tn_sums[2] / n_tn;
    let v_ms = win.tn_sums[3] / n_tn;
    let t_mean = win.sum_t_lc / win.n_lc as f64;
    let zero = inp.drift.offset_at(t_mean);
    let raw: [f64; 6] = std::array::from_fn(|i| win.sum_lc[i] / win.n_lc as f64 - zero[i]);
    let tare = tare_at(inp, q_pa);
    let net = net_loads(inp, raw, &tare);
    let qs = q_pa * inp.area_m2;
    let c = net.f_o.map(|f| f / qs);
    let cm = net.m_o.map(|m| m / (qs * inp.d_m));
    let stat = batch_errors(inp, &win);
    let budget = Budget::of(inp, &win, t_mean, q_pa, &tare);
    let forces = budget.forces(&stat, c, qs);
    let u95_m = budget.moments(&stat, cm, qs * inp.d_m);
    let re = reynolds(inp, t_k, rho_kgm3, v_ms, budget.u_q_rel);
    // Effective sample count of the drag-axis force: per-sample variance over
    // the squared standard error (channel covariances neglected).
    let c_ob = frames::tunnel_from_body(inp.alpha_deg, inp.beta_deg);
    let var_oy: f64 = (0..3).map(|j| c_ob[(1, j)].powi(2) * budget.var_b[j]).sum();
    let se_fy = stat.se[1] * qs;
    let n = win.n_lc as f64;
    let lost_loadcell = lost_in(inp.loadcell, inp.plateau, win.n_lc);
    Some(PointResult {
        campaign: String::new(),
        model: String::new(),
        run_id: String::new(),
        point: 0,
        alpha_deg: inp.alpha_deg,
        beta_deg: inp.beta_deg,
        t_start_s: inp.plateau.t_start_s,
        t_end_s: inp.plateau.t_end_s,
        q_pa,
        rho_kgm3,
        t_c: units::k_to_degc(t_k),
        v_ms,
        mu_pas: re.mu_pas,
        re_test: re.re_test,
        re_eff: re.re_eff,
        u_re_eff: 2.0 * re.u_rel * re.re_eff,
        cx: c[0],
        cy: c[1],
        cz: c[2],
        cd: c[1],
        u_cx: forces.u95[0],
        u_cd: forces.u95[1],
        u_cz: forces.u95[2],
        cmx: cm[0],
        cmy: cm[1],
        cmz: cm[2],
        u_cmx: u95_m[0],
        u_cmy: u95_m[1],
        u_cmz: u95_m[2],
        moment_centre_m: inp.moment_centre_m,
        m_body_nm: net.m_b,
        k95: forces.k_y,
        dof_eff: forces.dof_y,
        u_cd_stat: forces.parts_y[0],
        u_cd_q: forces.parts_y[1],
        u_cd_res: forces.parts_y[2],
        u_cd_zero: forces.parts_y[3],
        u_cd_tare: forces.parts_y[4],
        u_cd_area: forces.parts_y[5],
        f_body_n: net.f_b,
        f_tunnel_n: net.f_o,
        zero_removed_n: [zero[0], zero[1], zero[2]],
        tare_removed_n: [tare.ft[0], tare.ft[1], tare.ft[2]],
        tare: if inp.tare.is_some() { tare.status } else { TareStatus::Missing },
        tare_run: inp.tare.map(|t| t.run_id.clone()),
        drift_corrected: inp.drift.corrected(),
        window: inp.plateau.source,
        samples_loadcell: win.n_lc,
        samples_tunnel: win.n_tn,
        lost_loadcell,
        batch_s: stat.batch_bins as f64 * inp.bin_s,
        n_batches: stat.n_batches,
        n_eff: if se_fy > 0.0 { (var_oy / (se_fy * se_fy)).min(n) } else { n },
        blockage_pct: 100.0 * air::blockage_ratio(inp.area_m2, cfg.section_area_m2()),
        diameter_m: inp.d_m,
        area_m2: inp.area_m2,
    })
}

/// The tare at `q_pa` (nothing, flagged missing, without a tare curve).
fn tare_at(inp: &PointInputs, q_pa: f64) -> TareValue {
    let none = TareValue { ft: [0.0; 6], u: [0.0; 6], dof: f64::INFINITY, status: TareStatus::Missing };
    inp.tare.map_or(none, |c| c.at(q_pa))
}

/// Net loads after the zero and the tare (eq. 3.10), the moments moved to
/// the moment centre, both in the body and the tunnel frame (eqs. 3.7–3.9).
struct NetLoads {
    f_b: [f64; 3],
    m_b: [f64; 3],
    f_o: [f64; 3],
    m_o: [f64; 3],
}

fn net_loads(inp: &PointInputs, f: [f64; 6], tare: &TareValue) -> NetLoads {
    let t = tare.ft;
    let f_b = [f[0] - t[0], f[1] - t[1], f[2] - t[2]];
    let m_b = transfer_moment([f[3] - t[3], f[4] - t[4], f[5] - t[5]], f_b, inp.moment_centre_m);
    let f_o = frames::to_tunnel(f_b, inp.alpha_deg, inp.beta_deg);
    let m_o = frames::to_tunnel(m_b, inp.alpha_deg, inp.beta_deg);
    NetLoads { f_b, m_b, f_o, m_o }
}

/// The statistical part: standard errors of the six coefficients by batch means.
struct BatchErrors {
    batch_bins: usize,
    n_batches: usize,
    se: [f64; 6],
    dof: f64,
}

/// The coefficients formed batch by batch (c_j = ᴼC_B(F_j − tare(q_j))/(q_j S)),
/// the batch length chosen on C_y by [`stats::choose_batch_by`], and the
/// standard error of each coefficient's mean.
fn batch_errors(inp: &PointInputs, win: &Window) -> BatchErrors {
    let coeff_batches = |m: usize| -> Vec<[f64; 6]> {
        batch_series(win, m)
            .into_iter()
            .map(|(q, f)| {
                let net = net_loads(inp, f, &tare_at(inp, q));
                let (fo, mo) = (net.f_o, net.m_o);
                let qs = q * inp.area_m2;
                [
                    fo[0] / qs,
                    fo[1] / qs,
                    fo[2] / qs,
                    mo[0] / (qs * inp.d_m),
                    mo[1] / (qs * inp.d_m),
                    mo[2] / (qs * inp.d_m),
                ]
            })
            .collect()
    };
    let m = stats::choose_batch_by(|m| {
        let cb = coeff_batches(m);
        let cy: Vec<f64> = cb.iter().map(|c| c[1]).collect();
        (cb.len(), stats::lag1_autocorrelation(&cy))
    });
    let cb = coeff_batches(m);
    let nb = cb.len();
    let se: [f64; 6] = std::array::from_fn(|i| {
        let x: Vec<f64> = cb.iter().map(|c| c[i]).collect();
        let (_, var) = stats::mean_var(&x);
        (var / nb as f64).sqrt()
    });
    BatchErrors { batch_bins: m, n_batches: nb, se, dof: nb.saturating_sub(1).max(1) as f64 }
}

/// The systematic parts of the budget (resolution, zero, tare, q, diameter),
/// in the body frame, with what rotating them needs.
struct Budget {
    c_ob: nalgebra::Rotation3<f64>,
    /// Per-sample variance of each body channel.
    var_b: [f64; 6],
    /// Resolution (quantisation) of each body channel, N and N·m.
    res: [f64; 6],
    /// Resolution counted once, or twice with a tare reading.
    n_res: f64,
    uz: [f64; 6],
    zdof: f64,
    tare_u: [f64; 6],
    tare_dof: f64,
    u_q_rel: f64,
    u_area_rel: f64,
    u_d_rel: f64,
    h: f64,
}

/// The force coefficients' expanded uncertainties, and C_y's budget.
struct ForceU {
    u95: [f64; 3],
    parts_y: [f64; 6],
    dof_y: f64,
    k_y: f64,
}

impl Budget {
    fn of(inp: &PointInputs, win: &Window, t_mean: f64, q_pa: f64, tare: &TareValue) -> Budget {
        let n = win.n_lc as f64;
        let var_b: [f64; 6] =
            std::array::from_fn(|i| stats::variance_from_sums(n, win.sum_lc[i], win.sum_sq_lc[i]));
        let r6 = inp.cfg.resolution6();
        let res: [f64; 6] = std::array::from_fn(|i| stats::quantisation_u(r6[i], var_b[i].sqrt()));
        let (uz, zdof) = inp.drift.u_offset_at(t_mean);
        Budget {
            c_ob: frames::tunnel_from_body(inp.alpha_deg, inp.beta_deg),
            var_b,
            res,
            n_res: if inp.tare.is_some() { 2.0f64.sqrt() } else { 1.0 },
            uz,
            zdof,
            tare_u: tare.u,
            tare_dof: tare.dof,
            u_q_rel: inp.cfg.q_u_at(q_pa) / q_pa,
            u_area_rel: 2.0 * inp.u_d_m / inp.d_m,
            u_d_rel: inp.u_d_m / inp.d_m,
            h: inp.moment_centre_m,
        }
    }

    /// Body-frame standard uncertainties rotated with the squares of the direction cosines.
    fn rot(&self, u: [f64; 3]) -> [f64; 3] {
        std::array::from_fn(|i| (0..3).map(|j| (self.c_ob[(i, j)] * u[j]).powi(2)).sum::<f64>().sqrt())
    }

    /// Expanded (95 %) uncertainties of the force coefficients `c` (q·S = `qs`).
    fn forces(&self, stat: &BatchErrors, c: [f64; 3], qs: f64) -> ForceU {
        let (res, n_res, uz, tu) = (&self.res, self.n_res, &self.uz, &self.tare_u);
        let u_res_o = self.rot([res[0] * n_res, res[1] * n_res, res[2] * n_res]).map(|u| u / qs);
        let u_zero_o = self.rot([uz[0], uz[1], uz[2]]).map(|u| u / qs);
        let u_tare_o = self.rot([tu[0], tu[1], tu[2]]).map(|u| u / qs);
        let mut out = ForceU { u95: [0.0; 3], parts_y: [0.0; 6], dof_y: f64::INFINITY, k_y: 1.96 };
        for i in 0..3 {
            let comps = [
                (stat.se[i], stat.dof),
                (c[i].abs() * self.u_q_rel, f64::INFINITY),
                (u_res_o[i], f64::INFINITY),
                (u_zero_o[i], self.zdof),
                (u_tare_o[i], self.tare_dof),
                (c[i].abs() * self.u_area_rel, f64::INFINITY),
            ];
            let uc = comps.iter().map(|(u, _)| u * u).sum::<f64>().sqrt();
            let dof = stats::welch_satterthwaite(&comps);
            let k = stats::t95(dof);
            out.u95[i] = k * uc;
            if i == 1 {
                out.parts_y = comps.map(|(u, _)| u);
                out.dof_y = dof;
                out.k_y = k;
            }
        }
        out
    }

    /// Expanded (95 %) uncertainties of the moment coefficients `cm`
    /// (q·S·d = `qsd`): the torque channels' resolution, zero and tare, and
    /// the forces' through the transfer (|h| times the perpendicular force's).
    fn moments(&self, stat: &BatchErrors, cm: [f64; 3], qsd: f64) -> [f64; 3] {
        let h = self.h;
        let u_m_body = |u: &[f64; 6], scale: f64| -> [f64; 3] {
            [
                (u[3] * u[3] + (h * u[1]).powi(2)).sqrt() * scale,
                (u[4] * u[4] + (h * u[0]).powi(2)).sqrt() * scale,
                u[5] * scale,
            ]
        };
        let u_mres_o = self.rot(u_m_body(&self.res, self.n_res)).map(|u| u / qsd);
        let u_mzero_o = self.rot(u_m_body(&self.uz, 1.0)).map(|u| u / qsd);
        let u_mtare_o = self.rot(u_m_body(&self.tare_u, 1.0)).map(|u| u / qsd);
        std::array::from_fn(|i| {
            let comps = [
                (stat.se[3 + i], stat.dof),
                (cm[i].abs() * self.u_q_rel, f64::INFINITY),
                (u_mres_o[i], f64::INFINITY),
                (u_mzero_o[i], self.zdof),
                (u_mtare_o[i], self.tare_dof),
                (cm[i].abs() * (self.u_area_rel + self.u_d_rel), f64::INFINITY),
            ];
            let uc = comps.iter().map(|(u, _)| u * u).sum::<f64>().sqrt();
            stats::t95(stats::welch_satterthwaite(&comps)) * uc
        })
    }
}

/// Reynolds numbers of a point and the relative standard uncertainty of Re.
struct Reynolds {
    mu_pas: f64,
    re_test: f64,
    re_eff: f64,
    u_rel: f64,
}

/// μ by Sutherland, Re_test = ρvd/μ (eq. 3.1), Re_eff = TF·Re_test (eq. 3.4),
/// and u(Re)/Re from ρ, q, d and T (Re ∝ √(ρq)·d/μ with v = √(2q/ρ)).
fn reynolds(inp: &PointInputs, t_k: f64, rho_kgm3: f64, v_ms: f64, u_q_rel: f64) -> Reynolds {
    let cfg = inp.cfg;
    let mu_pas = air::sutherland_mu_air(t_k);
    let re_test = air::reynolds(rho_kgm3, v_ms, inp.d_m, mu_pas);
    let re_eff = air::effective_reynolds(re_test, cfg.turbulence_factor);
    let dlnmu_dlnt = 1.5 - t_k / (t_k + air::SUTHERLAND_S_AIR_K);
    let u_rel = ((0.5 * cfg.rho_u_frac).powi(2)
        + (0.5 * u_q_rel).powi(2)
        + (inp.u_d_m / inp.d_m).powi(2)
        + (dlnmu_dlnt * cfg.t_u_k / t_k).powi(2))
    .sqrt();
    Reynolds { mu_pas, re_test, re_eff, u_rel }
}

/// Samples missing from a window: expected from the bins' nominal fill less those present.
fn lost_in(lc: &[LoadcellBin], p: &Plateau, present: u64) -> u64 {
    let slice = &lc[p.bin_start.min(lc.len())..p.bin_end.min(lc.len())];
    let full = slice.iter().map(|b| b.n).max().unwrap_or(0) as u64;
    (full * slice.len() as u64).saturating_sub(present)
}
