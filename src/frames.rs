//! Reference frames and the direction-cosine matrices of the sting mount.
//!
//! Tunnel frame O: x across the flow (horizontal), y along the free stream,
//! z up. The load-cell (body) frame B coincides with O at α = β = 0. The mount
//! first pitches the cell by α about x, then yaws it by β about z, so
//! ᴮC_O = R_Z(β)·R_X(α) (thesis eq. 3.9) and ᴼC_B = (ᴮC_O)ᵀ (eq. 3.8). A force
//! measured in B is taken to O by {F}_O = ᴼC_B {F}_B (eq. 3.7).
//!
//! The matrices are nalgebra [`Rotation3`]s: orthonormal by construction,
//! and their inverse is their transpose.

use nalgebra::{Rotation3, Vector3};

/// Elementary rotation about x by θ (radians), as the thesis writes it:
/// `[[1,0,0],[0,cosθ,sinθ],[0,−sinθ,cosθ]]`. It gives the components in axes
/// turned by +θ, so it is the active rotation by −θ.
pub fn r_x(theta_rad: f64) -> Rotation3<f64> {
    Rotation3::from_axis_angle(&Vector3::x_axis(), -theta_rad)
}

/// Elementary rotation about z by ψ (radians): `[[cosψ,sinψ,0],[−sinψ,cosψ,0],[0,0,1]]`
/// (axes turned by +ψ, the active rotation by −ψ).
pub fn r_z(psi_rad: f64) -> Rotation3<f64> {
    Rotation3::from_axis_angle(&Vector3::z_axis(), -psi_rad)
}

/// ᴮC_O = R_Z(β)·R_X(α) (thesis eq. 3.9): takes tunnel-frame components to
/// load-cell-frame components.
pub fn body_from_tunnel(alpha_deg: f64, beta_deg: f64) -> Rotation3<f64> {
    r_z(beta_deg.to_radians()) * r_x(alpha_deg.to_radians())
}

/// ᴼC_B = (ᴮC_O)ᵀ (thesis eq. 3.8): takes load-cell-frame components to the tunnel frame.
pub fn tunnel_from_body(alpha_deg: f64, beta_deg: f64) -> Rotation3<f64> {
    body_from_tunnel(alpha_deg, beta_deg).inverse()
}

/// {F}_O = ᴼC_B {F}_B (thesis eq. 3.7).
pub fn to_tunnel(f_body: [f64; 3], alpha_deg: f64, beta_deg: f64) -> [f64; 3] {
    let v = tunnel_from_body(alpha_deg, beta_deg) * Vector3::from(f_body);
    [v.x, v.y, v.z]
}

/// {F}_B = ᴮC_O {F}_O, the inverse of [`to_tunnel`] (used by the simulator).
pub fn to_body(f_tunnel: [f64; 3], alpha_deg: f64, beta_deg: f64) -> [f64; 3] {
    let v = body_from_tunnel(alpha_deg, beta_deg) * Vector3::from(f_tunnel);
    [v.x, v.y, v.z]
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix3;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    #[test]
    fn identity_at_zero_attitude() {
        assert!((body_from_tunnel(0.0, 0.0).matrix() - Matrix3::identity()).norm() < 1e-15);
    }

    #[test]
    fn thesis_matrices_for_nonzero_angles() {
        // α = 30°, β = 45°, written out by hand from eq. 3.9:
        // R_Z(β)·R_X(α) = [[cβ, sβ cα, sβ sα], [−sβ, cβ cα, cβ sα], [0, −sα, cα]].
        let (a, b) = (30f64.to_radians(), 45f64.to_radians());
        let m = body_from_tunnel(30.0, 45.0);
        let expect = [
            [b.cos(), b.sin() * a.cos(), b.sin() * a.sin()],
            [-b.sin(), b.cos() * a.cos(), b.cos() * a.sin()],
            [0.0, -a.sin(), a.cos()],
        ];
        for (i, row) in expect.iter().enumerate() {
            for (j, &e) in row.iter().enumerate() {
                assert!(close(m[(i, j)], e), "({i},{j}): {} vs {e}", m[(i, j)]);
            }
        }
        // Numerically: cos 45 = 0.70711, sin 30 = 0.5.
        assert!((m[(0, 2)] - 0.353_553_39).abs() < 1e-8);
        assert!((m[(2, 1)] + 0.5).abs() < 1e-12);
    }

    #[test]
    fn elementary_rotations_are_the_thesis_matrices() {
        let (s, c) = 0.4f64.sin_cos();
        let x = Matrix3::new(1.0, 0.0, 0.0, 0.0, c, s, 0.0, -s, c);
        let z = Matrix3::new(c, s, 0.0, -s, c, 0.0, 0.0, 0.0, 1.0);
        assert!((r_x(0.4).into_inner() - x).norm() < 1e-15);
        assert!((r_z(0.4).into_inner() - z).norm() < 1e-15);
    }

    #[test]
    fn rotation_is_orthonormal_and_round_trips() {
        let f = [1.5, -2.0, 0.25];
        let b = to_body(f, 12.0, -7.5);
        let back = to_tunnel(b, 12.0, -7.5);
        for k in 0..3 {
            assert!(close(back[k], f[k]));
        }
        let m = body_from_tunnel(12.0, -7.5).into_inner();
        assert!((m * m.transpose() - Matrix3::identity()).norm() < 1e-14);
        assert!((tunnel_from_body(12.0, -7.5).into_inner() - m.transpose()).norm() < 1e-15);
        assert!((m.determinant() - 1.0).abs() < 1e-14);
    }

    #[test]
    fn pitched_cell_sees_drag_on_its_z_axis() {
        // Pitch the cell by 90°: the free-stream drag (+y in O) lands on −z of B.
        let b = to_body([0.0, 1.0, 0.0], 90.0, 0.0);
        assert!(close(b[0], 0.0) && close(b[1], 0.0) && close(b[2], -1.0), "{b:?}");
        // Yaw by 90°: +y of O lands on +x of B.
        let b = to_body([0.0, 1.0, 0.0], 0.0, 90.0);
        assert!(close(b[0], 1.0) && close(b[1], 0.0), "{b:?}");
    }
}
