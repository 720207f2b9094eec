"""Every script in examples/ runs (on small sizes) and writes what its docstring promises."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import pytest
from PIL import Image

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def run(script: str, *args: str, cwd: Path) -> str:
    r = subprocess.run(
        [sys.executable, str(EXAMPLES / script), *args], capture_output=True, text=True, cwd=cwd, timeout=300
    )
    assert r.returncode == 0, r.stderr
    return r.stdout


def rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_every_example_is_tested() -> None:
    tested = {"monte_carlo.py", "sweep_heatmap.py", "animation.py", "ppo_tracking.py"}
    assert {p.name for p in EXAMPLES.glob("*.py")} == tested


def test_monte_carlo(tmp_path: Path) -> None:
    out = run("monte_carlo.py", "--runs", "12", "--duration", "2", "--out", "mc", cwd=tmp_path)
    assert "12/12 runs completed" in out
    table = rows(tmp_path / "mc" / "monte_carlo.csv")
    assert [int(r["seed"]) for r in table] == list(range(12))
    assert len({r["rms_z1_second_half_1"] for r in table}) > 1  # the seeds differ
    with Image.open(tmp_path / "mc" / "monte_carlo.png") as im:
        assert im.format == "PNG" and im.size[0] > 500


def test_sweep_heatmap(tmp_path: Path) -> None:
    out = run("sweep_heatmap.py", "--n", "3", "--duration", "2", "--out", "sw", cwd=tmp_path)
    assert "9 runs (0 failed)" in out
    table = rows(tmp_path / "sw" / "sweep.csv")
    assert len(table) == 9 and {"controller.k2[0]", "controller.k1[1]", "max_abs_z1_0"} <= set(table[0])
    with Image.open(tmp_path / "sw" / "heatmap.png") as im:
        assert im.format == "PNG"


@pytest.mark.parametrize("name", ["run.gif"])
def test_animation(tmp_path: Path, name: str) -> None:
    out = run("animation.py", "--duration", "2", "--speed", "2", "--fps", "10", "--out", name, cwd=tmp_path)
    assert "11 frames" in out
    with Image.open(tmp_path / name) as im:
        assert im.n_frames == 11


def test_ppo_tracking(tmp_path: Path) -> None:
    pytest.importorskip("stable_baselines3")  # extra [sb3]: it brings torch
    out = run("ppo_tracking.py", "--steps", "4096", "--envs", "8", "--eval", "2", "--out", "ppo", cwd=tmp_path)
    assert "evaluation over 2 seeded episodes" in out and "BLF law" in out
    table = rows(tmp_path / "ppo" / "ppo_learning.csv")
    assert table and {"timesteps", "mean_return"} <= set(table[0])
    with Image.open(tmp_path / "ppo" / "ppo_learning.png") as im:
        assert im.format == "PNG"
