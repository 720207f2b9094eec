//! The batch of tracking episodes (`usv_dyn::task_batch`): a sub-environment's episodes depend on
//! its seed only; autoreset in both modes; what a run reaches ends an episode instead of failing.

use nalgebra::{Vector3, Vector6};
use usv_dyn::spec::{SaturationSpec, ScenarioSpec};
use usv_dyn::task::{TrackingTask, OBS_DIM};
use usv_dyn::task_batch::{Autoreset, EndReason, EpisodeOptions, StepBuffers, TaskBatch};
use usv_dyn::vessel::VesselParams;

/// Outputs of one step of `n` sub-environments.
struct Out {
    obs: Vec<f32>,
    z1: Vec<f64>,
    t: Vec<f64>,
    reward: Vec<f64>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    reason: Vec<u8>,
    final_obs: Vec<f32>,
    final_z1: Vec<f64>,
    final_t: Vec<f64>,
}

impl Out {
    fn new(n: usize) -> Self {
        Out {
            obs: vec![0.0; n * OBS_DIM],
            z1: vec![0.0; 3 * n],
            t: vec![0.0; n],
            reward: vec![0.0; n],
            terminated: vec![false; n],
            truncated: vec![false; n],
            reason: vec![0; n],
            final_obs: vec![0.0; n * OBS_DIM],
            final_z1: vec![0.0; 3 * n],
            final_t: vec![0.0; n],
        }
    }
    fn buffers(&mut self) -> StepBuffers<'_> {
        StepBuffers {
            obs: &mut self.obs,
            z1: &mut self.z1,
            t: &mut self.t,
            reward: &mut self.reward,
            terminated: &mut self.terminated,
            truncated: &mut self.truncated,
            reason: &mut self.reason,
            final_obs: &mut self.final_obs,
            final_z1: &mut self.final_z1,
            final_t: &mut self.final_t,
        }
    }
}

fn options(autoreset: Autoreset, terminate: bool) -> EpisodeOptions {
    EpisodeOptions {
        control_dt: 0.2,
        max_steps: 40,
        terminate_on_constraint: terminate,
        init_noise: Vector6::new(0.2, 0.2, 0.1, 0.05, 0.05, 0.02),
        randomize_disturbance: true,
        nu_limit: Vector3::repeat(10.0),
        vessel_spread: 0.0,
        autoreset,
    }
}

fn batch(spec: &ScenarioSpec, n: usize, opts: EpisodeOptions) -> TaskBatch {
    let task = TrackingTask::new(spec.saturation.tau_max.into(), Vector3::new(4.6, 0.57, 0.14), 0.1, 0.0).unwrap();
    TaskBatch::new(spec, n, task, opts).unwrap()
}

fn skjetne() -> ScenarioSpec {
    let mut spec = ScenarioSpec::paper();
    spec.vessel.params = VesselParams::cybership2_skjetne2004();
    spec.dt = 0.05;
    spec
}

/// Deterministic actions in [-1, 1]^3 for step `k` of sub-environment `i`.
fn action(k: usize, i: usize) -> Vector3<f64> {
    let x = ((k * 7919 + i * 104_729) % 1000) as f64 / 500.0 - 1.0;
    Vector3::new(x, -x * 0.5, (x * 3.0).sin())
}

#[test]
fn a_sub_environment_is_the_same_alone_and_in_a_batch_in_both_autoreset_modes() {
    let spec = skjetne();
    for mode in [Autoreset::NextStep, Autoreset::SameStep] {
        let n = 5;
        let mut many = batch(&spec, n, options(mode, true));
        let mut alone: Vec<TaskBatch> = (0..n).map(|_| batch(&spec, 1, options(mode, true))).collect();
        for (i, one) in alone.iter_mut().enumerate() {
            many.reset(i, Some(100 + i as u64)).unwrap();
            one.reset(0, Some(100 + i as u64)).unwrap();
        }
        let (mut out, mut one) = (Out::new(n), Out::new(1));
        let mut ended = 0;
        for k in 0..120 {
            let acts: Vec<Vector3<f64>> = (0..n).map(|i| action(k, i)).collect();
            many.step(&acts, out.buffers()).unwrap();
            for (i, env) in alone.iter_mut().enumerate() {
                env.step(&acts[i..=i], one.buffers()).unwrap();
                assert_eq!(
                    &out.obs[i * OBS_DIM..(i + 1) * OBS_DIM],
                    &one.obs[..],
                    "{mode:?} step {k} env {i}"
                );
                assert_eq!(out.reward[i].to_bits(), one.reward[0].to_bits());
                assert_eq!(
                    (out.terminated[i], out.truncated[i]),
                    (one.terminated[0], one.truncated[0])
                );
                if mode == Autoreset::SameStep && (one.terminated[0] || one.truncated[0]) {
                    assert_eq!(&out.final_obs[i * OBS_DIM..(i + 1) * OBS_DIM], &one.final_obs[..]);
                }
                ended += usize::from(one.terminated[0] || one.truncated[0]);
            }
        }
        assert!(ended > 10, "{mode:?}: {ended} episodes ended");
    }
}

