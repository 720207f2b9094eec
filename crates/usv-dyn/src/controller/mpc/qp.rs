//! The QP of one MPC sample, in the deviations from the nominal trajectory
//! `(x_bar_k, u_bar_k)` of the [`Linearisation`], built for `clarabel`
//! (`min 1/2 z^T P z + q^T z` s.t. `A z + s = b`, `s` in the cones: zero cone for the dynamics,
//! nonnegative cone for the inequalities), and its solution.
//!
//! Decision vector, stage by stage (`k = 0 .. N-1`):
//! `[du_k (3), dx_{k+1} (6), s1_{k+1} (3), s2_{k+1} (3, only with the b2 constraint)]`.
//!
//! ```text
//! cost   sum_{k=1..N} (dx_k + e_k)^T W_k (dx_k + e_k) + sum_{k=0..N-1} (du_k + f_k)^T R (du_k + f_k)
//!        + sum (rho1 s + rho2 s^2)                       W_k = Q (k < N), P_N (k = N)
//! dyn    dx_{k+1} = A_k dx_k + B_k du_k + d_k            dx_0 given (0 along the prediction)
//! box    lo <= u_bar_k + du_k <= hi                      (per axis; no row for an infinite limit)
//! rate   |u_k - u_{k-1}| <= rate_max Ts                  (u_{-1}: the force held now)
//! soft   |z1_k,i| <= b1_i + s1_k,i,  |z2_k,i| <= b2_i + s2_k,i,  s >= 0
//! ```
//!
//! with `e_k = x_bar_k - r_k` (heading wrapped), `z1 = eta - x_d`, `z2 = nu - nu_d`,
//! `f_k = u_bar_k - u_ref_k` (`u_ref` the feed-forward of the reference).
//!
//! The slack variables of the decision vector are `s / sigma`, `sigma = 1 / sqrt(rho2)`
//! ([`QpTerms::slack_unit`]): the same QP in other units (its optimum maps to the same `s`), in
//! which the slack's quadratic weight is 1 instead of `rho2` (1e4 in the paper's options).
//! clarabel's interior-point method is not scale invariant: in these units it needs 10.2
//! iterations per QP of the paper run instead of 12.8 (BENCHMARKS.md, "MPC: a leaner QP").

use clarabel::algebra::CscMatrix;
use clarabel::solver::{SolverStatus, SupportedConeT};
use nalgebra::{Matrix3, Matrix6, Vector3};

use super::linearise::a_structural;
use super::Linearisation;

/// Where each block of the decision vector sits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    /// Horizon `N`.
    pub horizon: usize,
    /// Whether the `b2` slacks are present.
    pub soft_b2: bool,
}

impl Layout {
    /// Variables per stage.
    pub fn per_stage(&self) -> usize {
        if self.soft_b2 {
            15
        } else {
            12
        }
    }
    /// Number of variables.
    pub fn len(&self) -> usize {
        self.horizon * self.per_stage()
    }
    /// `true` for a zero horizon (never built: the options require `N >= 1`).
    pub fn is_empty(&self) -> bool {
        self.horizon == 0
    }
    /// Index of `du_k[0]`, `k = 0..N-1`.
    pub fn du(&self, k: usize) -> usize {
        k * self.per_stage()
    }
    /// Index of `dx_k[0]`, `k = 1..N`.
    pub fn dx(&self, k: usize) -> usize {
        (k - 1) * self.per_stage() + 3
    }
    /// Index of `s1_k[0]`, `k = 1..N` (in units of [`QpTerms::slack_unit`]).
    pub fn s1(&self, k: usize) -> usize {
        (k - 1) * self.per_stage() + 9
    }
    /// Index of `s2_k[0]`, `k = 1..N` (only with [`Layout::soft_b2`]; units as `s1`).
    pub fn s2(&self, k: usize) -> usize {
        (k - 1) * self.per_stage() + 12
    }
}

/// The weights and limits the QP needs besides the linearisation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QpTerms {
    /// Stage state weight `Q` (diagonal).
    pub q: Matrix6<f64>,
    /// Terminal weight `P_N`.
    pub p_n: Matrix6<f64>,
    /// Input weight `R` (diagonal).
    pub r: Matrix3<f64>,
    /// Lower input limits (`-inf`: none).
    pub lo: Vector3<f64>,
    /// Upper input limits (`inf`: none).
    pub hi: Vector3<f64>,
    /// Largest `|u_k - u_{k-1}|` (`inf`: none), i.e. `rate_max Ts`.
    pub du_max: Vector3<f64>,
    /// The force held now (`u_{-1}`); `None`: no rate row at `k = 0` (the first sample).
    pub u_prev: Option<Vector3<f64>>,
    /// `b1`.
    pub b1: Vector3<f64>,
    /// `b2`, if constrained.
    pub b2: Option<Vector3<f64>>,
    /// Linear slack weight `rho1`.
    pub rho1: f64,
    /// Quadratic slack weight `rho2`.
    pub rho2: f64,
}

