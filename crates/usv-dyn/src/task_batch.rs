//! Many episodes of a task stepped together, with the bookkeeping a vectorised RL environment
//! needs: the decision period, the ends of episodes and the resets. The task is a [`Goal`]:
//! tracking the scenario's time reference ([`crate::task`]) or following its waypoint path
//! ([`crate::path_task`]). The Python package's `usvdyn.gym` and `usvdyn.sb3` environments are
//! thin layers over it.
//!
//! One [`TaskBatch::step`] holds each sub-environment's action for the decision period
//! `control_dt` while its [`Plant`] integrates `substeps` RK4 steps of `control_dt / substeps`
//! (the smallest count with a step no longer than the scenario's `dt`), then for each one:
//!
//! ```text
//! reason = non_finite  if a substep was refused (the state would stop being finite; the
//!                      vessel is kept at its last finite state)
//!        | diverged    if after a substep some |nu_j| > nu_limit_j (the vessel is kept at that
//!                      state) or at the end some |obs_k| > OBS_LIMIT (obs are clipped to it)
//!        | constraint  if some |z1_i| >= b1_i and terminate_on_constraint
//! terminated = reason != none,   reward = task reward (in [0, 1]), or -penalty if terminated
//! truncated  = !terminated and elapsed >= max_steps
//! ```
//!
//! A finished sub-environment is reset in this crate (autoreset): at the next step, whose action
//! it ignores ([`Autoreset::NextStep`], gymnasium's default), or in the same step, its last
//! observation kept aside ([`Autoreset::SameStep`]). So the batch never fails for a state it
//! reached; only bad input (a non-finite action, a row count that is not `n`, a step before the
//! first reset) is refused, and a refused call changes nothing: every check, and every draw of
//! a new episode (pending [`Autoreset::NextStep`] resets, the sub-environments of
//! [`TaskBatch::reset_many`]), is made before the first sub-environment is touched. The
//! [`Autoreset::SameStep`] resets, made after the substeps, cannot fail: [`TaskBatch::new`]
//! refuses the settings under which a draw could (`init_noise` above [`MAX_INIT_NOISE`], a
//! current to randomise in a disturbance that has none).
//!
//! Resets draw from counter-based random numbers ([`crate::random`]): episode `e` of the
//! sub-environment seeded `s` starts at `x0 + init_noise * N(0, 1)` with the normals
//! `counter_normal(s, INIT, 6 e + j)`, and its disturbance seed offset is
//! `counter_u64(s, DISTURBANCE, e)`. With `vessel_spread = x > 0` every coefficient of the
//! vessel is multiplied by its own factor `1 + x (2 u - 1)`, `u = counter_uniform(s, VESSEL,
//! 32 e + k)` (`N_dv` kept equal to `Y_dr`, as `M` must be symmetric). With a current range
//! ([`CurrentRange`]) the episode's earth-frame current is `V (cos beta, sin beta)`,
//! `V = V_lo + (V_hi - V_lo) counter_uniform(s, CURRENT, 2 e)`, `beta = beta_lo + (beta_hi -
//! beta_lo) counter_uniform(s, CURRENT, 2 e + 1)` (the scenario's slow variation, amplitude and
//! period, kept). An episode depends on `(s, e)` only, not on the batch.

use nalgebra::{Vector3, Vector6};

use crate::disturbance::AnyDisturbance;
use crate::error::{check, Result, UsvError};
use crate::path_task::PathTask;
use crate::plant::{Plant, MAX_T};
use crate::plant_actuated::ActuatedPlant;
use crate::random::{counter_normal, counter_u64, counter_uniform};
use crate::reference::{AnyReference, RefSample, Reference as _};
use crate::spec::{CurrentSpec, DisturbanceSpec, ReferenceSpec, ScenarioSpec};
use crate::task::{TrackingTask, OBS_DIM};
use crate::task_plant::TaskPlant;
use crate::vessel::{Vessel, VesselParams};

/// Largest `|obs_k|` of a running episode: beyond it the episode ends as diverged (an `f32`
/// observation stays finite and meaningful).
pub const OBS_LIMIT: f64 = 1.0e6;
/// Most RK4 substeps per decision period.
pub const MAX_SUBSTEPS: u64 = 100_000;

/// Vessels that take all the substeps of a decision period together (a multiple of the lane
/// widths 4 and 8; 64 plants, about 44 kB, stay in a core's cache).
const CHUNK: usize = 64;

