//! Reference trajectories `x_d(t) = [x_d, y_d, psi_d]` with their first two time derivatives,
//! which the virtual control (9) and its derivative need. All are closed-form: nothing is
//! differentiated numerically. `sin`, `cos` and `atan` come from [`crate::trig`] (polynomials
//! within 1 ulp of libm, the same in scalar and lane-wise code).

use nalgebra::Vector3;

use crate::error::{check, Result, UsvError};
use crate::real::{Lane, Lanes, Real, V3};
use crate::trig;

/// `x_d, x_d', x_d''` at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RefSample {
    /// `x_d = [x_d (m), y_d (m), psi_d (rad)]`, earth frame.
    pub pos: Vector3<f64>,
    /// `x_d'` (m/s, m/s, rad/s), earth frame.
    pub vel: Vector3<f64>,
    /// `x_d''` (m/s^2, m/s^2, rad/s^2), earth frame.
    pub acc: Vector3<f64>,
}

impl RefSample {
    /// The body-frame motion of a vessel exactly on the reference: `nu_d = J(psi_d)^T x_d'`
    /// (eq. 22) and its derivative `nu_d' = r_d S^T nu_d + J(psi_d)^T x_d''` (from
    /// `J' = r J S`, `r_d = psi_d'`; `S^T w = [w_1, -w_0, 0]`).
    pub fn body_motion(&self) -> (Vector3<f64>, Vector3<f64>) {
        let jdt = crate::vessel::rotation(self.pos[2]).transpose();
        let nu_d = jdt * self.vel;
        let nu_d_dot = Vector3::new(nu_d[1], -nu_d[0], 0.0) * self.vel[2] + jdt * self.acc;
        (nu_d, nu_d_dot)
    }
}

/// The reference `x_d, x_d', x_d''` at one instant over any [`Real`] (one run's, or a lane of
/// instants or of runs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefLanes<T> {
    /// `x_d` (m, m, rad), as [`RefSample::pos`].
    pub pos: V3<T>,
    /// `x_d'` (m/s, m/s, rad/s), as [`RefSample::vel`].
    pub vel: V3<T>,
    /// `x_d''` (m/s^2, m/s^2, rad/s^2), as [`RefSample::acc`].
    pub acc: V3<T>,
}

crate::lane_struct!(RefLanes { pos, vel, acc });

impl RefLanes<f64> {
    /// The same sample in this form (no rounding).
    #[inline(always)]
    pub fn of(rf: &RefSample) -> Self {
        RefLanes {
            pos: V3::of(&rf.pos),
            vel: V3::of(&rf.vel),
            acc: V3::of(&rf.acc),
        }
    }

    /// Back to a [`RefSample`] (no rounding).
    #[inline(always)]
    pub fn to_sample(&self) -> RefSample {
        RefSample {
            pos: self.pos.to_vector(),
            vel: self.vel.to_vector(),
            acc: self.acc.to_vector(),
        }
    }
}

/// Two `f64` lanes: SSE2 instructions on x86-64 (every such CPU has them), portable code
/// elsewhere.
#[cfg(target_arch = "x86_64")]
type Pair = Lanes<2, crate::real::x86::Sse2>;
#[cfg(not(target_arch = "x86_64"))]
type Pair = Lanes<2>;

/// A desired trajectory in the earth frame.
pub trait Reference {
    /// `x_d(t), x_d'(t), x_d''(t)`. Must be a pure function of `t` (the simulator caches it),
    /// finite for every finite `t`.
    fn sample(&self, t: f64) -> RefSample;

    /// The samples at two instants, bit for bit `[sample(t[0]), sample(t[1])]`. The
    /// simulator asks for the two new instants of an RK4 step (`t + h/2`, `t + h`) at once;
    /// a reference written over [`Real`] computes them side by side in two SIMD lanes.
    #[inline(always)]
    fn sample_pair(&self, t: [f64; 2]) -> [RefSample; 2] {
        [self.sample(t[0]), self.sample(t[1])]
    }
}

