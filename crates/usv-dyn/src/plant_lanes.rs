//! RK4 steps of `N` plants side by side, one per SIMD lane: what [`crate::plant_batch`] uses for
//! groups of `N` vessels on AVX2 (4) and AVX-512 (8) CPUs, and what [`crate::task_batch`] uses
//! for the substeps of a decision period (the group stays in lanes from one substep to the next
//! and is written back once). Each lane computes exactly what [`Plant::step`] computes (the
//! same generic eqs. (4)-(5), [`rates_still_water`], the same saturation, `J(psi)`, RK4 order and
//! time grid), so a vessel's steps are the same bits in a lane as alone. A group that the lanes
//! do not cover (a current, mixed Coriolis forms) is left untouched, and a run of substeps stops
//! before a refused time step or a state that would stop being finite: the caller steps the
//! rest of each plant one by one, which gives each its own result or error.
//!
//! The step is inlined into the instruction-set entry points (`#[inline(always)]`) in optimised
//! builds only: forced inlining at the test profile's `opt-level = 1` made one entry point take
//! 20-26 s of LLVM time per disturbance type (loop passes over the unrolled lane loops).

use nalgebra::{Vector3, Vector6};

use crate::disturbance::Disturbance;
use crate::plant::{next_grid, rates_still_water, Plant, MAX_T};
use crate::real::{Isa, Lane, Lanes, Real, SameBits, V3};
use crate::saturation::saturate;
use crate::vessel::{CoriolisForm, Rot, VesselCoeffs};

/// `[eta, nu]` of a lane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct X<T> {
    /// Position and heading.
    pub(crate) eta: V3<T>,
    /// Body-frame velocities.
    pub(crate) nu: V3<T>,
}

crate::lane_struct!(X { eta, nu });

impl<T: Real> X<T> {
    /// `self + a x` ([`crate::integrator::OdeState::axpy`] on `Vector6`, in its order).
    #[cfg_attr(not(debug_assertions), inline(always))]
    fn axpy(&self, a: T, x: &Self) -> Self {
        let (s, v) = (self.eta, x.eta);
        let eta = V3::new(s[0] + a * v[0], s[1] + a * v[1], s[2] + a * v[2]);
        let (s, v) = (self.nu, x.nu);
        let nu = V3::new(s[0] + a * v[0], s[1] + a * v[1], s[2] + a * v[2]);
        X { eta, nu }
    }
}

/// Which vessels end a run of substeps early ([`step_group`]): a run stops right after a
/// substep in which a `watched[i]` vessel has some `|nu_j| > limit_j` (the task batch's
/// `nu_limit`, checked after every substep).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Watch<'a> {
    /// One flag per plant.
    pub(crate) watched: &'a [bool],
    /// `nu_limit`.
    pub(crate) limit: Vector3<f64>,
}