/// Random stream of the initial-state noise.
const STREAM_INIT: u64 = 0x1;
/// Random stream of the disturbance seed offsets.
const STREAM_DISTURBANCE: u64 = 0x2;
/// Random stream of the vessel coefficients' factors.
const STREAM_VESSEL: u64 = 0x3;
/// Random stream of the current's speed and direction.
const STREAM_CURRENT: u64 = 0x4;
/// Largest `vessel_spread`.
pub const MAX_VESSEL_SPREAD: f64 = 0.5;
/// Largest standard deviation of the initial-state noise (m, rad, m/s, rad/s): a counter
/// normal is at most 8.6 in magnitude, so every start stays finite (and a start this far off
/// ends its episode as diverged at once).
pub const MAX_INIT_NOISE: f64 = 1.0e6;
/// Largest current speed (m/s) of a [`CurrentRange`].
pub const MAX_CURRENT_SPEED: f64 = 100.0;

/// What the episodes aim at.
#[derive(Debug, Clone)]
pub enum Goal {
    /// Track the scenario's time reference: the observation and reward of [`TrackingTask`].
    Reference(AnyReference),
    /// Follow the scenario's waypoint path: the observation and reward of [`PathTask`].
    Path(PathTask),
}

impl Goal {
    /// The goal `spec`'s `[reference]` section gives: [`Goal::Path`] (with the cross-track bound
    /// `cross_track_limit`, m) for waypoints, [`Goal::Reference`] for a time reference.
    pub fn of(spec: &ScenarioSpec, cross_track_limit: f64) -> Result<Self> {
        match &spec.reference {
            ReferenceSpec::Waypoints(w) => Ok(Goal::Path(PathTask::new(&w.build()?, cross_track_limit)?)),
            _ => Ok(Goal::Reference(spec.reference()?)),
        }
    }
}

/// Ranges the current of each episode is drawn from, uniformly (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurrentRange {
    /// `[V_lo, V_hi]` (m/s), `0 <= V_lo <= V_hi <= MAX_CURRENT_SPEED`.
    pub speed: [f64; 2],
    /// `[beta_lo, beta_hi]` (rad, earth frame, the direction the current flows towards),
    /// finite, `beta_lo <= beta_hi`.
    pub direction: [f64; 2],
}

/// When a finished sub-environment is reset (gymnasium's `AutoresetMode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Autoreset {
    /// At the next step, which ignores its action and returns the first observation, reward 0.
    NextStep,
    /// In the step that ended it: the returned observation is the new episode's first, the last
    /// one of the finished episode is in the step's `final_*` outputs.
    SameStep,
}

/// Why an episode ended by termination (`None`: it did not).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum EndReason {
    /// Not terminated.
    None = 0,
    /// Some `|z1_i| >= b1_i` (with `terminate_on_constraint`).
    Constraint = 1,
    /// Some `|nu_j| > nu_limit_j` or `|obs_k| > OBS_LIMIT`.
    Diverged = 2,
    /// A substep was refused: the state would have stopped being finite.
    NonFinite = 3,
}

/// The episode settings of a [`TaskBatch`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeOptions {
    /// Decision period (s): each action is held this long.
    pub control_dt: f64,
    /// Steps after which an episode is truncated (>= 1).
    pub max_steps: u64,
    /// End the episode when `z1` leaves `|z1_i| < b1_i`.
    pub terminate_on_constraint: bool,
    /// Standard deviations of the initial-state noise, `[x, y, psi, u, v, r]` (>= 0).
    pub init_noise: Vector6<f64>,
    /// Draw a new disturbance realisation (seed offset) each episode.
    pub randomize_disturbance: bool,
    /// `|u|, |v|` (m/s), `|r|` (rad/s) above which an episode ends as diverged (> 0).
    pub nu_limit: Vector3<f64>,
    /// Relative spread `x` in `[0, MAX_VESSEL_SPREAD]` of each vessel coefficient per episode
    /// (domain randomisation; 0: the scenario's vessel every episode).
    pub vessel_spread: f64,
    /// Draw each episode's current from these ranges (domain randomisation; `None`: the
    /// scenario's current every episode).
    pub current: Option<CurrentRange>,
    /// When finished sub-environments are reset.
    pub autoreset: Autoreset,
}

/// A sub-environment's bookkeeping.
#[derive(Debug, Clone, Copy, Default)]
struct Episode {
    seed: u64,
    /// Episodes started since `seed` was set (the next reset draws episode `count`).
    count: u64,
    elapsed: u64,
    /// Finished, to be reset at the next step ([`Autoreset::NextStep`]).
    pending: bool,
    ready: bool,
    /// The active segment ([`Goal::Path`]).
    segment: usize,
}

