//! The constrained allocator: a convex QP solved by `clarabel` (interior point, pure Rust).
//!
//! On the linear model `tau = B f`, `lo <= f <= hi` (magnitude and rate limits, [`super::LinearModel`]):
//!
//! ```text
//! stage 1:  min 1/2 f^T W f                      s.t. B f = tau,          lo <= f <= hi
//! stage 2:  min 1/2 f^T W f + 1/2 s^T Q s        s.t. B f + s = tau,      lo <= f <= hi
//! ```
//!
//! Stage 1 is tried first; when `tau` is not attainable (stage 1 infeasible) stage 2 trades the
//! deficit `s` (weighted per axis by `Q`) against effort. The interior-point answer is then
//! polished: the devices at a bound (within `1e-7` of the interval) are fixed there and the rest
//! solved in closed form on that active set ([`super::pinv::min_norm`]), so an attainable command
//! is met to rounding, not to the solver's tolerance. The polish is a primal active-set
//! iteration started from the interior-point guess (a force leaving its bounds is fixed there, a
//! fixed force whose multiplier has the wrong sign is freed), kept only when it ends primal and
//! dual feasible.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::Vector3;

use super::pinv::{free_devices, min_norm};
use super::{ActuatorVector, LinearModel, MAX_ACTUATORS};

/// What the QP allocator found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QpSolution {
    /// The virtual forces.
    pub f: ActuatorVector,
    /// Stage 1 was feasible: `B f = tau` (to rounding after the polish).
    pub attainable: bool,
    /// The interior-point solver failed in both stages (then `f` is the pseudo-inverse's).
    pub failed: bool,
    /// Answered by the warm start (no interior-point solve; see [`allocate`]).
    pub warm: bool,
}

/// A sparse matrix from dense rows.
fn csc(rows: &[Vec<f64>], n: usize) -> CscMatrix<f64> {
    let (mut ii, mut jj, mut vv) = (Vec::new(), Vec::new(), Vec::new());
    for (i, row) in rows.iter().enumerate() {
        for (j, v) in row.iter().enumerate() {
            if *v != 0.0 {
                ii.push(i);
                jj.push(j);
                vv.push(*v);
            }
        }
    }
    CscMatrix::new_from_triplets(rows.len(), n, ii, jj, vv)
}

/// One interior-point solve over the free forces (`slack`: stage 2). `None` if not solved.
fn solve_stage(
    m: &LinearModel,
    idx: &[usize],
    r: &Vector3<f64>,
    w: &ActuatorVector,
    q: &Vector3<f64>,
    slack: bool,
) -> Option<Vec<f64>> {
    let nf = idx.len();
    let n = nf + if slack { 3 } else { 0 };
    let mut p_diag: Vec<f64> = idx.iter().map(|&i| w[i]).collect();
    if slack {
        p_diag.extend(q.iter());
    }
    let p_rows: Vec<Vec<f64>> = (0..n)
        .map(|i| (0..n).map(|j| if i == j { p_diag[i] } else { 0.0 }).collect())
        .collect();
    let mut a_rows: Vec<Vec<f64>> = Vec::with_capacity(3 + 2 * nf);
    let mut b: Vec<f64> = Vec::with_capacity(3 + 2 * nf);
    for k in 0..3 {
        let mut row: Vec<f64> = idx.iter().map(|&i| m.b[(k, i)]).collect();
        if slack {
            row.extend((0..3).map(|j| if j == k { 1.0 } else { 0.0 }));
        }
        a_rows.push(row);
        b.push(r[k]);
    }
    for (c, &i) in idx.iter().enumerate() {
        let mut up = vec![0.0; n];
        up[c] = 1.0;
        a_rows.push(up);
        b.push(m.hi[i]);
        let mut down = vec![0.0; n];
        down[c] = -1.0;
        a_rows.push(down);
        b.push(-m.lo[i]);
    }
    let p = csc(&p_rows, n);
    let a = csc(&a_rows, n);
    let cones = [SupportedConeT::ZeroConeT(3), SupportedConeT::NonnegativeConeT(2 * nf)];
    let settings = DefaultSettingsBuilder::default().verbose(false).build().ok()?;
    let mut solver = DefaultSolver::new(&p, &vec![0.0; n], &a, &b, &cones, settings).ok()?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => Some(solver.solution.x[..nf].to_vec()),
        _ => None,
    }
}