/// Step `plants[i]` up to `substeps` times by `dt` under `taus[i]`, held over them
/// (`plants.len() == taus.len() == N`; `taus` finite and `dt > 0`, as the callers check first),
/// the group kept in lanes from one substep to the next and committed once. Returns how many
/// substeps every plant of the group took: fewer than `substeps` when the next one needs the
/// one-by-one path (a step off the time grid's range, or a state that would stop being finite:
/// the plants stay after the last good substep), or, with `watch`, right after a substep that
/// left a watched vessel past its limit; 0, every plant unchanged, for a group the lanes do not
/// cover (a current, mixed Coriolis forms).
#[cfg_attr(not(debug_assertions), inline(always))]
pub(crate) fn step_group<const N: usize, I: Isa, D: Disturbance>(
    plants: &mut [Plant<D>],
    taus: &[Vector3<f64>],
    dt: f64,
    substeps: u64,
    watch: Option<Watch<'_>>,
) -> u64 {
    debug_assert!(plants.len() == N && taus.len() == N);
    if substeps == 0 {
        return 0;
    }
    let form = plants[0].model().vessel.coriolis_form();
    let mut clock = [(0.0, 0.0, 0u64, 0.0); N];
    let mut x = X::<Lanes<N, I>>::splat_from(&X {
        eta: V3::zeros(),
        nu: V3::zeros(),
    });
    // One vessel for the group (the usual case: a batch of one scenario) is splatted rather than
    // gathered lane by lane (the same bits: `SameBits`, not `==`, which has 0.0 == -0.0).
    let first = *plants[0].model().vessel.coeffs();
    let shared = plants[1..]
        .iter()
        .fold(true, |s, p| s & p.model().vessel.coeffs().same_bits(&first));
    let mut k = VesselCoeffs::<Lanes<N, I>>::splat_from(&first);
    let mut tau = V3::<Lanes<N, I>>::zeros();
    let mut tau_max = V3::<Lanes<N, I>>::zeros();
    for i in 0..N {
        let p = &plants[i];
        let m = p.model();
        if m.disturbance.has_current() || m.vessel.coriolis_form() != form {
            return 0;
        }
        clock[i] = p.clock();
        let s = p.state();
        x.set(
            i,
            &X {
                eta: V3::new(s[0], s[1], s[2]),
                nu: V3::new(s[3], s[4], s[5]),
            },
        );
        if !shared {
            k.set(i, m.vessel.coeffs());
        }
        tau.set(i, &V3::of(&taus[i]));
        tau_max.set(i, &V3::of(m.saturation.limits()));
    }
    let tau_sat = saturate(tau, tau_max); // (1), held over the substeps
    let h = Lanes::<N, I>::splat(dt);
    let still = plants.iter().all(|p| p.model().disturbance.is_zero());

    // The time grid (`Plant::next_time`): the first substep's point plant by plant (it may
    // start a grid), then `n_grid + 1` on that grid, side by side: `t_grid + n dt`, the same
    // operations, so the same bits.
    let mut first = [(0.0, 0u64, 0.0); N];
    for i in 0..N {
        let Some(g) = next_grid(clock[i], dt) else { return 0 };
        first[i] = g;
    }
    let t_grid = Lanes::<N, I>::new(first.map(|g| g.0));
    let mut n_grid = Lanes::<N, I>::new(first.map(|g| g.1 as f64)); // exact below 2^53
    let mut t = Lanes::<N, I>::new(clock.map(|c| c.0));
    let mut t_next = Lanes::<N, I>::new(first.map(|g| g.2));
    let max_t = Lanes::<N, I>::splat(MAX_T);
    // `nu_limit` of the watched vessels (no limit for the others).
    let limit = watch.map(|w| {
        V3::<Lanes<N, I>>::new(
            Lanes::new(std::array::from_fn(|i| {
                if w.watched[i] {
                    w.limit[0]
                } else {
                    f64::INFINITY
                }
            })),
            Lanes::new(std::array::from_fn(|i| {
                if w.watched[i] {
                    w.limit[1]
                } else {
                    f64::INFINITY
                }
            })),
            Lanes::new(std::array::from_fn(|i| {
                if w.watched[i] {
                    w.limit[2]
                } else {
                    f64::INFINITY
                }
            })),
        )
    });
    let mut h1 = V3::<Lanes<N, I>>::zeros();
    let mut taken = 0;
    loop {
        // (No closures: they would not inherit the instruction set of the entry point.)
        let (xn, h_start) = step_held(&mut Forces { plants, still }, &k, form, &x, &t, &t_next, h, tau_sat);
        let mut probe = xn.eta[0].nan_unless_finite();
        for v in [xn.eta[1], xn.eta[2], xn.nu[0], xn.nu[1], xn.nu[2]] {
            probe = probe + v.nan_unless_finite();
        }
        if <Lanes<N, I> as Real>::any(probe.is_nan()) {
            break; // not taken: the one-by-one path names the culprit
        }
        (x, h1, t, taken) = (xn, h_start, t_next, taken + 1);
        if taken == substeps {
            break;
        }
        if let Some(lim) = &limit {
            let mut past = x.nu[0].abs().gt(lim[0]);
            for j in 1..3 {
                past = <Lanes<N, I> as Real>::or(past, x.nu[j].abs().gt(lim[j]));
            }
            if <Lanes<N, I> as Real>::any(past) {
                break;
            }
        }
        let n_after = n_grid + Lanes::splat(1.0);
        let t_after = t_grid + n_after * h;
        let refused = <Lanes<N, I> as Real>::or(t_after.abs().gt(max_t), t_after.eq(t));
        if <Lanes<N, I> as Real>::any(refused) {
            break;
        }
        (n_grid, t_next) = (n_after, t_after);
    }
    if taken > 0 {
        for (i, p) in plants.iter_mut().enumerate() {
            let (e, n) = (x.eta.get(i), x.nu.get(i));
            p.commit_steps(
                Vector6::new(e[0], e[1], e[2], n[0], n[1], n[2]),
                (first[i].0, first[i].1 + taken - 1, t.0[i]),
                dt,
                tau_sat.get(i).to_vector(),
                h1.get(i).to_vector(),
                taken,
            );
        }
    }
    taken
}

