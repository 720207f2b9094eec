"""Waypoint guidance from Python: the scenario section, its validation, outputs, batch runs,
the comparison and the command line; and the heading-error option."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import usvdyn
from usvdyn import _toml, cli, comparison, plot

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


def survey(**changes: object) -> usvdyn.Scenario:
    """The default lawnmower survey flown by the paper's BLF law, from rest on the first waypoint."""
    base = usvdyn.Scenario.paper(
        name="survey",
        reference=usvdyn.WaypointsReference(),
        initial=usvdyn.Initial(eta=(0.0, 0.0, 0.0), nu=(0.0, 0.0, 0.0)),
        duration=120.0,
        dt=2e-3,
        record_every=50,
    )
    return dataclasses.replace(base, **changes) if changes else base  # type: ignore[arg-type]


# ------------------------------------------------------------------------------------ validation
@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"points": [(0.0, 0.0)]}, "reference.points"),
        ({"points": []}, "reference.points"),
        ({"points": [(0.0, 0.0), (1.0, 0.0), (1.0, 0.0)]}, "reference.points[2]"),
        ({"points": [(0.0, 0.0), (math.nan, 1.0)]}, "reference.points[1][0]"),
        ({"points": [(0.0, 0.0), (1.0, 2.0, 3.0)]}, "reference.points[1]"),
        ({"points": "abc"}, "reference.points"),
        ({"speed": 0.0}, "reference.speed"),
        ({"speed": -0.5}, "reference.speed"),
        ({"speed": math.nan}, "reference.speed"),
        ({"lookahead": 0.0}, "reference.lookahead"),
        ({"lookahead": -2.0}, "reference.lookahead"),
        ({"lookahead_kind": "cross_track", "lookahead_min": 5.0}, "reference.lookahead_min"),
        ({"acceptance_radius": 0.0}, "reference.acceptance_radius"),
        ({"guidance": "pure_pursuit"}, "reference.guidance"),
        ({"guidance": "ilos", "ilos_gain": 0.0}, "reference.ilos_gain"),
        ({"speed_profile": "slow_down", "slow_down_distance": -1.0}, "reference.slow_down_distance"),
        ({"model_omega": (1.0, -1.0, 1.0)}, "reference.model_omega[1]"),
        ({"model_zeta": (1.0, 1.0, 0.0)}, "reference.model_zeta[2]"),
        ({"model_omega": (1.0, 1.0, 2000.0)}, "reference.model_omega[2]"),
        ({"points": [(0.0, 0.0), (1e10, 0.0)]}, "reference.points[1][0]"),
    ],
)
def test_bad_waypoint_fields_name_their_path(changes: dict[str, object], field: str) -> None:
    with pytest.raises(usvdyn.InvalidParameterError) as e:
        survey(reference=usvdyn.WaypointsReference(**changes))  # type: ignore[arg-type]
    assert e.value.field == field, str(e.value)
    assert isinstance(e.value, ValueError)


def test_reference_model_too_fast_for_dt_names_omega() -> None:
    # Accepted at dt = 2e-3 (fastest pole 900 rad/s x dt = 1.8), refused at dt = 5e-3 (4.5).
    ref = usvdyn.WaypointsReference(model_omega=(1.0, 1.0, 900.0))
    survey(reference=ref)
    with pytest.raises(usvdyn.InvalidParameterError) as e:
        survey(reference=ref, dt=5e-3)
    assert e.value.field == "reference.model_omega[2]"
    assert "RK4" in str(e.value)


def test_toml_round_trip_and_file_errors(tmp_path: Path) -> None:
    sc = survey(reference=usvdyn.WaypointsReference(guidance="ilos", lookahead_kind="cross_track"))
    text = sc.to_toml()
    table = tomllib.loads(text)
    assert table["reference"]["kind"] == "waypoints"
    assert table["reference"]["points"][:2] == [[0.0, 0.0], [12.0, 0.0]]
    back = usvdyn.Scenario.from_toml_str(text)
    assert back == sc
    a, b = usvdyn.simulate(sc), usvdyn.simulate(back)
    assert np.array_equal(a.eta, b.eta) and np.array_equal(a.cross_track, b.cross_track)
    # A file with a repeated waypoint names the key path.
    table["reference"]["points"][2] = [12.0, 0.0]
    p = tmp_path / "bad.toml"
    p.write_text(_toml.dumps(table), encoding="utf-8")
    with pytest.raises(usvdyn.InvalidParameterError) as e:
        usvdyn.Scenario.from_toml(p)
    assert e.value.field == "reference.points[2]"
    # with_values reaches into the section by path.
    assert sc.with_values({"reference.points[1]": [10.0, 0.0]}).reference.points[1] == (10.0, 0.0)  # type: ignore[union-attr]


