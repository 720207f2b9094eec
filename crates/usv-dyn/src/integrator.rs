//! Fixed-step classical Runge–Kutta (RK4) that owns its stage buffers: a step never allocates,
//! clones a heap object or pushes.

use nalgebra::SVector;

use crate::error::Result;

/// A state the integrator can combine linearly. Implementations are plain `Copy` data.
pub trait OdeState: Copy + std::fmt::Debug {
    /// The zero state (also the initial content of the stage buffers).
    fn zero() -> Self;
    /// `self += a * x`.
    fn axpy(&mut self, a: f64, x: &Self);
    /// `true` iff every component is finite.
    fn all_finite(&self) -> bool;
}

impl<const N: usize> OdeState for SVector<f64, N> {
    #[inline]
    fn zero() -> Self {
        SVector::zeros()
    }
    #[inline]
    fn axpy(&mut self, a: f64, x: &Self) {
        for i in 0..N {
            self[i] += a * x[i];
        }
    }
    #[inline]
    fn all_finite(&self) -> bool {
        self.iter().all(|v| v.is_finite())
    }
}

/// A controller state: an [`OdeState`] whose components can be read in order (for recording).
pub trait ControllerState: OdeState {
    /// The components in order (e.g. `[kappa_hat, mu_hat]` for the BLF law).
    fn components(&self) -> &[f64];
}

impl<const N: usize> ControllerState for SVector<f64, N> {
    #[inline]
    fn components(&self) -> &[f64] {
        self.as_slice()
    }
}

/// A first-order system `x' = f(t, x)`. `deriv` may fail (constraint, non-finite, singular).
pub trait System {
    /// The state `x`.
    type State: OdeState;
    /// Write `f(t, x)` into `dx`. An error stops the step (and the run).
    fn deriv(&mut self, t: f64, x: &Self::State, dx: &mut Self::State) -> Result<()>;
}

/// Classical RK4 with its four stage buffers.
#[derive(Debug, Clone, Copy)]
pub struct Rk4<S: OdeState> {
    k1: S,
    k2: S,
    k3: S,
    k4: S,
    tmp: S,
}

impl<S: OdeState> Default for Rk4<S> {
    fn default() -> Self {
        Rk4 {
            k1: S::zero(),
            k2: S::zero(),
            k3: S::zero(),
            k4: S::zero(),
            tmp: S::zero(),
        }
    }
}

impl<S: OdeState> Rk4<S> {
    /// Stage buffers set to [`OdeState::zero`] (the same as `Default`).
    pub fn new() -> Self {
        Self::default()
    }

    /// The first stage of the last step (`f(t, x)` at the start of the step).
    pub fn k1(&self) -> &S {
        &self.k1
    }

    /// Advance `x` from `t` to `t + h` in place.
    pub fn step<Sys: System<State = S>>(&mut self, sys: &mut Sys, t: f64, h: f64, x: &mut S) -> Result<()> {
        sys.deriv(t, x, &mut self.k1)?;
        self.step_with_k1(sys, t, h, t + h, x)
    }

    /// As [`Rk4::step`], with `k1 = f(t, x)` already stored by [`Rk4::set_k1`] (saves one
    /// evaluation when the caller needed it anyway, e.g. for recording). The last stage is
    /// evaluated at `t_end`, which the caller passes as its own `t + h` (e.g. `t0 + (n + 1) h`,
    /// free of accumulated rounding) so that the next step starts at bit-for-bit the same time.
    #[inline(always)]
    pub fn step_with_k1<Sys: System<State = S>>(
        &mut self,
        sys: &mut Sys,
        t: f64,
        h: f64,
        t_end: f64,
        x: &mut S,
    ) -> Result<()> {
        let h2 = 0.5 * h;
        self.tmp = *x;
        self.tmp.axpy(h2, &self.k1);
        sys.deriv(t + h2, &self.tmp, &mut self.k2)?;
        self.tmp = *x;
        self.tmp.axpy(h2, &self.k2);
        sys.deriv(t + h2, &self.tmp, &mut self.k3)?;
        self.tmp = *x;
        self.tmp.axpy(h, &self.k3);
        sys.deriv(t_end, &self.tmp, &mut self.k4)?;
        let h6 = h / 6.0;
        x.axpy(h6, &self.k1);
        x.axpy(2.0 * h6, &self.k2);
        x.axpy(2.0 * h6, &self.k3);
        x.axpy(h6, &self.k4);
        Ok(())
    }

    /// Store `k1` computed by the caller.
    pub fn set_k1(&mut self, k1: S) {
        self.k1 = k1;
    }
}