/// The paper's reference, eq. (21):
/// `x_d = a_x sin(w t)`, `y_d = a_y cos(4 w t)`, `psi_d = atan(y_d' / x_d')`, with the paper's
/// `a_x = 4`, `a_y = 1.4`, `w = 0.5` (so `y_d = 1.4 cos 2t`).
///
/// `atan`, not `atan2`: `psi_d` stays in `(-pi/2, pi/2)` and the vessel runs astern whenever
/// `x_d' < 0`. The ratio `y_d'/x_d'` is `0/0` at `w t = pi/2 + k pi` (t = pi + 2k pi for the paper),
/// but it simplifies exactly to `f(t) = -16 (a_y/a_x) sin(w t) cos(2 w t)` (a smooth function), so
/// `psi_d = atan f` and its derivatives are evaluated in closed form, finite everywhere, `t = pi`
/// included.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperReference {
    ax: f64,
    ay: f64,
    w: f64,
}

impl PaperReference {
    /// The paper's exact trajectory.
    pub fn paper() -> Self {
        PaperReference {
            ax: 4.0,
            ay: 1.4,
            w: 0.5,
        }
    }

    /// Same family with other amplitudes and base frequency (y keeps frequency `4 w`).
    pub fn new(ax: f64, ay: f64, w: f64) -> Result<Self> {
        check::positive("reference.ax", ax)?;
        check::finite("reference.ay", ay)?;
        check::positive("reference.w", w)?;
        // psi_d = atan(-16 (ay/ax) sin cos): keep (16 ay/ax)^2 far from overflow.
        let c = 16.0 * ay / ax;
        if c.is_nan() || c.abs() > 1e100 {
            return Err(UsvError::invalid(
                "reference.ay",
                ay,
                format!(
                    "ratio ay / ax = {} is too large (must keep 16 |ay/ax| <= 1e100)",
                    ay / ax
                ),
            ));
        }
        Ok(PaperReference { ax, ay, w })
    }
}

impl PaperReference {
    /// Eq. (21) at `t` over any [`Real`]: the one implementation behind
    /// [`Reference::sample`] (`T = f64`) and [`Reference::sample_pair`] (two lanes).
    #[inline(always)]
    fn sample_real<T: Real>(&self, t: T) -> RefLanes<T> {
        let (ax, ay, w) = (self.ax, self.ay, self.w);
        // Products are written lane value first (`s1 * 2.0`, not `2.0 * s1`): a `Real` multiplies
        // by an `f64` on the right. The grouping is the formula's, so each value rounds as before.
        // One sin_cos; the 2wt and 4wt terms by the double-angle formulas (exact to rounding).
        let (s1, c1) = (t * w).sin_cos();
        let (s2, c2) = (s1 * 2.0 * c1, (c1 - s1) * (c1 + s1));
        let (s4, c4) = (s2 * 2.0 * c2, (c2 - s2) * (c2 + s2));
        // Position and its derivatives, eq. (21).
        let (x, xd, xdd) = (s1 * ax, c1 * (ax * w), s1 * (-ax * w * w));
        let (y, yd, ydd) = (c4 * ay, s4 * (-4.0 * ay * w), c4 * (-16.0 * ay * w * w));
        // psi_d = atan(f), f = y_d'/x_d' = -c sin(wt) cos(2wt), c = 16 a_y / a_x.
        let c = 16.0 * ay / ax;
        let f = s1 * -c * c2;
        let fd = (c1 * c2 - s1 * 2.0 * s2) * (-c * w);
        let fdd = (s1 * 5.0 * c2 + c1 * 4.0 * s2) * (c * w * w);
        let g = f * f + 1.0;
        let psi = f.atan();
        let psid = fd / g;
        let psidd = fdd / g - f * 2.0 * fd * fd / (g * g);
        RefLanes {
            pos: V3::new(x, y, psi),
            vel: V3::new(xd, yd, psid),
            acc: V3::new(xdd, ydd, psidd),
        }
    }
}

impl Reference for PaperReference {
    #[inline(always)]
    fn sample(&self, t: f64) -> RefSample {
        self.sample_real(t).to_sample()
    }