# --------------------------------------------------------------------------------------- outputs
def test_survey_outputs_path_errors_and_reached_waypoints() -> None:
    run = usvdyn.simulate(survey())
    n = len(run)
    assert run.cross_track.shape == (n,) and run.along_track.shape == (n,)
    assert np.isfinite(run.cross_track).all() and np.isfinite(run.along_track).all()
    assert len(run.waypoints_reached) == 6
    assert all(t is not None for t in run.waypoints_reached)
    assert run.waypoints_finished == run.waypoints_reached[-1]
    m = run.metrics()
    # Over every step, so at least the recorded samples' extremes.
    assert m.max_abs_cross_track >= float(np.max(np.abs(run.cross_track)))
    assert 0.0 < m.rms_cross_track < 0.3 * survey().reference.acceptance_radius  # type: ignore[union-attr]
    s = run.summary()
    assert s["cross_track"]["rms"] == m.rms_cross_track
    assert s["waypoints_reached"] == list(run.waypoints_reached)
    json.dumps(s)
    assert "cross_track" in run.columns()


def test_time_only_reference_has_no_path_outputs(paper_run: usvdyn.Run) -> None:
    assert np.isnan(paper_run.cross_track).all() and len(paper_run.cross_track) == len(paper_run)
    assert paper_run.waypoints_reached == ()
    assert math.isnan(paper_run.metrics().rms_cross_track)
    assert "cross_track" not in paper_run.summary()
    assert "cross_track" not in paper_run.columns()


def test_every_controller_completes_the_survey() -> None:
    controllers = {
        "qlf": usvdyn.BacksteppingController(law="qlf"),
        "pid": usvdyn.PidController.tuned(2.0),
        "blf_strict": usvdyn.BacksteppingController(barrier="strict"),
    }
    runs = usvdyn.simulate_many([survey(controller=c) for c in controllers.values()], record="metrics")
    for name, r in zip(controllers, runs, strict=True):
        assert isinstance(r, usvdyn.Run), f"{name}: {r}"
        assert all(t is not None for t in r.waypoints_reached), name
        assert math.isfinite(r.metrics().rms_cross_track)


def test_sweep_over_guidance_fields() -> None:
    table = usvdyn.sweep(survey(duration=20.0), {"reference.guidance": ["los", "ilos"], "reference.speed": [0.3, 0.5]})
    assert len(table) == 4
    for row in table:
        assert math.isfinite(row["rms_cross_track"]), row


def test_figures(tmp_path: Path) -> None:
    run = usvdyn.simulate(survey(duration=60.0))
    fig = plot.path(run)
    assert acceptance_circles(fig.axes[0]) == 6
    assert sorted(t.get_text() for t in fig.axes[0].texts) == [str(i) for i in range(6)]
    assert plot.cross_track(run).axes[0].get_ylabel().startswith("$e$ (m)")
    written = plot.save_all(run, tmp_path)
    assert os.path.basename(written[-1]) == "cross_track.png"


def acceptance_circles(ax: object) -> int:
    """How many acceptance circles the path figure drew (one collection per reached state)."""
    from matplotlib.collections import EllipseCollection

    return sum(len(c.get_offsets()) for c in ax.collections if isinstance(c, EllipseCollection))  # type: ignore[attr-defined]


