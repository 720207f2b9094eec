"""A table of bad inputs: each raises the right exception, and its message names the field."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

import usvdyn
from usvdyn import BacksteppingController as BC
from usvdyn import Scenario as S

nan, inf = math.nan, math.inf


def paper_dict() -> dict[str, Any]:
    return S.paper().to_dict()


def edit(path: str, value: Any) -> Callable[[], object]:
    """A scenario dict (as read from TOML) with one key replaced or (value = DELETE) removed."""

    def make() -> object:
        d = paper_dict()
        node: Any = d
        *parents, last = path.split(".")
        for p in parents:
            node = node[p]
        if value is DELETE:
            del node[last]
        else:
            node[last] = value
        return S.from_dict(d)

    return make


DELETE = object()

# (id, callable, exception type, text that must appear in the message)
CASES: list[tuple[str, Callable[[], object], type[BaseException], str]] = [
    # --- Python API: numbers
    ("k1 nan", lambda: BC(k1=(1, 10, nan)), ValueError, "controller.k1[2]"),
    ("k1 inf", lambda: BC(k1=(inf, 10, 0.1)), ValueError, "controller.k1[0]"),
    ("k1 negative", lambda: S.paper(controller=BC(k1=(1, -10, 0.1))), ValueError, "controller.k1[1]"),
    ("k2 zero", lambda: S.paper(controller=BC(k2=(0.4, 0, 0.001))), ValueError, "controller.k2[1]"),
    ("b1 zero", lambda: S.paper(controller=BC(b1=(4.6, 0.57, 0))), ValueError, "controller.b1[2]"),
    ("b2 negative", lambda: S.paper(controller=BC(b2=(-5.8, 5, 8))), ValueError, "controller.b2[0]"),
    ("gamma0 zero", lambda: S.paper(controller=BC(gamma0=0.0)), ValueError, "controller.gamma0"),
    ("eps negative", lambda: S.paper(controller=BC(eps=-0.5)), ValueError, "controller.eps"),
    ("margin 1", lambda: S.paper(controller=BC(margin=1.0)), ValueError, "controller.margin"),
    ("rho zero", lambda: S.paper(controller=BC(pseudo_inverse="damped", rho=0.0)), ValueError, "controller.rho"),
    ("leakage negative", lambda: S.paper(controller=BC(leakage=-1.0)), ValueError, "controller.leakage"),
    ("kappa0 negative", lambda: S.paper(controller=BC(kappa_hat0=-1.0)), ValueError, "controller.kappa_hat0"),
    ("dt zero", lambda: S.paper(dt=0.0), ValueError, "`dt`"),
    ("dt negative", lambda: S.paper(dt=-1e-3), ValueError, "`dt`"),
    ("dt > duration", lambda: S.paper(duration=1.0, dt=2.0), ValueError, "`dt`"),
    ("duration nan", lambda: S.paper(duration=nan), ValueError, "`duration`"),
    ("record_every 0", lambda: S.paper(record_every=0), ValueError, "record_every"),
    ("tau_max zero", lambda: S.paper(saturation=usvdyn.Saturation((300, 0, 350))), ValueError, "saturation.tau_max[1]"),
    ("tau_max nan", lambda: usvdyn.Saturation((300, nan, 350)), ValueError, "saturation.tau_max[1]"),
    ("radius zero", lambda: S.paper(reference=usvdyn.CircleReference(radius=0.0)), ValueError, "reference.radius"),
    ("h_m negative", lambda: S.paper(disturbance=usvdyn.GaussMarkovDisturbance(h_m=-1)), ValueError, "disturbance.h_m"),
    ("seed negative", lambda: usvdyn.GaussMarkovDisturbance(seed=-1), ValueError, "disturbance.seed"),
    ("vessel mass", lambda: S.paper(vessel=usvdyn.Vessel(overrides={"m": -1.0})), ValueError, "vessel.m"),
    ("vessel M not PD", lambda: S.paper(vessel=usvdyn.Vessel(overrides={"x_du": 30.0})), ValueError, "vessel.x_du"),
    ("vessel unknown coef", lambda: usvdyn.Vessel(overrides={"x_q": 1.0}), ValueError, "vessel.x_q"),
    ("vessel bad preset", lambda: usvdyn.Vessel("titanic"), ValueError, "vessel.preset"),
    # --- Python API: types and lengths
    ("k1 length", lambda: BC(k1=(1, 10)), ValueError, "controller.k1"),
    ("k1 string", lambda: BC(k1="1,2,3"), ValueError, "controller.k1"),  # type: ignore[arg-type]
    ("gamma0 string", lambda: BC(gamma0="0.1"), ValueError, "controller.gamma0"),  # type: ignore[arg-type]
    ("gamma0 bool", lambda: BC(gamma0=True), ValueError, "controller.gamma0"),
    ("record_every float", lambda: S.paper(record_every=1.5), ValueError, "record_every"),  # type: ignore[arg-type]
    ("barrier choice", lambda: BC(barrier="soft"), ValueError, "controller.barrier"),
    ("timing choice", lambda: S.paper(timing="discrete"), ValueError, "timing"),
    ("section type", lambda: S.paper(controller=usvdyn.PaperReference()), ValueError, "controller"),  # type: ignore[arg-type]
    ("eta length", lambda: usvdyn.Initial(eta=(0, 0, 0, 0)), ValueError, "initial.eta"),
    ("eta nan", lambda: usvdyn.Initial(eta=(0, nan, 0)), ValueError, "initial.eta[1]"),
    # --- strict barrier: initial errors must lie inside the set
    (
        "initial outside barrier (strict)",
        lambda: S.paper(controller=BC(barrier="strict"), initial=usvdyn.Initial(eta=(0.01, 1.0, 0.5))),
        ValueError,
        "initial.eta",
    ),
    # --- resource limits
    ("too many steps", lambda: S.paper(duration=1e9, dt=1e-6), usvdyn.ResourceLimitError, "steps"),
    (
        "recording too large",
        lambda: usvdyn.simulate(S.paper(duration=2e5, dt=1e-3, record_every=1)),
        usvdyn.ResourceLimitError,
        "recording",
    ),
    # --- scenario dicts / TOML
    ("unknown top key", edit("speed", 3), usvdyn.ScenarioFileError, "`speed`"),
    ("unknown nested key", edit("controller.k3", [1, 2, 3]), usvdyn.ScenarioFileError, "controller.k3"),
    ("missing key", edit("controller.k2", DELETE), usvdyn.ScenarioFileError, "controller.k2"),
    ("missing section", edit("initial", DELETE), usvdyn.ScenarioFileError, "initial"),
    ("missing kind", edit("reference.kind", DELETE), usvdyn.ScenarioFileError, "reference.kind"),
    ("unknown kind", edit("disturbance.kind", "tsunami"), usvdyn.ScenarioFileError, "disturbance.kind"),
    ("section not a table", edit("vessel", 3), usvdyn.ScenarioFileError, "vessel"),
    ("nested type", edit("initial.nu", "fast"), ValueError, "initial.nu"),
    ("not TOML", lambda: S.from_toml_str("a = = b"), usvdyn.ScenarioFileError, "not valid TOML"),
]


@pytest.mark.parametrize(("make", "exc", "needle"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_input(make: Callable[[], object], exc: type[BaseException], needle: str) -> None:
    with pytest.raises(exc) as info:
        make()
    assert needle in str(info.value)
    assert isinstance(info.value, usvdyn.UsvError)


def test_the_table_is_large_enough() -> None:
    assert len(CASES) + len(FILE_CASES) >= 30


def test_invalid_parameter_carries_the_field() -> None:
    with pytest.raises(usvdyn.InvalidParameterError) as info:
        S.paper(controller=BC(k1=(1, -10, 0.1)))
    assert info.value.field == "controller.k1[1]"
    assert "must be > 0" in info.value.reason


FILE_CASES = ["missing file", "directory", "not utf8"]


@pytest.mark.parametrize("case", FILE_CASES)
def test_bad_files(tmp_path: Path, case: str) -> None:
    target = {
        "missing file": tmp_path / "nope.toml",
        "directory": tmp_path,
        "not utf8": tmp_path / "bin.toml",
    }[case]
    (tmp_path / "bin.toml").write_bytes(b"\xff\xfe\x00bad")
    with pytest.raises(usvdyn.ScenarioFileError) as info:
        S.from_toml(target)
    assert str(target) in str(info.value)


def test_a_batch_too_large_to_record_is_refused_before_running() -> None:
    # 20 runs of 4e6 recorded samples each need about 20 GB: refused at once, with the size.
    big = [S.paper(duration=4000.0, record_every=1) for _ in range(20)]
    with pytest.raises(usvdyn.ResourceLimitError) as info:
        usvdyn.simulate_many(big)
    assert "batch" in str(info.value) and info.value.needed > info.value.limit
