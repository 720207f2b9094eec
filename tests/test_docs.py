"""The documentation site builds offline with warnings as errors, and its Python examples run."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PAGES = sorted((ROOT / "docs").rglob("*.md"))
BLOCKS = [
    (page, block)
    for page in PAGES
    for block in re.findall(r"```python\n(.*?)```", page.read_text(encoding="utf-8"), flags=re.S)
]


def test_site_builds_strict(tmp_path: Path) -> None:
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1", "NO_COLOR": "1"}
    r = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")],
        cwd=ROOT, capture_output=True, text=True, timeout=300, env=env,
    )  # fmt: skip
    assert r.returncode == 0, r.stdout + r.stderr
    assert "WARNING" not in r.stderr, r.stderr
    site = tmp_path / "site"
    for page in ("guide/choices", "guide/results", "api/run", "api/scenario"):
        assert (site / page / "index.html").is_file(), page
    choices = (site / "guide/choices/index.html").read_text(encoding="utf-8")
    assert "eps_delta_sign" in choices  # the README's choices table is included, not copied
    api = (site / "api/run/index.html").read_text(encoding="utf-8")
    assert "flat_metrics" in api and "Read back a run written by" in api  # generated from the docstrings
    assert ":class:" not in api and ":meth:" not in api  # Sphinx roles rendered as code


def test_docs_have_python_examples() -> None:
    assert len(BLOCKS) >= 5


@pytest.mark.parametrize(
    ("page", "source"), BLOCKS, ids=[f"{p.relative_to(ROOT / 'docs')}:{i}" for i, (p, _) in enumerate(BLOCKS)]
)
def test_docs_python_block_runs(page: Path, source: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        exec(compile(source, str(page), "exec"), {"__name__": "__docs__"})
    finally:
        os.chdir(cwd)
    assert capsys.readouterr().out