    #[inline(always)]
    fn sample_pair(&self, t: [f64; 2]) -> [RefSample; 2] {
        let l = self.sample_real(Pair::new(t));
        [l.get(0).to_sample(), l.get(1).to_sample()]
    }
}

/// A circle of radius `radius` about `center`, at angular rate `omega` (rad/s, sign = direction),
/// heading tangent to the circle (`psi_d = theta + sign(omega) pi/2`, continuous, unwrapped).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Circle {
    center: [f64; 2],
    radius: f64,
    omega: f64,
    phase: f64,
}

impl Circle {
    /// `center = [x, y]` (m, earth frame; finite), `radius` (m, > 0), `omega` (rad/s, finite,
    /// non-zero; `> 0` turns from the `x` axis towards the `y` axis, north towards east in NED),
    /// `phase` (rad, finite): the polar angle `theta = omega t + phase` of the point at `t = 0`.
    pub fn new(center: [f64; 2], radius: f64, omega: f64, phase: f64) -> Result<Self> {
        check::finite("reference.center[0]", center[0])?;
        check::finite("reference.center[1]", center[1])?;
        check::positive("reference.radius", radius)?;
        check::finite("reference.omega", omega)?;
        if omega == 0.0 {
            return Err(UsvError::invalid("reference.omega", omega, "must be non-zero"));
        }
        check::finite("reference.phase", phase)?;
        Ok(Circle {
            center,
            radius,
            omega,
            phase,
        })
    }
}

impl Reference for Circle {
    #[inline(always)]
    fn sample(&self, t: f64) -> RefSample {
        let th = self.omega * t + self.phase;
        let (s, c) = trig::sin_cos(th);
        let (r, w) = (self.radius, self.omega);
        RefSample {
            pos: Vector3::new(
                self.center[0] + r * c,
                self.center[1] + r * s,
                th + w.signum() * std::f64::consts::FRAC_PI_2,
            ),
            vel: Vector3::new(-r * w * s, r * w * c, w),
            acc: Vector3::new(-r * w * w * c, -r * w * w * s, 0.0),
        }
    }
}

/// A straight line from `start` at constant `speed` along `heading` (rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StraightLine {
    start: [f64; 2],
    heading: f64,
    speed: f64,
}

impl StraightLine {
    /// `start = [x, y]` (m, earth frame) at `t = 0`, `heading` (rad, from the `x` axis), `speed`
    /// (m/s; negative runs astern along `heading`). All must be finite.
    pub fn new(start: [f64; 2], heading: f64, speed: f64) -> Result<Self> {
        check::finite("reference.start[0]", start[0])?;
        check::finite("reference.start[1]", start[1])?;
        check::finite("reference.heading", heading)?;
        check::finite("reference.speed", speed)?;
        Ok(StraightLine { start, heading, speed })
    }
}

impl Reference for StraightLine {
    #[inline(always)]
    fn sample(&self, t: f64) -> RefSample {
        let (s, c) = trig::sin_cos(self.heading);
        let u = self.speed;
        RefSample {
            pos: Vector3::new(self.start[0] + u * c * t, self.start[1] + u * s * t, self.heading),
            vel: Vector3::new(u * c, u * s, 0.0),
            acc: Vector3::zeros(),
        }
    }
}

/// Any built-in reference, for callers that pick one at run time (static dispatch by `match`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AnyReference {
    /// Eqs. (21)-(22) of the paper ([`PaperReference`]).
    Paper(PaperReference),
    /// A circle ([`Circle`]).
    Circle(Circle),
    /// A straight line ([`StraightLine`]).
    Line(StraightLine),
}

impl Reference for AnyReference {
    #[inline(always)]
    fn sample(&self, t: f64) -> RefSample {
        match self {
            AnyReference::Paper(r) => r.sample(t),
            AnyReference::Circle(r) => r.sample(t),
            AnyReference::Line(r) => r.sample(t),
        }
    }
    #[inline(always)]
    fn sample_pair(&self, t: [f64; 2]) -> [RefSample; 2] {
        match self {
            AnyReference::Paper(r) => r.sample_pair(t),
            AnyReference::Circle(r) => r.sample_pair(t),
            AnyReference::Line(r) => r.sample_pair(t),
        }
    }
}