/// A new episode of one sub-environment, drawn before anything is changed.
#[derive(Debug)]
struct Start<P> {
    plant: P,
    episode: Episode,
}

/// What one sub-environment's step gave: written into the caller's buffers.
#[derive(Debug)]
pub struct StepBuffers<'a> {
    /// `(n, OBS_DIM)` observations (after an autoreset in [`Autoreset::SameStep`]: the new one).
    pub obs: &'a mut [f32],
    /// `(n, 3)` `z1` at those observations.
    pub z1: &'a mut [f64],
    /// `(n,)` time (s) of the observations.
    pub t: &'a mut [f64],
    /// `(n,)` rewards.
    pub reward: &'a mut [f64],
    /// `(n,)` terminated flags.
    pub terminated: &'a mut [bool],
    /// `(n,)` truncated flags.
    pub truncated: &'a mut [bool],
    /// `(n,)` [`EndReason`] codes.
    pub reason: &'a mut [u8],
    /// `(n, OBS_DIM)`: the last observation of an episode that ended in this step
    /// ([`Autoreset::SameStep`] only; untouched otherwise).
    pub final_obs: &'a mut [f32],
    /// `(n, 3)`: `z1` at `final_obs`.
    pub final_z1: &'a mut [f64],
    /// `(n,)`: time at `final_obs`.
    pub final_t: &'a mut [f64],
}

impl StepBuffers<'_> {
    /// Every buffer has its length for `n` sub-environments.
    fn check(&self, n: usize) -> Result<()> {
        let lens = [
            ("obs", self.obs.len(), n * OBS_DIM),
            ("z1", self.z1.len(), 3 * n),
            ("t", self.t.len(), n),
            ("reward", self.reward.len(), n),
            ("terminated", self.terminated.len(), n),
            ("truncated", self.truncated.len(), n),
            ("reason", self.reason.len(), n),
            ("final_obs", self.final_obs.len(), n * OBS_DIM),
            ("final_z1", self.final_z1.len(), 3 * n),
            ("final_t", self.final_t.len(), n),
        ];
        match lens.iter().find(|(_, got, want)| got != want) {
            Some((name, got, want)) => Err(UsvError::invalid(
                *name,
                format!("{got} numbers"),
                format!("must have {want}"),
            )),
            None => Ok(()),
        }
    }
}

/// `n` tracking episodes on the plant of one scenario, driven by forces (the default `P`) or
/// by actuator commands ([`ActuatedTaskBatch`]; [`crate::task_plant`]).
#[derive(Debug, Clone)]
pub struct TaskBatch<P: TaskPlant = Plant<AnyDisturbance>> {
    task: TrackingTask,
    goal: Goal,
    disturbance: DisturbanceSpec,
    vessel: Vessel,
    opts: EpisodeOptions,
    substeps: u64,
    h: f64,
    x0: Vector6<f64>,
    plants: Vec<P>,
    episodes: Vec<Episode>,
    taus: Vec<P::Input>,
    /// Per sub-environment, a state to go back to after the substeps: set for a vessel reset at
    /// this step (it does not move) or one whose substep was refused (its last finite state).
    hold: Vec<Option<(P::Snapshot, EndReason)>>,
    /// The end of a decision period, lane-wise ([`TaskBatch::step`]).
    end: EndBuffers,
}

/// What [`TaskBatch::step`] computes for all its sub-environments before their outcomes:
/// `(sin psi, cos psi)` and the reference sample of each (for [`Goal::Reference`]), and the
/// reference samples by time (direct-mapped on the bits of `t`: the episodes of a batch stand
/// at the few instants of their common time grid). Kept between steps for their memory only.
#[derive(Debug, Clone)]
struct EndBuffers {
    psi: Vec<f64>,
    sin: Vec<f64>,
    cos: Vec<f64>,
    held: Vec<Option<EndReason>>,
    samples: Vec<RefSample>,
    by_time: Vec<(u64, RefSample)>,
}

/// Slots of [`EndBuffers::by_time`] (a power of two).
const SAMPLE_SLOTS: usize = 256;

impl EndBuffers {
    fn new(n: usize) -> Self {
        EndBuffers {
            psi: vec![0.0; n],
            sin: vec![0.0; n],
            cos: vec![0.0; n],
            held: vec![None; n],
            samples: vec![RefSample::default(); n],
            // `u64::MAX` is a NaN's bits, never a time's: every slot starts empty.
            by_time: vec![(u64::MAX, RefSample::default()); SAMPLE_SLOTS],
        }
    }