/// Eqs. (4)-(5) at a stage ([`rates_still_water`]).
#[cfg_attr(not(debug_assertions), inline(always))]
fn rates<T: Real>(k: &VesselCoeffs<T>, form: CoriolisForm, x: &X<T>, rot: &Rot<T>, tau_sat: V3<T>, hf: V3<T>) -> X<T> {
    let (eta, nu) = rates_still_water(k, form, rot, x.nu, tau_sat, hf, None);
    X { eta, nu }
}

/// The disturbance force `H(t, x)` of a held-force step.
pub(crate) trait HeldForce<T> {
    /// `H` at `(t, x)`.
    fn force(&mut self, t: &T, x: &X<T>) -> V3<T>;
}

/// One RK4 step of the plant from `x` at `t` to `t_next = t + h` under `tau_sat` held over it,
/// over any [`Real`]: the stages of [`Plant::step`] (its `Held` system: `k1` with `H` at the
/// step's start, `J` by angle addition from there), written once for the lane groups here and
/// for the open-loop sensitivities of [`crate::gradient::plant_sensitivity`] (`T = Dual<P>`).
/// Returns the new state and `H` at the step's start.
#[cfg_attr(not(debug_assertions), inline(always))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn step_held<T: Real + std::ops::Div<f64, Output = T>, F: HeldForce<T>>(
    f: &mut F,
    k: &VesselCoeffs<T>,
    form: CoriolisForm,
    x: &X<T>,
    t: &T,
    t_next: &T,
    h: T,
    tau_sat: V3<T>,
) -> (X<T>, V3<T>) {
    let h1 = f.force(t, x);
    let rot = Rot::new(x.eta[2]);
    let k1 = rates(k, form, x, &rot, tau_sat, h1);
    let (psi0, h2) = (x.eta[2], h * 0.5);
    let t2 = *t + h2;
    let k2 = stage(f, k, form, &t2, &x.axpy(h2, &k1), psi0, &rot, tau_sat);
    let k3 = stage(f, k, form, &t2, &x.axpy(h2, &k2), psi0, &rot, tau_sat);
    let k4 = stage(f, k, form, t_next, &x.axpy(h, &k3), psi0, &rot, tau_sat);
    let h6 = h / 6.0;
    let h3 = h6 * 2.0;
    (x.axpy(h6, &k1).axpy(h3, &k2).axpy(h3, &k3).axpy(h6, &k4), h1)
}

/// A stage after the first: `J` by angle addition from the step's start (`Plant`'s `Held`).
#[cfg_attr(not(debug_assertions), inline(always))]
#[allow(clippy::too_many_arguments)]
fn stage<T: Real, F: HeldForce<T>>(
    f: &mut F,
    k: &VesselCoeffs<T>,
    form: CoriolisForm,
    t: &T,
    x: &X<T>,
    psi0: T,
    base: &Rot<T>,
    tau_sat: V3<T>,
) -> X<T> {
    let rot = Rot::near(x.eta[2], psi0, base);
    let hf = f.force(t, x);
    rates(k, form, x, &rot, tau_sat, hf)
}

/// The plants of a lane group, as the force of their step; `still`: every disturbance is zero
/// (asked once per group, not at every stage).
struct Forces<'a, D> {
    plants: &'a mut [Plant<D>],
    still: bool,
}

impl<const N: usize, I: Isa, D: Disturbance> HeldForce<Lanes<N, I>> for Forces<'_, D> {
    /// `H(t_i, x_i)` of every lane's plant (`PlantModel::force`); zero disturbances are not asked.
    #[cfg_attr(not(debug_assertions), inline(always))]
    fn force(&mut self, t: &Lanes<N, I>, x: &X<Lanes<N, I>>) -> V3<Lanes<N, I>> {
        let mut h = V3::<Lanes<N, I>>::zeros();
        if self.still {
            return h;
        }
        for (i, p) in self.plants.iter_mut().enumerate() {
            let d = &mut p.model_mut().disturbance;
            if d.is_zero() {
                continue;
            }
            let one = x.get(i);
            h.set(i, &V3::of(&d.force(t.0[i], &one.eta.to_vector(), &one.nu.to_vector())));
        }
        h
    }
}

