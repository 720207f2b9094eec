"""The steppable plant from Python: the same physics as the closed loop, shapes, batches and the
guarantees of a refused step."""

from __future__ import annotations

import dataclasses
import pickle

import numpy as np
import pytest

import usvdyn

SKJETNE = usvdyn.Scenario.paper(vessel=usvdyn.Vessel.skjetne2004(), duration=5.0, dt=0.01)
RANDOM = dataclasses.replace(
    SKJETNE, disturbance=usvdyn.GaussMarkovDisturbance(seed=4, h_m=5.0, sigma=(3.0, 3.0, 1.0), t_corr=1.0)
)


def schedule(t: float) -> np.ndarray:
    return np.array([200.0 * np.sin(0.7 * t) + 150.0, 80.0 * np.cos(1.3 * t), 400.0 * np.sin(0.4 * t)])


def test_plant_steps_reproduce_the_closed_loop_bit_for_bit() -> None:
    # A Python law that ignores the state gives the thrust schedule; stepping the plant by hand
    # with the same schedule must give the recorded trajectory exactly: one implementation.
    scenario = dataclasses.replace(RANDOM, record_every=1)
    run = usvdyn.simulate(scenario, controller=lambda t, eta, nu, ref: schedule(t))
    plant = usvdyn.Plant(scenario)
    plant.reset()
    for k in range(run.steps):
        assert plant.t == run.t[k]
        np.testing.assert_array_equal(plant.state, np.concatenate([run.eta[k], run.nu[k]]))
        plant.step(schedule(plant.t))
        limits = np.array([300.0, 350.0, 350.0])
        np.testing.assert_array_equal(plant.tau_sat, np.clip(schedule(run.t[k]), -limits, limits))
        np.testing.assert_array_equal(plant.tau_sat, run.tau_sat[k])
    np.testing.assert_array_equal(plant.eta, run.eta[-1])


def test_rollout_equals_steps_and_is_all_or_nothing() -> None:
    rng = np.random.default_rng(1)
    taus = rng.normal(scale=50.0, size=(300, 3))
    a = usvdyn.Plant(RANDOM)
    a.reset()
    r = a.rollout(taus)
    b = usvdyn.Plant(RANDOM)
    b.reset()
    states = [b.state] + [b.step(tau) for tau in taus]
    np.testing.assert_array_equal(r.state, np.array(states))
    assert r.t.shape == (301,) and r.tau_sat.shape == (300, 3) and r.disturbance.shape == (300, 3)
    assert np.all(np.linalg.norm(r.disturbance, axis=1) <= 5.0 + 1e-12)
    np.testing.assert_array_equal(r.eta, r.state[:, :3])
    # A NaN in row 200: refused, and the plant stays where the rollout started.
    start = a.state
    bad = taus.copy()
    bad[200, 2] = np.nan
    with pytest.raises(usvdyn.InvalidParameterError, match=r"taus\[200\]\[2\]"):
        a.rollout(bad)
    np.testing.assert_array_equal(a.state, start)


def test_zero_thrust_from_rest_stays_at_rest() -> None:
    p = usvdyn.Plant(SKJETNE)
    p.reset(eta=[1.0, 2.0, 0.5], nu=[0.0, 0.0, 0.0], t0=3.0)
    for _ in range(100):
        p.step([0.0, 0.0, 0.0])
    np.testing.assert_array_equal(p.eta, [1.0, 2.0, 0.5])
    np.testing.assert_array_equal(p.nu, [0.0, 0.0, 0.0])
    assert p.t == pytest.approx(4.0)
    assert p.steps == 100


def test_saturation_and_disturbance_are_reported() -> None:
    p = usvdyn.Plant(RANDOM)
    p.reset()
    p.step([1000.0, -1000.0, 10.0])
    np.testing.assert_array_equal(p.tau_sat, [300.0, -350.0, 10.0])
    assert 0.0 < np.linalg.norm(p.disturbance) <= 5.0


