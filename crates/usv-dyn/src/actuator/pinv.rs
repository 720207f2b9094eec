//! The weighted pseudo-inverse allocator with saturation and redistribution.
//!
//! Unconstrained, `min sum_i w_i f_i^2` subject to `B f = tau` has the solution
//! `f = W^-1 B^T (B W^-1 B^T)^+ tau` (the `+` a Moore-Penrose inverse, so an axis no device
//! reaches, e.g. sway without a bow thruster at rest, is left out instead of making the solve
//! singular). Redistribution: every force outside its bounds is clamped to the bound and fixed,
//! and the rest of `tau` is allocated again to the free devices, until none is out of bounds or
//! none is free (Fossen 2011, sec. 12.3; the "redistributed pseudo-inverse").

use nalgebra::{Matrix3, Vector3};

use super::{ActuatorVector, LinearModel, MAX_ACTUATORS};

/// Devices of `m` that can move: within `len`, with `lo < hi` and a non-zero column of `B`.
pub fn free_devices(m: &LinearModel) -> [bool; MAX_ACTUATORS] {
    let mut free = [false; MAX_ACTUATORS];
    for (i, slot) in free.iter_mut().enumerate().take(m.len) {
        *slot = m.hi[i] > m.lo[i] && m.b.column(i).iter().any(|v| *v != 0.0);
    }
    free
}

/// `G^+ r` for a symmetric positive semi-definite 3 x 3 matrix `G`: by Cholesky when `G` is
/// well conditioned (every pivot above `1e-6` of the largest, i.e. a condition number below
/// about `1e12`), else by the SVD with singular values below `1e-12` of the largest treated as
/// 0 (an axis no free device reaches).
fn solve_psd3(g: &Matrix3<f64>, r: &Vector3<f64>) -> Vector3<f64> {
    if let Some(ch) = g.cholesky() {
        let l = ch.l_dirty();
        let d = [l[(0, 0)], l[(1, 1)], l[(2, 2)]];
        let (lo, hi) = (d[0].min(d[1]).min(d[2]), d[0].max(d[1]).max(d[2]));
        if lo > 1e-6 * hi {
            return ch.solve(r);
        }
    }
    let svd = g.svd(true, true);
    let eps = 1e-12 * svd.singular_values.max();
    svd.pseudo_inverse(eps.max(f64::MIN_POSITIVE))
        .map_or_else(|_| Vector3::zeros(), |p| p * r)
}

/// Overwrite the free entries of `f` with the minimiser of `sum w_i f_i^2 + sum q_j s_j^2`
/// subject to `B f + s = tau`, the fixed entries held: `f_F = W^-1 B_F^T (G + Q^-1)^+ r` with
/// `G = B_F W^-1 B_F^T` and `r = tau - B_fixed f_fixed`. `q_inv = 0` is the exact equality
/// `B f = tau` (least squares where it cannot hold). Returns the multiplier
/// `lambda = (G + Q^-1)^+ r` of `B f + s = tau` (so `f_F = W^-1 B_F^T lambda`).
pub fn min_norm(
    m: &LinearModel,
    free: &[bool; MAX_ACTUATORS],
    f: &mut ActuatorVector,
    tau: &Vector3<f64>,
    w: &ActuatorVector,
    q_inv: &Vector3<f64>,
) -> Vector3<f64> {
    let mut r = *tau;
    let mut g = Matrix3::from_diagonal(q_inv);
    for i in 0..m.len {
        let b = m.b.column(i);
        if free[i] {
            g += b * b.transpose() / w[i];
        } else {
            r -= b * f[i];
        }
    }
    let lambda = solve_psd3(&g, &r);
    for i in 0..m.len {
        if free[i] {
            f[i] = m.b.column(i).dot(&lambda) / w[i];
        }
    }
    lambda
}

/// The redistributed weighted pseudo-inverse (module docs): forces within `[lo, hi]`.
pub fn allocate(m: &LinearModel, tau: &Vector3<f64>, w: &ActuatorVector) -> ActuatorVector {
    let mut free = free_devices(m);
    let mut f = ActuatorVector::zeros();
    for i in 0..m.len {
        if !free[i] {
            f[i] = 0.0f64.clamp(m.lo[i], m.hi[i]);
        }
    }
    for _ in 0..=m.len {
        min_norm(m, &free, &mut f, tau, w, &Vector3::zeros());
        let mut clamped = false;
        for i in 0..m.len {
            if free[i] && (f[i] < m.lo[i] || f[i] > m.hi[i]) {
                f[i] = f[i].clamp(m.lo[i], m.hi[i]);
                free[i] = false;
                clamped = true;
            }
        }
        if !clamped || !free.iter().any(|v| *v) {
            break;
        }
    }
    f
}
