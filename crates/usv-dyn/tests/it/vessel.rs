//! What the crate says about the damping of the two CyberShip II parameter sets.

use nalgebra::Vector3;
use usv_dyn::vessel::VesselParams;

#[test]
fn the_paper_set_is_anti_damped_in_yaw_everywhere() {
    let d = VesselParams::cybership2_paper()
        .dissipativity(&Vector3::new(2.0, 1.0, 3.0), 41)
        .unwrap();
    assert!(!d.is_dissipative());
    // d33 = -N_r - N_vr |v| - N_rr |r| = -4 - 0.5 |v| - 0.8 |r| <= -4.
    assert!(
        d.min_diag[2] <= -4.0 && d.min_diag[2] >= -4.0 - 0.5 - 0.8 * 3.0 - 1e-12,
        "{d:?}"
    );
    // A pure yaw rotation loses energy to the water's (anti-)damping: nu^T D nu < 0 there.
    let p = VesselParams::cybership2_paper();
    let nu = Vector3::new(0.0, 0.0, 0.5);
    assert!(nu.dot(&(p.damping(&nu) * nu)) < 0.0);
}

#[test]
fn the_published_set_is_damped_on_every_axis_but_not_dissipative_near_zero() {
    let p = VesselParams::cybership2_skjetne2004();
    let d = p.dissipativity(&Vector3::new(2.0, 1.0, 3.0), 41).unwrap();
    assert!(d.min_diag.iter().all(|&x| x > 0.0), "{d:?}");
    // The linear sway-yaw coupling (d23 = 7.25, d32 = -0.0313) is larger than the diagonal
    // terms (0.89, 1.9), so the quadratic form is indefinite at small (v, r) of opposite sign.
    assert!(!d.is_dissipative(), "{d:?}");
    assert!(d.argmin[1] * d.argmin[2] < 0.0, "{d:?}");
}

#[test]
fn a_purely_linear_diagonal_damping_is_dissipative() {
    let mut p = VesselParams::cybership2_skjetne2004();
    (p.y_r, p.y_vr, p.y_rr, p.n_v, p.n_vv, p.n_rv) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let d = p.dissipativity(&Vector3::new(2.0, 1.0, 3.0), 21).unwrap();
    assert!(d.is_dissipative(), "{d:?}");
    // Smallest at the grid point nearest the origin on the surge axis (|u| = 0.2):
    // 0.72253 + 1.32742 * 0.2 + 5.86643 * 0.04.
    assert!(
        (d.min_ratio - (0.72253 + 1.32742 * 0.2 + 5.86643 * 0.04)).abs() < 1e-9,
        "{d:?}"
    );
}

#[test]
fn sparse_forces_and_mass_products_equal_the_dense_matrices() {
    use usv_dyn::vessel::{CoriolisForm, Vessel};
    for params in [VesselParams::cybership2_paper(), VesselParams::cybership2_skjetne2004()] {
        for form in [CoriolisForm::SkewSymmetric, CoriolisForm::Printed] {
            let v = Vessel::with_coriolis(params, form).unwrap();
            for k in 0..200 {
                let x = k as f64 * 0.37;
                let nu = Vector3::new(3.0 * x.sin(), 1.5 * (1.3 * x).cos(), 4.0 * (0.7 * x).sin());
                let dense = (v.coriolis(&nu) + v.damping(&nu)) * nu;
                assert!(
                    (v.forces(&nu) - dense).norm() <= 1e-12 * dense.norm().max(1.0),
                    "{nu:?}"
                );
                assert!((v.mul_mass(&nu) - v.mass() * nu).norm() <= 1e-12 * nu.norm());
                assert!((v.mul_mass_inv(&nu) - v.mass_inv() * nu).norm() <= 1e-12 * nu.norm());
            }
        }
    }
}
