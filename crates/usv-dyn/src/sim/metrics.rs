//! Run metrics and constraint events, accumulated over every integration step.

use nalgebra::Vector3;

use crate::controller::ControlOutput;
use crate::error::Signal;
use crate::guidance::PathErrors;

/// How one constrained signal behaved over a run (checked at every step).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConstraintEvent {
    /// The constrained signal, `z1[i]` or `z2[i]`.
    pub signal: Signal,
    /// Its bound, `b1_i` or `b2_i` (in the units of the signal: m, rad, m/s or rad/s).
    pub bound: f64,
    /// First step time (s) with `|z| >= bound` (`None` if never).
    pub first_t: Option<f64>,
    /// Last step time (s) with `|z| >= bound` (`None` if never).
    pub last_t: Option<f64>,
    /// Time spent on or outside the bound (steps outside times `dt`).
    pub time_outside: f64,
    /// Time the law's guard was engaged (`|z|` beyond [`crate::controller::Controller::guard_bounds`], e.g. the
    /// guarded barrier's clamp at `(1 - margin) b`); 0 if the law has no guard.
    pub time_guarded: f64,
    /// Largest `|z|` over the run.
    pub max_abs: f64,
}

impl ConstraintEvent {
    /// Whether `|z| >= bound` at some step.
    pub fn violated(&self) -> bool {
        self.first_t.is_some()
    }
}

/// Summary statistics over every integration step (not only the recorded ones).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Metrics {
    /// Largest `|z1_i|` per axis (m, m, rad).
    pub max_abs_z1: Vector3<f64>,
    /// Largest `|z2_i|` per axis (m/s, m/s, rad/s).
    pub max_abs_z2: Vector3<f64>,
    /// RMS of `z1_i` over the steps with `t >= t0 + duration / 2` (m, m, rad).
    pub rms_z1_second_half: Vector3<f64>,
    /// RMS of `z2_i` over the same steps (m/s, m/s, rad/s).
    pub rms_z2_second_half: Vector3<f64>,
    /// Fraction of steps with `|tau_i| > tau_i_max`.
    pub saturation_fraction: Vector3<f64>,
    /// `integral |sat(tau)| dt` (left rectangles on the step grid).
    pub thrust_integral: f64,
    /// Largest `|sat(tau_i)|`.
    pub max_abs_tau_sat: Vector3<f64>,
    /// Cross-track error over every step, when the reference follows a path.
    pub cross_track: Option<PathMetrics>,
}

/// Path-following statistics of a guided run (every step, the whole run).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathMetrics {
    /// RMS of the cross-track error `e` (m).
    pub rms_cross_track: f64,
    /// Largest `|e|` (m).
    pub max_abs_cross_track: f64,
    /// RMS of the along-track error (vessel arc length minus the target's).
    pub rms_along_track: f64,
}

#[derive(Debug, Clone, Copy)]
pub(crate) struct Accumulator {
    n: u64,
    n_half: u64,
    sum_sq_z1: [SumSq; 3],
    sum_sq_z2: [SumSq; 3],
    sat_count: [u64; 3],
    thrust: f64,
    max_z1: Vector3<f64>,
    max_z2: Vector3<f64>,
    max_tau: Vector3<f64>,
    events: Option<[ConstraintEvent; 6]>,
    guard: [f64; 6],
    /// Cross-track and along-track sums of squares, largest `|cross-track|` (guided runs).
    path: Option<(SumSq, SumSq, f64)>,
}

impl Accumulator {
    pub(crate) fn new(
        bounds: Option<(Vector3<f64>, Vector3<f64>)>,
        guard: Option<(Vector3<f64>, Vector3<f64>)>,
    ) -> Self {
        let events = bounds.map(|(b1, b2)| {
            std::array::from_fn(|k| {
                let (signal, bound) = if k < 3 {
                    (Signal::Z1(k), b1[k])
                } else {
                    (Signal::Z2(k - 3), b2[k - 3])
                };
                ConstraintEvent {
                    signal,
                    bound,
                    first_t: None,
                    last_t: None,
                    time_outside: 0.0,
                    time_guarded: 0.0,
                    max_abs: 0.0,
                }
            })
        });
        let guard = guard.map_or([f64::INFINITY; 6], |(g1, g2)| {
            std::array::from_fn(|k| if k < 3 { g1[k] } else { g2[k - 3] })
        });
        Accumulator {
            n: 0,
            n_half: 0,
            sum_sq_z1: [SumSq::ZERO; 3],
            sum_sq_z2: [SumSq::ZERO; 3],
            sat_count: [0; 3],
            thrust: 0.0,
            max_z1: Vector3::zeros(),
            max_z2: Vector3::zeros(),
            max_tau: Vector3::zeros(),
            events,
            guard,
            path: None,
        }
    }

    /// One step's path errors (guided runs only).
    #[inline]
    pub(crate) fn add_path(&mut self, pe: &PathErrors) {
        let (e, a, m) = self.path.get_or_insert((SumSq::ZERO, SumSq::ZERO, 0.0));
        e.add(pe.cross_track);
        a.add(pe.along_track);
        *m = m.max(pe.cross_track.abs());
    }

