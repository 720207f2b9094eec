from __future__ import annotations

import pytest

import usvdyn


@pytest.fixture(scope="session")
def paper_run() -> usvdyn.Run:
    """The paper's reproduction, run once per test session (40 s at dt = 1e-3)."""
    return usvdyn.simulate(usvdyn.Scenario.paper())
