"""simulate_many's SIMD lanes: every lane path gives the scalar driver's results bit for bit
(arrays, metrics, failures), and a bad ``lanes`` value is refused with the field named."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import usvdyn


def mixed(n: int) -> list[usvdyn.Scenario]:
    """Paper runs that differ (initial state, disturbance, length), one strict-barrier exit and
    one PID run (which runs alone) in the middle."""
    out = []
    for k in range(n):
        sc = usvdyn.Scenario.paper(name=f"r{k}", duration=1.0 + 0.1 * (k % 3))
        sc = dataclasses.replace(
            sc, initial=dataclasses.replace(sc.initial, eta=(sc.initial.eta[0] + 1e-3 * k, *sc.initial.eta[1:]))
        )
        if k % 2:
            sc = dataclasses.replace(
                sc, disturbance=usvdyn.GaussMarkovDisturbance(seed=k, h_m=30.0, sigma=(20.0, 20.0, 5.0))
            )
        out.append(sc)
    strict = usvdyn.Scenario.paper(name="strict", duration=1.0)
    strict = dataclasses.replace(strict, controller=dataclasses.replace(strict.controller, barrier="strict"))
    out.insert(3, strict)
    out.insert(5, usvdyn.Scenario.paper(name="pid", duration=1.0, controller=usvdyn.PidController()))
    return out


def same(a: usvdyn.Run | usvdyn.RunFailure, b: usvdyn.Run | usvdyn.RunFailure, what: str) -> None:
    assert type(a) is type(b), what
    if isinstance(a, usvdyn.RunFailure):
        assert isinstance(b, usvdyn.RunFailure)
        assert repr(a.error) == repr(b.error), what
        return
    assert isinstance(b, usvdyn.Run)
    for name in usvdyn.Run.ARRAYS:
        x, y = getattr(a, name), getattr(b, name)
        assert x.shape == y.shape and x.tobytes() == y.tobytes(), f"{what}: {name}"
    assert a.metrics().to_dict() == b.metrics().to_dict(), what


def test_cpu_paths_lists_baseline_first() -> None:
    paths = usvdyn.cpu_paths()
    assert paths[0] == "baseline"
    assert set(paths) <= {"baseline", "avx2", "avx512"}


@pytest.mark.parametrize("record", ["full", "metrics"])
def test_every_lane_path_gives_the_scalar_bits(record: str) -> None:
    scenarios = mixed(11)
    scalar = usvdyn.simulate_many(scenarios, threads=1, record=record, lanes="off")  # type: ignore[arg-type]
    assert sum(isinstance(r, usvdyn.RunFailure) for r in scalar) == 1
    assert isinstance(scalar[3], usvdyn.RunFailure)
    assert isinstance(scalar[3].error, usvdyn.ConstraintViolation)
    for lanes in ["auto", *usvdyn.cpu_paths(), "avx512"]:  # a path the CPU lacks falls back
        for threads in (1, 2):
            got = usvdyn.simulate_many(scenarios, threads=threads, record=record, lanes=lanes)  # type: ignore[arg-type]
            for k, (a, b) in enumerate(zip(scalar, got, strict=True)):
                same(a, b, f"lanes={lanes}, threads={threads}, run {k}")
    # And one run alone, through simulate().
    single = usvdyn.simulate(scenarios[0])
    assert isinstance(scalar[0], usvdyn.Run)
    if record == "full":
        assert np.array_equal(single.eta, scalar[0].eta)


def test_bad_lanes_value_names_the_field() -> None:
    with pytest.raises(usvdyn.InvalidParameterError, match="lanes"):
        usvdyn.simulate_many([usvdyn.Scenario.paper(duration=0.1)], lanes="avx9")  # type: ignore[arg-type]
