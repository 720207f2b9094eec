"""The documentation site builds offline with warnings as errors, and its Python examples run."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path
from urllib.parse import urljoin, urlparse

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


def _build(site: Path) -> None:
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1", "NO_COLOR": "1"}
    r = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(site)],
        cwd=ROOT, capture_output=True, text=True, timeout=300, env=env,
    )  # fmt: skip
    assert r.returncode == 0, r.stdout + r.stderr


def test_site_math_is_typeset_from_local_assets(tmp_path: Path) -> None:
    """The equations reach the page as arithmatex math, and MathJax is served by the site itself."""
    site = tmp_path / "site"
    _build(site)
    for page in ("index.html", "guide/choices/index.html", "guide/waypoints/index.html"):
        html = (site / page).read_text(encoding="utf-8")
        # Every script and stylesheet is a relative path that exists in the built site.
        refs = re.findall(r'<script[^>]*\ssrc="([^"]+)"', html)
        refs += re.findall(r'<link[^>]*rel="stylesheet"[^>]*href="([^"]+)"', html)
        base = f"file://{site / page}"
        for ref in refs:
            assert not urlparse(ref).scheme and not ref.startswith("//"), (page, ref)
            assert Path(urlparse(urljoin(base, ref)).path).is_file(), (page, ref)
        assert any(ref.endswith("assets/mathjax/tex-svg.js") for ref in refs), (page, refs)
        assert "javascripts/mathjax.js" in " ".join(refs), page
        assert not re.search(r"https?://[^\"' ]*(cdn|unpkg|jsdelivr|mathjax|katex)", html, flags=re.I), page
    mathjax = site / "assets/mathjax"
    assert (mathjax / "tex-svg.js").stat().st_size > 1_000_000  # the real component, not a stub
    assert (mathjax / "LICENSE").is_file()
    assert (mathjax / "input/tex/extensions/boldsymbol.js").is_file()  # autoloaded by macro
    assert not list(site.rglob("*.py"))  # the hook and the griffe extension stay out of the site
    # A known formula of the README's model section (control (15)), included by the home page,
    # arrives wrapped for MathJax, and no text code block of the old plain-text form is left.
    home = (site / "index.html").read_text(encoding="utf-8")
    blocks = re.findall(r'<div class="arithmatex">(.*?)</div>', home, flags=re.S)
    assert any(r"\dot{\hat\kappa} = \gamma_0" in b for b in blocks), blocks
    law = [b for b in blocks if r"\tau = {}&amp;" in b]
    assert law and r"(z_2^T)^+" in law[0] and r"\frac{\varepsilon^2}{2}" in law[0], blocks
    assert re.search(r'<span class="arithmatex">\\\(Q_\{1i\} = ', home), "inline math of (10)"
    assert "M nu' + C(nu) nu" not in home


def test_readme_starts_with_the_ci_block() -> None:
    """CI runs the second line of the README's first code block; the math changes kept it."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    first = re.search(r"```\w*\n(.*?)```", readme, flags=re.S)
    assert first is not None
    assert first.group(1).splitlines() == [
        "pip install . && usvdyn reproduce --out out",
        'pip install ".[test,dask]" && cargo test && python -m pytest',
    ]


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