impl QpTerms {
    /// `sigma = 1 / sqrt(rho2)`: the QP's slack variables are `s / sigma` (module docs).
    pub fn slack_unit(&self) -> f64 {
        1.0 / self.rho2.sqrt()
    }
}

/// The data of one QP in clarabel's form.
#[derive(Debug, Clone)]
pub struct Qp {
    /// Where the blocks sit.
    pub layout: Layout,
    /// `P` (upper triangle).
    pub p: CscMatrix<f64>,
    /// `q`.
    pub q: Vec<f64>,
    /// `A`.
    pub a: CscMatrix<f64>,
    /// `b`.
    pub b: Vec<f64>,
    /// The cones, in row order: equalities first, then the inequalities.
    pub cones: Vec<SupportedConeT<f64>>,
}

/// Triplets of a sparse matrix under construction.
#[derive(Default)]
struct Triplets {
    i: Vec<usize>,
    j: Vec<usize>,
    v: Vec<f64>,
}

impl Triplets {
    fn push(&mut self, i: usize, j: usize, v: f64) {
        self.i.push(i);
        self.j.push(j);
        self.v.push(v);
    }
    /// The CSC matrix, by a counting sort on the column (linear in the entries): [`build`] pushes
    /// each column's entries in increasing row order, so the sort is stable and leaves the rows
    /// of every column sorted. Should a column ever get a repeated or unsorted row, the general
    /// (sorting, summing) constructor is used instead.
    fn into_csc(self, m: usize, n: usize) -> CscMatrix<f64> {
        let mut colptr = vec![0usize; n + 1];
        for &j in &self.j {
            colptr[j + 1] += 1;
        }
        for j in 0..n {
            colptr[j + 1] += colptr[j];
        }
        let mut next = colptr.clone();
        let nnz = self.v.len();
        let mut rowval = vec![0usize; nnz];
        let mut nzval = vec![0.0; nnz];
        for t in 0..nnz {
            let pos = &mut next[self.j[t]];
            rowval[*pos] = self.i[t];
            nzval[*pos] = self.v[t];
            *pos += 1;
        }
        let sorted = (0..n).all(|j| rowval[colptr[j]..colptr[j + 1]].windows(2).all(|w| w[0] < w[1]));
        if sorted {
            CscMatrix::new(m, n, colptr, rowval, nzval)
        } else {
            CscMatrix::new_from_triplets(m, n, self.i, self.j, self.v)
        }
    }
}

