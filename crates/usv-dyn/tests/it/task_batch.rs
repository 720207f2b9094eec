//! The batch of tracking episodes (`usv_dyn::task_batch`): a sub-environment's episodes depend on
//! its seed only; autoreset in both modes; what a run reaches ends an episode instead of failing.

use nalgebra::{Vector3, Vector6};
use usv_dyn::spec::{SaturationSpec, ScenarioSpec};
use usv_dyn::task::{TrackingTask, OBS_DIM};
use usv_dyn::task_batch::{Autoreset, CurrentRange, EndReason, EpisodeOptions, Goal, StepBuffers, TaskBatch};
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
        current: None,
        autoreset,
    }
}

fn batch(spec: &ScenarioSpec, n: usize, opts: EpisodeOptions) -> TaskBatch {
    let task = TrackingTask::new(spec.saturation.tau_max.into(), Vector3::new(4.6, 0.57, 0.14), 0.1, 0.0).unwrap();
    TaskBatch::new(spec, n, task, goal(spec), opts).unwrap()
}

fn goal(spec: &ScenarioSpec) -> Goal {
    Goal::of(spec, 1.0).unwrap()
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
fn a_vessel_that_runs_away_ends_the_same_alone_and_in_a_batch() {
    // The anti-damped paper vessel under 300 N, several substeps per decision: the lanes take a
    // group's substeps together and must stop where a vessel passes `nu_limit` (diverged: kept at
    // that substep) or its next substep would not be finite (non_finite: kept before it), giving
    // every sub-environment the steps it takes alone (one by one, no lanes).
    let mut spec = ScenarioSpec::paper();
    spec.saturation = SaturationSpec {
        tau_max: [300.0, 350.0, 350.0],
    };
    let mut reasons = [0usize; 4];
    // `nu_limit` 10 m/s stops the runaway first; 1e150 lets it run until a substep overflows.
    for (dt, control_dt, limit) in [(0.05, 0.2, 10.0), (0.2, 0.6, 1e150)] {
        spec.dt = dt;
        let opts = EpisodeOptions {
            control_dt,
            nu_limit: Vector3::repeat(limit),
            ..options(Autoreset::NextStep, false)
        };
        let n = 9;
        let mut many = batch(&spec, n, opts);
        let mut alone: Vec<TaskBatch> = (0..n).map(|_| batch(&spec, 1, opts)).collect();
        for (i, one) in alone.iter_mut().enumerate() {
            many.reset(i, Some(i as u64)).unwrap();
            one.reset(0, Some(i as u64)).unwrap();
        }
        let (mut out, mut one) = (Out::new(n), Out::new(1));
        for k in 0..150 {
            let acts: Vec<Vector3<f64>> = (0..n).map(|i| action(k, i)).collect();
            many.step(&acts, out.buffers()).unwrap();
            for (i, env) in alone.iter_mut().enumerate() {
                env.step(&acts[i..=i], one.buffers()).unwrap();
                let at = format!("dt {dt} step {k} env {i}");
                assert_eq!(&out.obs[i * OBS_DIM..(i + 1) * OBS_DIM], &one.obs[..], "{at}");
                assert_eq!(out.reward[i].to_bits(), one.reward[0].to_bits(), "{at}");
                assert_eq!(out.reason[i], one.reason[0], "{at}");
                assert_eq!(out.t[i].to_bits(), one.t[0].to_bits(), "{at}");
                reasons[usize::from(one.reason[0])] += 1;
            }
        }
    }
    assert!(
        reasons[EndReason::Diverged as usize] > 0 && reasons[EndReason::NonFinite as usize] > 0,
        "both ends met: {reasons:?}"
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
        let e = TaskBatch::new(&spec, 1, task, goal(&spec), opts).unwrap_err();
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
    match TaskBatch::new(
        &skjetne(),
        n,
        task,
        goal(&skjetne()),
        options(Autoreset::NextStep, true),
    ) {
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

/// Step `b` with the deterministic actions of step `k`.
fn step_k(b: &mut TaskBatch, k: usize, out: &mut Out) {
    let acts: Vec<Vector3<f64>> = (0..b.len()).map(|i| action(k, i)).collect();
    b.step(&acts, out.buffers()).unwrap();
}

/// A step refused for bad input after some episodes ended (NEXT_STEP resets pending) changes
/// nothing: the batch goes on exactly as a copy that never saw the refused calls (plants,
/// episode counters, seeds, pending resets, outputs).
#[test]
fn a_refused_step_with_resets_pending_changes_nothing() {
    let spec = skjetne();
    for mode in [Autoreset::NextStep, Autoreset::SameStep] {
        let n = 6;
        let mut b = batch(&spec, n, options(mode, true));
        let seeds: Vec<Option<u64>> = (0..n).map(|i| Some(40 + i as u64)).collect();
        b.reset_many(&[true; 6], &seeds).unwrap();
        let mut out = Out::new(n);
        let mut k = 0;
        // Until some episode has just ended (its reset pending in NEXT_STEP).
        while !out.terminated.iter().chain(&out.truncated).any(|&d| d) {
            step_k(&mut b, k, &mut out);
            k += 1;
            assert!(k < 500, "no episode ended");
        }
        let twin = b.clone();
        let mut bad: Vec<Vector3<f64>> = (0..n).map(|i| action(k, i)).collect();
        bad[n - 1] = Vector3::new(0.0, 0.0, f64::INFINITY);
        assert!(b.step(&bad, out.buffers()).is_err());
        assert!(b.step(&bad[..n - 1], out.buffers()).is_err());
        assert!(b.reset_many(&[true; 5], &seeds[..5]).is_err());
        let mut twin = twin;
        let (mut o1, mut o2) = (Out::new(n), Out::new(n));
        for j in k..k + 80 {
            step_k(&mut b, j, &mut o1);
            step_k(&mut twin, j, &mut o2);
            assert_eq!(o1.obs, o2.obs, "{mode:?} step {j}");
            assert_eq!(
                (&o1.reward, &o1.terminated, &o1.truncated),
                (&o2.reward, &o2.terminated, &o2.truncated)
            );
            assert_eq!(o1.final_obs, o2.final_obs);
        }
        assert_eq!(b.elapsed().collect::<Vec<_>>(), twin.elapsed().collect::<Vec<_>>());
    }
}

#[test]
fn settings_under_which_a_reset_could_fail_are_refused_up_front() {
    let spec = skjetne();
    let task = TrackingTask::new(Vector3::repeat(1.0), Vector3::repeat(1.0), 0.1, 0.0).unwrap();
    let mut opts = options(Autoreset::SameStep, true);
    opts.init_noise[2] = 1e308; // 1e308 * a normal beyond 1.8: not finite for some draws
    let e = TaskBatch::new(&spec, 1, task, goal(&spec), opts)
        .unwrap_err()
        .to_string();
    assert!(e.contains("init_noise[2]"), "{e}");
    let mut constant = spec.clone();
    constant.disturbance = usv_dyn::spec::DisturbanceSpec::Constant {
        value: [1.0, 0.0, 0.0],
        frame: usv_dyn::disturbance::Frame::Body,
    };
    let current = Some(CurrentRange {
        speed: [0.0, 0.1],
        direction: [0.0, 1.0],
    });
    let opts = EpisodeOptions {
        current,
        ..options(Autoreset::NextStep, true)
    };
    let e = TaskBatch::new(&constant, 1, task, goal(&spec), opts)
        .unwrap_err()
        .to_string();
    assert!(e.contains("randomize_current"), "{e}");
    for (speed, direction, field) in [
        ([0.2, 0.1], [0.0, 1.0], "randomize_current.speed"),
        ([-0.1, 0.1], [0.0, 1.0], "randomize_current.speed[0]"),
        ([0.0, 1e3], [0.0, 1.0], "randomize_current.speed"),
        ([0.0, 0.1], [1.0, 0.0], "randomize_current.direction"),
        ([0.0, 0.1], [0.0, f64::NAN], "randomize_current.direction[1]"),
    ] {
        let opts = EpisodeOptions {
            current: Some(CurrentRange { speed, direction }),
            ..options(Autoreset::NextStep, true)
        };
        let e = TaskBatch::new(&spec, 1, task, goal(&spec), opts).unwrap_err();
        assert!(
            matches!(&e, usv_dyn::UsvError::InvalidParameter { name, .. } if name == field),
            "{field}: {e}"
        );
    }
}

/// The current of an episode is drawn from its seed: the same alone and in a batch, inside the
/// ranges, new each episode.
#[test]
fn a_current_range_draws_a_current_per_episode_from_the_seed() {
    let mut spec = skjetne();
    spec.disturbance = usv_dyn::spec::DisturbanceSpec::GaussMarkov(usv_dyn::spec::GaussMarkovSpec {
        seed: 3,
        h_m: 0.5,
        sigma: [0.2, 0.2, 0.1],
        t_corr: 5.0,
        dt_knot: 0.5,
    });
    let range = CurrentRange {
        speed: [0.1, 0.3],
        direction: [-1.0, 2.0],
    };
    let current = |b: &TaskBatch, i: usize| {
        let mut d = b.plants()[i].model().disturbance.clone();
        usv_dyn::disturbance::Disturbance::current(&mut d, 0.0).vel
    };
    let mut b = batch(
        &spec,
        3,
        EpisodeOptions {
            current: Some(range),
            ..options(Autoreset::NextStep, true)
        },
    );
    b.reset_many(&[true; 3], &[Some(5), Some(5), Some(6)]).unwrap();
    assert_eq!(current(&b, 0), current(&b, 1), "same seed, same current");
    assert_ne!(current(&b, 0), current(&b, 2));
    let first = current(&b, 0);
    b.reset(0, None).unwrap();
    assert_ne!(current(&b, 0), first, "the next episode draws again");
    let mut seen = (f64::INFINITY, f64::NEG_INFINITY);
    for _ in 0..200 {
        b.reset(0, None).unwrap();
        let v = current(&b, 0);
        let (speed, beta) = (v.norm(), v[1].atan2(v[0]));
        assert!((0.1..=0.3).contains(&speed) && (-1.0..=2.0).contains(&beta), "{v:?}");
        seen = (seen.0.min(speed), seen.1.max(speed));
    }
    assert!(seen.0 < 0.12 && seen.1 > 0.28, "the range is covered: {seen:?}");
    for mode in [Autoreset::NextStep, Autoreset::SameStep] {
        let opts = EpisodeOptions {
            current: Some(range),
            ..options(mode, true)
        };
        let n = 4;
        let mut many = batch(&spec, n, opts);
        let mut alone: Vec<TaskBatch> = (0..n).map(|_| batch(&spec, 1, opts)).collect();
        for (i, one) in alone.iter_mut().enumerate() {
            many.reset(i, Some(7 + i as u64)).unwrap();
            one.reset(0, Some(7 + i as u64)).unwrap();
        }
        let (mut out, mut one) = (Out::new(n), Out::new(1));
        let mut ended = 0;
        for k in 0..100 {
            step_k(&mut many, k, &mut out);
            for (i, env) in alone.iter_mut().enumerate() {
                env.step(&[action(k, i)], one.buffers()).unwrap();
                assert_eq!(
                    &out.obs[i * OBS_DIM..(i + 1) * OBS_DIM],
                    &one.obs[..],
                    "{mode:?} {k} {i}"
                );
                ended += usize::from(one.terminated[0] || one.truncated[0]);
            }
        }
        assert!(ended > 3, "{mode:?}: {ended}");
    }
}

fn lawnmower() -> ScenarioSpec {
    let mut spec = skjetne();
    spec.dt = 0.1;
    spec.reference = usv_dyn::spec::ReferenceSpec::Waypoints(usv_dyn::spec::WaypointsSpec::lawnmower());
    spec.initial.eta = [0.0, 0.0, 0.0];
    spec.initial.nu = [0.4, 0.0, 0.0];
    spec
}

#[test]
fn the_path_task_observes_its_errors_on_the_active_segment_and_moves_on() {
    use usv_dyn::path_task::PathTask;
    let task = PathTask::new(&usv_dyn::spec::WaypointsSpec::lawnmower().build().unwrap(), 1.0).unwrap();
    // 3 m along the first leg (east... along +x), 0.5 m to its n side, heading 0.1 rad off.
    let x = Vector6::new(3.0, 0.5, 0.1, 0.4, 0.0, 0.0);
    let (obs, errors) = task.observe(0, &x);
    let v_p = 0.4 * 0.1f64.cos();
    let want = [
        0.5,
        0.1,
        v_p - 0.4,
        0.4,
        0.0,
        0.0,
        0.4 * 0.1f64.sin(),
        9.0,
        std::f64::consts::FRAC_PI_2,
    ];
    for (k, (o, w)) in obs.iter().zip(want).enumerate() {
        assert!((o - w).abs() < 1e-12, "obs[{k}] = {o}, want {w}");
    }
    assert_eq!(errors, Vector3::new(obs[0], obs[1], obs[2]));
    // Inside waypoint 1's circle: on to leg 1; past leg 1's end and inside waypoint 2's: leg 2.
    assert_eq!(task.advance(0, &Vector6::new(11.8, 0.1, 0.0, 0.0, 0.0, 0.0)), 1);
    assert_eq!(task.advance(0, &Vector6::new(12.2, 2.9, 0.0, 0.0, 0.0, 0.0)), 2);
    assert_eq!(task.advance(0, &Vector6::new(5.0, 0.9, 0.0, 0.0, 0.0, 0.0)), 0);
    assert_eq!(
        task.advance(4, &Vector6::new(20.0, 6.0, 0.0, 0.0, 0.0, 0.0)),
        4,
        "the last leg stays"
    );
    // On the path at its speed earns 1; standing still on it only 1 - (1 - c) / 2.
    let costs = TrackingTask::new(Vector3::repeat(1.0), Vector3::repeat(1.0), 0.2, 0.0).unwrap();
    let on = task.observe(0, &Vector6::new(3.0, 0.0, 0.0, 0.4, 0.0, 0.0)).1;
    let still = task.observe(0, &Vector6::new(3.0, 0.0, 0.0, 0.0, 0.0, 0.0)).1;
    assert_eq!(task.reward(&costs, &on, Vector3::zeros().as_slice()), (1.0, false));
    assert!((task.reward(&costs, &still, Vector3::zeros().as_slice()).0 - 0.6).abs() < 1e-12);
    assert!(
        task.reward(&costs, &Vector3::new(-1.0, 0.0, 0.0), Vector3::zeros().as_slice())
            .1,
        "|e| >= b_e"
    );
    // Past the last waypoint the profile asks for a stop.
    let end = task.observe(4, &Vector6::new(13.0, 6.0, 0.0, 0.0, 0.0, 0.0)).1;
    assert_eq!(end[2], 0.0);
}

#[test]
fn a_path_following_batch_is_the_same_alone_and_in_it_and_ends_off_the_path() {
    let spec = lawnmower();
    let task = TrackingTask::new(Vector3::new(4.0, 4.0, 2.5), Vector3::repeat(1.0), 0.1, 0.0).unwrap();
    let goal = Goal::of(&spec, 0.5).unwrap();
    assert!(matches!(goal, Goal::Path(_)));
    let opts = EpisodeOptions {
        max_steps: 60,
        ..options(Autoreset::SameStep, true)
    };
    let n = 4;
    let mut many = TaskBatch::new(&spec, n, task, goal.clone(), opts).unwrap();
    let mut alone: Vec<TaskBatch> = (0..n)
        .map(|_| TaskBatch::new(&spec, 1, task, goal.clone(), opts).unwrap())
        .collect();
    for (i, one) in alone.iter_mut().enumerate() {
        many.reset(i, Some(i as u64)).unwrap();
        one.reset(0, Some(i as u64)).unwrap();
    }
    let (mut out, mut one) = (Out::new(n), Out::new(1));
    let mut constraint = 0;
    for k in 0..150 {
        step_k(&mut many, k, &mut out);
        for (i, env) in alone.iter_mut().enumerate() {
            env.step(&[action(k, i)], one.buffers()).unwrap();
            assert_eq!(&out.obs[i * OBS_DIM..(i + 1) * OBS_DIM], &one.obs[..], "{k} {i}");
            assert_eq!(out.reward[i].to_bits(), one.reward[0].to_bits());
            if one.reason[0] == EndReason::Constraint as u8 {
                constraint += 1;
                assert!(one.final_z1[0].abs() >= 0.5, "ended with |e| = {}", one.final_z1[0]);
            }
        }
    }
    assert!(constraint > 0, "random actions leave the path");
}
