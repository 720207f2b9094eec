"""Scenario files with several problems report all of them, with "did you mean"; frozen scenarios
say how to change them."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

import usvdyn
from usvdyn.cli import main

PAPER = usvdyn.Scenario.paper().to_toml()


def broken() -> str:
    text = "extra = 1\n" + PAPER
    text = text.replace('coriolis = "skew_symmetric"', 'coriolis = "printd"')
    text = text.replace('kind = "none"', 'kind = "nne"')
    text = text.replace("gamma0 = ", "gama0 = ")
    return text.replace("[initial]\n", "[initial]\nspeed = 2.0\n")


def test_a_file_with_several_problems_reports_them_all() -> None:
    with pytest.raises(usvdyn.ScenarioFileError) as info:
        usvdyn.Scenario.from_toml_str(broken())
    e = info.value
    fields = [p.field for p in e.problems]
    assert fields == ["extra", "vessel.coriolis", "initial.speed", "disturbance.kind", "controller.gama0"]
    assert e.field == "extra" and str(e).startswith("<string>: 5 problems:")  # the origin first
    assert len(str(e).splitlines()) == 6
    text = str(e)
    assert "`vessel.coriolis` = 'printd'" in text and "(did you mean `printed`?)" in text
    assert "'nne' (did you mean `none`?)" in text
    # a misspelt key is one problem (not also a missing `gamma0`)
    assert "unknown key `controller.gama0` (did you mean `controller.gamma0`, which is missing?)" in text
    assert "missing key" not in text


def test_one_problem_is_one_plain_error() -> None:
    with pytest.raises(usvdyn.ScenarioFileError) as info:
        usvdyn.Scenario.from_toml_str(PAPER.replace("eps = 0.5", "epss = 0.5"))
    assert info.value.problems == ()
    assert info.value.field == "controller.epss"
    assert "did you mean `controller.eps`" in str(info.value) and "\n" not in str(info.value)


def test_a_missing_key_without_a_near_miss_is_reported_as_missing() -> None:
    with pytest.raises(usvdyn.ScenarioFileError, match=r"missing key `controller.leakage`"):
        usvdyn.Scenario.from_toml_str(PAPER.replace("leakage = 0.0\n", ""))


def test_several_bad_values_of_one_section_are_reported_together() -> None:
    with pytest.raises(usvdyn.InvalidParameterError) as info:
        usvdyn.BacksteppingController(k1=(1.0, 2.0), eps=float("nan"))  # type: ignore[arg-type]
    assert [p.field for p in info.value.problems] == ["controller.k1", "controller.eps"]
    assert not isinstance(info.value, usvdyn.ScenarioFileError)  # no file involved


def test_unknown_paths_suggest_the_near_miss() -> None:
    s = usvdyn.Scenario.paper()
    with pytest.raises(usvdyn.ScenarioFileError, match=r"did you mean `controller.k1`\?"):
        s.with_values({"controller.k_1": 1.0})
    with pytest.raises(usvdyn.ScenarioFileError, match=r"did you mean `controller`\?"):
        s.with_values({"controler.k1": 1.0})


def test_assigning_to_a_frozen_scenario_says_what_to_do() -> None:
    s = usvdyn.Scenario.paper()
    with pytest.raises(dataclasses.FrozenInstanceError, match=r"with_values\(\{'dt': \.\.\.\}\)"):
        s.dt = 1.0  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError, match=r"dataclasses.replace\(obj, k2=\.\.\.\)"):
        s.controller.k2 = (1.0, 1.0, 1.0)  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError, match=r"'controller.k2'"):
        s.controller.k2 = (1.0, 1.0, 1.0)  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError, match="frozen"):
        del s.vessel.preset  # type: ignore[misc]
    # the hinted way works and the original is unchanged
    assert (
        dataclasses.replace(s, dt=2e-3).dt == 2e-3 and s.with_values({"controller.k2[0]": 1.0}).controller.k2[0] == 1.0
    )
    assert s.dt == 1e-3 and s.controller.k2[0] == 0.4


def test_the_cli_prints_every_problem_and_writes_nothing(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "bad.toml"
    f.write_text(broken())
    assert main(["run", str(f), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"usvdyn: error: {str(f)!r}: 5 problems:")  # the file named first
    assert len(err.strip().splitlines()) == 6
    assert not (tmp_path / "o").exists()