    /// `r.sample(t)`, from the slot of `t` when it holds `t` (a reference is a pure function of
    /// time: the same bits).
    fn sample(&mut self, r: &AnyReference, t: f64) -> RefSample {
        let key = t.to_bits();
        // Fibonacci hashing of the bits onto the slots.
        let slot = (key.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> (64 - SAMPLE_SLOTS.trailing_zeros())) as usize;
        let (k, rf) = &mut self.by_time[slot];
        if *k != key {
            (*k, *rf) = (key, r.sample(t));
        }
        *rf
    }
}

/// Tracking episodes of a vessel driven by actuator commands: an action has one value per
/// device, scaled to its command limits ([`crate::task_plant`]).
pub type ActuatedTaskBatch = TaskBatch<ActuatedPlant<AnyDisturbance>>;

impl TaskBatch {
    /// `n` sub-environments on `spec`'s plant driven by forces, with the action map and reward
    /// of `task`, towards `goal`; each needs a [`TaskBatch::reset`] before its first step.
    pub fn new(spec: &ScenarioSpec, n: usize, task: TrackingTask, goal: Goal, opts: EpisodeOptions) -> Result<Self> {
        Self::build(spec, n, task, goal, opts)
    }
}

impl ActuatedTaskBatch {
    /// As [`TaskBatch::new`] on `spec`'s actuated plant (its `[actuators]` section; the
    /// force box of `task` is then unused): actions have one value per device.
    pub fn actuated(
        spec: &ScenarioSpec,
        n: usize,
        task: TrackingTask,
        goal: Goal,
        opts: EpisodeOptions,
    ) -> Result<Self> {
        Self::build(spec, n, task, goal, opts)
    }
}

impl<P: TaskPlant> TaskBatch<P> {
    /// `n` sub-environments on `spec`'s plant of kind `P` ([`TaskBatch::new`]).
    pub fn build(spec: &ScenarioSpec, n: usize, task: TrackingTask, goal: Goal, opts: EpisodeOptions) -> Result<Self> {
        if n == 0 {
            return Err(UsvError::invalid("num_envs", 0, "must be >= 1"));
        }
        let per_env = std::mem::size_of::<P>()
            + std::mem::size_of::<P::Snapshot>()
            + spec.disturbance.build()?.heap_bytes()
            + std::mem::size_of::<Episode>()
            + std::mem::size_of::<Option<(P::Snapshot, EndReason)>>()
            + std::mem::size_of::<P::Input>();
        crate::plant_batch::check_batch_memory("num_envs", n, per_env)?;
        check::positive("control_dt", opts.control_dt)?;
        check::positive("dt", spec.dt)?;
        let substeps = (opts.control_dt / spec.dt * (1.0 - 1e-12)).ceil().max(1.0);
        if substeps > MAX_SUBSTEPS as f64 {
            return Err(UsvError::invalid(
                "control_dt",
                opts.control_dt,
                format!(
                    "needs {substeps:e} substeps of dt = {}; at most {MAX_SUBSTEPS}",
                    spec.dt
                ),
            ));
        }
        if opts.max_steps == 0 {
            return Err(UsvError::invalid("max_episode_steps", 0, "must be >= 1"));
        }
        if opts.max_steps as f64 * opts.control_dt > MAX_T {
            return Err(UsvError::invalid(
                "max_episode_steps",
                opts.max_steps,
                format!("an episode of max_episode_steps * control_dt must not pass {MAX_T:e} s"),
            ));
        }
        for j in 0..6 {
            let name = format!("init_noise[{j}]");
            if check::non_negative(&name, opts.init_noise[j])? > MAX_INIT_NOISE {
                return Err(UsvError::invalid(
                    name,
                    opts.init_noise[j],
                    format!("must not exceed {MAX_INIT_NOISE:e}"),
                ));
            }
        }
        if let Some(c) = opts.current {
            check_current(&c, &spec.disturbance)?;
        }
        check::positive3("nu_limit", &opts.nu_limit)?;
        check::non_negative("randomize_vessel", opts.vessel_spread)?;
        if opts.vessel_spread > MAX_VESSEL_SPREAD {
            return Err(UsvError::invalid(
                "randomize_vessel",
                opts.vessel_spread,
                format!("must be in [0, {MAX_VESSEL_SPREAD}]"),
            ));
        }
        let plant = P::build(spec)?;
        let vessel = plant.plant().model().vessel;
        let (eta, nu) = (Vector3::from(spec.initial.eta), Vector3::from(spec.initial.nu));
        Ok(TaskBatch {
            task,
            goal,
            disturbance: spec.disturbance,
            vessel,
            opts,
            substeps: substeps as u64,
            h: opts.control_dt / substeps,
            x0: Vector6::new(eta[0], eta[1], eta[2], nu[0], nu[1], nu[2]),
            plants: vec![plant; n],
            episodes: vec![Episode::default(); n],
            taus: vec![P::idle(); n],
            hold: vec![None; n],
            end: EndBuffers::new(n),
        })
    }