#[test]
fn a_vessel_spread_draws_a_vessel_per_episode_from_the_seed() {
    let spec = skjetne();
    let opts = EpisodeOptions {
        vessel_spread: 0.3,
        ..options(Autoreset::NextStep, false)
    };
    let mut b = batch(&spec, 3, opts);
    b.reset(0, Some(9)).unwrap();
    b.reset(1, Some(9)).unwrap();
    b.reset(2, Some(10)).unwrap();
    let m = |b: &TaskBatch, i: usize| b.plants()[i].model().vessel.params().m;
    assert_eq!(m(&b, 0), m(&b, 1), "same seed, same vessel");
    assert_ne!(m(&b, 0), m(&b, 2));
    let nominal = VesselParams::cybership2_skjetne2004();
    for i in 0..3 {
        let p = b.plants()[i].model().vessel.params();
        assert!((p.m / nominal.m - 1.0).abs() <= 0.3 && p.m != nominal.m);
        assert!((p.n_r / nominal.n_r - 1.0).abs() <= 0.3);
        assert_eq!(p.n_dv, p.y_dr);
    }
    let first = m(&b, 0);
    b.reset(0, None).unwrap();
    assert_ne!(m(&b, 0), first, "the next episode draws again");
}

#[test]
fn next_step_resets_after_the_end_and_same_step_in_it() {
    let spec = skjetne();
    let mut next = batch(&spec, 1, options(Autoreset::NextStep, false));
    let mut same = batch(&spec, 1, options(Autoreset::SameStep, false));
    next.reset(0, Some(3)).unwrap();
    same.reset(0, Some(3)).unwrap();
    let (mut a, mut b) = (Out::new(1), Out::new(1));
    let zero = [Vector3::zeros()];
    for _ in 0..40 {
        next.step(&zero, a.buffers()).unwrap();
        same.step(&zero, b.buffers()).unwrap();
    }
    assert!(a.truncated[0] && b.truncated[0], "max_steps = 40");
    assert_eq!(a.obs, b.final_obs, "SAME_STEP keeps the last observation aside");
    assert_eq!(b.t[0], 0.0, "and returns the new episode's first");
    // NEXT_STEP: the next step resets, ignores the action and returns reward 0.
    next.step(&[Vector3::repeat(1.0)], a.buffers()).unwrap();
    assert_eq!(
        (a.t[0], a.reward[0], a.terminated[0], a.truncated[0]),
        (0.0, 0.0, false, false)
    );
    assert_eq!(a.obs, b.obs, "both start episode 1 of seed 3 at the same state");
    assert_eq!(next.elapsed().next(), Some(0));
}

#[test]
fn an_unstable_plant_ends_episodes_as_diverged_or_non_finite_and_never_fails() {
    // The paper's anti-damped vessel with 300 N at a coarse step: the state runs away.
    let mut spec = ScenarioSpec::paper();
    spec.dt = 0.2;
    spec.saturation = SaturationSpec {
        tau_max: [300.0, 350.0, 350.0],
    };
    let n = 16;
    let mut b = batch(&spec, n, options(Autoreset::NextStep, false));
    for i in 0..n {
        b.reset(i, Some(i as u64)).unwrap();
    }
    let mut out = Out::new(n);
    let mut reasons = [0usize; 4];
    for k in 0..300 {
        let acts: Vec<Vector3<f64>> = (0..n).map(|i| action(k, i)).collect();
        b.step(&acts, out.buffers()).unwrap();
        assert!(out.obs.iter().all(|v| v.is_finite()) && out.reward.iter().all(|v| v.is_finite()));
        for i in 0..n {
            reasons[usize::from(out.reason[i])] += 1;
            assert_eq!(out.terminated[i], out.reason[i] != EndReason::None as u8);
        }
    }
    assert!(
        reasons[EndReason::Diverged as usize] + reasons[EndReason::NonFinite as usize] > 0,
        "{reasons:?}"
    );
    assert_eq!(
        reasons[EndReason::Constraint as usize],
        0,
        "constraint termination is off"
    );
}