@pytest.mark.parametrize(
    ("tau", "dt", "match"),
    [
        ([1.0, 2.0], None, "tau"),
        ([1.0, np.nan, 2.0], None, r"tau\[1\]"),
        ([1.0, np.inf, 2.0], None, r"tau\[1\]"),
        ("abc", None, "tau"),
        (np.zeros((3, 1)), None, "shape"),
        ([1.0, 2.0, 3.0], 0.0, "dt"),
        ([1.0, 2.0, 3.0], -1.0, "dt"),
        ([1.0, 2.0, 3.0], float("nan"), "dt"),
    ],
)
def test_refused_steps_name_the_field_and_leave_the_state(tau: object, dt: float | None, match: str) -> None:
    p = usvdyn.Plant(SKJETNE)
    p.reset()
    p.step([1.0, 0.0, 0.0])
    before, t = p.state, p.t
    with pytest.raises(usvdyn.InvalidParameterError, match=match):
        p.step(tau, dt)  # type: ignore[arg-type]
    np.testing.assert_array_equal(p.state, before)
    assert p.t == t and p.steps == 1


def test_stepping_before_reset_is_refused() -> None:
    p = usvdyn.Plant()
    with pytest.raises(usvdyn.StateError, match="reset"):
        p.step([0.0, 0.0, 0.0])
    with pytest.raises(usvdyn.StateError):
        p.rollout(np.zeros((2, 3)))
    assert "not reset" in repr(p)


def test_a_state_that_overflows_is_refused_with_the_state_kept() -> None:
    scenario = dataclasses.replace(SKJETNE, saturation=usvdyn.Saturation(tau_max=(np.inf, np.inf, np.inf)))
    p = usvdyn.Plant(scenario)
    p.reset()
    before = p.state
    with pytest.raises(usvdyn.NonFiniteError):
        p.step([1e307, 0.0, 0.0], 1.0)
    np.testing.assert_array_equal(p.state, before)


def test_reset_validates_and_keeps_the_state() -> None:
    p = usvdyn.Plant(SKJETNE)
    p.reset()
    with pytest.raises(usvdyn.InvalidParameterError, match="eta"):
        p.reset(eta=[0.0, np.nan, 0.0])
    with pytest.raises(usvdyn.InvalidParameterError, match="nu"):
        p.reset(nu=[0.0, 0.0])
    with pytest.raises(usvdyn.InvalidParameterError, match="t0"):
        p.reset(t0=1e12)
    np.testing.assert_array_equal(p.eta, SKJETNE.initial.eta)


def test_sections_replace_the_scenario() -> None:
    p = usvdyn.Plant(vessel=usvdyn.Vessel.skjetne2004(), saturation=usvdyn.Saturation(tau_max=(1.0, 1.0, 1.0)), dt=0.1)
    p.reset()
    p.step([5.0, 5.0, 5.0])
    np.testing.assert_array_equal(p.tau_sat, [1.0, 1.0, 1.0])
    assert p.dt == 0.1 and p.t == pytest.approx(0.1)
    with pytest.raises(usvdyn.InvalidParameterError, match="scenario"):
        usvdyn.Plant("paper")  # type: ignore[arg-type]


def test_batch_rows_equal_single_plants_at_any_thread_count() -> None:
    n = 600
    rng = np.random.default_rng(2)
    taus = rng.normal(scale=40.0, size=(50, n, 3))
    finals = []
    for threads in (1, 2):
        b = usvdyn.PlantBatch(n, RANDOM, threads=threads)
        b.reset()
        for tau in taus:
            b.step(tau)
        finals.append(b.state)
    np.testing.assert_array_equal(finals[0], finals[1])
    # Vessel i is the scenario with every seed offset by i: vessel 0 is a plain Plant of it, and
    # vessel 7 a plant whose disturbance seed is 4 + 7.
    for i, scenario in [(0, RANDOM), (7, RANDOM.with_values({"disturbance.seed": 11}))]:
        p = usvdyn.Plant(scenario)
        p.reset()
        for tau in taus:
            p.step(tau[i])
        np.testing.assert_array_equal(p.state, finals[0][i])
    assert not np.array_equal(finals[0][0], finals[0][1]), "different seeds, different seas"


