"""The reproduction behaves as the paper reports (Figures 1-5 and the text around them)."""

from __future__ import annotations

import numpy as np
import pytest

import usvdyn


def test_only_the_heading_error_leaves_its_constraint(paper_run: usvdyn.Run) -> None:
    # "z13 is the only signal which violates the constraint in the first 2 s"
    assert [e.signal for e in paper_run.violations] == ["z1[2]"]
    e = paper_run.event("z1[2]")
    assert e.bound == pytest.approx(0.14)
    assert e.first_t is not None and e.last_t is not None
    assert 0.0 < e.first_t <= e.last_t < 2.0
    assert e.max_abs > e.bound


def test_heading_error_is_back_inside_after_the_exit(paper_run: usvdyn.Run) -> None:
    e = paper_run.event("z1[2]")
    assert e.last_t is not None
    after = paper_run.t > e.last_t
    assert after.sum() > 0.9 * len(paper_run.t)
    assert np.all(np.abs(paper_run.z1[after, 2]) < 0.14)


def test_every_other_signal_stays_inside(paper_run: usvdyn.Run) -> None:
    b1 = np.array(paper_run.scenario.controller.b1)
    b2 = np.array(paper_run.scenario.controller.b2)
    assert np.all(np.abs(paper_run.z1[:, :2]) < b1[:2])
    assert np.all(np.abs(paper_run.z2) < b2)


def test_signals_are_finite_and_bounded(paper_run: usvdyn.Run) -> None:
    assert paper_run.finite()
    assert np.all(np.abs(paper_run.eta[:, :2]) < 6.0)  # the reference spans |x| <= 4, |y| <= 1.4
    assert np.all(np.abs(paper_run.nu) < 10.0)
    assert np.all(np.diff(paper_run.kappa_hat) >= 0.0)  # (16) without leakage only grows
    assert np.all(np.diff(paper_run.mu_hat) >= 0.0)
    assert paper_run.mu_hat[-1] < 100.0


def test_second_half_tracking_errors_are_small(paper_run: usvdyn.Run) -> None:
    # Thresholds: "high accuracy" for x11 and x13 -> RMS below 1 cm and 0.01 rad (7% of b1_3);
    # "slight deviations" for x12 -> RMS below 5 cm (9% of b1_2). Measured: 0.0031 m, 0.023 m,
    # 0.0049 rad (usvdyn reproduce --out out).
    rms = paper_run.metrics().rms_z1_second_half
    assert rms[0] < 0.01
    assert rms[1] < 0.05
    assert rms[2] < 0.01
    half = paper_run.t >= 20.0
    assert np.all(np.abs(paper_run.z1[half]) < 0.1 * np.array(paper_run.scenario.controller.b1))


def test_applied_thrust_respects_the_limits(paper_run: usvdyn.Run) -> None:
    tau_max = np.array(paper_run.scenario.saturation.tau_max)
    assert np.all(np.abs(paper_run.tau_sat) <= tau_max)
    assert np.all(np.abs(paper_run.tau_sat) < 500.0)  # "-500 < sat(tau_i) < 500"
    frac = paper_run.metrics().saturation_fraction
    assert all(0.0 < f < 0.05 for f in frac)  # saturation only in the transient


def test_strict_mode_stops_where_the_paper_run_leaves_the_set() -> None:
    strict = usvdyn.Scenario.paper(controller=usvdyn.BacksteppingController(barrier="strict"))
    with pytest.raises(usvdyn.ConstraintViolation) as info:
        usvdyn.simulate(strict)
    err = info.value
    assert err.signal == "z1[2]"
    assert err.bound == pytest.approx(0.14)
    assert abs(err.value) >= 0.14
    assert 0.05 < err.t < 0.07


def test_printed_sign_holds_the_velocity_error_on_a_shell(paper_run: usvdyn.Run) -> None:
    # With the printed sign the last sum of (15) vanishes where
    # |z2|^2 (kh/(2 eps^2) + mh/(2 delta^2)) = 3 (eps^2 + delta^2)/2, so |z2| cannot go to zero.
    c = paper_run.scenario.controller
    late = paper_run.t >= 20.0
    n2 = np.sum(paper_run.z2[late] ** 2, axis=1)
    lhs = n2 * (paper_run.kappa_hat[late] / (2 * c.eps**2) + paper_run.mu_hat[late] / (2 * c.delta**2))
    rhs = 1.5 * (c.eps**2 + c.delta**2)
    assert np.mean(lhs) == pytest.approx(rhs, rel=0.15)


def test_corrected_sign_tracks_position_far_better(paper_run: usvdyn.Run) -> None:
    corrected = usvdyn.simulate(
        usvdyn.Scenario.paper(controller=usvdyn.BacksteppingController(eps_delta_sign="corrected"))
    )
    printed = paper_run.metrics().rms_z1_second_half
    fixed = corrected.metrics().rms_z1_second_half
    assert fixed[0] < 0.1 * printed[0]
    assert fixed[1] < 0.1 * printed[1]
    assert [e.signal for e in corrected.violations] == ["z1[2]"]


def test_skjetne_vessel_behaves_the_same_way() -> None:
    run = usvdyn.simulate(usvdyn.Scenario.paper(vessel=usvdyn.Vessel.skjetne2004()))
    assert [e.signal for e in run.violations] == ["z1[2]"]
    assert run.metrics().rms_z1_second_half[1] < 0.05


def test_guard_engages_only_around_the_exit(paper_run: usvdyn.Run) -> None:
    e = paper_run.event("z1[2]")
    # The clamp engages at (1 - margin) b = 0.1386 rad, a little before the bound is reached.
    assert e.time_outside <= e.time_guarded < e.time_outside + 0.01
    assert all(ev.time_guarded == 0.0 for ev in paper_run.events if ev.signal != "z1[2]")
    qlf = usvdyn.simulate(usvdyn.Scenario.paper(duration=5.0, controller=usvdyn.BacksteppingController(law="qlf")))
    assert all(ev.time_guarded == 0.0 for ev in qlf.events)  # the QLF has no barrier to guard