/// Step `plants` (any number) by `dt` under `taus`: groups of the CPU's lane width where
/// [`step_group`] covers them, `one` for the rest (a plant's own step). Returns the first
/// error of `one`, offset by its index.
pub(crate) fn step_all<D: Disturbance>(
    plants: &mut [Plant<D>],
    taus: &[Vector3<f64>],
    dt: f64,
    mut one: impl FnMut(usize, &mut Plant<D>, &Vector3<f64>) -> Option<crate::error::UsvError>,
) -> Option<(usize, crate::error::UsvError)> {
    let mut first = None;
    let mut scalar = |start: usize, ps: &mut [Plant<D>], ts: &[Vector3<f64>]| {
        for (j, (p, t)) in ps.iter_mut().zip(ts).enumerate() {
            if let Some(e) = one(start + j, p, t) {
                first.get_or_insert((start + j, e));
            }
        }
    };
    let width = group_width();
    let mut i = 0;
    while i < plants.len() {
        let end = (i + width).min(plants.len());
        let done = width > 1 && end - i == width && run_group(&mut plants[i..end], &taus[i..end], dt, 1, None) == 1;
        if !done {
            scalar(i, &mut plants[i..end], &taus[i..end]);
        }
        i = end;
    }
    first
}

/// Up to `substeps` steps of `dt` of `plants` (any number) under `taus` held over them: groups
/// of the CPU's lane width in lanes, each kept there over its substeps ([`step_group`], with
/// `watch` over the whole slice); `taken[i]` is the number plant `i` took (0 outside a full
/// group, or on a CPU without lanes). The caller takes each plant's remaining substeps itself.
pub(crate) fn step_together<D: Disturbance>(
    plants: &mut [Plant<D>],
    taus: &[Vector3<f64>],
    dt: f64,
    substeps: u64,
    watch: Watch<'_>,
    taken: &mut [u64],
) {
    let width = group_width();
    let mut i = 0;
    while i < plants.len() {
        let end = (i + width).min(plants.len());
        let n = if width > 1 && end - i == width {
            let w = Watch {
                watched: &watch.watched[i..end],
                limit: watch.limit,
            };
            run_group(&mut plants[i..end], &taus[i..end], dt, substeps, Some(w))
        } else {
            0
        };
        taken[i..end].fill(n);
        i = end;
    }
}

/// The lane width of this CPU's group step: 8 (AVX-512), 4 (AVX2), 1 (none: one by one).
fn group_width() -> usize {
    match crate::trig::CpuPath::detect() {
        crate::trig::CpuPath::Avx512 => 8,
        crate::trig::CpuPath::Avx2 => 4,
        crate::trig::CpuPath::Baseline => 1,
    }
}

/// [`step_group`] on the CPU's widest path (`plants.len()` is its width).
fn run_group<D: Disturbance>(
    plants: &mut [Plant<D>],
    taus: &[Vector3<f64>],
    dt: f64,
    substeps: u64,
    watch: Option<Watch<'_>>,
) -> u64 {
    #[cfg(target_arch = "x86_64")]
    {
        // SAFETY: `group_width` gave this length only for a CPU with the instruction set.
        match plants.len() {
            8 => return unsafe { x86::group_avx512(plants, taus, dt, substeps, watch) },
            4 => return unsafe { x86::group_avx2(plants, taus, dt, substeps, watch) },
            _ => {}
        }
    }
    let _ = (plants, taus, dt, substeps, watch);
    0
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use nalgebra::Vector3;

    use super::{step_group, Watch};
    use crate::disturbance::Disturbance;
    use crate::plant::Plant;
    use crate::real::x86::{Avx2, Avx512};

    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn group_avx2<D: Disturbance>(
        plants: &mut [Plant<D>],
        taus: &[Vector3<f64>],
        dt: f64,
        substeps: u64,
        watch: Option<Watch<'_>>,
    ) -> u64 {
        step_group::<4, Avx2, D>(plants, taus, dt, substeps, watch)
    }

    #[target_feature(enable = "avx512f,avx512dq,avx512vl")]
    pub(super) unsafe fn group_avx512<D: Disturbance>(
        plants: &mut [Plant<D>],
        taus: &[Vector3<f64>],
        dt: f64,
        substeps: u64,
        watch: Option<Watch<'_>>,
    ) -> u64 {
        step_group::<8, Avx512, D>(plants, taus, dt, substeps, watch)
    }
}
