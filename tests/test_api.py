"""Shapes, dtypes, reproducibility, TOML round trips and saving."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

import usvdyn
from usvdyn import _core


def short(**changes: object) -> usvdyn.Scenario:
    return usvdyn.Scenario.paper(duration=2.0, **changes)  # type: ignore[arg-type]


def test_shapes_and_dtypes() -> None:
    run = usvdyn.simulate(short(record_every=10))
    n = 2000 // 10 + 1
    assert run.t.shape == (n,)
    for name in ("eta", "nu", "eta_d", "nu_d", "z1", "z2", "alpha", "tau", "tau_sat"):
        a = getattr(run, name)
        assert a.shape == (n, 3), name
        assert a.dtype == np.float64, name
    assert run.kappa_hat.shape == (n,) and run.mu_hat.shape == (n,)
    assert run.t[0] == 0.0 and run.t[-1] == pytest.approx(2.0)
    assert np.allclose(np.diff(run.t), 0.01)


def test_last_sample_is_always_recorded() -> None:
    run = usvdyn.simulate(short(record_every=300))
    assert run.t[-1] == pytest.approx(2.0)
    assert len(run) == 2000 // 300 + 2


def test_recorded_signals_are_consistent() -> None:
    run = usvdyn.simulate(short(record_every=1))
    assert np.allclose(run.z1, run.eta - run.eta_d)
    assert np.allclose(run.z2, run.nu - run.alpha)
    tau_max = np.array(run.scenario.saturation.tau_max)
    assert np.array_equal(run.tau_sat, np.clip(run.tau, -tau_max, tau_max))
    psi_d = run.eta_d[:, 2]
    assert np.all(np.abs(psi_d) < math.pi / 2)  # atan, not atan2


def test_python_paper_scenario_matches_the_core() -> None:
    def plain(d: object) -> object:
        return json.loads(json.dumps(d))

    assert plain(usvdyn.Scenario.paper()._to_core()) == plain(_core.paper_spec())


def disturbed(seed: int) -> usvdyn.Scenario:
    return short(disturbance=usvdyn.GaussMarkovDisturbance(seed=seed, h_m=20.0, sigma=(15.0, 15.0, 3.0)))


def test_same_seed_same_run_bit_for_bit() -> None:
    a, b = usvdyn.simulate(disturbed(7)), usvdyn.simulate(disturbed(7))
    for name in usvdyn.Run.ARRAYS:
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    c = usvdyn.simulate(disturbed(8))
    assert not np.array_equal(a.eta, c.eta)


def test_disturbance_changes_the_run() -> None:
    assert not np.array_equal(usvdyn.simulate(disturbed(1)).nu, usvdyn.simulate(short()).nu)


ALL_SECTIONS = [
    short(),
    short(
        reference=usvdyn.CircleReference(radius=3.0, omega=0.3), initial=usvdyn.Initial((3.0, 0.0, 1.6), (0, 0.9, 0.3))
    ),
    short(
        reference=usvdyn.LineReference(start=(0, 1), heading=0.0, speed=1.0),
        initial=usvdyn.Initial((0, 1, 0), (1, 0, 0)),
    ),
    short(disturbance=usvdyn.ConstantDisturbance((2.0, -1.0, 0.3), frame="earth")),
    short(disturbance=usvdyn.SinusoidalDisturbance((1, 2, 0.1), (0.5, 1.0, 2.0), (0, 1, 2))),
    short(disturbance=usvdyn.GaussMarkovDisturbance(seed=3)),
    short(vessel=usvdyn.Vessel("skjetne2004", overrides={"x_u": -1.0}), timing="zoh"),
    short(saturation=usvdyn.Saturation((math.inf, math.inf, math.inf))),
    short(controller=usvdyn.BacksteppingController(law="qlf", pseudo_inverse="damped", rho=0.2)),
    short(controller=usvdyn.BacksteppingController(algebraic_loop="previous_step", leakage=0.01)),
    short(controller=usvdyn.PidController()),
    short(controller=usvdyn.PidController.tuned(3.0, feedforward=False, anti_windup="none")),
]


@pytest.mark.parametrize("scenario", ALL_SECTIONS, ids=range(len(ALL_SECTIONS)))
def test_toml_round_trip(scenario: usvdyn.Scenario) -> None:
    text = scenario.to_toml()
    back = usvdyn.Scenario.from_toml_str(text)
    assert back == scenario
    assert back.to_toml() == text


@pytest.mark.parametrize("scenario", ALL_SECTIONS, ids=range(len(ALL_SECTIONS)))
def test_every_section_runs(scenario: usvdyn.Scenario) -> None:
    run = usvdyn.simulate(scenario)
    assert run.finite()
    assert run.t[-1] == pytest.approx(2.0)


def test_toml_file_round_trip(tmp_path: pytest.TempPathFactory) -> None:
    p = tmp_path / "s.toml"  # type: ignore[operator]
    usvdyn.Scenario.paper().save_toml(p)
    assert usvdyn.Scenario.from_toml(p) == usvdyn.Scenario.paper()


def test_with_values_by_path() -> None:
    s = usvdyn.Scenario.paper().with_values(
        {"controller.k2": [1.0, 40.0, 0.01], "initial.eta[2]": 0.05, "vessel.x_u": -1.5, "dt": 2e-3}
    )
    assert s.controller.k2 == (1.0, 40.0, 0.01)
    assert s.initial.eta == (0.01, 1.0, 0.05)
    assert s.vessel.params()["x_u"] == -1.5
    assert s.dt == 2e-3
    with pytest.raises(usvdyn.ScenarioFileError, match=r"controller\.k9"):
        usvdyn.Scenario.paper().with_values({"controller.k9": 1.0})


def test_vessel_presets_differ_where_documented() -> None:
    paper = usvdyn.Vessel.paper().params()
    skj = usvdyn.Vessel.skjetne2004().params()
    assert paper["m"] == skj["m"] == 23.8
    assert paper["n_r"] == 4.0 and skj["n_r"] == -1.9  # the paper's yaw anti-damping


def test_save_npz_and_csv(tmp_path: pytest.TempPathFactory) -> None:
    run = usvdyn.simulate(short(record_every=100))
    npz = tmp_path / "r.npz"  # type: ignore[operator]
    csv = tmp_path / "r.csv"  # type: ignore[operator]
    run.save(npz)
    run.save(csv)
    with np.load(npz) as data:
        assert np.array_equal(data["z1"], run.z1)
        assert usvdyn.Scenario.from_toml_str(str(data["scenario_toml"])) == run.scenario
    table = np.genfromtxt(csv, delimiter=",", names=True)
    assert np.allclose(table["eta_2"], run.eta[:, 2])  # component i of eta is column eta_i
    assert np.allclose(table["mu_hat"], run.mu_hat)
    with pytest.raises(usvdyn.InvalidParameterError, match="path"):
        run.save(tmp_path / "r.txt")  # type: ignore[operator]


def test_scenarios_are_frozen() -> None:
    s = usvdyn.Scenario.paper()
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.dt = 1.0  # type: ignore[misc]


def test_zero_order_hold_differs_and_converges() -> None:
    cont = usvdyn.simulate(short(record_every=2000))
    zoh = usvdyn.simulate(short(record_every=2000, timing="zoh"))
    fine = usvdyn.simulate(short(record_every=20000, timing="zoh", dt=1e-4))
    assert not np.array_equal(cont.eta, zoh.eta)
    # A faster digital controller approaches the continuous-time law.
    assert np.max(np.abs(fine.eta[-1] - cont.eta[-1])) < np.max(np.abs(zoh.eta[-1] - cont.eta[-1]))


def test_toml_writer_quotes_names_and_special_floats() -> None:
    s = usvdyn.Scenario.paper(name='run "A"\n\tdü\\', saturation=usvdyn.Saturation((math.inf, 350.0, 1e-7)))
    back = usvdyn.Scenario.from_toml_str(s.to_toml())
    assert back == s
    assert back.saturation.tau_max == (math.inf, 350.0, 1e-7)


def test_vessel_dissipativity_from_python() -> None:
    paper = usvdyn.Vessel.paper().dissipativity()
    assert not paper["dissipative"]
    assert paper["min_diag"][2] <= -4.0  # yaw anti-damped everywhere on the box
    skj = usvdyn.Vessel.skjetne2004().dissipativity()
    assert all(d > 0 for d in skj["min_diag"])  # damped on every axis...
    assert not skj["dissipative"]  # ...but the sway-yaw coupling makes nu^T D nu < 0 near zero
    with pytest.raises(usvdyn.InvalidParameterError, match=r"half_width\[1\]"):
        usvdyn.Vessel.paper().dissipativity(half_width=(1.0, 0.0, 1.0))
