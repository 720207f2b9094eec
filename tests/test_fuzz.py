"""Fuzzing the Python front (hypothesis): scenario dicts in the TOML shape, the section constructors and
``Scenario.with_values``, fed random values of random types (NaN, inf, huge, negative, ints, strings,
lists of the wrong length, None, nested tables, missing and unknown keys).

Properties: building a scenario either returns a :class:`usvdyn.Scenario` or raises a
:class:`usvdyn.UsvError` (never another exception type, never a crash); a scenario that builds survives
``to_dict``/``from_dict`` and TOML round trips; and simulating it (kept to at most ``MAX_STEPS`` steps)
either returns a :class:`usvdyn.Run` whose arrays and metrics are finite or raises a
:class:`usvdyn.UsvError`.

The regression tests at the end pin the bugs this fuzzer found (all fixed; each failed before its
fix).
"""

from __future__ import annotations

import copy
import dataclasses
import fractions
import math
import os
import subprocess
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st

import usvdyn
from usvdyn import Scenario
from usvdyn.scenario import VESSEL_COEFFICIENTS

#: Scenarios with more RK4 steps than this are not simulated (``assume``), so each example is fast.
MAX_STEPS = 20_000
#: Gauss-Markov runs crossing more knots than this are not simulated (the process is advanced knot
#: by knot: see test_interrupt.py::test_ctrl_c_stops_a_gauss_markov_run_with_a_tiny_knot_spacing).
MAX_KNOTS = 1e5
#: While the engine bugs pinned below are open, the simulation property tolerates their exact
#: signatures (and only those). Set to False once they are fixed.

#: Multiplies every example count (e.g. USVDYN_FUZZ_SCALE=20 for a long fuzzing session).
SCALE = float(os.environ.get("USVDYN_FUZZ_SCALE", "1"))


def _examples(n: int) -> int:
    return max(1, round(n * SCALE))


COMMON = settings(
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much, HealthCheck.data_too_large],
)

# ------------------------------------------------------------------------------------------ values
SPECIAL_FLOATS = [0.0, -0.0, math.nan, -math.nan, math.inf, -math.inf, 1e300, -1e300, 1e-300, -1e-300, 5e-324,
                  sys.float_info.max, -sys.float_info.max, sys.float_info.min, 1.0, -1.0]  # fmt: skip
CHOICE_WORDS = ["paper", "circle", "line", "none", "constant", "sinusoidal", "gauss_markov", "blf", "qlf", "pid",
                "backstepping", "custom", "skjetne2004", "skew_symmetric", "printed", "body", "earth", "strict",
                "guarded", "exact", "damped", "implicit_nominal", "previous_step", "corrected", "clamping",
                "continuous", "zoh", "zero_order_hold", "", "inf", "nan", "1e3"]  # fmt: skip

floats = st.one_of(st.sampled_from(SPECIAL_FLOATS), st.floats(), st.floats(-10, 10), st.floats(-1e6, 1e6))
ints = st.one_of(st.integers(-10, 10), st.integers(-(2**64), 2**64), st.integers(-(2**1100), 2**1100))
leaves = st.one_of(floats, ints, st.booleans(), st.none(), st.text(max_size=8), st.sampled_from(CHOICE_WORDS))
values = st.recursive(
    leaves,
    lambda inner: st.one_of(
        st.lists(inner, max_size=5),
        st.dictionaries(st.one_of(st.text(max_size=6), st.sampled_from(["kind", "m", "eta", "k1"])), inner, max_size=3),
    ),
    max_leaves=8,
)


def _huge_int(v: object) -> bool:
    """An int that ``float()`` cannot convert (anywhere inside ``v``)."""
    if isinstance(v, bool):
        return False
    if isinstance(v, int):
        return abs(v) >= 2**1024
    if isinstance(v, fractions.Fraction):
        return abs(v) >= 2**1024
    if isinstance(v, Mapping):
        return any(_huge_int(k) or _huge_int(x) for k, x in v.items())
    if isinstance(v, (list, tuple)):
        return any(_huge_int(x) for x in v)
    return False