#[test]
fn bad_input_is_refused_with_nothing_changed() {
    let spec = skjetne();
    let mut b = batch(&spec, 2, options(Autoreset::NextStep, true));
    let mut out = Out::new(2);
    let zero = [Vector3::zeros(), Vector3::zeros()];
    assert!(b.step(&zero, out.buffers()).is_err(), "never reset");
    b.reset(0, Some(1)).unwrap();
    b.reset(1, Some(2)).unwrap();
    let before: Vec<_> = b.plants().iter().map(|p| *p.state()).collect();
    let err = b
        .step(&[Vector3::zeros(), Vector3::new(0.0, f64::NAN, 0.0)], out.buffers())
        .unwrap_err();
    assert!(err.to_string().contains("action[1, 1]"), "{err}");
    assert!(
        b.step(&zero[..1], out.buffers()).is_err(),
        "one row per sub-environment"
    );
    let after: Vec<_> = b.plants().iter().map(|p| *p.state()).collect();
    assert_eq!(before, after);
    assert!(b.reset(2, None).is_err());
    let task = TrackingTask::new(Vector3::repeat(1.0), Vector3::repeat(1.0), 0.1, 0.0).unwrap();
    for (opts, field) in [
        (
            EpisodeOptions {
                control_dt: 0.0,
                ..options(Autoreset::NextStep, true)
            },
            "control_dt",
        ),
        (
            EpisodeOptions {
                control_dt: 1e9,
                ..options(Autoreset::NextStep, true)
            },
            "control_dt",
        ),
        (
            EpisodeOptions {
                max_steps: 0,
                ..options(Autoreset::NextStep, true)
            },
            "max_episode_steps",
        ),
        (
            EpisodeOptions {
                nu_limit: Vector3::new(1.0, -1.0, 1.0),
                ..options(Autoreset::NextStep, true)
            },
            "nu_limit",
        ),
    ] {
        let e = TaskBatch::new(&spec, 1, task, opts).unwrap_err();
        assert!(e.to_string().contains(field), "{e}");
    }
}

/// A batch whose vessels would not fit in memory is refused before anything is allocated, with
/// the argument named (a vessel holds its disturbance inline: kilobytes with a sea), for the
/// task batch and the plant batch alike.
#[test]
fn a_batch_too_large_for_memory_is_refused_up_front() {
    use usv_dyn::disturbance::AnyDisturbance;
    use usv_dyn::error::UsvError;
    use usv_dyn::plant_batch::{bytes_per_vessel, check_batch_memory, MAX_BATCH_BYTES};
    let per = bytes_per_vessel::<AnyDisturbance>();
    let n = (MAX_BATCH_BYTES / per as u64) as usize + 1;
    let task = TrackingTask::new(Vector3::new(4.0, 4.0, 2.5), Vector3::new(4.6, 0.57, 0.14), 0.1, 0.0).unwrap();
    match TaskBatch::new(&skjetne(), n, task, options(Autoreset::NextStep, true)) {
        Err(UsvError::ResourceLimit { what, needed, limit }) => {
            assert!(what.contains("`num_envs`"), "{what}");
            assert!(needed > limit && limit == MAX_BATCH_BYTES);
        }
        other => panic!("expected a resource limit, got {:?}", other.map(|_| ())),
    }
    assert!(check_batch_memory("n", n - 1, per).is_ok());
    let e = check_batch_memory("n", n, per).unwrap_err().to_string();
    assert!(e.contains("`n`") && e.contains(&format!("{n} vessels")), "{e}");
    // The Python PlantBatch's own cap (10 million vessels) is above what memory allows.
    assert!(
        check_batch_memory("n", 10_000_000, per).is_err(),
        "{per} bytes per vessel"
    );
}
