"""usvdyn.compare and `usvdyn compare`: every controller and case present; numbers match separate runs."""

from __future__ import annotations

import csv
import dataclasses
import math
from pathlib import Path

import pytest

import usvdyn
from usvdyn import comparison
from usvdyn.cli import main


@pytest.fixture(scope="module")
def table() -> list[dict[str, object]]:
    return usvdyn.compare(seeds=2, duration=6.0)


def test_a_row_for_every_controller_and_case(table: list[dict[str, object]]) -> None:
    keys = {(r["controller"], r["vessel"], r["disturbance"]) for r in table}
    expected = {(c, v, d) for c in comparison.CONTROLLERS for v in comparison.VESSELS for d in ("none", "random")}
    assert keys == expected
    assert len(table) == len(expected)
    for r in table:
        assert r["runs"] == (1 if r["disturbance"] == "none" else 2)
        for col in comparison.COLUMNS:
            assert col in r and f"{col}_std" in r


def test_numbers_match_separate_simulate_runs(table: list[dict[str, object]]) -> None:
    for cname, ctrl in comparison.CONTROLLERS.items():
        run = usvdyn.simulate(usvdyn.Scenario.paper(controller=ctrl, duration=6.0))
        row = next(
            r for r in table if r["controller"] == cname and r["vessel"] == "paper" and r["disturbance"] == "none"
        )
        m = run.metrics()
        assert row["rms_z1[1]"] == m.rms_z1_second_half[1]
        assert row["thrust_integral"] == m.thrust_integral
        assert row["max_z1_over_b1[2]"] == m.max_abs_z1[2] / 0.14
        assert row["time_outside_z1[2]"] == run.event("z1[2]").time_outside
        assert row["rms_z1[1]_std"] == 0.0


def test_random_case_is_mean_and_spread_over_seeds(table: list[dict[str, object]]) -> None:
    cname = "BLF (paper, printed sign)"
    runs = [
        usvdyn.simulate(
            usvdyn.Scenario.paper(
                controller=comparison.CONTROLLERS[cname],
                vessel=usvdyn.Vessel.skjetne2004(),
                disturbance=dataclasses.replace(comparison.DISTURBANCE, seed=s),
                duration=6.0,
            )
        )
        for s in range(2)
    ]
    values = [r.metrics().mu_hat_final for r in runs]
    row = next(
        r for r in table if r["controller"] == cname and r["vessel"] == "skjetne2004" and r["disturbance"] == "random"
    )
    assert row["mu_hat_final"] == pytest.approx(sum(values) / 2, rel=1e-12)
    assert row["mu_hat_final_std"] == pytest.approx(abs(values[0] - values[1]) / 2, rel=1e-9)
    assert values[0] != values[1]


def test_pid_has_no_adaptive_estimates(table: list[dict[str, object]]) -> None:
    row = next(r for r in table if str(r["controller"]).startswith("PID"))
    assert math.isnan(float(row["kappa_hat_final"]))  # type: ignore[arg-type]


def test_the_barrier_keeps_the_heading_tighter_than_the_qlf(table: list[dict[str, object]]) -> None:
    def row(c: str) -> dict[str, object]:
        return next(r for r in table if r["controller"] == c and r["vessel"] == "paper" and r["disturbance"] == "none")

    blf, qlf = row("BLF (paper, printed sign)"), row("QLF (no barrier terms)")
    assert float(blf["max_z1_over_b1[2]"]) < float(qlf["max_z1_over_b1[2]"])  # type: ignore[arg-type]
    assert float(blf["time_outside_z1[2]"]) < float(qlf["time_outside_z1[2]"])  # type: ignore[arg-type]


def test_compare_command_writes_the_report(tmp_path: Path) -> None:
    assert main(["compare", "--out", str(tmp_path), "--seeds", "1", "--duration", "3"]) == 0
    md = (tmp_path / "comparison.md").read_text()
    for cname in comparison.CONTROLLERS:
        assert cname in md
    with open(tmp_path / "comparison.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == len(comparison.CONTROLLERS) * len(comparison.VESSELS) * 2
    for png in ("z1_overlay.png", "tau_overlay.png"):
        assert (tmp_path / png).stat().st_size > 20_000
    assert main(["compare", "--out", str(tmp_path), "--seeds", "1", "--duration", "3"]) == 2  # no overwrite


def test_sea_state_case_is_added_on_request() -> None:
    table = usvdyn.compare(seeds=1, duration=2.0, sea=True, controllers={"BLF": usvdyn.BacksteppingController()})
    assert [(r["vessel"], r["disturbance"]) for r in table] == [
        ("paper", "none"),
        ("paper", "random"),
        ("paper", "sea"),
        ("skjetne2004", "none"),
        ("skjetne2004", "random"),
        ("skjetne2004", "sea"),
    ]
    assert all(r["failed"] == 0 for r in table)