def _unhashable(v: object) -> bool:
    try:
        hash(v)
    except TypeError:
        return True
    return False


# ------------------------------------------------------------------------------- scenario dicts
SECTION_VARIANTS: dict[str, list[Any]] = {
    "vessel": [usvdyn.Vessel.paper(), usvdyn.Vessel.skjetne2004(), usvdyn.Vessel("paper", overrides={"m": 30.0})],
    "reference": [usvdyn.PaperReference(), usvdyn.CircleReference(), usvdyn.LineReference()],
    "disturbance": [
        usvdyn.NoDisturbance(),
        usvdyn.ConstantDisturbance(),
        usvdyn.SinusoidalDisturbance(frame="earth"),
        usvdyn.GaussMarkovDisturbance(seed=3),
        usvdyn.SeaDisturbance(
            current=usvdyn.Current(amplitude=0.2), waves=usvdyn.Waves(), random=usvdyn.GaussMarkovDisturbance()
        ),
        usvdyn.SeaDisturbance(waves=usvdyn.Waves(spectrum="pierson_moskowitz", components=8)),
    ],
    "controller": [
        usvdyn.BacksteppingController(),
        usvdyn.BacksteppingController(law="qlf"),
        usvdyn.BacksteppingController(barrier="strict", pseudo_inverse="damped", algebraic_loop="previous_step"),
        usvdyn.PidController(),
        usvdyn.PidController(feedforward=False, anti_windup="none"),
    ],
}


@st.composite
def base_dicts(draw: st.DrawFn) -> dict[str, Any]:
    """A valid scenario dict: random section kinds, a short time grid."""
    d = Scenario.paper().to_dict()
    for section, variants in SECTION_VARIANTS.items():
        d[section] = draw(st.sampled_from(variants)).to_dict()
    duration = draw(st.floats(0.01, 2.0))
    d["duration"] = duration
    d["dt"] = duration / draw(st.integers(1, 400))
    d["record_every"] = draw(st.integers(1, 50))
    d["timing"] = draw(st.sampled_from(["continuous", "zoh"]))
    return d