    /// Number of sub-environments.
    pub fn len(&self) -> usize {
        self.plants.len()
    }

    /// Never true (a batch has at least one sub-environment).
    pub fn is_empty(&self) -> bool {
        self.plants.is_empty()
    }

    /// RK4 substeps per decision period and their length (s).
    pub fn substeps(&self) -> (u64, f64) {
        (self.substeps, self.h)
    }

    /// The settings.
    pub fn options(&self) -> &EpisodeOptions {
        &self.opts
    }

    /// The sub-environments' plants.
    pub fn plants(&self) -> &[P] {
        &self.plants
    }

    /// Values per action (3 forces; one per device).
    pub fn action_len(&self) -> usize {
        self.plants[0].actions()
    }

    /// Steps of the running episode of each sub-environment.
    pub fn elapsed(&self) -> impl Iterator<Item = u64> + '_ {
        self.episodes.iter().map(|e| e.elapsed)
    }

    /// Start a new episode of sub-environment `i` (`i < len()`): with `seed`, its stream is
    /// restarted at `seed` (episode 0); without, it draws its next episode. Refused with
    /// nothing changed.
    pub fn reset(&mut self, i: usize, seed: Option<u64>) -> Result<()> {
        let n = self.plants.len();
        if i >= n {
            return Err(UsvError::invalid("index", i, format!("must be < num_envs = {n}")));
        }
        let start = self.draw(i, seed)?;
        self.begin(i, start);
        Ok(())
    }

    /// Reset every sub-environment `i` with `mask[i]`, with `seeds[i]` as [`TaskBatch::reset`];
    /// all or nothing: every new episode is drawn before the first is started.
    pub fn reset_many(&mut self, mask: &[bool], seeds: &[Option<u64>]) -> Result<()> {
        let n = self.plants.len();
        if mask.len() != n || seeds.len() != n {
            return Err(UsvError::invalid(
                "reset_mask",
                format!("{} flags and {} seeds", mask.len(), seeds.len()),
                format!("must have one per sub-environment ({n})"),
            ));
        }
        let starts = (0..n)
            .filter(|&i| mask[i])
            .map(|i| Ok((i, self.draw(i, seeds[i])?)))
            .collect::<Result<Vec<_>>>()?;
        for (i, start) in starts {
            self.begin(i, start);
        }
        Ok(())
    }

    /// The next episode of sub-environment `i` (episode 0 of `seed` when given), changing
    /// nothing: its plant at the drawn start, with the episode's vessel and disturbance.
    fn draw(&self, i: usize, seed: Option<u64>) -> Result<Start<P>> {
        let ep = &self.episodes[i];
        let (s, e) = seed.map_or((ep.seed, ep.count), |s| (s, 0));
        let mut x = self.x0;
        for j in 0..6 {
            if self.opts.init_noise[j] > 0.0 {
                x[j] += self.opts.init_noise[j] * counter_normal(s, STREAM_INIT, 6 * e + j as u64);
            }
        }
        let mut p = self.plants[i].clone();
        if self.opts.vessel_spread > 0.0 {
            let q = perturbed(self.vessel.params(), self.opts.vessel_spread, s, e);
            // A draw the vessel's validation refuses keeps the scenario's vessel (none does for
            // the CyberShip II sets at spreads up to MAX_VESSEL_SPREAD: M stays positive definite).
            p.model_mut().vessel = Vessel::with_coriolis(q, self.vessel.coriolis_form()).unwrap_or(self.vessel);
        }
        let mut d = self.disturbance;
        if self.opts.randomize_disturbance {
            d = d.reseeded(counter_u64(s, STREAM_DISTURBANCE, e));
        }
        if let Some(c) = &self.opts.current {
            let u = |k| counter_uniform(s, STREAM_CURRENT, 2 * e + k);
            let speed = c.speed[0] + (c.speed[1] - c.speed[0]) * u(0);
            let beta = c.direction[0] + (c.direction[1] - c.direction[0]) * u(1);
            d = with_current(d, [speed * beta.cos(), speed * beta.sin()])?;
        }
        let randomized = self.opts.randomize_disturbance && self.disturbance != DisturbanceSpec::None;
        if randomized || self.opts.current.is_some() {
            p.model_mut().disturbance = d.build()?;
        }
        p.restart(x.fixed_rows::<3>(0).into_owned(), x.fixed_rows::<3>(3).into_owned())?;
        let segment = match &self.goal {
            Goal::Path(path) => path.advance(0, p.plant().state()),
            Goal::Reference(_) => 0,
        };
        Ok(Start {
            plant: p,
            episode: Episode {
                seed: s,
                count: e + 1,
                elapsed: 0,
                pending: false,
                ready: true,
                segment,
            },
        })
    }

    /// Start the drawn episode.
    fn begin(&mut self, i: usize, start: Start<P>) {
        self.plants[i] = start.plant;
        self.episodes[i] = start.episode;
    }

    /// Observation and errors of sub-environment `i` now (`obs` has `OBS_DIM` numbers,
    /// `errors` 3: `z1` for [`Goal::Reference`], `[e, chi_e, v_p - U_d]` for [`Goal::Path`]).
    pub fn observe(&self, i: usize, obs: &mut [f32], errors: &mut [f64]) {
        let (o, z) = self.observation(i);
        for (dst, src) in obs.iter_mut().zip(o) {
            *dst = src.clamp(-OBS_LIMIT, OBS_LIMIT) as f32;
        }
        errors.copy_from_slice(z.as_slice());
    }

    /// The goal's observation and errors of sub-environment `i` (unclipped).
    #[inline]
    fn observation(&self, i: usize) -> ([f64; OBS_DIM], Vector3<f64>) {
        let p = self.plants[i].plant();
        match &self.goal {
            Goal::Reference(r) => self.task.observe(p.state(), &r.sample(p.t())),
            Goal::Path(path) => path.observe(self.episodes[i].segment, p.state()),
        }
    }

    /// The goal's reward and constraint flag for `errors` after the action `a`.
    #[inline]
    fn reward(&self, errors: &Vector3<f64>, a: &[f64]) -> (f64, bool) {
        match &self.goal {
            Goal::Reference(_) => self.task.reward(errors, a),
            Goal::Path(path) => path.reward(&self.task, errors, a),
        }
    }

    /// One decision period of every sub-environment under `actions[i]` (in `[-1, 1]^m`, clipped;
    /// each must be finite), with autoreset. Refused, with nothing changed, when an action is
    /// not finite or a sub-environment was never reset.
    pub fn step(&mut self, actions: &[P::Action], mut out: StepBuffers<'_>) -> Result<()> {
        let n = self.plants.len();
        if actions.len() != n {
            return Err(UsvError::invalid(
                "actions",
                format!("{} rows", actions.len()),
                format!("must have one row per sub-environment ({n})"),
            ));
        }
        out.check(n)?;
        if let Some(i) = self.episodes.iter().position(|e| !e.ready) {
            return Err(UsvError::invalid(
                "actions",
                format!("a step of sub-environment {i}"),
                "every sub-environment must be reset before its first step",
            ));
        }
        for (i, a) in actions.iter().enumerate() {
            self.taus[i] = self.plants[i].input(&self.task, a).map_err(|e| match e {
                UsvError::InvalidParameter { name, value, reason } if n > 1 => UsvError::InvalidParameter {
                    name: name.replacen("action[", &format!("action[{i}, "), 1),
                    value,
                    reason,
                },
                other => other,
            })?;
        }
        // NEXT_STEP: the finished ones start over now and stand still during this step. All
        // drawn first, so that a refusal leaves every sub-environment as it was.
        let starts = (0..n)
            .filter(|&i| self.episodes[i].pending)
            .map(|i| Ok((i, self.draw(i, None)?)))
            .collect::<Result<Vec<_>>>()?;
        for (i, start) in starts {
            self.begin(i, start);
            self.hold[i] = Some((self.plants[i].snapshot(), EndReason::None));
        }
        let (h, limit, substeps) = (self.h, self.opts.nu_limit, self.substeps);
        let past = |p: &P| (0..3).any(|j| p.plant().state()[3 + j].abs() > limit[j]);
        // A chunk of vessels takes all its substeps while it is in cache, then the next: first
        // together where the plant type can (in lanes, each group over all its substeps), then
        // each vessel's remaining substeps one by one.
        let chunks = self
            .plants
            .chunks_mut(CHUNK)
            .zip(self.taus.chunks(CHUNK))
            .zip(self.hold.chunks_mut(CHUNK));
        for ((plants, taus), hold) in chunks {
            let m = plants.len();
            let (mut watched, mut taken) = ([false; CHUNK], [0u64; CHUNK]);
            for (w, held) in watched.iter_mut().zip(hold.iter()) {
                *w = held.is_none();
            }
            P::step_together(plants, taus, h, substeps, &watched[..m], limit, &mut taken[..m]);
            for i in 0..m {
                // Taken together: no watched vessel passed `nu_limit` before its last substep.
                if taken[i] > 0 && hold[i].is_none() && past(&plants[i]) {
                    hold[i] = Some((plants[i].snapshot(), EndReason::Diverged));
                }
                for _ in taken[i]..substeps {
                    // A refused substep keeps the vessel's last finite state for the end of the
                    // period.
                    P::step_each(&mut plants[i..=i], &taus[i..=i], h, |_, p| {
                        if hold[i].is_none() {
                            hold[i] = Some((p.snapshot(), EndReason::NonFinite));
                        }
                    });
                    // A vessel past `nu_limit` is kept where it first was, before it runs away
                    // further.
                    if hold[i].is_none() && past(&plants[i]) {
                        hold[i] = Some((plants[i].snapshot(), EndReason::Diverged));
                    }
                }
            }
        }
        // Every vessel where the period leaves it, then (tracking a time reference) the
        // heading's sin/cos of all of them in lanes and each one's reference sample, then the
        // outcomes one by one.
        for i in 0..n {
            self.end.held[i] = self.hold[i].take().map(|(snap, reason)| {
                self.plants[i].restore(&snap);
                reason
            });
        }
        if let Goal::Reference(r) = &self.goal {
            let end = &mut self.end;
            for (psi, p) in end.psi.iter_mut().zip(&self.plants) {
                *psi = p.plant().state()[2];
            }
            crate::trig::sin_cos_slice(&end.psi, &mut end.sin, &mut end.cos);
            for i in 0..n {
                end.samples[i] = end.sample(r, self.plants[i].plant().t());
            }
        }
        for (i, a) in actions.iter().enumerate() {
            self.finish(i, a, &mut out)?;
        }
        Ok(())
    }

    /// The end of sub-environment `i`'s step: outcome, reward, flags, autoreset.
    fn finish(&mut self, i: usize, action: &P::Action, out: &mut StepBuffers<'_>) -> Result<()> {
        let (o, z) = (i * OBS_DIM..(i + 1) * OBS_DIM, 3 * i..3 * i + 3);
        let held = self.end.held[i];
        if let Some(reason) = held {
            if reason == EndReason::None {
                // Reset at this step: the first observation, reward 0.
                self.observe(i, &mut out.obs[o], &mut out.z1[z]);
                (
                    out.t[i],
                    out.reward[i],
                    out.terminated[i],
                    out.truncated[i],
                    out.reason[i],
                ) = (self.plants[i].plant().t(), 0.0, false, false, 0);
                return Ok(());
            }
        }
        if let Goal::Path(path) = &self.goal {
            self.episodes[i].segment = path.advance(self.episodes[i].segment, self.plants[i].plant().state());
        }
        let (obs, z1) = match &self.goal {
            Goal::Reference(_) => {
                let (x, end) = (self.plants[i].plant().state(), &self.end);
                self.task.observe_turned(x, &end.samples[i], (end.sin[i], end.cos[i]))
            }
            Goal::Path(_) => self.observation(i),
        };
        let (r, outside) = self.reward(&z1, self.plants[i].values(action));
        let ep = &mut self.episodes[i];
        ep.elapsed += 1;
        let p = self.plants[i].plant();
        let nu = p.nu();
        let reason = if let Some(reason) = held {
            reason
        } else if (0..3).any(|j| nu[j].abs() > self.opts.nu_limit[j]) || obs.iter().any(|v| v.abs() > OBS_LIMIT) {
            EndReason::Diverged
        } else if outside && self.opts.terminate_on_constraint {
            EndReason::Constraint
        } else {
            EndReason::None
        };
        let terminated = reason != EndReason::None;
        let truncated = !terminated && ep.elapsed >= self.opts.max_steps;
        // Clipped: only an episode that ends (diverged, non_finite) can reach the clip.
        for (dst, src) in out.obs[o.clone()].iter_mut().zip(obs) {
            *dst = src.clamp(-OBS_LIMIT, OBS_LIMIT) as f32;
        }
        out.z1[z.clone()].copy_from_slice(z1.as_slice());
        out.t[i] = p.t();
        out.reward[i] = if terminated { self.task.terminal_reward() } else { r };
        (out.terminated[i], out.truncated[i], out.reason[i]) = (terminated, truncated, reason as u8);
        if terminated || truncated {
            match self.opts.autoreset {
                Autoreset::NextStep => ep.pending = true,
                Autoreset::SameStep => {
                    out.final_obs[o.clone()].copy_from_slice(&out.obs[o.clone()]);
                    out.final_z1[z.clone()].copy_from_slice(&out.z1[z.clone()]);
                    out.final_t[i] = out.t[i];
                    // Cannot fail: `new` refused every setting under which a draw could.
                    let start = self.draw(i, None)?;
                    self.begin(i, start);
                    self.observe(i, &mut out.obs[o], &mut out.z1[z]);
                    out.t[i] = self.plants[i].plant().t();
                }
            }
        }
        Ok(())
    }
}

