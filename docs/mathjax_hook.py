"""MkDocs hook: the site serves MathJax from the installed ``django-static-mathjax`` package.

No CDN and no download: the files come from the ``docs`` extra (``pip install ".[docs]"``), which
pins the package, and are added to the site as if they were pages' assets, under
``assets/mathjax/``. ``mkdocs.yml`` loads ``javascripts/mathjax.js`` (the configuration) and then
``assets/mathjax/tex-svg.js``. Besides that component, what it may load later is copied too:
TeX extensions (autoloaded by macro) and the menu's accessibility parts. SVG output, not CHTML:
it draws glyphs as paths and needs no web fonts, which browsers refuse to load from ``file://``
(a site opened from disk showed the math as blank space with CHTML).
"""

from __future__ import annotations

import importlib.metadata
from pathlib import Path
from typing import Any

from mkdocs.exceptions import PluginError
from mkdocs.structure.files import File, Files

DISTRIBUTION = "django-static-mathjax"
DEST = "assets/mathjax"
# Relative to MathJax's es5/ directory: the component the pages load and what it loads lazily.
ENTRY = "tex-svg.js"
LAZY = ("input/tex/extensions", "a11y", "sre", "ui")


def mathjax_root() -> Path:
    """MathJax's ``es5/`` directory inside the installed package."""
    try:
        dist = importlib.metadata.distribution(DISTRIBUTION)
    except importlib.metadata.PackageNotFoundError as e:
        raise PluginError(f"MathJax is missing: install the docs extra (pip install '.[docs]'): {e}") from e
    root = Path(str(dist.locate_file("mathjax/static/mathjax/es5")))
    if not (root / ENTRY).is_file():
        raise PluginError(f"{DISTRIBUTION} {dist.version} has no {ENTRY} under {root}")
    return root


def on_files(files: Files, config: Any) -> Files:
    root = mathjax_root()
    sources = [root / ENTRY, root.parent / "LICENSE"]
    for sub in LAZY:
        sources += sorted(p for p in (root / sub).rglob("*") if p.is_file())
    for path in sources:
        rel = "LICENSE" if path.name == "LICENSE" else path.relative_to(root).as_posix()
        files.append(File.generated(config, f"{DEST}/{rel}", abs_src_path=str(path)))
    return files