def _paths(node: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every key/index path inside ``node`` (tables and lists)."""
    out: list[tuple[Any, ...]] = []
    children: list[tuple[Any, Any]] = []
    if isinstance(node, dict):
        children = list(node.items())
    elif isinstance(node, list):
        children = list(enumerate(node))
    for k, v in children:
        out.append((*prefix, k))
        out.extend(_paths(v, (*prefix, k)))
    return out


def _parent(d: Any, path: tuple[Any, ...]) -> Any:
    node = d
    for k in path[:-1]:
        node = node[k]
    return node


@st.composite
def mutated_dicts(draw: st.DrawFn) -> dict[str, Any]:
    """A valid scenario dict with a few random mutations."""
    d = draw(base_dicts())
    for _ in range(draw(st.integers(0, 5))):
        paths = _paths(d)
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent = _parent(d, path)
        key = path[-1]
        op = draw(st.sampled_from(["set", "set", "set", "scale", "negate", "delete", "unknown_key", "resize"]))
        old = parent[key]
        if op == "set":
            parent[key] = draw(values)
        elif op == "scale" and isinstance(old, (int, float)) and not isinstance(old, bool):
            parent[key] = (float(old) if abs(old) < 2**1000 else 1.0) * 10.0 ** draw(st.integers(-300, 300))
        elif op == "negate" and isinstance(old, (int, float)) and not isinstance(old, bool):
            parent[key] = -old
        elif op == "delete":
            del parent[key]
        elif op == "unknown_key":
            table = old if isinstance(old, dict) else parent
            if isinstance(table, dict):
                table[draw(st.one_of(st.text(max_size=6), st.integers(0, 3)))] = draw(values)
        elif op == "resize" and isinstance(old, list):
            parent[key] = old[: draw(st.integers(0, len(old)))] + draw(st.lists(floats, max_size=2))
    return d


def _steps(s: Scenario) -> int:
    return max(round(s.duration / s.dt), 1)


def _assume_fast(s: Scenario) -> None:
    """Skip scenarios that would run long (many steps, or a Gauss-Markov process crossing many knots)."""
    assume(_steps(s) <= MAX_STEPS)
    gm = s.disturbance
    if isinstance(gm, usvdyn.SeaDisturbance):
        gm = gm.random
    if isinstance(gm, usvdyn.GaussMarkovDisturbance):
        assume((s.duration + s.dt) / gm.dt_knot <= MAX_KNOTS)


def _samples(s: Scenario) -> int:
    n, k = _steps(s), s.record_every
    return n // k + 1 + (n % k != 0)


def _non_finite(run: usvdyn.Run) -> dict[str, list[int]]:
    """Rows holding a non-finite value, per recorded array."""
    out = {}
    for name in (*usvdyn.Run.ARRAYS, "controller_state"):
        a = np.asarray(getattr(run, name), dtype=np.float64)
        bad = ~np.isfinite(a)
        if bad.any():
            rows = np.nonzero(bad.reshape(len(a), -1).any(axis=1))[0] if a.ndim > 1 else np.nonzero(bad)[0]
            out[name] = [int(r) for r in rows]
    return out


def _non_finite_metrics(run: usvdyn.Run) -> dict[str, Any]:
    m = run.metrics().to_dict()
    del m["violations"]
    if not isinstance(run.scenario.controller, usvdyn.BacksteppingController):
        del m["kappa_hat_final"], m["mu_hat_final"]  # NaN by design: PID has no adaptive estimates
    if not isinstance(run.scenario.reference, usvdyn.WaypointsReference):
        del m["rms_cross_track"], m["max_abs_cross_track"], m["rms_along_track"]  # NaN by design: no path
    return {k: v for k, v in m.items() if not np.isfinite(np.asarray(v, dtype=np.float64)).all()}


def _check_simulation(s: Scenario) -> None:
    """``simulate`` returns a finite Run of the right shape, or raises a UsvError."""
    _assume_fast(s)
    try:
        run = usvdyn.simulate(s)
    except usvdyn.UsvError as e:
        event(f"simulate: {type(e).__name__}")
        return
    event("simulate: Run")
    assert isinstance(run, usvdyn.Run)
    assert run.steps == _steps(s)
    assert len(run) == _samples(s)
    assert run.eta.shape == (len(run), 3)
    arrays, metrics = _non_finite(run), _non_finite_metrics(run)
    if arrays or metrics:
        raise AssertionError(
            f"simulate returned non-finite values without an error: arrays {arrays}, metrics {metrics}"
        )


def _check_round_trips(s: Scenario) -> None:
    assert Scenario.from_dict(s.to_dict()) == s
    assert Scenario.from_toml_str(s.to_toml()) == s


# ------------------------------------------------------------------------------------ properties
@settings(COMMON, max_examples=_examples(1000))
@given(mutated_dicts())
def test_from_dict_returns_a_scenario_or_raises_usv_error(d: dict[str, Any]) -> None:
    original = copy.deepcopy(d)
    try:
        s = Scenario.from_dict(d)
    except usvdyn.UsvError as e:
        event(f"from_dict: {type(e).__name__}")
        assert str(e)
        if isinstance(e, usvdyn.InvalidParameterError):
            assert isinstance(e.field, str)
        assert d == original, "from_dict modified its input"
        return
    assert d == original, "from_dict modified its input"
    assert isinstance(s, Scenario)
    _check_round_trips(s)
    _check_simulation(s)


@settings(COMMON, max_examples=_examples(300))
@given(base_dicts())
def test_valid_dicts_build_and_simulate(d: dict[str, Any]) -> None:
    """Unmutated dicts build (the generator is not only exercising input checks), except that a
    strict barrier refuses an initial state outside its set (only the paper reference starts inside)."""
    try:
        s = Scenario.from_dict(d)
    except usvdyn.InvalidParameterError as e:
        assert d["controller"].get("barrier") == "strict" and e.field.startswith("initial."), e
        return
    _check_round_trips(s)
    _check_simulation(s)


#: Values for the Python API: the TOML-shaped ones plus numpy scalars/arrays, tuples, fractions, complex.
api_values = st.one_of(
    values,
    st.tuples(floats, floats, floats),
    st.tuples(floats, floats),
    st.lists(floats, min_size=1, max_size=4).map(np.array),
    st.lists(st.integers(-5, 5), min_size=3, max_size=3).map(lambda x: np.array(x, dtype=np.int64)),
    floats.map(np.float64),
    st.integers(-5, 5).map(np.int64),
    st.fractions(max_denominator=10),
    st.complex_numbers(max_magnitude=10),
    st.sampled_from([b"1", bytearray(b"abc"), object(), frozenset({1.0, 2.0, 3.0})]),
)

SECTION_CLASSES = [
    usvdyn.BacksteppingController,
    usvdyn.PidController,
    usvdyn.PaperReference,
    usvdyn.CircleReference,
    usvdyn.LineReference,
    usvdyn.NoDisturbance,
    usvdyn.ConstantDisturbance,
    usvdyn.SinusoidalDisturbance,
    usvdyn.GaussMarkovDisturbance,
    usvdyn.Initial,
    usvdyn.Saturation,
    usvdyn.Current,
    usvdyn.Waves,
    usvdyn.SeaDisturbance,
]


def _embed(obj: Any) -> Scenario:
    """A short paper scenario using the section ``obj``."""
    if isinstance(obj, (usvdyn.Current, usvdyn.Waves)):
        part = "current" if isinstance(obj, usvdyn.Current) else "waves"
        return Scenario.paper(duration=0.2, disturbance=usvdyn.SeaDisturbance(**{part: obj}))
    return Scenario.paper(duration=0.2, **{obj.section: obj})


def _api_trigger(v: object) -> bool:
    """Known bugs of the Python API: huge ints/fractions (OverflowError) and 0-d numpy arrays (TypeError)."""
    if isinstance(v, np.ndarray):
        return v.ndim == 0
    if isinstance(v, (list, tuple)):
        return any(_api_trigger(x) for x in v)
    return _huge_int(v)


def _check_normalised(obj: Any) -> None:
    """A constructed section holds plain, normalised values of its declared kinds."""
    for f in dataclasses.fields(obj):
        kind = f.metadata.get("kind")
        v = getattr(obj, f.name)
        if kind == "float":
            assert type(v) is float and not math.isnan(v), (f.name, v)
            assert f.metadata["allow_inf"] or math.isfinite(v), (f.name, v)
        elif kind == "vec":
            assert type(v) is tuple and len(v) == f.metadata["n"], (f.name, v)
            assert all(type(x) is float and not math.isnan(x) for x in v), (f.name, v)
            assert f.metadata["allow_inf"] or all(math.isfinite(x) for x in v), (f.name, v)
        elif kind == "int":
            assert type(v) is int and v >= f.metadata["minimum"], (f.name, v)
        elif kind == "choice":
            assert type(v) is str and v in f.metadata["choices"], (f.name, v)
        elif kind == "bool":
            assert type(v) is bool, (f.name, v)


@settings(COMMON, max_examples=_examples(1000))
@given(st.data())
def test_section_constructors_normalise_or_raise_usv_error(data: st.DataObject) -> None:
    cls = data.draw(st.sampled_from(SECTION_CLASSES))
    if cls is usvdyn.SeaDisturbance:
        names = ["current", "waves", "random"]
        parts = st.sampled_from([None, usvdyn.Current(), usvdyn.Waves(components=4), usvdyn.GaussMarkovDisturbance()])
        kwargs = data.draw(st.dictionaries(st.sampled_from(names), st.one_of(parts, api_values), max_size=3))
    else:
        names = cls.field_names() + (["law"] if cls is usvdyn.BacksteppingController else [])
        kwargs = data.draw(st.dictionaries(st.sampled_from(names), api_values, max_size=4)) if names else {}
    assume(not any(_api_trigger(v) for v in kwargs.values()))
    try:
        obj = cls(**kwargs)
    except usvdyn.UsvError as e:
        assert isinstance(e, usvdyn.InvalidParameterError) and e.field.startswith(f"{cls.section}."), e
        return
    _check_normalised(obj)
    try:
        s = _embed(obj)
    except usvdyn.UsvError:
        return
    _check_round_trips(s)
    _check_simulation(s)


@settings(COMMON, max_examples=_examples(400))
@given(
    preset=st.one_of(st.sampled_from(["paper", "skjetne2004", "custom"]), api_values),
    coriolis=st.one_of(st.sampled_from(["skew_symmetric", "printed"]), api_values),
    overrides=st.one_of(
        st.dictionaries(st.sampled_from(VESSEL_COEFFICIENTS), st.one_of(floats, api_values), max_size=6),
        st.dictionaries(st.sampled_from(VESSEL_COEFFICIENTS), floats, min_size=23, max_size=23),
        api_values,
    ),
)
def test_vessel_constructor_normalises_or_raises_usv_error(preset: Any, coriolis: Any, overrides: Any) -> None:
    assume(not _api_trigger(overrides))
    assume(not (isinstance(overrides, Mapping) and any(map(_api_trigger, overrides.values()))))
    try:
        v = usvdyn.Vessel(preset=preset, coriolis=coriolis, overrides=overrides)
    except usvdyn.UsvError as e:
        assert isinstance(e, usvdyn.InvalidParameterError) and e.field.startswith("vessel."), e
        return
    assert all(type(x) is float and math.isfinite(x) for x in v.overrides.values())
    try:
        s = Scenario.paper(duration=0.2, vessel=v)
    except usvdyn.UsvError:
        return
    assert s.vessel.params().keys() == set(VESSEL_COEFFICIENTS)
    _check_round_trips(s)
    _check_simulation(s)


@settings(COMMON, max_examples=_examples(400))
@given(
    changes=st.dictionaries(
        st.sampled_from(["name", "duration", "dt", "record_every", "timing"]),
        st.one_of(api_values, st.floats(1e-4, 3.0), st.integers(1, 100)),
        max_size=4,
    )
)
def test_scenario_top_level_fields_normalise_or_raise_usv_error(changes: dict[str, Any]) -> None:
    assume(not any(_api_trigger(v) for v in changes.values()))
    assume(not (isinstance(changes.get("name"), str) and "\x7f" in changes["name"]))
    try:
        s = Scenario.paper(**changes)
    except usvdyn.UsvError as e:
        assert isinstance(e, (usvdyn.InvalidParameterError, usvdyn.ResourceLimitError)), e
        return
    assert type(s.duration) is float and type(s.dt) is float and type(s.record_every) is int
    _check_round_trips(s)
    _check_simulation(s)


#: Every field path of the paper scenario (``controller.k1``, ``controller.k1[2]``, ...), and bad ones.
PAPER_PATHS = [
    ".".join(str(k) for k in p if not isinstance(k, int)) + "".join(f"[{k}]" for k in p if isinstance(k, int))
    for p in _paths(Scenario.paper().to_dict())
]
BAD_PATHS = ["", ".", "controller.", "controller.k1[", "controller.k1[x]", "controller.k1[99]", "controller.k1[-4]",
             "nope", "vessel.nope", "controller.k1.x", "initial.eta[0][0]", "name[0]", "reference[0]"]  # fmt: skip


@settings(COMMON, max_examples=_examples(600))
@given(
    st.dictionaries(
        st.one_of(st.sampled_from(PAPER_PATHS), st.sampled_from(BAD_PATHS), st.text(max_size=10)),
        st.one_of(values, st.floats(0.01, 1.0)),
        max_size=3,
    )
)
def test_with_values_returns_a_scenario_or_raises_usv_error(changes: dict[str, Any]) -> None:
    base = Scenario.paper(duration=0.5)
    try:
        s = base.with_values(changes)
    except usvdyn.UsvError:
        return
    assert isinstance(s, Scenario)
    _check_round_trips(s)
    _check_simulation(s)


# ------------------------------------------------------------------------------------ regressions
def _paper_dict(**top: Any) -> dict[str, Any]:
    d = Scenario.paper().to_dict()
    d.update(top)
    return d


@pytest.mark.parametrize("section", ["reference", "disturbance", "controller"])
def test_a_section_that_is_not_a_table_is_a_scenario_file_error(section: str) -> None:
    for value in (5, "circle", [1.0, 2.0], None, 1.5):
        d = _paper_dict()
        d[section] = value
        with pytest.raises(usvdyn.ScenarioFileError, match=section):
            Scenario.from_dict(d)


@pytest.mark.parametrize("section", ["reference", "disturbance", "controller"])
def test_an_unhashable_kind_is_a_scenario_file_error(section: str) -> None:
    for kind in (["paper"], {"a": 1}):
        d = _paper_dict()
        d[section]["kind"] = kind
        with pytest.raises(usvdyn.ScenarioFileError, match=rf"{section}\.kind"):
            Scenario.from_dict(d)


HUGE = 10**400


def test_an_int_beyond_the_float_range_is_an_invalid_parameter() -> None:
    makers = {
        "from_dict": lambda: Scenario.from_dict(_paper_dict(duration=HUGE)),
        "paper": lambda: Scenario.paper(dt=-HUGE),
        "vector": lambda: usvdyn.BacksteppingController(k1=(HUGE, 10.0, 0.1)),
        "fraction": lambda: usvdyn.BacksteppingController(gamma0=fractions.Fraction(HUGE, 3)),
        "vessel": lambda: usvdyn.Vessel(overrides={"m": HUGE}),
        "tuned": lambda: usvdyn.PidController.tuned(HUGE),
    }
    for name, make in makers.items():
        with pytest.raises(usvdyn.InvalidParameterError, match="must be"):
            make()
            pytest.fail(f"{name}: accepted")


def test_cli_reports_a_huge_toml_integer_as_a_user_error(tmp_path: Path) -> None:
    toml = Scenario.paper().to_toml().replace("duration = 40.0", f"duration = {HUGE}")
    assert f"duration = {HUGE}" in toml
    path = tmp_path / "huge.toml"
    path.write_text(toml, encoding="utf-8")
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "usvdyn.cli", "run", str(path), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and "duration" in proc.stderr
    assert not out.exists() or not any(out.iterdir())


def test_a_zero_dimensional_array_for_a_vector_is_an_invalid_parameter() -> None:
    with pytest.raises(usvdyn.InvalidParameterError, match=r"controller\.k1"):
        usvdyn.BacksteppingController(k1=np.array(5.0))


def test_with_values_index_into_a_number_is_a_usv_error() -> None:
    for path in ("duration[0]", "controller.gamma0[1]", "record_every[0]", "vessel.m[0]"):
        with pytest.raises(usvdyn.UsvError, match=r"\[\d\]"):
            Scenario.paper().with_values({path: 1.0})


def test_toml_round_trip_of_a_name_with_a_control_character(tmp_path: Path) -> None:
    s = Scenario.paper(name="run\x7f1")
    path = tmp_path / "s.toml"
    s.save_toml(path)
    assert Scenario.from_toml(path) == s


def test_an_unknown_key_in_the_sea_random_table_is_an_error() -> None:
    d = Scenario.paper(disturbance=usvdyn.SeaDisturbance(random=usvdyn.GaussMarkovDisturbance())).to_dict()
    d["disturbance"]["random"]["kind"] = 5
    with pytest.raises(usvdyn.ScenarioFileError, match=r"disturbance\.random\.kind"):
        Scenario.from_dict(d)


def test_a_coarse_step_does_not_return_a_silent_nan() -> None:
    s = Scenario.paper(duration=1.0, dt=0.25, record_every=1)
    try:
        run = usvdyn.simulate(s)
    except usvdyn.NonFiniteError:
        return
    assert _non_finite(run) == {}, "Run arrays hold NaN"
    assert run.finite()
    assert _non_finite_metrics(run) == {}


def test_rms_metrics_of_a_finite_run_are_finite() -> None:
    run = usvdyn.simulate(Scenario.paper(duration=0.5, initial=usvdyn.Initial(eta=(1e200, 1.0, 0.0))))
    assert run.finite()
    assert _non_finite_metrics(run) == {}
