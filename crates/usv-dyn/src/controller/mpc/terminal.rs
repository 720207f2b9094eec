//! The terminal weight `P_N`: the stabilising solution of the discrete algebraic Riccati
//! equation of the last linearisation `(A_{N-1}, B_{N-1})`,
//!
//! ```text
//! P = Q + A^T P A - A^T P B (R + B^T P B)^-1 B^T P A,
//! ```
//!
//! by the structure-preserving doubling algorithm (Chu, Fan, Lin, Wang 2004): quadratic
//! convergence, a few 6x6 inverses, no eigen-decomposition.

use nalgebra::{Matrix3, Matrix6, Matrix6x3};

/// Largest number of doubling steps.
pub const MAX_DOUBLING_STEPS: usize = 60;

/// `P` of the DARE, and whether the doubling converged (relative change below `1e-12`
/// within [`MAX_DOUBLING_STEPS`]). `None` when a step is singular or not finite (e.g. `(A, B)`
/// not stabilisable).
pub fn dare(a: &Matrix6<f64>, b: &Matrix6x3<f64>, q: &Matrix6<f64>, r: &Matrix3<f64>) -> Option<(Matrix6<f64>, bool)> {
    let r_inv = r.try_inverse()?;
    let mut ak = *a;
    let mut gk = b * r_inv * b.transpose();
    let mut hk = *q;
    let id = Matrix6::identity();
    for _ in 0..MAX_DOUBLING_STEPS {
        let w = (id + gk * hk).try_inverse()?;
        let a_next = ak * w * ak;
        let g_next = gk + ak * w * gk * ak.transpose();
        let h_next = hk + ak.transpose() * hk * w * ak;
        let change = (h_next - hk).norm();
        let scale = h_next.norm();
        ak = a_next;
        gk = 0.5 * (g_next + g_next.transpose());
        hk = 0.5 * (h_next + h_next.transpose());
        if !hk.iter().all(|v| v.is_finite()) {
            return None;
        }
        if change <= 1e-12 * scale {
            return Some((hk, true));
        }
    }
    Some((hk, false))
}
