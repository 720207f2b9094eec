"""Smoke test of benchmarks/compare.py: the re-implementations agree with the engine.

Runs ``python benchmarks/compare.py --quick`` in a subprocess. It checks the exit status, the
agreement lines and the JSON output; it never looks at a timing. numba and scipy are optional:
the script skips what is not installed and says so.
"""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SCRIPT = ROOT / "benchmarks" / "compare.py"


@pytest.mark.slow
def test_compare_quick_agrees_with_the_engine(tmp_path: Path) -> None:
    out_json = tmp_path / "compare.json"
    r = subprocess.run(
        [sys.executable, str(SCRIPT), "--quick", "--json", str(out_json)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        # A guard against a hang, not a speed check: on a shared 2-core machine at load 9 the
        # quick comparison took over 60 s.
        timeout=600,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    out = r.stdout
    assert "AGREEMENT SUMMARY: PASS" in out, out
    for check in ("smooth", "paper_prefix"):
        assert f"AGREEMENT numpy  vs engine ({check})" in out, out
    have_numba = importlib.util.find_spec("numba") is not None
    have_scipy = importlib.util.find_spec("scipy") is not None
    if have_numba:
        assert "AGREEMENT numba  vs engine (smooth)" in out, out
    else:
        assert "numba is not installed" in out, out
    if have_scipy:
        assert "AGREEMENT solve_ivp_RK45" in out, out
    else:
        assert "scipy is not installed" in out, out

    payload = json.loads(out_json.read_text())
    assert payload["mode"] == "quick"
    assert payload["agreement_ok"] is True
    smooth = payload["agreement"]["smooth"]
    assert smooth["inside"] is True
    assert smooth["numpy"]["max_rel"] <= 1e-8
    if have_numba:
        assert smooth["numba"]["max_rel"] <= 1e-8
    names = [row["implementation"] for row in payload["timings"]]
    assert names[:2] == ["engine simulate", "engine simulate_many"]
