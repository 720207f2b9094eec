"""Results you can hand on: Run.load round trips, CSV sidecars, .mat, DataFrames, sweeps over lists,
the naming convention and the progress bar."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import usvdyn
from usvdyn.run import column_of

ALL_ARRAYS = (*usvdyn.Run.ARRAYS, "controller_state", "kappa_hat", "mu_hat")


def short(**changes: object) -> usvdyn.Scenario:
    return usvdyn.Scenario.paper(duration=1.0, **changes)  # type: ignore[arg-type]


def same_run(a: usvdyn.Run, b: usvdyn.Run) -> None:
    for name in ALL_ARRAYS:
        x, y = getattr(a, name), getattr(b, name)
        assert x.shape == y.shape, name
        assert np.array_equal(x, y, equal_nan=True), name
    assert a.scenario == b.scenario
    assert a.events == b.events
    assert a.metrics() == b.metrics() or (  # PID: kappa_hat_final is NaN, and NaN != NaN
        a.metrics().to_dict().keys() == b.metrics().to_dict().keys()
        and json.dumps(a.metrics().to_dict()) == json.dumps(b.metrics().to_dict())
    )
    assert (a.steps, a.t_end, a.wall_time_s, a.recorded) == (b.steps, b.t_end, b.wall_time_s, b.recorded)
    assert a.summary() == b.summary() or json.dumps(a.summary()) == json.dumps(b.summary())


SCENARIOS = {
    "paper": short(),
    "pid": short(controller=usvdyn.PidController()),
    "sea_inf_limit": short(
        saturation=usvdyn.Saturation((math.inf, 350.0, 350.0)),
        disturbance=usvdyn.SeaDisturbance(current=usvdyn.Current(), wind=usvdyn.Wind()),
    ),
}


@pytest.mark.parametrize("ext", ["npz", "json"])
@pytest.mark.parametrize("key", list(SCENARIOS))
def test_load_reads_back_everything_save_wrote(tmp_path: Path, ext: str, key: str) -> None:
    run = usvdyn.simulate(SCENARIOS[key])
    path = tmp_path / f"r.{ext}"
    run.save(path)
    back = usvdyn.Run.load(path)
    same_run(run, back)
    assert back.saved_with is not None and back.saved_with["usvdyn"] == usvdyn.__version__
    assert set(back.saved_with) == {"usvdyn", "numpy", "python"}
    assert run.saved_with is None
    # The loaded run is a full Run: it saves again to the same content.
    back.save(tmp_path / f"again.{ext}")
    same_run(run, usvdyn.Run.load(tmp_path / f"again.{ext}"))


def test_json_is_strict_json_with_the_summary_inside(tmp_path: Path) -> None:
    run = usvdyn.simulate(SCENARIOS["pid"])  # NaN kappa_hat_final; strict JSON has no NaN
    run.save(tmp_path / "r.json")
    text = (tmp_path / "r.json").read_text()
    doc = json.loads(text, parse_constant=lambda c: pytest.fail(f"non-standard JSON constant {c}"))
    assert doc["summary"]["kappa_hat_final"] is None
    assert doc["summary"]["max_abs"]["z1"] == list(run.metrics().max_abs_z1)
    assert len(doc["arrays"]["eta"]) == len(run) and len(doc["arrays"]["eta"][0]) == 3


def test_a_metrics_only_run_round_trips(tmp_path: Path) -> None:
    (run,) = usvdyn.simulate_many([short()], record="metrics")
    assert isinstance(run, usvdyn.Run) and not run.recorded
    run.save(tmp_path / "m.npz")
    back = usvdyn.Run.load(tmp_path / "m.npz")
    assert not back.recorded and len(back) == 0
    assert back.metrics() == run.metrics() and back.events == run.events


def test_load_rejects_what_it_cannot_read(tmp_path: Path) -> None:
    with pytest.raises(usvdyn.InvalidParameterError, match="no such file"):
        usvdyn.Run.load(tmp_path / "missing.npz")
    with pytest.raises(usvdyn.InvalidParameterError, match=r"\.npz and \.json"):
        usvdyn.Run.load(tmp_path / "r.csv")
    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    with pytest.raises(usvdyn.InvalidParameterError, match="not a usvdyn run file"):
        usvdyn.Run.load(tmp_path / "other.npz")
    (tmp_path / "bad.json").write_text("[1, 2")
    with pytest.raises(usvdyn.InvalidParameterError, match="not a readable usvdyn run file"):
        usvdyn.Run.load(tmp_path / "bad.json")
    run = usvdyn.simulate(short())
    run.save(tmp_path / "r.json")
    doc = json.loads((tmp_path / "r.json").read_text())
    doc["format_version"] = 99
    (tmp_path / "new.json").write_text(json.dumps(doc))
    with pytest.raises(usvdyn.InvalidParameterError, match="newer usvdyn"):
        usvdyn.Run.load(tmp_path / "new.json")


def test_csv_has_units_and_the_scenario_beside_it(tmp_path: Path) -> None:
    run = usvdyn.simulate(short())
    run.save(tmp_path / "r.csv")
    table = np.genfromtxt(tmp_path / "r.csv", delimiter=",", names=True)
    assert list(table.dtype.names or ()) == list(run.columns())
    for name, col in run.columns().items():
        assert np.array_equal(table[name], col), name  # %.17g: exact
    lines = (tmp_path / "r.columns.csv").read_text().splitlines()
    assert lines[0] == "column,unit,meaning"
    units = {ln.split(",")[0]: ln.split(",")[1] for ln in lines[1:]}
    assert list(units) == list(run.columns())
    assert units["t"] == "s" and units["eta_2"] == "rad" and units["nu_0"] == "m/s" and units["tau_sat_2"] == "N m"
    assert usvdyn.Scenario.from_toml(tmp_path / "r.scenario.toml") == run.scenario


def test_mat_export_opens_in_scipy(tmp_path: Path) -> None:
    import scipy.io

    run = usvdyn.simulate(short())
    run.save(tmp_path / "r.mat")
    m = scipy.io.loadmat(tmp_path / "r.mat", squeeze_me=True, struct_as_record=False)
    for name in ("t", "eta", "z1", "tau", "tau_sat", "kappa_hat"):
        assert np.array_equal(m[name], getattr(run, name)), name
    assert usvdyn.Scenario.from_toml_str(str(m["scenario_toml"])) == run.scenario
    e = m["events"].z1_2
    assert e.signal == "z1[2]" and e.first_t == run.event("z1[2]").first_t
    assert math.isnan(m["events"].z1_0.first_t)  # never left: NaN in MATLAB
    assert m["metrics"].max_abs_z1_2 == run.metrics().max_abs_z1[2]
    assert m["units"].eta == "m, m, rad"


def test_to_pandas_has_the_flat_columns_and_units() -> None:
    run = usvdyn.simulate(short())
    df = run.to_pandas()
    assert list(df.columns) == list(run.columns())
    assert np.array_equal(df["z1_2"].to_numpy(), run.z1[:, 2])
    assert df.attrs["units"]["z1_2"] == "rad"
    assert usvdyn.Scenario.from_toml_str(df.attrs["scenario_toml"]) == run.scenario


def test_naming_convention_maps_signal_to_column_everywhere() -> None:
    run = usvdyn.simulate(short())
    flat = run.flat_metrics()
    for e in run.events:
        arr, i = e.signal[:2], int(e.signal[3])
        col = column_of(e.signal)
        assert col == f"{arr}_{i}"
        assert np.array_equal(run.columns()[col], getattr(run, arr)[:, i])
        assert flat[f"time_outside_{col}"] == e.time_outside
        assert flat[f"max_abs_{col}"] == e.max_abs
        # recorded samples are a subset of the steps the metric was taken over
        assert float(np.max(np.abs(getattr(run, arr)[:, i]))) <= e.max_abs


def test_sweep_frame_has_parameters_and_flat_numeric_metrics() -> None:
    base = short()
    table = usvdyn.sweep(base, {"controller.k2[0]": [0.4, 4.0], "controller.eps_delta_sign": ["printed", "corrected"]})
    df = usvdyn.to_frame(table)
    assert len(df) == 4
    assert list(df["controller.k2[0]"]) == [0.4, 0.4, 4.0, 4.0]
    assert list(df["controller.eps_delta_sign"]) == ["printed", "corrected"] * 2
    for col in ("max_abs_z1_0", "max_abs_z1_2", "rms_z1_second_half_1", "saturation_fraction_2", "thrust_integral"):
        assert df[col].dtype == np.float64, col
    assert bool(df["left_z1_2"].iloc[0]) and not bool(df["left_z1_0"].iloc[0])
    single = usvdyn.simulate(base.with_values({"controller.k2[0]": 4.0, "controller.eps_delta_sign": "corrected"}))
    assert df["max_abs_z1_2"].iloc[3] == single.metrics().max_abs_z1[2]


def test_sweep_over_an_explicit_list_of_parameter_sets() -> None:
    base = short()
    sets = [
        {"controller.k2[0]": 1.0},
        {"controller.k2": [1.0, 20.0, 0.01], "controller.eps_delta_sign": "corrected"},
        {"disturbance": {"kind": "constant", "value": [1.0, 2.0, 0.1], "frame": "earth"}},
    ]
    table = usvdyn.sweep(base, sets)
    assert len(table) == 3 and all(r["ok"] for r in table)
    for params, rec in zip(sets, table, strict=True):
        assert rec["max_abs_z1"] == usvdyn.simulate(base.with_values(params)).metrics().max_abs_z1
    df = usvdyn.to_frame(table)
    assert df["controller.k2[1]"].iloc[1] == 20.0  # a list value becomes one column per component
    assert math.isnan(df["controller.k2[1]"].iloc[0])  # parameter not set in that row
    with pytest.raises(usvdyn.InvalidParameterError, match=r"grid\[1\]"):
        usvdyn.sweep(base, [{"dt": 1e-3}, 3])  # type: ignore[list-item]
    with pytest.raises(usvdyn.InvalidParameterError, match="grid"):
        usvdyn.sweep(base, "dt")  # type: ignore[arg-type]


def test_batch_frame_keeps_failures_as_rows() -> None:
    strict = usvdyn.BacksteppingController(barrier="strict")
    scenarios = [short(), short(controller=strict)]
    runs = usvdyn.simulate_many(scenarios, record="metrics")
    df = usvdyn.to_frame(runs, params=[{"seed": 0}, {"seed": 1}])
    assert list(df["ok"]) == [True, False]
    assert list(df["seed"]) == [0, 1]
    assert "z1[2]" in df["error"].iloc[1]
    assert not math.isnan(df["max_abs_z1_0"].iloc[0]) and math.isnan(df["max_abs_z1_0"].iloc[1])
    with pytest.raises(usvdyn.InvalidParameterError, match="params"):
        usvdyn.to_frame(runs, params=[{"seed": 0}])


PROGRESS = """
import usvdyn
s = [usvdyn.Scenario.paper(duration=0.05) for _ in range(60)]
usvdyn.simulate_many(s, progress={arg})
print("ok")
"""


@pytest.mark.parametrize("arg", ["None", "True"])
def test_progress_bar_is_quiet_when_stderr_is_not_a_terminal(arg: str) -> None:
    r = subprocess.run(
        [sys.executable, "-c", PROGRESS.format(arg=arg)], capture_output=True, text=True, timeout=120, check=True
    )
    assert r.stdout == "ok\n"
    if arg == "None":
        assert r.stderr == ""  # a log file gets no bar at all
    else:
        assert "60/60" in r.stderr and "usvdyn" in r.stderr  # tqdm's bar, when asked for


def test_a_run_of_a_user_law_round_trips_and_says_so(tmp_path: Path) -> None:
    def hold(t: float, eta: np.ndarray, nu: np.ndarray, ref: object) -> list[float]:
        return [20.0, 0.0, 0.0]

    run = usvdyn.simulate(short(), controller=hold)
    assert run.user_controller is not None and "hold" in run.user_controller
    for ext in ("npz", "json"):
        run.save(tmp_path / f"u.{ext}")
        back = usvdyn.Run.load(tmp_path / f"u.{ext}")
        assert back.user_controller == run.user_controller
        assert np.array_equal(back.eta, run.eta) and back.controller_state.shape == (len(run), 0)
    assert usvdyn.simulate(short()).user_controller is None
