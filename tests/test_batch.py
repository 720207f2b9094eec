"""simulate_many and sweep: order, determinism across thread counts, metrics-only records, failures."""

from __future__ import annotations

import numpy as np
import pytest

import usvdyn


def seeds(n: int, duration: float = 3.0) -> list[usvdyn.Scenario]:
    return [
        usvdyn.Scenario.paper(
            name=f"seed{i}",
            duration=duration,
            disturbance=usvdyn.GaussMarkovDisturbance(seed=i, h_m=30.0, sigma=(20.0, 20.0, 5.0)),
        )
        for i in range(n)
    ]


def test_results_come_back_in_input_order_and_match_simulate() -> None:
    scenarios = seeds(6)
    runs = usvdyn.simulate_many(scenarios, threads=2)
    assert [r.scenario.name for r in runs] == [s.name for s in scenarios]
    for s, r in zip(scenarios, runs, strict=True):
        assert isinstance(r, usvdyn.Run)
        single = usvdyn.simulate(s)
        for name in usvdyn.Run.ARRAYS:
            assert np.array_equal(getattr(r, name), getattr(single, name)), name


def test_bit_identical_whatever_the_thread_count() -> None:
    scenarios = seeds(8)
    one = usvdyn.simulate_many(scenarios, threads=1)
    two = usvdyn.simulate_many(scenarios, threads=2)
    default = usvdyn.simulate_many(scenarios)
    for a, b, c in zip(one, two, default, strict=True):
        assert isinstance(a, usvdyn.Run) and isinstance(b, usvdyn.Run) and isinstance(c, usvdyn.Run)
        for name in usvdyn.Run.ARRAYS:
            assert np.array_equal(getattr(a, name), getattr(b, name))
            assert np.array_equal(getattr(a, name), getattr(c, name))
        assert a.metrics() == b.metrics() == c.metrics()
    # and the seeds really differ
    assert not np.array_equal(one[0].eta, one[1].eta)  # type: ignore[union-attr]


def test_metrics_only_keeps_metrics_and_events_but_no_arrays() -> None:
    scenarios = seeds(3)
    full = usvdyn.simulate_many(scenarios, record="full")
    lean = usvdyn.simulate_many(scenarios, record="metrics")
    for f, m in zip(full, lean, strict=True):
        assert isinstance(f, usvdyn.Run) and isinstance(m, usvdyn.Run)
        assert len(m) == 0 and m.eta.shape == (0, 3) and not m.recorded
        assert m.metrics() == f.metrics()
        assert m.events == f.events


def test_a_failed_run_is_marked_and_the_others_complete() -> None:
    strict = usvdyn.Scenario.paper(duration=1.0, controller=usvdyn.BacksteppingController(barrier="strict"))
    ok = usvdyn.Scenario.paper(duration=1.0)
    out = usvdyn.simulate_many([ok, strict, ok], threads=2)
    assert isinstance(out[0], usvdyn.Run) and isinstance(out[2], usvdyn.Run)
    failure = out[1]
    assert isinstance(failure, usvdyn.RunFailure)
    assert isinstance(failure.error, usvdyn.ConstraintViolation)
    assert failure.error.signal == "z1[2]"


def test_progress_callback_sees_the_whole_batch() -> None:
    calls: list[tuple[int, int]] = []
    usvdyn.simulate_many(seeds(4, duration=1.0), progress=lambda d, t: calls.append((d, t)))
    assert calls and calls[-1] == (4, 4)
    assert all(t == 4 and 0 <= d <= 4 for d, t in calls)


def test_bad_batch_arguments() -> None:
    with pytest.raises(ValueError, match="threads"):
        usvdyn.simulate_many(seeds(1), threads=0)
    with pytest.raises(ValueError, match="record"):
        usvdyn.simulate_many(seeds(1), record="everything")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"scenarios\[1\]"):
        usvdyn.simulate_many([seeds(1)[0], "paper"])  # type: ignore[list-item]
    assert usvdyn.simulate_many([]) == []


def test_sweep_is_a_cartesian_product_with_metrics() -> None:
    base = usvdyn.Scenario.paper(duration=2.0)
    table = usvdyn.sweep(base, {"controller.k2[0]": [0.4, 4.0], "controller.eps_delta_sign": ["printed", "corrected"]})
    assert len(table) == 4
    assert [(r["controller.k2[0]"], r["controller.eps_delta_sign"]) for r in table] == [
        (0.4, "printed"),
        (0.4, "corrected"),
        (4.0, "printed"),
        (4.0, "corrected"),
    ]
    assert all(r["ok"] for r in table)
    single = usvdyn.simulate(base.with_values({"controller.k2[0]": 4.0, "controller.eps_delta_sign": "corrected"}))
    assert table[3]["rms_z1_second_half"] == single.metrics().rms_z1_second_half
    assert table[0]["violated"] == ["z1[2]"]
