//! One clarabel solver kept from sample to sample: the QP of every sample has the same sparsity
//! ([`super::qp::build`] stores every structural entry, zeros included), so the solver built at
//! the first sample (its KKT matrix, the symbolic LDL factorisation with its AMD ordering, the
//! equilibration) is reused and only its data are overwritten in place (`update_P`, `update_q`,
//! `update_A`, `update_b`, clarabel's data-updating methods; they need presolve off and no
//! dropped zeros, both set in [`settings`]).
//!
//! What reuse changes: clarabel applies the equilibration (Ruiz scaling) computed from the data
//! it was built with to the new data, instead of recomputing it. The QP solved is the same; the
//! iterates, and so the solution within the solver's tolerance, differ from a fresh solver's
//! (BENCHMARKS.md, "MPC beside the BLF law": the closed loop agrees to about 1e-9).
//! [`Reuse::Fresh`] builds a new solver for every QP, as before.

use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};

use super::qp::{Qp, QpSolution};

/// Whether the solver is kept across QPs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum Reuse {
    /// One solver, its data updated in place while the sparsity stays the same (a new one
    /// when it changes). Default.
    #[default]
    Update,
    /// A new solver for every QP (setup and symbolic factorisation every time).
    Fresh,
}

/// The clarabel settings the law chooses ([`super::MpcOptions`]: `tol`, `max_iter`, `refine`,
/// `equilibrate`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolverSettings {
    /// Tolerance on the duality gap (absolute and relative) and on feasibility.
    pub tol: f64,
    /// Interior-point iteration limit.
    pub max_iter: u32,
    /// Iterative refinement of the KKT solves.
    pub refine: bool,
    /// Ruiz equilibration of the data (computed once, from the QP the solver is built with).
    pub equilibrate: bool,
}

/// Clarabel's settings for the MPC's QPs: no presolve (no row is dropped, and data updates
/// stay allowed), the choices of `s`, and interior-point steps to 0.998 of the way to the cone's
/// boundary instead of clarabel's 0.99 ([`MAX_STEP_FRACTION`]); the rest is clarabel's default.
pub fn settings(s: &SolverSettings) -> DefaultSettings<f64> {
    DefaultSettings {
        verbose: false,
        max_step_fraction: MAX_STEP_FRACTION,
        presolve_enable: false,
        input_sparse_dropzeros: false,
        max_iter: s.max_iter,
        tol_gap_abs: s.tol,
        tol_gap_rel: s.tol,
        tol_feas: s.tol,
        iterative_refinement_enable: s.refine,
        equilibrate_enable: s.equilibrate,
        ..DefaultSettings::default()
    }
}

/// The fraction of the step to the cone's boundary an interior-point iteration takes (clarabel's
/// `max_step_fraction`, default 0.99). The stopping tolerances are unchanged, so the answer is
/// as accurate; the longer steps save iterations: per QP 10.4 -> 9.7 on the 40-s paper run,
/// 9.0 -> 7.0 on the waypoint survey (0.995: 10.1, 8.0; 0.999: 9.5, 7.0; BENCHMARKS.md, "MPC: a
/// leaner QP").
pub const MAX_STEP_FRACTION: f64 = 0.998;

/// A kept solver and the structure it was built for.
struct Kept {
    solver: DefaultSolver<f64>,
    p_colptr: Vec<usize>,
    p_rowval: Vec<usize>,
    a_colptr: Vec<usize>,
    a_rowval: Vec<usize>,
    cones: Vec<SupportedConeT<f64>>,
    settings: SolverSettings,
}

impl Kept {
    fn fits(&self, qp: &Qp, settings: &SolverSettings) -> bool {
        self.settings == *settings
            && self.p_colptr == qp.p.colptr
            && self.p_rowval == qp.p.rowval
            && self.a_colptr == qp.a.colptr
            && self.a_rowval == qp.a.rowval
            && self.cones == qp.cones
    }
}

/// The solver cache of one MPC law (empty until the first QP).
#[derive(Default)]
pub struct Workspace {
    kept: Option<Kept>,
    /// Solvers built so far (a new one when the structure or the settings change).
    pub builds: u64,
}

impl std::fmt::Debug for Workspace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Workspace")
            .field("kept", &self.kept.is_some())
            .field("builds", &self.builds)
            .finish()
    }
}

impl Clone for Workspace {
    /// A clone starts empty (a clarabel solver is not `Clone`); it builds its own at its first QP.
    fn clone(&self) -> Self {
        Workspace::default()
    }
}

impl Workspace {
    /// Solve `qp` with the settings `s`, reusing the kept solver when `reuse` is
    /// [`Reuse::Update`] and the structure and settings are the same.
    pub fn solve(&mut self, qp: &Qp, s: &SolverSettings, reuse: Reuse) -> QpSolution {
        let updated = match (&mut self.kept, reuse) {
            (Some(k), Reuse::Update) if k.fits(qp, s) => {
                let s = &mut k.solver;
                s.update_P(&qp.p.nzval).is_ok()
                    && s.update_q(&qp.q).is_ok()
                    && s.update_A(&qp.a.nzval).is_ok()
                    && s.update_b(&qp.b).is_ok()
            }
            _ => false,
        };
        if !updated {
            self.kept = None;
            match DefaultSolver::new(&qp.p, &qp.q, &qp.a, &qp.b, &qp.cones, settings(s)) {
                Ok(solver) => {
                    self.builds += 1;
                    self.kept = Some(Kept {
                        solver,
                        p_colptr: qp.p.colptr.clone(),
                        p_rowval: qp.p.rowval.clone(),
                        a_colptr: qp.a.colptr.clone(),
                        a_rowval: qp.a.rowval.clone(),
                        cones: qp.cones.clone(),
                        settings: *s,
                    });
                }
                // A malformed problem is a bug of `build`; reported as a failed solve, never a
                // panic.
                Err(_) => return failed(),
            }
        }
        let Some(k) = self.kept.as_mut() else {
            return failed();
        };
        k.solver.solve();
        let sol = &k.solver.solution;
        let out = QpSolution {
            x: sol.x.clone(),
            z: sol.z.clone(),
            s: sol.s.clone(),
            status: sol.status,
            iterations: sol.iterations,
        };
        if reuse == Reuse::Fresh {
            self.kept = None;
        }
        out
    }
}

/// The answer for a QP clarabel refused to set up.
fn failed() -> QpSolution {
    QpSolution {
        x: Vec::new(),
        z: Vec::new(),
        s: Vec::new(),
        status: SolverStatus::NumericalError,
        iterations: 0,
    }
}