/// `p` with each coefficient multiplied by `1 + spread (2 u_k - 1)` (module docs), `N_dv = Y_dr`.
fn perturbed(p: &VesselParams, spread: f64, seed: u64, episode: u64) -> VesselParams {
    let mut q = *p;
    let fields = [
        &mut q.m,
        &mut q.iz,
        &mut q.xg,
        &mut q.x_du,
        &mut q.y_dv,
        &mut q.y_dr,
        &mut q.n_dr,
        &mut q.x_u,
        &mut q.x_uu,
        &mut q.x_uuu,
        &mut q.y_v,
        &mut q.y_vv,
        &mut q.y_rv,
        &mut q.y_r,
        &mut q.y_vr,
        &mut q.y_rr,
        &mut q.n_v,
        &mut q.n_vv,
        &mut q.n_rv,
        &mut q.n_r,
        &mut q.n_vr,
        &mut q.n_rr,
    ];
    for (k, v) in fields.into_iter().enumerate() {
        *v *= 1.0 + spread * (2.0 * counter_uniform(seed, STREAM_VESSEL, 32 * episode + k as u64) - 1.0);
    }
    q.n_dv = q.y_dr;
    q
}

/// Refuse a current range that is out of bounds or that `d` cannot carry.
fn check_current(c: &CurrentRange, d: &DisturbanceSpec) -> Result<()> {
    let [lo, hi] = c.speed;
    check::non_negative("randomize_current.speed[0]", lo)?;
    check::non_negative("randomize_current.speed[1]", hi)?;
    if lo > hi || hi > MAX_CURRENT_SPEED {
        return Err(UsvError::invalid(
            "randomize_current.speed",
            format!("[{lo}, {hi}]"),
            format!("must be a range [lo, hi] with 0 <= lo <= hi <= {MAX_CURRENT_SPEED} m/s"),
        ));
    }
    let [a, b] = c.direction;
    check::finite("randomize_current.direction[0]", a)?;
    check::finite("randomize_current.direction[1]", b)?;
    if a > b || (b - a).abs() > 1.0e3 {
        return Err(UsvError::invalid(
            "randomize_current.direction",
            format!("[{a}, {b}]"),
            "must be a range [lo, hi] (rad) with lo <= hi and hi - lo <= 1000",
        ));
    }
    with_current(*d, [hi, 0.0])?.build().map(|_| ())
}

