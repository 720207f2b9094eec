"""The package type-checks strictly, lints clean, and its stub matches the compiled module."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", *args], capture_output=True, text=True, cwd=ROOT, timeout=600)


def test_stub_matches_the_extension_module() -> None:
    r = run("mypy.stubtest", "usvdyn._core")
    assert r.returncode == 0, r.stdout + r.stderr


def test_mypy_strict() -> None:
    r = run("mypy", "--strict", "python/usvdyn")
    assert r.returncode == 0, r.stdout + r.stderr


def test_ruff() -> None:
    r = run("ruff", "check", "python", "tests", "examples")
    assert r.returncode == 0, r.stdout + r.stderr
    r = run("ruff", "format", "--check", "python", "tests", "examples")
    assert r.returncode == 0, r.stdout + r.stderr