/// Build the QP of [`Linearisation`] `lin` with `terms`. Every structural entry is stored
/// (zeros included), so the sparsity depends only on the layout, on which limits are finite and
/// on the zeros of the stage weight `Q` (fixed for a law): the stage blocks of `P` hold the
/// diagonal and the nonzeros of `Q` (diagonal in [`super::MpcOptions`]: 6 entries instead of the
/// 21 of a full block, which is what `P` costs clarabel in every interior-point iteration), the
/// terminal block all 21 entries of the upper triangle of `P_N`; the dynamics rows hold the 23
/// entries of `A_k` that are not zero by construction ([`a_structural`]) and all of `B_k`.
pub fn build(lin: &Linearisation, terms: &QpTerms) -> Qp {
    let n = lin.a.len();
    let layout = Layout {
        horizon: n,
        soft_b2: terms.b2.is_some(),
    };
    let nv = layout.len();
    let mut p = Triplets::default();
    let mut q = vec![0.0; nv];
    // Cost: states.
    for k in 1..=n {
        let w = if k == n { &terms.p_n } else { &terms.q };
        let e = lin.x_nom[k] - lin.x_ref[k];
        let we = w * e;
        let c = layout.dx(k);
        for jj in 0..6 {
            for ii in 0..=jj {
                if k == n || ii == jj || w[(ii, jj)] != 0.0 {
                    p.push(c + ii, c + jj, 2.0 * w[(ii, jj)]);
                }
            }
            q[c + jj] += 2.0 * we[jj];
        }
    }
    // Cost: inputs.
    for k in 0..n {
        let f = lin.u_nom[k] - lin.u_ref[k];
        let c = layout.du(k);
        for ii in 0..3 {
            p.push(c + ii, c + ii, 2.0 * terms.r[(ii, ii)]);
            q[c + ii] += 2.0 * terms.r[(ii, ii)] * f[ii];
        }
    }
    // Cost: slacks, rho1 s + rho2 s^2 with s = sigma s'.
    let sigma = terms.slack_unit();
    for k in 1..=n {
        let mut blocks = vec![layout.s1(k)];
        if layout.soft_b2 {
            blocks.push(layout.s2(k));
        }
        for c in blocks {
            for ii in 0..3 {
                p.push(c + ii, c + ii, 2.0 * terms.rho2 * sigma * sigma);
                q[c + ii] += terms.rho1 * sigma;
            }
        }
    }

    let mut a = Triplets::default();
    let mut b = Vec::new();
    let mut row = 0;
    // Dynamics: dx_{k+1} - A_k dx_k - B_k du_k = d_k (+ A_0 dx_0 at k = 0).
    for k in 0..n {
        let rhs = if k == 0 {
            lin.d[0] + lin.a[0] * lin.dx0
        } else {
            lin.d[k]
        };
        for ii in 0..6 {
            a.push(row + ii, layout.dx(k + 1) + ii, 1.0);
            if k > 0 {
                // Only the entries of A_k that can be nonzero (13 of 36 are zero by construction).
                for jj in (0..6).filter(|&jj| a_structural(ii, jj)) {
                    a.push(row + ii, layout.dx(k) + jj, -lin.a[k][(ii, jj)]);
                }
            }
            for jj in 0..3 {
                a.push(row + ii, layout.du(k) + jj, -lin.b[k][(ii, jj)]);
            }
            b.push(rhs[ii]);
        }
        row += 6;
    }
    let n_eq = row;
    // Input box.
    for k in 0..n {
        for ii in 0..3 {
            let c = layout.du(k) + ii;
            if terms.hi[ii].is_finite() {
                a.push(row, c, 1.0);
                b.push(terms.hi[ii] - lin.u_nom[k][ii]);
                row += 1;
            }
            if terms.lo[ii].is_finite() {
                a.push(row, c, -1.0);
                b.push(lin.u_nom[k][ii] - terms.lo[ii]);
                row += 1;
            }
        }
    }
    // Rate limits: u_k - u_{k-1} = (u_bar_k + du_k) - (u_bar_{k-1} + du_{k-1}).
    for k in 0..n {
        for ii in 0..3 {
            let lim = terms.du_max[ii];
            if !lim.is_finite() {
                continue;
            }
            let c = layout.du(k) + ii;
            let (prev_nom, prev_col) = if k == 0 {
                (terms.u_prev.map(|u| u[ii]), None)
            } else {
                (Some(lin.u_nom[k - 1][ii]), Some(layout.du(k - 1) + ii))
            };
            // No force held yet: the k = 0 row is present (fixed sparsity) but never binds.
            let (gap, lim) = match prev_nom {
                Some(pn) => (lin.u_nom[k][ii] - pn, lim),
                None => (0.0, f64::MAX.sqrt()),
            };
            for sign in [1.0, -1.0] {
                a.push(row, c, sign);
                if let Some(pc) = prev_col {
                    a.push(row, pc, -sign);
                }
                b.push(lim - sign * gap);
                row += 1;
            }
        }
    }
    // Soft state constraints: +-(e_k,i + dx_k,i) - sigma s'_k,i <= b_i, -s'_k,i <= 0.
    for k in 1..=n {
        let e = lin.x_nom[k] - lin.x_ref[k];
        let mut groups = vec![(0usize, layout.s1(k), terms.b1)];
        if let Some(b2) = terms.b2 {
            groups.push((3, layout.s2(k), b2));
        }
        for (off, sc, bound) in groups {
            for ii in 0..3 {
                for sign in [1.0, -1.0] {
                    a.push(row, layout.dx(k) + off + ii, sign);
                    a.push(row, sc + ii, -sigma);
                    b.push(bound[ii] - sign * e[off + ii]);
                    row += 1;
                }
                a.push(row, sc + ii, -1.0); // s >= 0
                b.push(0.0);
                row += 1;
            }
        }
    }
    let cones = vec![
        SupportedConeT::ZeroConeT(n_eq),
        SupportedConeT::NonnegativeConeT(row - n_eq),
    ];
    Qp {
        layout,
        p: p.into_csc(nv, nv),
        q,
        a: a.into_csc(row, nv),
        b,
        cones,
    }
}

/// What clarabel returned.
#[derive(Debug, Clone, PartialEq)]
pub struct QpSolution {
    /// Primal solution `z`.
    pub x: Vec<f64>,
    /// Dual variables (one per row of `A`).
    pub z: Vec<f64>,
    /// Slacks `s = b - A z` in the cones.
    pub s: Vec<f64>,
    /// The solver's status.
    pub status: SolverStatus,
    /// Interior-point iterations.
    pub iterations: u32,
}

/// Solve `qp` with a new clarabel solver ([`super::workspace::settings`]: no presolve, so that
/// no row is dropped; the choices of `s`). The law keeps one solver instead
/// ([`super::workspace::Workspace`]).
pub fn solve(qp: &Qp, s: &super::workspace::SolverSettings) -> QpSolution {
    super::workspace::Workspace::default().solve(qp, s, super::workspace::Reuse::Fresh)
}