/// `d` with the earth-frame current `velocity` (m/s): the sea's current replaced (its slow
/// variation kept) or added (constant); none and a random force become a sea with a current.
fn with_current(d: DisturbanceSpec, velocity: [f64; 2]) -> Result<DisturbanceSpec> {
    let current = |c: Option<CurrentSpec>| {
        Some(match c {
            Some(c) => CurrentSpec { velocity, ..c },
            None => CurrentSpec {
                velocity,
                amplitude: 0.0,
                period: 1.0,
            },
        })
    };
    match d {
        DisturbanceSpec::Sea {
            current: c,
            waves,
            random,
            wind,
        } => Ok(DisturbanceSpec::Sea {
            current: current(c),
            waves,
            random,
            wind,
        }),
        DisturbanceSpec::None => Ok(DisturbanceSpec::Sea {
            current: current(None),
            waves: None,
            random: None,
            wind: None,
        }),
        DisturbanceSpec::GaussMarkov(g) => Ok(DisturbanceSpec::Sea {
            current: current(None),
            waves: None,
            random: Some(g),
            wind: None,
        }),
        DisturbanceSpec::Constant { .. } | DisturbanceSpec::Sinusoidal { .. } => Err(UsvError::invalid(
            "randomize_current",
            "a constant or sinusoidal disturbance",
            "a current is part of the sea: needs a disturbance of kind none, gauss_markov or sea",
        )),
    }
}
