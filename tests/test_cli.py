"""The command line: outputs, summary keys, no overwrite, clear one-line errors."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import usvdyn
from usvdyn.cli import OUTPUTS, main

SUMMARY_KEYS = {
    "scenario", "duration", "dt", "finite", "violations", "max_abs", "rms_second_half",
    "saturation_fraction", "kappa_hat_final", "mu_hat_final", "wall_time_s",
}  # fmt: skip
PNG = b"\x89PNG\r\n\x1a\n"


def usvdyn_cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "usvdyn.cli", *args], capture_output=True, text=True, cwd=cwd, timeout=300
    )


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("repro") / "out"
    assert main(["reproduce", "--out", str(out)]) == 0
    return out


def test_reproduce_writes_every_output(reproduced: Path) -> None:
    assert sorted(os.listdir(reproduced)) == sorted(OUTPUTS)
    for name in OUTPUTS:
        assert (reproduced / name).stat().st_size > 0, name
        if name.endswith(".png"):
            assert (reproduced / name).read_bytes()[:8] == PNG
            assert (reproduced / name).stat().st_size > 20_000  # a real figure, not a blank canvas


def test_summary_has_exactly_the_documented_keys(reproduced: Path) -> None:
    s = json.loads((reproduced / "summary.json").read_text())
    assert set(s) == SUMMARY_KEYS
    assert s["scenario"] == "paper" and s["duration"] == 40.0 and s["dt"] == 1e-3
    assert s["finite"] is True
    assert [v["signal"] for v in s["violations"]] == ["z1[2]"]
    assert set(s["violations"][0]) == {"signal", "bound", "first_t", "last_t", "max_abs"}
    assert len(s["max_abs"]["z1"]) == 3 and len(s["rms_second_half"]["z2"]) == 3
    assert len(s["saturation_fraction"]) == 3
    assert s["kappa_hat_final"] > 0 and s["mu_hat_final"] > 0


def test_outputs_agree_with_a_direct_simulation(reproduced: Path) -> None:
    import numpy as np

    run = usvdyn.simulate(usvdyn.Scenario.paper())
    with np.load(reproduced / "run.npz") as data:
        assert np.array_equal(data["eta"], run.eta)
    assert usvdyn.Scenario.from_toml(reproduced / "scenario.toml") == usvdyn.Scenario.paper()


def test_refuses_to_overwrite_without_force(reproduced: Path) -> None:
    before = (reproduced / "summary.json").read_bytes()
    r = usvdyn_cli("reproduce", "--out", str(reproduced), "--duration", "1")
    assert r.returncode == 2
    assert "--force" in r.stderr and "Traceback" not in r.stderr
    assert (reproduced / "summary.json").read_bytes() == before


def test_force_overwrites(tmp_path: Path) -> None:
    assert main(["reproduce", "--out", str(tmp_path), "--duration", "1"]) == 0
    assert main(["reproduce", "--out", str(tmp_path), "--duration", "2", "--force"]) == 0
    assert json.loads((tmp_path / "summary.json").read_text())["duration"] == 2.0
    assert not [f for f in os.listdir(tmp_path) if f.startswith(".usvdyn")]


def test_run_a_scenario_file(tmp_path: Path) -> None:
    f = tmp_path / "circle.toml"
    usvdyn.Scenario(
        name="circle",
        duration=3.0,
        reference=usvdyn.CircleReference(radius=3.0, omega=0.3),
        initial=usvdyn.Initial((3.0, 0.0, 1.6), (0.0, 0.9, 0.3)),
    ).save_toml(f)
    r = usvdyn_cli("run", str(f), "--out", str(tmp_path / "o"))
    assert r.returncode == 0, r.stderr
    assert "circle" in r.stdout
    assert json.loads((tmp_path / "o" / "summary.json").read_text())["scenario"] == "circle"


def test_scenario_command_prints_a_complete_file(tmp_path: Path) -> None:
    r = usvdyn_cli("scenario", "paper")
    assert r.returncode == 0
    assert usvdyn.Scenario.from_toml_str(r.stdout) == usvdyn.Scenario.paper()


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["reproduce", "--out", "{tmp}/o", "--dt", "-1"], "`dt`"),
        (["reproduce", "--out", "{tmp}/o", "--duration", "nan"], "`duration`"),
        (["reproduce", "--out", "{tmp}/o", "--dt", "100"], "`dt`"),
        (["run", "{tmp}/missing.toml", "--out", "{tmp}/o"], "does not exist"),
        (["run", "{tmp}/bad.toml", "--out", "{tmp}/o"], "not valid TOML"),
        (["reproduce", "--out", "{tmp}/file.txt"], "not a directory"),
    ],
)
def test_user_errors_are_one_line(tmp_path: Path, args: list[str], needle: str) -> None:
    (tmp_path / "bad.toml").write_text("this is = = not toml")
    (tmp_path / "file.txt").write_text("x")
    r = usvdyn_cli(*[a.format(tmp=tmp_path) for a in args])
    assert r.returncode == 2
    assert needle in r.stderr
    assert "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_strict_failure_exits_1_and_writes_nothing(tmp_path: Path) -> None:
    f = tmp_path / "strict.toml"
    usvdyn.Scenario.paper(controller=usvdyn.BacksteppingController(barrier="strict")).save_toml(f)
    r = usvdyn_cli("run", str(f), "--out", str(tmp_path / "o"))
    assert r.returncode == 1
    assert "z1[2]" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "o").exists()  # --out is created only to write results