def test_path_figure_of_a_long_survey_draws_every_circle_and_a_few_labels() -> None:
    # 2000 waypoints: one circle each, in collections (not 2000 patches), and at most 25 labels.
    pts = [(20.0 * (i // 2), 5.0 * (((i + 1) // 2) % 2)) for i in range(2000)]
    run = usvdyn.simulate(survey(reference=usvdyn.WaypointsReference(points=pts), duration=2.0))
    ax = plot.path(run).axes[0]
    assert acceptance_circles(ax) == 2000
    assert not [p for p in ax.patches if type(p).__name__ == "Circle"]
    labels = [int(t.get_text()) for t in ax.texts if t.get_text().isdigit()]
    assert len(labels) == 25 and labels[0] == 0 and labels[-1] == 1999


def test_too_many_waypoints_are_refused_before_each_point_is_checked() -> None:
    n = usvdyn._core.MAX_WAYPOINTS + 1
    pts: list[object] = [(float(i), 0.0) for i in range(n)]
    pts[7] = ("not", "a point")  # would be the error if the points were checked one by one first
    with pytest.raises(usvdyn.InvalidParameterError, match=r"reference\.points.*at most 100000 waypoints"):
        usvdyn.WaypointsReference(points=pts)  # type: ignore[arg-type]


# ------------------------------------------------------------------------------- heading error
def test_heading_error_is_wrapped_by_default() -> None:
    turned = usvdyn.Initial(eta=(0.01, 1.0, 2 * math.pi - 0.012))
    a = usvdyn.simulate(usvdyn.Scenario.paper(duration=3.0))
    b = usvdyn.simulate(usvdyn.Scenario.paper(duration=3.0, initial=turned))
    assert np.allclose(a.z1, b.z1, atol=1e-6)
    assert b.event("z1[2]").max_abs < 1.0
    # Unwrapped: the same vessel is 6.27 rad off, refused in strict mode...
    strict = usvdyn.BacksteppingController(barrier="strict")
    with pytest.raises(usvdyn.InvalidParameterError) as e:
        usvdyn.Scenario.paper(initial=turned, heading_error="unwrapped", controller=strict)
    assert e.value.field == "initial.eta[2]" and "6.27" in str(e.value)
    # ...and a constraint exit of 6.27 rad in guarded mode.
    c = usvdyn.simulate(usvdyn.Scenario.paper(duration=3.0, initial=turned, heading_error="unwrapped"))
    assert c.event("z1[2]").max_abs > 6.2


def test_heading_error_is_optional_in_a_file() -> None:
    text = usvdyn.Scenario.paper().to_toml()
    assert 'heading_error = "wrapped"' in text
    old = "\n".join(line for line in text.splitlines() if not line.startswith("heading_error"))
    assert usvdyn.Scenario.from_toml_str(old) == usvdyn.Scenario.paper()
    with pytest.raises(usvdyn.InvalidParameterError) as e:
        usvdyn.Scenario.from_toml_str(text.replace('"wrapped"', '"wrap"'))
    assert e.value.field == "heading_error"


# ------------------------------------------------------------------------- compare and the CLI
def test_compare_on_the_waypoint_survey() -> None:
    ctrls = {"BLF": usvdyn.BacksteppingController(), "PID": usvdyn.PidController()}
    table = comparison.compare(seeds=0, duration=120.0, controllers=ctrls, reference=usvdyn.WaypointsReference())
    assert len(table) == 4  # 2 controllers x 2 vessels, H = 0
    for row in table:
        if row["failed"] == 0:
            assert math.isfinite(row["rms_cross_track"]), row
    md = comparison.markdown(table, 0, 120.0, "waypoints")
    assert "e RMS (m)" in md and "--reference waypoints" in md


def test_cli_run_writes_the_cross_track_figure_and_removes_a_stale_one(tmp_path: Path) -> None:
    f = tmp_path / "survey.toml"
    f.write_text(survey(duration=60.0).to_toml(), encoding="utf-8")
    out = tmp_path / "out"
    assert cli.main(["run", str(f), "--out", str(out)]) == 0
    assert (out / "cross_track.png").is_file()
    summary = json.loads((out / "summary.json").read_text())
    assert len(summary["waypoints_reached"]) == 6
    # A time-only run over it: no stale path figure is left beside the new summary.
    assert cli.main(["reproduce", "--out", str(out), "--duration", "1", "--force"]) == 0
    assert not (out / "cross_track.png").exists()


def test_cli_compare_reference_waypoints(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "cmp"
    # 40 s of the 120-s survey: the same table and report at a third of the cost (~4 s, not ~10).
    assert cli.main(["compare", "--out", str(out), "--seeds", "0", "--reference", "waypoints", "--duration", "40"]) == 0
    md = (out / "comparison.md").read_text(encoding="utf-8")
    assert "WaypointsReference()" in md and "e RMS (m)" in md
    assert "cross-track RMS" in capsys.readouterr().out


def test_a_python_law_flies_the_survey() -> None:
    """A user's law (``simulate(controller=f)``) gets the guided reference like any built-in law."""

    def pd(t: float, eta: np.ndarray, nu: np.ndarray, ref: Any) -> np.ndarray:
        c, s = np.cos(eta[2]), np.sin(eta[2])
        jt = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
        e = ref.pos - eta
        return jt @ (np.array([40.0, 40.0, 20.0]) * e) + np.array([30.0, 30.0, 5.0]) * (ref.nu_d - nu)

    run = usvdyn.simulate(survey(dt=0.01, record_every=10), controller=pd)
    assert all(t is not None for t in run.waypoints_reached), run.waypoints_reached
    assert math.isfinite(run.metrics().rms_cross_track)
    np.testing.assert_allclose(run.z1, run.eta - run.eta_d, atol=1e-12)
