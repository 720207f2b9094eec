//! Environmental disturbances `H` of eq. (4) (body-frame forces and moment), bounded as in
//! Assumption 3 (`|H| <= h_m`), and the sea (current, waves, wind). The controller never sees
//! them.
//!
//! Files, bottom up: [`force`] (the [`Disturbance`] trait, frames, the current sample),
//! [`simple`] (none, constant, sinusoidal), [`gauss_markov`] (a seeded bounded random force),
//! [`sea`] (current, waves, wind and their sum), [`any`] (every built-in one behind one type).

pub mod any;
pub mod force;
pub mod gauss_markov;
pub mod sea;
pub mod simple;

pub use any::AnyDisturbance;
pub use force::{CurrentSample, Disturbance, Frame};
pub use gauss_markov::{GaussMarkovDisturbance, MAX_KNOTS_PER_RUN};
pub use sea::SeaDisturbance;
pub use simple::{ConstantDisturbance, NoDisturbance, SinusoidalDisturbance};