/// Allocate `tau` on `m` with device weights `w` (> 0) and axis weights `q` (> 0) of the
/// deficit (module docs).
///
/// `warm`: a previous solution (of the last pass or control period). The active-set iteration
/// is run from it on stage 1 first; when it ends primal and dual feasible with `B f = tau`, that
/// is the unique optimum of stage 1 (the problem is strictly convex: `W > 0`), the answer
/// clarabel would give up to its tolerance, and no interior-point solve is made. Otherwise (the
/// warm start fails, or `tau` is out of reach) clarabel solves cold as above.
pub fn allocate(
    m: &LinearModel,
    tau: &Vector3<f64>,
    w: &ActuatorVector,
    q: &Vector3<f64>,
    warm: Option<&ActuatorVector>,
) -> QpSolution {
    let free = free_devices(m);
    let mut f = ActuatorVector::zeros();
    let mut r = *tau;
    let mut idx = Vec::with_capacity(MAX_ACTUATORS);
    for i in 0..m.len {
        if free[i] {
            idx.push(i);
        } else {
            f[i] = 0.0f64.clamp(m.lo[i], m.hi[i]);
            r -= m.b.column(i) * f[i];
        }
    }
    if idx.is_empty() {
        let attained = m.b * f;
        return QpSolution {
            f,
            attainable: (attained - tau).amax() <= 1e-12 * (1.0 + tau.amax()),
            failed: false,
            warm: false,
        };
    }
    if let Some(g) = warm {
        let mut f1 = f;
        for &i in &idx {
            f1[i] = g[i].clamp(m.lo[i], m.hi[i]);
        }
        if polish(m, &idx, &mut f1, tau, w, &Vector3::zeros()) && (m.b * f1 - tau).amax() <= 1e-10 * (1.0 + tau.amax())
        {
            return QpSolution {
                f: f1,
                attainable: true,
                failed: false,
                warm: true,
            };
        }
    }
    let (x, attainable, q_inv) = if let Some(x) = solve_stage(m, &idx, &r, w, q, false) {
        (x, true, Vector3::zeros())
    } else if let Some(x) = solve_stage(m, &idx, &r, w, q, true) {
        (x, false, q.map(|v| 1.0 / v))
    } else {
        return QpSolution {
            f: super::pinv::allocate(m, tau, w),
            attainable: false,
            failed: true,
            warm: false,
        };
    };
    for (c, &i) in idx.iter().enumerate() {
        f[i] = x[c].clamp(m.lo[i], m.hi[i]);
    }
    polish(m, &idx, &mut f, tau, w, &q_inv);
    QpSolution {
        f,
        attainable,
        failed: false,
        warm: false,
    }
}

/// Refine `f` to the exact optimum on its active set (module docs); `f` is unchanged unless the
/// iteration ends with every force within its bounds and every multiplier of the right sign
/// (then `true`).
fn polish(
    m: &LinearModel,
    idx: &[usize],
    f: &mut ActuatorVector,
    tau: &Vector3<f64>,
    w: &ActuatorVector,
    q_inv: &Vector3<f64>,
) -> bool {
    // -1: at lo, +1: at hi, 0: free; devices outside `idx` stay fixed where they are.
    let mut at = [0i8; MAX_ACTUATORS];
    let mut free = [false; MAX_ACTUATORS];
    for &i in idx {
        let tol = 1e-4 * (m.hi[i] - m.lo[i]);
        if f[i] - m.lo[i] <= tol {
            at[i] = -1;
        } else if m.hi[i] - f[i] <= tol {
            at[i] = 1;
        } else {
            free[i] = true;
        }
    }
    let mut g = *f;
    for _ in 0..3 * MAX_ACTUATORS {
        for &i in idx {
            match at[i] {
                -1 => g[i] = m.lo[i],
                1 => g[i] = m.hi[i],
                _ => {}
            }
        }
        let lambda = min_norm(m, &free, &mut g, tau, w, q_inv);
        // Primal: fix the worst violator at its bound.
        let mut worst: Option<(usize, f64)> = None;
        for &i in idx {
            if free[i] {
                let v = (m.lo[i] - g[i]).max(g[i] - m.hi[i]) / (m.hi[i] - m.lo[i]);
                if v > 1e-12 && worst.is_none_or(|(_, w0)| v > w0) {
                    worst = Some((i, v));
                }
            }
        }
        if let Some((i, _)) = worst {
            free[i] = false;
            at[i] = if g[i] < m.lo[i] { -1 } else { 1 };
            continue;
        }
        // Dual: the gradient W f - B^T lambda must push against the bound a force sits at.
        let mut worst: Option<(usize, f64)> = None;
        for &i in idx {
            if !free[i] {
                let grad = w[i] * g[i] - m.b.column(i).dot(&lambda);
                let scale = 1.0 + (w[i] * g[i]).abs() + m.b.column(i).abs().dot(&lambda.abs());
                // At lo the gradient must be >= 0, at hi <= 0: `at * grad > 0` is a wrong sign.
                let wrong = f64::from(at[i]) * grad / scale;
                if wrong > 1e-9 && worst.is_none_or(|(_, w0)| wrong > w0) {
                    worst = Some((i, wrong));
                }
            }
        }
        match worst {
            Some((i, _)) => {
                free[i] = true;
                at[i] = 0;
            }
            None => {
                for &i in idx {
                    f[i] = g[i].clamp(m.lo[i], m.hi[i]);
                }
                return true;
            }
        }
    }
    false
}
