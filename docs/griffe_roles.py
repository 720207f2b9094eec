"""A griffe extension for the docs build: the package's docstrings use Sphinx roles
(``:class:`~usvdyn.Run```, ``:meth:`load```), which Markdown would show raw; this turns each into
inline code with the name a reader knows (``Run``, ``load()``)."""

from __future__ import annotations

import re
from typing import Any

import griffe

ROLE = re.compile(r":(?:class|meth|func|attr|mod|data|exc|obj):`(~?)([^`]+)`")


def _code(m: re.Match[str]) -> str:
    name = m.group(2)
    if m.group(1):  # ~a.b.C shows only C, as in Sphinx
        name = name.rsplit(".", 1)[-1]
    return f"`{name}`"


class SphinxRoles(griffe.Extension):
    def on_instance(self, *, obj: griffe.Object, **kwargs: Any) -> None:
        if obj.docstring is not None:
            obj.docstring.value = ROLE.sub(_code, obj.docstring.value)
