"""Your own control law in the closed loop: ``simulate(scenario, controller=f)``."""

from __future__ import annotations

import dataclasses
import signal
import subprocess
import sys
import textwrap
import threading
from typing import Any

import numpy as np
import pytest

import usvdyn

SCENARIO = usvdyn.Scenario.paper(
    vessel=usvdyn.Vessel.skjetne2004(),
    reference=usvdyn.CircleReference(radius=2.0, omega=0.2),
    initial=usvdyn.Initial(eta=(2.0, 0.1, 1.6), nu=(0.0, 0.0, 0.0)),
    duration=30.0,
    dt=0.01,
    record_every=1,
)


def pd(t: float, eta: np.ndarray, nu: np.ndarray, ref: Any) -> np.ndarray:
    """A body-frame PD with velocity feed-forward."""
    c, s = np.cos(eta[2]), np.sin(eta[2])
    jt = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    e = ref.pos - eta
    e[2] = (e[2] + np.pi) % (2 * np.pi) - np.pi
    return jt @ (np.array([40.0, 40.0, 20.0]) * e) + np.array([30.0, 30.0, 5.0]) * (ref.nu_d - nu)


def test_a_pd_tracks_and_the_run_is_complete() -> None:
    run = usvdyn.simulate(SCENARIO, controller=pd)
    m = run.metrics()
    assert max(m.rms_z1_second_half) < 0.1, m.rms_z1_second_half
    # z2 = nu - nu_d and alpha = nu_d for a law without virtual control; z1 = eta - x_d.
    np.testing.assert_allclose(run.z2, run.nu - run.nu_d, atol=1e-15)
    np.testing.assert_array_equal(run.alpha, run.nu_d)
    np.testing.assert_allclose(run.z1, run.eta - run.eta_d, atol=1e-15)
    assert len(run.events) == 6 and run.controller_state.shape == (len(run), 0)
    assert np.isnan(m.kappa_hat_final)
    # The law's output is what was commanded, sampled at each step and held (tau_sat is its clip).
    for k in (0, 100, 2000):
        ref = SCENARIO.reference.sample(run.t[k])
        ref_obj = type("R", (), {"pos": ref.pos, "vel": ref.vel, "acc": ref.acc, "nu_d": run.nu_d[k]})
        np.testing.assert_allclose(run.tau[k], pd(run.t[k], run.eta[k], run.nu[k], ref_obj), rtol=1e-12, atol=1e-9)
    from usvdyn import plot

    plot.fig3(run)


def test_the_law_is_called_once_per_step_with_reset_first() -> None:
    class Counting:
        def __init__(self) -> None:
            self.calls: list[float] = []
            self.resets = 0

        def reset(self) -> None:
            self.resets += 1
            self.calls.clear()

        def __call__(self, t: float, eta: np.ndarray, nu: np.ndarray, ref: Any) -> list[float]:
            assert eta.shape == (3,) and nu.shape == (3,) and ref.pos.shape == (3,)
            self.calls.append(t)
            return [0.0, 0.0, 0.0]

    law = Counting()
    scenario = dataclasses.replace(SCENARIO, duration=1.0)
    run = usvdyn.simulate(scenario, controller=law)
    assert law.resets == 1
    assert len(law.calls) == run.steps + 1  # each step's start, and the last sample
    np.testing.assert_allclose(law.calls, run.t, atol=1e-12)


def test_an_exception_in_the_law_propagates_with_the_step_time() -> None:
    def law(t: float, eta: np.ndarray, nu: np.ndarray, ref: Any) -> list[float]:
        if t >= 0.5:
            raise ZeroDivisionError("my law gave up")
        return [0.0, 0.0, 0.0]

    with pytest.raises(ZeroDivisionError, match="my law gave up") as info:
        usvdyn.simulate(SCENARIO, controller=law)
    if sys.version_info >= (3, 11):
        assert any("t = 0.5" in n for n in info.value.__notes__)


@pytest.mark.parametrize(
    ("returned", "match"),
    [
        ([1.0, 2.0], "step 0"),
        ([1.0, float("nan"), 2.0], r"tau\[1\] = NaN"),
        (np.zeros((3, 1)), r"shape \(3, 1\)"),
        ("abc", "str"),
        (None, "None"),
        ({"x": 1}, "dict"),
    ],
)
def test_a_bad_return_value_is_a_clear_error(returned: object, match: str) -> None:
    with pytest.raises(usvdyn.ControllerError, match=match) as info:
        usvdyn.simulate(SCENARIO, controller=lambda *a: returned)
    assert info.value.t == 0.0


def test_a_late_nan_names_its_time() -> None:
    def law(t: float, *_: Any) -> list[float]:
        return [0.0, float("inf") if t > 1.0 else 0.0, 0.0]

    with pytest.raises(usvdyn.ControllerError, match=r"t = 1\.01 s") as info:
        usvdyn.simulate(SCENARIO, controller=law)
    assert info.value.t == pytest.approx(1.01)


def test_a_failing_reset_stops_the_run() -> None:
    class Law:
        def reset(self) -> None:
            raise RuntimeError("cannot reset")

        def __call__(self, *a: Any) -> list[float]:
            return [0.0, 0.0, 0.0]

    with pytest.raises(RuntimeError, match="cannot reset"):
        usvdyn.simulate(SCENARIO, controller=Law())


def test_not_callable_is_refused() -> None:
    with pytest.raises(usvdyn.InvalidParameterError, match="controller"):
        usvdyn.simulate(SCENARIO, controller=3)  # type: ignore[arg-type]


def test_ctrl_c_stops_a_python_law() -> None:
    code = textwrap.dedent(
        """
        import dataclasses, sys, time
        import usvdyn
        s = usvdyn.Scenario.paper(vessel=usvdyn.Vessel.skjetne2004(), duration=1e5, dt=0.01, record_every=1000)
        print("ready", flush=True)
        def law(t, eta, nu, ref):
            return [0.0, 0.0, 0.0]
        try:
            usvdyn.simulate(s, controller=law)
        except KeyboardInterrupt:
            print("interrupted", flush=True)
            sys.exit(0)
        sys.exit(3)
        """
    )
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    assert proc.stdout.readline().strip() == "ready"
    timer = threading.Timer(1.0, lambda: proc.send_signal(signal.SIGINT))
    timer.start()
    try:
        out, _ = proc.communicate(timeout=60)
    finally:
        timer.cancel()
    assert proc.returncode == 0, out
    assert "interrupted" in out