    /// `weight` is the step length this sample stands for (0 for the final sample).
    #[inline(always)]
    pub(crate) fn add<S>(
        &mut self,
        t: f64,
        second_half: bool,
        out: &ControlOutput<S>,
        tau_sat: &Vector3<f64>,
        sat_active: [bool; 3],
        weight: f64,
    ) {
        self.n += 1;
        // |z1|, |z2|: the law's output is finite here (the driver checked it), so the largest
        // values need no NaN handling: `bigger` is one compare.
        let a: [f64; 6] = std::array::from_fn(|k| if k < 3 { out.z1[k] } else { out.z2[k - 3] }.abs());
        for i in 0..3 {
            self.max_z1[i] = bigger(self.max_z1[i], a[i]);
            self.max_z2[i] = bigger(self.max_z2[i], a[3 + i]);
            self.max_tau[i] = bigger(self.max_tau[i], tau_sat[i].abs());
            self.sat_count[i] += u64::from(sat_active[i]);
        }
        if second_half {
            self.n_half += 1;
            for i in 0..3 {
                self.sum_sq_z1[i].add(out.z1[i]);
                self.sum_sq_z2[i].add(out.z2[i]);
            }
        }
        if weight > 0.0 {
            self.thrust += scaled_norm(tau_sat) * weight;
        }
        if let Some(events) = self.events.as_mut() {
            // The largest |z| of each event is max_z1 / max_z2, filled in by `finish`.
            for (k, e) in events.iter_mut().enumerate() {
                if a[k] >= e.bound {
                    e.first_t.get_or_insert(t);
                    e.last_t = Some(t);
                    e.time_outside += weight;
                }
                if a[k] > self.guard[k] {
                    e.time_guarded += weight;
                }
            }
        }
    }

    pub(crate) fn finish(&self) -> (Metrics, Option<[ConstraintEvent; 6]>) {
        let nh = self.n_half.max(1) as f64;
        let n = self.n.max(1) as f64;
        (
            Metrics {
                max_abs_z1: self.max_z1,
                max_abs_z2: self.max_z2,
                rms_z1_second_half: Vector3::from_fn(|i, _| self.sum_sq_z1[i].rms(nh)),
                rms_z2_second_half: Vector3::from_fn(|i, _| self.sum_sq_z2[i].rms(nh)),
                saturation_fraction: Vector3::from_fn(|i, _| self.sat_count[i] as f64 / n),
                thrust_integral: self.thrust,
                max_abs_tau_sat: self.max_tau,
                cross_track: self.path.map(|(e, a, m)| PathMetrics {
                    rms_cross_track: e.rms(n),
                    max_abs_cross_track: m,
                    rms_along_track: a.rms(n),
                }),
            },
            self.events.map(|mut events| {
                for (k, e) in events.iter_mut().enumerate() {
                    e.max_abs = if k < 3 { self.max_z1[k] } else { self.max_z2[k - 3] };
                }
                events
            }),
        )
    }
}

/// `max(m, a)` for a finite `a` (no NaN to propagate): one compare and select.
#[inline(always)]
fn bigger(m: f64, a: f64) -> f64 {
    if a > m {
        a
    } else {
        m
    }
}

/// Sum of squares without overflow: moderate values (|x| <= 1e100, the usual case) are summed
/// plainly; larger ones go to a scaled sum (as LAPACK's dnrm2), `scale^2 * ssq`.
#[derive(Debug, Clone, Copy)]
struct SumSq {
    plain: f64,
    scale: f64,
    ssq: f64,
}

impl SumSq {
    const ZERO: SumSq = SumSq {
        plain: 0.0,
        scale: 0.0,
        ssq: 0.0,
    };
    const PLAIN_MAX: f64 = 1e100;

    #[inline]
    fn add(&mut self, x: f64) {
        let a = x.abs();
        if a <= Self::PLAIN_MAX {
            self.plain += a * a;
        } else if a > self.scale {
            self.ssq = 1.0 + self.ssq * (self.scale / a).powi(2);
            self.scale = a;
        } else {
            self.ssq += (a / self.scale).powi(2);
        }
    }

    /// `sqrt(sum x_i^2 / n)`.
    fn rms(&self, n: f64) -> f64 {
        if self.scale == 0.0 {
            (self.plain / n).sqrt()
        } else {
            self.scale * ((self.plain / self.scale / self.scale + self.ssq) / n).sqrt()
        }
    }
}

/// `|v|` without overflow or underflow: the plain norm when no square can overflow or
/// underflow (the usual case, one square root), else scaled by the largest component.
#[inline]
fn scaled_norm(v: &Vector3<f64>) -> f64 {
    let m = v.amax();
    if (1e-150..=1e150).contains(&m) {
        return v.norm();
    }
    if m == 0.0 || !m.is_finite() {
        return m;
    }
    m * (v / m).norm()
}
