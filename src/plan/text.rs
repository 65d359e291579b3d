//! A plan as the operator reads it: the §3.1 working in a few lines, then a
//! table of set-points and the warnings.

use std::fmt::Write as _;

use super::{MAX_U_CD_REL, Plan};

impl Plan {
    /// The plan as a readable report with a table of set-points.
    pub fn to_text(&self) -> String {
        let mut o = String::new();
        let w = &mut o;
        let _ = writeln!(
            w,
            "Full scale   {} m body in {}: rho {:.5} kg/m3, mu {:.4e} Pa s; wind {} to {} m/s",
            self.body_diameter_m,
            self.atmosphere,
            self.full_scale_rho_kgm3,
            self.full_scale_mu_pas,
            self.wind_min_ms,
            self.wind_max_ms
        );
        let _ = writeln!(w, "             Re_full {:.0} to {:.0}", self.re_full_min, self.re_full_max);
        let _ = writeln!(
            w,
            "Tunnel       {}, TF {}: Re_test = Re_full/TF = {:.0} to {:.0}",
            self.tunnel, self.turbulence_factor, self.re_test_min, self.re_test_max
        );
        let _ = writeln!(
            w,
            "             {} mm model in air of rho {:.4} kg/m3, mu {:.4e} Pa s",
            self.model_diameter_m * 1000.0,
            self.tunnel_rho_kgm3,
            self.tunnel_mu_pas
        );
        let _ = writeln!(
            w,
            "             v {:.2} to {:.2} m/s, q {:.2} to {:.1} Pa ({:.3} to {:.2} psf)",
            self.v_min_ms, self.v_max_ms, self.q_min_pa, self.q_max_pa, self.q_min_psf, self.q_max_psf
        );
        let _ = writeln!(
            w,
            "             minimum q {} psf ({:.2} Pa): v {:.2} m/s, Re_eff {:.0} = full-scale wind {:.2} m/s",
            self.tunnel_min_q_psf,
            self.tunnel_min_q_pa,
            self.v_at_min_q_ms,
            self.re_eff_at_min_q,
            self.wind_full_at_min_q_ms
        );
        let _ = writeln!(
            w,
            "Blockage     {:.3} % (S {:.4e} m2 / C {:.4} m2){}; Maskell (eps {}, CD {}): q x {:.5}, CD {:+.2} %",
            self.blockage_pct,
            self.reference_area_m2,
            self.section_area_m2,
            if self.blockage_warning { " ABOVE 1 %" } else { "" },
            self.maskell_epsilon,
            self.cd_guess,
            self.maskell_q_factor,
            self.maskell_cd_effect_pct
        );
        let _ = writeln!(
            w,
            "Load cell    {}: Fy range {} N, resolution {:.4} N, u(F) = sqrt(2) res/sqrt(12) = {:.4} N",
            self.load_cell.name, self.drag_range_n, self.drag_resolution_n, self.u_drag_res_n
        );
        let _ = writeln!(
            w,
            "             u(CD) <= {:.0} % needs q >= {:.1} Pa ({:.3} psf) at CD {}",
            100.0 * MAX_U_CD_REL,
            self.q_for_u_limit_pa,
            self.q_for_u_limit_psf,
            self.cd_guess
        );
        let _ = writeln!(w);
        self.write_table(w);
        for warning in &self.warnings {
            let _ = writeln!(w, "\n{}", crate::warning::line(warning));
        }
        o
    }

    /// The table of set-points, one line each with its flags.
    fn write_table(&self, w: &mut String) {
        let _ = writeln!(
            w,
            "{:>3} {:>8} {:>9} {:>7} {:>9} {:>9} {:>9} {:>8} {:>7} {:>8} {:>7}  flags",
            "#",
            "q_psf",
            "q_pa",
            "v_ms",
            "re_test",
            "re_eff",
            "wind_ms",
            "drag_n",
            "%range",
            "u_cd",
            "u_cd_%"
        );
        for p in &self.setpoints {
            let mut flags = Vec::new();
            if p.below_min_q {
                flags.push("below-min-q");
            }
            if p.over_range {
                flags.push("over-range");
            }
            if p.resolution_limited {
                flags.push("u>5%");
            }
            let _ = writeln!(
                w,
                "{:>3} {:>8.3} {:>9.2} {:>7.2} {:>9.0} {:>9.0} {:>9.2} {:>8.4} {:>7.2} {:>8.5} {:>7.2}  {}",
                p.index,
                p.q_psf,
                p.q_pa,
                p.v_ms,
                p.re_test,
                p.re_eff,
                p.wind_full_ms,
                p.drag_n,
                p.drag_pct_of_range,
                p.u_cd,
                p.u_cd_pct,
                flags.join(",")
            );
        }
    }
}
