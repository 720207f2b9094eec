//! Many independent plants stepped together: what a vectorised RL environment, a Python MPC
//! rolling out candidates or a Monte Carlo of open-loop manoeuvres needs. Each vessel is a
//! [`Plant`] (the one implementation of eqs. (4)-(5)); a step of the batch is all or nothing.

use nalgebra::Vector3;

use crate::disturbance::Disturbance;
use crate::error::{check, Result, UsvError};
use crate::plant::{Plant, PlantSnapshot};

/// `n` plants with their own states, times and disturbances.
#[derive(Debug, Clone)]
pub struct PlantBatch<D> {
    plants: Vec<Plant<D>>,
    saved: Vec<PlantSnapshot>,
}

impl<D: Disturbance> PlantBatch<D> {
    /// A batch of the given plants (at least one).
    pub fn new(plants: Vec<Plant<D>>) -> Result<Self> {
        if plants.is_empty() {
            return Err(UsvError::invalid("n", 0, "a batch needs at least one vessel"));
        }
        let saved = plants.iter().map(Plant::snapshot).collect();
        Ok(PlantBatch { plants, saved })
    }

    pub fn len(&self) -> usize {
        self.plants.len()
    }

    /// Never true (a batch has at least one vessel).
    pub fn is_empty(&self) -> bool {
        self.plants.is_empty()
    }

    pub fn plants(&self) -> &[Plant<D>] {
        &self.plants
    }

    /// One vessel, to reset or step alone.
    pub fn plant_mut(&mut self, i: usize) -> Option<&mut Plant<D>> {
        self.plants.get_mut(i)
    }

    /// Check a whole batch of forces before anything moves: `taus[i, j]` must be finite.
    fn check_taus(&self, taus: &[Vector3<f64>], dt: f64) -> Result<()> {
        if taus.len() != self.plants.len() {
            return Err(UsvError::invalid(
                "taus",
                format!("{} rows", taus.len()),
                format!("must have one row per vessel ({})", self.plants.len()),
            ));
        }
        check::positive("dt", dt)?;
        for (i, tau) in taus.iter().enumerate() {
            if let Some(j) = tau.iter().position(|v| !v.is_finite()) {
                return Err(UsvError::invalid(
                    format!("taus[{i}, {j}]"),
                    tau[j],
                    "must be a finite number",
                ));
            }
        }
        Ok(())
    }

    /// Step every vessel `i` by `dt` under `taus[i]`, on this thread. All or nothing: if one
    /// vessel's step is refused, every vessel is put back where it was and the error names it.
    pub fn step(&mut self, taus: &[Vector3<f64>], dt: f64) -> Result<()> {
        self.check_taus(taus, dt)?;
        self.save();
        let failed = self
            .plants
            .iter_mut()
            .zip(taus)
            .enumerate()
            .find_map(|(i, (p, tau))| p.step(tau, dt).err().map(|e| (i, e)));
        self.finish(failed)
    }

    /// As [`PlantBatch::step`], on the threads of `pool` (vessels split into chunks of at least
    /// `min_chunk`). The result is the same, bit for bit, as the sequential step.
    #[cfg(feature = "parallel")]
    pub fn par_step(&mut self, taus: &[Vector3<f64>], dt: f64, pool: &rayon::ThreadPool, min_chunk: usize) -> Result<()>
    where
        D: Send,
    {
        use rayon::prelude::*;
        self.check_taus(taus, dt)?;
        self.save();
        let failed = pool.install(|| {
            self.plants
                .par_iter_mut()
                .zip(taus.par_iter())
                .enumerate()
                .with_min_len(min_chunk.max(1))
                .filter_map(|(i, (p, tau))| p.step(tau, dt).err().map(|e| (i, e)))
                .min_by_key(|(i, _)| *i)
        });
        self.finish(failed)
    }

    fn save(&mut self) {
        for (s, p) in self.saved.iter_mut().zip(&self.plants) {
            *s = p.snapshot();
        }
    }

    fn finish(&mut self, failed: Option<(usize, UsvError)>) -> Result<()> {
        let Some((i, e)) = failed else {
            return Ok(());
        };
        for (p, s) in self.plants.iter_mut().zip(&self.saved) {
            p.restore(s);
        }
        Err(match e {
            UsvError::NonFinite { t, what } => UsvError::NonFinite {
                t,
                what: format!("vessel {i}: {what}"),
            },
            UsvError::InvalidParameter { name, value, reason } => UsvError::InvalidParameter {
                name: format!("vessel {i}: {name}"),
                value,
                reason,
            },
            other => other,
        })
    }
}
