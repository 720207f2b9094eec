//! The MPC's prediction model: eqs. (4)-(5) ([`crate::plant::rates`], still water, `H = 0`)
//! over one sample `Ts` with the force held (zero-order hold), integrated by the crate's RK4
//! ([`Rk4`]) in `substeps` steps, and the exact derivatives of that discrete map.
//!
//! ```text
//! x_{k+1} = F(x_k, u_k),     A_k = dF/dx (x_k, u_k),     B_k = dF/du (x_k, u_k)
//! ```
//!
//! `A_k`, `B_k` come from integrating the variational equations `Phi' = A_c Phi` (`Phi(0) = I`),
//! `Gamma' = A_c Gamma + B_c` (`Gamma(0) = 0`) with `(A_c, B_c)` = [`crate::plant::rates_jacobian`],
//! together with the state, by the same RK4 stages: for an explicit Runge-Kutta method this is
//! the derivative of the numerical map itself, not an approximation of it.

use nalgebra::{Matrix6, Matrix6x3, SVector, Vector3, Vector6};

use crate::error::Result;
use crate::integrator::{Rk4, System};
use crate::plant::{rates, rates_jacobian};
use crate::vessel::Vessel;

/// Whether `A_k[(i, j)] = dF_i/dx_j` can be nonzero. The prediction model is still water with
/// `g(eta) = 0` (eq. (5) with `H = 0`), so by [`rates_jacobian`] the continuous `A_c` has zero
/// columns for `x`, `y` (nothing depends on the position), zeros in the rows of `nu'` under `eta`
/// (eq. (5) has no `eta`) and `psi' = r`. `Phi' = A_c Phi` from `Phi(0) = I` then keeps, at every
/// RK4 stage, columns 0 and 1 equal to `e_0`, `e_1`, rows 3-5 zero under `eta` and
/// `Phi[2][0..3] = [0, 0, 1]`: each of these entries is a sum of products with an exact zero
/// factor of `A_c` or of the previous stage (finite values), i.e. 0.0 bitwise whatever the state
/// and input. The other 23 entries (the `1`s of the diagonal included) are kept; `B_k` is full
/// (`Gamma` couples through `nu'`). The QP omits the zeros ([`super::qp::build`]); the test
/// `discrete_jacobians_have_the_structural_zeros` checks them.
pub const fn a_structural(i: usize, j: usize) -> bool {
    match j {
        0 | 1 => i == j,
        2 => i <= 2,
        _ => true,
    }
}

/// State, `Phi` (column-major) and `Gamma` (column-major): 6 + 36 + 18.
type Augmented = SVector<f64, 60>;

/// The plant and its variational equations under a held force.
struct Variational<'a> {
    vessel: &'a Vessel,
    u: Vector3<f64>,
}

impl System for Variational<'_> {
    type State = Augmented;

    fn deriv(&mut self, _t: f64, z: &Augmented, dz: &mut Augmented) -> Result<()> {
        let zs = z.as_slice();
        let x = Vector6::from_column_slice(&zs[0..6]);
        let (a, b) = rates_jacobian(self.vessel, &x);
        let dx = rates(self.vessel, &x, &self.u);
        let out = dz.as_mut_slice();
        out[0..6].copy_from_slice(dx.as_slice());
        // Phi' = A_c Phi: columns 0 and 1 of A_c are zero, so those of Phi' are (a_structural).
        out[6..18].fill(0.0);
        for c in 2..6 {
            let o = 6 + 6 * c;
            a_c_mul(&a, &zs[o..o + 6], &mut out[o..o + 6]);
        }
        // Gamma' = A_c Gamma + B_c, B_c = [0; M^-1].
        for c in 0..3 {
            let o = 42 + 6 * c;
            a_c_mul(&a, &zs[o..o + 6], &mut out[o..o + 6]);
            for i in 3..6 {
                out[o + i] += b[(i, c)];
            }
        }
        Ok(())
    }
}

/// `out = A_c v` on the structure of [`rates_jacobian`]'s `A_c = [[0, dJ/dpsi nu, J(psi)], [0, 0,
/// -M^-1 dn/dnu]]` (`J`'s third row and column `e_3`): 15 multiply-adds instead of 36 (the
/// products with its exact zeros left out; the linearisation's cost was a fifth of the QP build
/// and solve's besides clarabel).
fn a_c_mul(a: &Matrix6<f64>, v: &[f64], out: &mut [f64]) {
    out[0] = a[(0, 2)] * v[2] + a[(0, 3)] * v[3] + a[(0, 4)] * v[4];
    out[1] = a[(1, 2)] * v[2] + a[(1, 3)] * v[3] + a[(1, 4)] * v[4];
    out[2] = v[5];
    for i in 3..6 {
        out[i] = a[(i, 3)] * v[3] + a[(i, 4)] * v[4] + a[(i, 5)] * v[5];
    }
}

/// One sample of the discrete model: `F(x, u)`, `dF/dx`, `dF/du`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiscreteStep {
    /// `F(x, u)`: the state one sample later.
    pub next: Vector6<f64>,
    /// `A = dF/dx`.
    pub a: Matrix6<f64>,
    /// `B = dF/du`.
    pub b: Matrix6x3<f64>,
}

/// `F(x, u)` and its Jacobians over `ts` seconds in `substeps` RK4 steps, `u` held.
pub fn discrete_step(
    vessel: &Vessel,
    x: &Vector6<f64>,
    u: &Vector3<f64>,
    ts: f64,
    substeps: usize,
) -> Result<DiscreteStep> {
    let mut z = Augmented::zeros();
    z.as_mut_slice()[0..6].copy_from_slice(x.as_slice());
    for i in 0..6 {
        z[6 + 7 * i] = 1.0; // Phi(0) = I
    }
    let mut sys = Variational { vessel, u: *u };
    let mut rk4 = Rk4::new();
    let n = substeps.max(1);
    let h = ts / n as f64;
    for i in 0..n {
        rk4.step(&mut sys, i as f64 * h, h, &mut z)?;
    }
    Ok(DiscreteStep {
        next: Vector6::from_column_slice(&z.as_slice()[0..6]),
        a: Matrix6::from_column_slice(&z.as_slice()[6..42]),
        b: Matrix6x3::from_column_slice(&z.as_slice()[42..60]),
    })
}