def test_batch_masked_reset_and_all_or_nothing_steps() -> None:
    b = usvdyn.PlantBatch(4, SKJETNE)
    with pytest.raises(usvdyn.StateError, match="vessel 0"):
        b.step(np.zeros((4, 3)))
    b.reset()
    b.step(np.ones((4, 3)))
    mask = np.array([False, True, False, True])
    states = b.reset(mask, eta=[[1.0, 1.0, 0.0], [2.0, 2.0, 0.0]], nu=[0.0, 0.0, 0.0], t0=[5.0, 6.0])
    np.testing.assert_array_equal(states[1], [1.0, 1.0, 0.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(b.t, [0.01, 5.0, 0.01, 6.0])
    before = b.state
    taus = np.ones((4, 3))
    taus[2, 1] = np.nan
    with pytest.raises(usvdyn.InvalidParameterError, match=r"taus\[2, 1\]"):
        b.step(taus)
    with pytest.raises(usvdyn.InvalidParameterError, match=r"\(4, 3\)"):
        b.step(np.ones((3, 3)))
    np.testing.assert_array_equal(b.state, before)
    with pytest.raises(usvdyn.InvalidParameterError, match="mask"):
        b.reset(np.array([1, 0, 1, 0]))
    with pytest.raises(usvdyn.InvalidParameterError, match="eta"):
        b.reset(mask, eta=np.zeros((3, 3)))
    with pytest.raises(usvdyn.InvalidParameterError, match="n"):
        usvdyn.PlantBatch(0, SKJETNE)
    with pytest.raises(usvdyn.InvalidParameterError, match="threads"):
        usvdyn.PlantBatch(2, SKJETNE, threads=100_000)
    with pytest.raises(usvdyn.InvalidParameterError, match="seeds"):
        usvdyn.PlantBatch(2, SKJETNE, seeds=[1])


def test_batch_overflow_in_one_vessel_moves_none() -> None:
    scenario = dataclasses.replace(SKJETNE, saturation=usvdyn.Saturation(tau_max=(np.inf, np.inf, np.inf)))
    b = usvdyn.PlantBatch(3, scenario)
    b.reset()
    before = b.state
    taus = np.zeros((3, 3))
    taus[1, 0] = 1e307
    with pytest.raises(usvdyn.NonFiniteError, match="vessel 1"):
        b.step(taus, 1.0)
    np.testing.assert_array_equal(b.state, before)


def test_reference_sample_is_vectorised_and_matches_the_run() -> None:
    run = usvdyn.simulate(usvdyn.Scenario.paper(duration=2.0))
    ref = usvdyn.Scenario.paper().reference
    s = ref.sample(run.t)
    np.testing.assert_array_equal(s.pos, run.eta_d)
    one = ref.sample(float(run.t[5]))
    assert one.pos.shape == (3,)
    np.testing.assert_array_equal(one.pos, run.eta_d[5])
    # x_d' and x_d'' are the derivatives of x_d (central differences).
    t = np.linspace(0.1, 10.0, 50)
    h = 1e-5
    fd = (ref.sample(t + h).pos - ref.sample(t - h).pos) / (2 * h)
    np.testing.assert_allclose(ref.sample(t).vel, fd, atol=1e-6)
    fd2 = (ref.sample(t + h).vel - ref.sample(t - h).vel) / (2 * h)
    np.testing.assert_allclose(ref.sample(t).acc, fd2, atol=1e-5)
    with pytest.raises(usvdyn.InvalidParameterError, match="t"):
        ref.sample([0.0, np.nan])
    # Sections stay picklable (executors send them to other processes).
    assert pickle.loads(pickle.dumps(ref)) == ref
