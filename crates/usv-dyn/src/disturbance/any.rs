//! Any built-in disturbance behind one type (static dispatch by `match`).

use nalgebra::Vector3;

use super::force::{CurrentSample, Disturbance};
use super::gauss_markov::GaussMarkovDisturbance;
use super::sea::SeaDisturbance;
use super::simple::{ConstantDisturbance, NoDisturbance, SinusoidalDisturbance};
use crate::error::Result;

/// Any built-in disturbance (static dispatch by `match`).
#[derive(Debug, Clone, PartialEq)]
pub enum AnyDisturbance {
    /// `H = 0` ([`NoDisturbance`]).
    None(NoDisturbance),
    /// A constant force ([`ConstantDisturbance`]).
    Constant(ConstantDisturbance),
    /// A sinusoid per axis ([`SinusoidalDisturbance`]).
    Sinusoidal(SinusoidalDisturbance),
    /// A seeded, bounded random force ([`GaussMarkovDisturbance`]).
    GaussMarkov(GaussMarkovDisturbance),
    /// Current, waves, wind and a random force together ([`SeaDisturbance`]; boxed: it holds the
    /// wave tables).
    Sea(Box<SeaDisturbance>),
}

impl AnyDisturbance {
    /// Bytes this disturbance holds on the heap, beyond `size_of::<AnyDisturbance>()` (the boxed
    /// sea; nothing for the others).
    pub fn heap_bytes(&self) -> usize {
        match self {
            AnyDisturbance::Sea(_) => std::mem::size_of::<SeaDisturbance>(),
            _ => 0,
        }
    }
}

impl Disturbance for AnyDisturbance {
    #[inline]
    fn force(&mut self, t: f64, eta: &Vector3<f64>, nu: &Vector3<f64>) -> Vector3<f64> {
        match self {
            AnyDisturbance::None(d) => d.force(t, eta, nu),
            AnyDisturbance::Constant(d) => d.force(t, eta, nu),
            AnyDisturbance::Sinusoidal(d) => d.force(t, eta, nu),
            AnyDisturbance::GaussMarkov(d) => d.force(t, eta, nu),
            AnyDisturbance::Sea(d) => d.force(t, eta, nu),
        }
    }
    fn bound(&self) -> f64 {
        match self {
            AnyDisturbance::None(d) => d.bound(),
            AnyDisturbance::Constant(d) => d.bound(),
            AnyDisturbance::Sinusoidal(d) => d.bound(),
            AnyDisturbance::GaussMarkov(d) => d.bound(),
            AnyDisturbance::Sea(d) => d.bound(),
        }
    }
    fn reset(&mut self, t0: f64) {
        match self {
            AnyDisturbance::None(d) => d.reset(t0),
            AnyDisturbance::Constant(d) => d.reset(t0),
            AnyDisturbance::Sinusoidal(d) => d.reset(t0),
            AnyDisturbance::GaussMarkov(d) => d.reset(t0),
            AnyDisturbance::Sea(d) => d.reset(t0),
        }
    }
    fn check_horizon(&self, t0: f64, t_end: f64) -> Result<()> {
        match self {
            AnyDisturbance::GaussMarkov(d) => d.check_horizon(t0, t_end),
            AnyDisturbance::Sea(d) => d.check_horizon(t0, t_end),
            _ => Ok(()),
        }
    }
    #[inline]
    fn is_zero(&self) -> bool {
        matches!(self, AnyDisturbance::None(_))
    }
    fn has_current(&self) -> bool {
        match self {
            AnyDisturbance::Sea(d) => d.has_current(),
            _ => false,
        }
    }
    #[inline]
    fn current(&mut self, t: f64) -> CurrentSample {
        match self {
            AnyDisturbance::Sea(d) => d.current(t),
            _ => CurrentSample::default(),
        }
    }
}
