"""A table of bad inputs: each raises the right exception, and its message names the field.

The second half (issue 13) has one section per class of failure: all-or-nothing CLI outputs,
the umask, limits on every path, validation parity, numbers at the edges, parser robustness
and messages that say what is true."""

from __future__ import annotations

import concurrent.futures
import errno
import json
import math
import os
import re
import stat
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import usvdyn
from usvdyn import BacksteppingController as BC
from usvdyn import Scenario as S
from usvdyn import cli

nan, inf = math.nan, math.inf


def paper_dict() -> dict[str, Any]:
    return S.paper().to_dict()


def edit(path: str, value: Any) -> Callable[[], object]:
    """A scenario dict (as read from TOML) with one key replaced or (value = DELETE) removed."""

    def make() -> object:
        d = paper_dict()
        node: Any = d
        *parents, last = path.split(".")
        for p in parents:
            node = node[p]
        if value is DELETE:
            del node[last]
        else:
            node[last] = value
        return S.from_dict(d)

    return make


DELETE = object()

# (id, callable, exception type, text that must appear in the message)
CASES: list[tuple[str, Callable[[], object], type[BaseException], str]] = [
    # --- Python API: numbers
    ("k1 nan", lambda: BC(k1=(1, 10, nan)), ValueError, "controller.k1[2]"),
    ("k1 inf", lambda: BC(k1=(inf, 10, 0.1)), ValueError, "controller.k1[0]"),
    ("k1 negative", lambda: S.paper(controller=BC(k1=(1, -10, 0.1))), ValueError, "controller.k1[1]"),
    ("k2 zero", lambda: S.paper(controller=BC(k2=(0.4, 0, 0.001))), ValueError, "controller.k2[1]"),
    ("b1 zero", lambda: S.paper(controller=BC(b1=(4.6, 0.57, 0))), ValueError, "controller.b1[2]"),
    ("b2 negative", lambda: S.paper(controller=BC(b2=(-5.8, 5, 8))), ValueError, "controller.b2[0]"),
    ("gamma0 zero", lambda: S.paper(controller=BC(gamma0=0.0)), ValueError, "controller.gamma0"),
    ("eps negative", lambda: S.paper(controller=BC(eps=-0.5)), ValueError, "controller.eps"),
    ("margin 1", lambda: S.paper(controller=BC(margin=1.0)), ValueError, "controller.margin"),
    ("rho zero", lambda: S.paper(controller=BC(pseudo_inverse="damped", rho=0.0)), ValueError, "controller.rho"),
    ("leakage negative", lambda: S.paper(controller=BC(leakage=-1.0)), ValueError, "controller.leakage"),
    ("kappa0 negative", lambda: S.paper(controller=BC(kappa_hat0=-1.0)), ValueError, "controller.kappa_hat0"),
    ("dt zero", lambda: S.paper(dt=0.0), ValueError, "`dt`"),
    ("dt negative", lambda: S.paper(dt=-1e-3), ValueError, "`dt`"),
    ("dt > duration", lambda: S.paper(duration=1.0, dt=2.0), ValueError, "`dt`"),
    ("duration nan", lambda: S.paper(duration=nan), ValueError, "`duration`"),
    ("record_every 0", lambda: S.paper(record_every=0), ValueError, "record_every"),
    ("tau_max zero", lambda: S.paper(saturation=usvdyn.Saturation((300, 0, 350))), ValueError, "saturation.tau_max[1]"),
    ("tau_max nan", lambda: usvdyn.Saturation((300, nan, 350)), ValueError, "saturation.tau_max[1]"),
    ("radius zero", lambda: S.paper(reference=usvdyn.CircleReference(radius=0.0)), ValueError, "reference.radius"),
    ("h_m negative", lambda: S.paper(disturbance=usvdyn.GaussMarkovDisturbance(h_m=-1)), ValueError, "disturbance.h_m"),
    ("seed negative", lambda: usvdyn.GaussMarkovDisturbance(seed=-1), ValueError, "disturbance.seed"),
    ("vessel mass", lambda: S.paper(vessel=usvdyn.Vessel(overrides={"m": -1.0})), ValueError, "vessel.m"),
    ("vessel M not PD", lambda: S.paper(vessel=usvdyn.Vessel(overrides={"x_du": 30.0})), ValueError, "vessel.x_du"),
    ("vessel unknown coef", lambda: usvdyn.Vessel(overrides={"x_q": 1.0}), ValueError, "vessel.x_q"),
    ("vessel bad preset", lambda: usvdyn.Vessel("titanic"), ValueError, "vessel.preset"),
    # --- Python API: types and lengths
    ("k1 length", lambda: BC(k1=(1, 10)), ValueError, "controller.k1"),
    ("k1 string", lambda: BC(k1="1,2,3"), ValueError, "controller.k1"),  # type: ignore[arg-type]
    ("gamma0 string", lambda: BC(gamma0="0.1"), ValueError, "controller.gamma0"),  # type: ignore[arg-type]
    ("gamma0 bool", lambda: BC(gamma0=True), ValueError, "controller.gamma0"),
    ("record_every float", lambda: S.paper(record_every=1.5), ValueError, "record_every"),  # type: ignore[arg-type]
    ("barrier choice", lambda: BC(barrier="soft"), ValueError, "controller.barrier"),
    ("timing choice", lambda: S.paper(timing="discrete"), ValueError, "timing"),
    ("section type", lambda: S.paper(controller=usvdyn.PaperReference()), ValueError, "controller"),  # type: ignore[arg-type]
    ("eta length", lambda: usvdyn.Initial(eta=(0, 0, 0, 0)), ValueError, "initial.eta"),
    ("eta nan", lambda: usvdyn.Initial(eta=(0, nan, 0)), ValueError, "initial.eta[1]"),
    # --- strict barrier: initial errors must lie inside the set
    (
        "initial outside barrier (strict)",
        lambda: S.paper(controller=BC(barrier="strict"), initial=usvdyn.Initial(eta=(0.01, 1.0, 0.5))),
        ValueError,
        "initial.eta",
    ),
    # --- resource limits
    ("too many steps", lambda: S.paper(duration=1e9, dt=1e-6), usvdyn.ResourceLimitError, "steps"),
    (
        "recording too large",
        lambda: usvdyn.simulate(S.paper(duration=2e5, dt=1e-3, record_every=1)),
        usvdyn.ResourceLimitError,
        "recording",
    ),
    # --- scenario dicts / TOML
    ("unknown top key", edit("speed", 3), usvdyn.ScenarioFileError, "`speed`"),
    ("unknown nested key", edit("controller.k3", [1, 2, 3]), usvdyn.ScenarioFileError, "controller.k3"),
    ("missing key", edit("controller.k2", DELETE), usvdyn.ScenarioFileError, "controller.k2"),
    ("missing section", edit("initial", DELETE), usvdyn.ScenarioFileError, "initial"),
    ("missing kind", edit("reference.kind", DELETE), usvdyn.ScenarioFileError, "reference.kind"),
    ("unknown kind", edit("disturbance.kind", "tsunami"), usvdyn.ScenarioFileError, "disturbance.kind"),
    ("section not a table", edit("vessel", 3), usvdyn.ScenarioFileError, "vessel"),
    ("nested type", edit("initial.nu", "fast"), ValueError, "initial.nu"),
    ("not TOML", lambda: S.from_toml_str("a = = b"), usvdyn.ScenarioFileError, "not valid TOML"),
]


@pytest.mark.parametrize(("make", "exc", "needle"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_input(make: Callable[[], object], exc: type[BaseException], needle: str) -> None:
    with pytest.raises(exc) as info:
        make()
    assert needle in str(info.value)
    assert isinstance(info.value, usvdyn.UsvError)


def test_the_table_is_large_enough() -> None:
    assert len(CASES) + len(FILE_CASES) >= 30


def test_invalid_parameter_carries_the_field() -> None:
    with pytest.raises(usvdyn.InvalidParameterError) as info:
        S.paper(controller=BC(k1=(1, -10, 0.1)))
    assert info.value.field == "controller.k1[1]"
    assert "must be > 0" in info.value.reason


FILE_CASES = ["missing file", "directory", "not utf8"]


@pytest.mark.parametrize("case", FILE_CASES)
def test_bad_files(tmp_path: Path, case: str) -> None:
    target = {
        "missing file": tmp_path / "nope.toml",
        "directory": tmp_path,
        "not utf8": tmp_path / "bin.toml",
    }[case]
    (tmp_path / "bin.toml").write_bytes(b"\xff\xfe\x00bad")
    with pytest.raises(usvdyn.ScenarioFileError) as info:
        S.from_toml(target)
    assert str(target) in str(info.value)


def test_a_batch_too_large_to_record_is_refused_before_running() -> None:
    # 20 runs of 4e6 recorded samples each need about 20 GB: refused at once, with the size.
    big = [S.paper(duration=4000.0, record_every=1) for _ in range(20)]
    with pytest.raises(usvdyn.ResourceLimitError) as info:
        usvdyn.simulate_many(big)
    assert "batch" in str(info.value) and info.value.needed > info.value.limit


# =============================================================================================
# Round two (issue 13). One section per class; each case is the user's input and what they see.


def quick_scenario_file(tmp_path: Path, **changes: Any) -> Path:
    """A scenario file for a 0.2 s run (fast CLI tests)."""
    f = tmp_path / "quick.toml"
    f.write_text(S.paper(duration=0.2, **changes).to_toml(), encoding="utf-8")
    return f


def snapshot(directory: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(directory.iterdir()) if p.is_file()}


def leftovers(*dirs: Path) -> list[str]:
    return [p.name for d in dirs for p in d.iterdir() if p.name.startswith(".usvdyn")]


def one_line_error(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err
    assert err.startswith("usvdyn: error: ") and err.count("\n") == 1 and "Traceback" not in err, err
    return err


def fake_figures(run: object, directory: str, dpi: int = 130, format: str = "png") -> list[str]:
    """Stands in for plot.save_all where the pixels do not matter (saves seconds per test)."""
    names = []
    for name in ("fig1", "fig2", "fig3", "fig4", "fig5", "path"):
        target = os.path.join(directory, f"{name}.{format}")
        with usvdyn.run.atomic_write(target, "wb") as fh:
            fh.write(b"\x89PNG\r\n\x1a\nnew")
        names.append(target)
    return names


@pytest.fixture
def old_set(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> tuple[Path, Path, dict[str, bytes]]:
    """An --out holding a complete earlier result set; figures are stubbed from here on."""
    from usvdyn import plot

    monkeypatch.setattr(plot, "save_all", fake_figures)
    f = quick_scenario_file(tmp_path)
    out = tmp_path / "out"
    assert cli.main(["run", str(f), "--out", str(out)]) == 0
    for name in cli.OUTPUTS:  # mark the old set so that any mix would show
        (out / name).write_bytes(b"OLD " + name.encode())
    return f, out, snapshot(out)


# ---- 1. The output set is all or nothing -----------------------------------------------------


def test_force_with_a_directory_in_the_way_changes_nothing(
    old_set: tuple[Path, Path, dict[str, bytes]], capsys: pytest.CaptureFixture[str]
) -> None:
    f, out, before = old_set
    (out / "run.csv").unlink()
    (out / "run.csv").mkdir()
    before.pop("run.csv")
    capsys.readouterr()
    assert cli.main(["run", str(f), "--out", str(out), "--force"]) == 2
    assert "run.csv" in one_line_error(capsys)
    assert snapshot(out) == before and (out / "run.csv").is_dir()
    assert leftovers(out, out.parent) == []


def test_a_directory_appearing_during_the_run_is_found_before_the_first_rename(
    old_set: tuple[Path, Path, dict[str, bytes]], capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    f, out, before = old_set

    def figures_then_obstacle(run: object, directory: str, dpi: int = 130, format: str = "png") -> list[str]:
        names = fake_figures(run, directory)
        (out / "fig4.png").unlink()
        (out / "fig4.png").mkdir()  # someone else puts a directory there meanwhile
        return names

    from usvdyn import plot

    monkeypatch.setattr(plot, "save_all", figures_then_obstacle)
    capsys.readouterr()
    assert cli.main(["run", str(f), "--out", str(out), "--force"]) == 2
    assert "fig4.png" in one_line_error(capsys)
    before.pop("fig4.png")
    assert snapshot(out) == before  # no new figure beside the old summary.json
    assert leftovers(out, out.parent) == []


def test_a_rename_failing_part_way_restores_the_old_set(
    old_set: tuple[Path, Path, dict[str, bytes]], capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    f, out, before = old_set
    real_replace = os.replace
    placed: list[str] = []

    def flaky_replace(src: Any, dst: Any) -> None:
        new_file = os.path.basename(os.path.dirname(os.fspath(src))).startswith(".usvdyn-staging-")
        if os.path.dirname(os.fspath(dst)) == str(out) and new_file:
            placed.append(os.path.basename(os.fspath(dst)))
            if len(placed) == 4:
                raise OSError(errno.EIO, "Input/output error", os.fspath(dst))
        real_replace(src, dst)

    monkeypatch.setattr(os, "replace", flaky_replace)
    capsys.readouterr()
    assert cli.main(["run", str(f), "--out", str(out), "--force"]) == 2
    assert "unchanged" in one_line_error(capsys)
    assert len(placed) == 4 and "summary.json" not in placed[:3]  # the marker goes last
    assert snapshot(out) == before
    assert leftovers(out, out.parent) == []


def test_ctrl_c_during_the_renames_puts_the_old_set_back(
    old_set: tuple[Path, Path, dict[str, bytes]], capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    f, out, before = old_set
    real_replace = os.replace
    calls = []

    def interrupted_replace(src: Any, dst: Any) -> None:
        calls.append(dst)
        if len(calls) == len(cli.OUTPUTS) + 3:  # the old set is aside, three new files are in
            raise KeyboardInterrupt
        real_replace(src, dst)

    monkeypatch.setattr(os, "replace", interrupted_replace)
    assert cli.main(["run", str(f), "--out", str(out), "--force"]) == 130
    assert "interrupted" in capsys.readouterr().err
    assert snapshot(out) == before
    assert leftovers(out, out.parent) == []


def test_an_os_error_while_writing_is_one_line_and_leaves_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from usvdyn import plot

    def disk_full(run: object, directory: str, dpi: int = 130, format: str = "png") -> list[str]:
        raise OSError(errno.ENOSPC, "No space left on device", os.path.join(directory, "fig1.png"))

    monkeypatch.setattr(plot, "save_all", disk_full)
    f = quick_scenario_file(tmp_path)
    out = tmp_path / "fresh"
    assert cli.main(["run", str(f), "--out", str(out)]) == 2
    assert "No space left on device" in one_line_error(capsys)
    assert not out.exists() and leftovers(tmp_path) == []


def test_a_new_out_appears_complete_with_the_marker(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from usvdyn import plot

    monkeypatch.setattr(plot, "save_all", fake_figures)
    f = quick_scenario_file(tmp_path)
    out = tmp_path / "new"
    assert cli.main(["run", str(f), "--out", str(out)]) == 0
    assert sorted(os.listdir(out)) == sorted(cli.OUTPUTS)
    assert json.loads((out / "summary.json").read_text())["duration"] == 0.2
    assert leftovers(out, tmp_path) == []


def test_compare_force_with_a_directory_in_the_way(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "cmp"
    out.mkdir()
    (out / "comparison.md").write_text("old")
    (out / "z1_overlay.png").mkdir()
    assert cli.main(["compare", "--out", str(out), "--seeds", "0", "--duration", "0.2", "--force"]) == 2
    assert "z1_overlay.png" in one_line_error(capsys)
    assert (out / "comparison.md").read_text() == "old" and sorted(os.listdir(out)) == [
        "comparison.md",
        "z1_overlay.png",
    ]


# ---- 2. Every output follows the umask -------------------------------------------------------


def modes(directory: Path) -> dict[str, int]:
    return {p.name: stat.S_IMODE(p.stat().st_mode) for p in directory.iterdir()}


@pytest.mark.parametrize(("umask", "file_mode", "dir_mode"), [(0o022, 0o644, 0o755), (0o077, 0o600, 0o700)])
def test_cli_outputs_follow_the_umask(tmp_path: Path, umask: int, file_mode: int, dir_mode: int) -> None:
    f = quick_scenario_file(tmp_path)
    out = tmp_path / "out"
    old = os.umask(umask)
    try:
        assert cli.main(["run", str(f), "--out", str(out)]) == 0  # real figures
    finally:
        os.umask(old)
    assert modes(out) == dict.fromkeys(cli.OUTPUTS, file_mode)
    assert stat.S_IMODE(out.stat().st_mode) == dir_mode


def test_run_save_follows_the_umask(tmp_path: Path) -> None:
    run = usvdyn.simulate(S.paper(duration=0.1))
    old = os.umask(0o027)
    try:
        for name in ("r.npz", "r.csv", "r.json"):
            run.save(tmp_path / name)
    finally:
        os.umask(old)
    assert modes(tmp_path) == {
        "r.npz": 0o640,
        "r.csv": 0o640,
        "r.columns.csv": 0o640,
        "r.scenario.toml": 0o640,
        "r.json": 0o640,
    }


def test_replaced_outputs_follow_the_umask_too(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from usvdyn import plot

    monkeypatch.setattr(plot, "save_all", fake_figures)
    f = quick_scenario_file(tmp_path)
    out = tmp_path / "out"
    old = os.umask(0o002)
    try:
        assert cli.main(["run", str(f), "--out", str(out)]) == 0
        assert cli.main(["run", str(f), "--out", str(out), "--force"]) == 0
    finally:
        os.umask(old)
    assert set(modes(out).values()) == {0o664}


# ---- 3. Limits hold on every path, checked before any work is sent --------------------------


class CountingExecutor(concurrent.futures.Executor):
    """Runs tasks inline and counts them."""

    def __init__(self) -> None:
        self.submitted = 0

    def submit(self, fn: Any, /, *args: Any, **kwargs: Any) -> concurrent.futures.Future[Any]:
        self.submitted += 1
        fut: concurrent.futures.Future[Any] = concurrent.futures.Future()
        fut.set_result(fn(*args, **kwargs))
        return fut


def test_the_batch_recording_limit_holds_with_an_executor() -> None:
    big = [S.paper(duration=4000.0, record_every=1) for _ in range(20)]  # about 20 GB recorded
    ex = CountingExecutor()
    with pytest.raises(usvdyn.ResourceLimitError) as info:
        usvdyn.simulate_many(big, executor=ex)
    assert "batch" in str(info.value) and info.value.needed > info.value.limit == usvdyn._core.MAX_BATCH_RECORD_BYTES
    assert ex.submitted == 0
    # Metrics only: the same batch is within every limit (not run here: the check alone).
    usvdyn._core.check_batch([s._to_core() for s in big], 0, False)


def test_one_run_too_large_to_record_stops_the_batch_before_it_starts() -> None:
    batch = [S.paper(duration=0.1), S.paper(duration=2e5, record_every=1)]  # the second: 48 GB
    ex = CountingExecutor()
    for kwargs in ({}, {"executor": ex}):
        with pytest.raises(usvdyn.ResourceLimitError) as info:
            usvdyn.simulate_many(batch, **kwargs)  # type: ignore[arg-type]
        assert "scenarios[1]" in str(info.value) and info.value.limit == 1 << 30
    assert ex.submitted == 0
    usvdyn._core.check_batch([s._to_core() for s in batch], 0, False)  # metrics only: within the limits


@pytest.mark.parametrize("threads", [257, 4096, 10**6])
def test_threads_are_capped(threads: int) -> None:
    ex = CountingExecutor()
    for kwargs in ({}, {"executor": ex}):
        with pytest.raises(usvdyn.InvalidParameterError) as info:
            usvdyn.simulate_many([S.paper(duration=0.1)], threads=threads, **kwargs)  # type: ignore[arg-type]
        assert info.value.field == "threads" and "256" in info.value.reason
    assert ex.submitted == 0
    with pytest.raises(usvdyn.InvalidParameterError, match="threads"):
        usvdyn.compare(seeds=0, duration=0.1, threads=threads)


def test_the_thread_cap_holds_in_the_core_too() -> None:
    with pytest.raises(usvdyn.InvalidParameterError, match="threads"):
        usvdyn._core.check_batch([S.paper()._to_core()], 257, False)
    # At the cap, one scenario runs (on one thread: never more threads than scenarios).
    (r,) = usvdyn.simulate_many([S.paper(duration=0.1)], threads=usvdyn._core.MAX_THREADS)
    assert isinstance(r, usvdyn.Run)


@pytest.mark.parametrize(
    ("kwargs", "what"),
    [
        ({"seeds": 10**12}, "runs"),  # would not even fit the scenario list in memory
        ({"seeds": 3000}, "runs"),
        ({"seeds": 10, "duration": 1e5}, "RK4 steps"),  # 132 runs x 1e8 steps
    ],
)
def test_compare_refuses_a_comparison_beyond_its_budget_up_front(kwargs: dict[str, Any], what: str) -> None:
    from usvdyn import comparison

    with pytest.raises(usvdyn.ResourceLimitError) as info:
        usvdyn.compare(**kwargs)
    assert info.value.what == f"comparison {what}" and info.value.needed > info.value.limit
    assert "allow_large" in str(info.value)
    size = comparison.plan(**kwargs, allow_large=True)  # the override: the size, nothing run
    assert size["runs"] == 2 * len(comparison.CONTROLLERS) * (1 + kwargs["seeds"])


def test_compare_plan_counts_what_compare_runs() -> None:
    from usvdyn import comparison

    for seeds, sea in ((0, False), (3, False), (2, True)):
        size = comparison.plan(seeds, 1.0, sea=sea)
        pairs = comparison.scenarios(seeds, 1.0, sea=sea)
        assert size["runs"] == len(pairs) and size["steps"] == len(pairs) * 1000
        assert size["cases"] == len({(c["controller"], c["vessel"], c["disturbance"]) for c, _ in pairs})


def test_cli_compare_says_the_size_and_refuses_beyond_the_budget(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "cmp"
    assert cli.main(["compare", "--out", str(out), "--seeds", "5000"]) == 2
    err = one_line_error(capsys)
    assert "comparison runs" in err and "--allow-large" in err
    assert not out.exists()
    assert cli.main(["compare", "--out", str(out), "--threads", "300"]) == 2
    assert "--threads" in one_line_error(capsys)
    assert cli.main(["compare", "--out", str(out), "--seeds", "0", "--duration", "0.2"]) == 0
    assert "12 runs, 2.4e+03 RK4 steps" in capsys.readouterr().out  # 6 controllers x 2 vessels


# ---- 4. Python entry points validate like their CLI twins, and name the argument -----------


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"seeds": -1}, "seeds"),
        ({"seeds": 2.5}, "seeds"),
        ({"seeds": "10"}, "seeds"),
        ({"duration": "40"}, "duration"),
        ({"duration": -1.0}, "duration"),
        ({"sea": "yes"}, "sea"),
        ({"progress": "bar"}, "progress"),
        ({"controllers": {"mine": 3}}, "controllers['mine']"),
        ({"controllers": {}}, "controllers"),
    ],
)
def test_compare_validates_its_arguments(kwargs: dict[str, Any], field: str) -> None:
    with pytest.raises(usvdyn.InvalidParameterError) as info:
        usvdyn.compare(**kwargs)
    assert info.value.field == field


@pytest.mark.parametrize(
    ("grid", "field"),
    [
        ({"controller.k2[0]": 1.0}, "grid['controller.k2[0]']"),  # a scalar, not a list
        ({"controller.barrier": "strict"}, "grid['controller.barrier']"),  # a str is not iterated
        ({"controller.k2[0]": {1.0, 2.0}}, "grid['controller.k2[0]']"),  # unordered
        ({"controller.k2[0]": None}, "grid['controller.k2[0]']"),
        ([("controller.k2[0]", [1.0])], "grid[0]"),  # a list of parameter sets holds mappings
    ],
)
def test_sweep_names_a_bad_grid(grid: Any, field: str) -> None:
    with pytest.raises(usvdyn.InvalidParameterError) as info:
        usvdyn.sweep(S.paper(duration=0.1), grid)
    assert info.value.field == field


@pytest.mark.parametrize("source", [None, b"name = 'x'", 3, ["a"]])
def test_from_toml_str_names_a_non_text_source(source: Any) -> None:
    with pytest.raises(usvdyn.InvalidParameterError) as info:
        S.from_toml_str(source)
    assert info.value.field == "source"
    assert ("decode" in str(info.value)) == isinstance(source, bytes)


@pytest.mark.parametrize("path", [None, 3, ["scenario.toml"]])
def test_file_methods_name_a_bad_path(path: Any, tmp_path: Path) -> None:
    with pytest.raises(usvdyn.InvalidParameterError) as info:
        S.from_toml(path)
    assert info.value.field == "path"
    with pytest.raises(usvdyn.InvalidParameterError):
        S.paper().save_toml(path)


def test_factories_name_what_they_do_not_know() -> None:
    with pytest.raises(usvdyn.InvalidParameterError) as info:
        S.paper(speed=3.0)
    assert info.value.field == "speed" and "known: name" in info.value.reason
    with pytest.raises(usvdyn.InvalidParameterError) as info:
        S.paper().with_values([("dt", 1e-3)])  # type: ignore[arg-type]
    assert info.value.field == "values"


class OddExecutor(concurrent.futures.Executor):
    def __init__(self, returns: str) -> None:
        self.returns = returns

    def submit(self, fn: Any, /, *args: Any, **kwargs: Any) -> Any:
        if self.returns == "none":
            return None
        fut: concurrent.futures.Future[Any] = concurrent.futures.Future()
        fut.set_result({"short": fn(*args, **kwargs)[:-1], "dict": {}}[self.returns])
        return fut


@pytest.mark.parametrize("returns", ["none", "short", "dict"])
def test_an_executor_returning_something_odd_is_named(returns: str) -> None:
    with pytest.raises(usvdyn.InvalidParameterError) as info:
        usvdyn.simulate_many([S.paper(duration=0.1)] * 2, executor=OddExecutor(returns))
    assert info.value.field == "executor"


@pytest.mark.parametrize("value", [{0.01, 1.0, -0.012}, frozenset({1.0, 2.0, 3.0}), {1.0: 0, 2.0: 0, 3.0: 0}.keys()])
def test_an_unordered_container_is_refused_for_a_vector(value: Any) -> None:
    with pytest.raises(usvdyn.InvalidParameterError) as info:
        usvdyn.Initial(eta=value)
    assert info.value.field == "initial.eta" and "order" in info.value.reason
    with pytest.raises(usvdyn.InvalidParameterError):
        S.paper().with_values({"controller.k1": value})


def test_numpy_scalars_of_every_kind_work_where_python_scalars_do() -> None:
    with_numpy = S.paper(
        duration=np.float32(0.5),
        dt=np.float64(1e-3),
        record_every=np.int64(5),
        timing=np.str_("zoh"),
        initial=usvdyn.Initial(eta=np.array([0.01, 1.0, -0.012]), nu=(np.float16(0.0), np.int8(0), np.float64(-0.1))),
        controller=usvdyn.PidController(feedforward=np.bool_(False), anti_windup=np.str_("none")),
        disturbance=usvdyn.GaussMarkovDisturbance(seed=np.uint64(3), h_m=np.int32(5)),
        vessel=usvdyn.Vessel(np.str_("skjetne2004"), overrides={np.str_("m"): np.float32(24.0)}),
    )
    plain = S.paper(
        duration=float(np.float32(0.5)),
        dt=1e-3,
        record_every=5,
        timing="zoh",
        initial=usvdyn.Initial(eta=(0.01, 1.0, -0.012), nu=(0.0, 0.0, -0.1)),
        controller=usvdyn.PidController(feedforward=False, anti_windup="none"),
        disturbance=usvdyn.GaussMarkovDisturbance(seed=3, h_m=5.0),
        vessel=usvdyn.Vessel("skjetne2004", overrides={"m": 24.0}),
    )
    assert with_numpy == plain and with_numpy.to_toml() == plain.to_toml()
    assert type(with_numpy.controller.feedforward) is bool and type(with_numpy.vessel.preset) is str
    (r,) = usvdyn.simulate_many([with_numpy], threads=np.int64(1), progress=np.False_, chunk_size=np.int16(1))
    assert isinstance(r, usvdyn.Run)
    table = usvdyn.sweep(S.paper(duration=0.1), {"controller.k2[0]": np.array([0.4, 1.0])}, progress=np.bool_(False))
    assert [row["controller.k2[0]"] for row in table] == [0.4, 1.0] and all(row["ok"] for row in table)
    assert len(usvdyn.Vessel.paper().dissipativity(n=np.int64(3))["argmin"]) == 3


@pytest.mark.parametrize("value", [np.True_, np.bool_(False), np.float32(1.0), np.int64(1)])
def test_numpy_scalars_are_refused_where_python_ones_are(value: Any) -> None:
    # Symmetry: a numpy bool is refused for a number, a numpy number for a bool.
    field = "controller.gamma0" if isinstance(value, np.bool_) else "controller.feedforward"
    with pytest.raises(usvdyn.InvalidParameterError) as info:
        if isinstance(value, np.bool_):
            BC(gamma0=value)
        else:
            usvdyn.PidController(feedforward=value)
    assert info.value.field == field


# ---- 5. Numbers at the edges: refused with the field named, or computed without overflow ---


@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda: S.paper(controller=BC(b1=(1e200, 0.57, 0.14))), "controller.b1[0]"),  # b1^2 overflows
        (lambda: S.paper(controller=BC(b2=(5.8, 5.0, 1e-200))), "controller.b2[2]"),  # b2^2 underflows to 0
        (lambda: S.paper(controller=BC(eps=1e-160)), "controller.eps"),  # 1/eps^2 overflows
        (lambda: S.paper(controller=BC(delta=1e160)), "controller.delta"),
        (lambda: S.paper(controller=BC(pseudo_inverse="damped", rho=1e200)), "controller.rho"),
        (lambda: S.paper(controller=BC(margin=1e-17)), "controller.margin"),  # 1 - margin == 1
        (lambda: S.paper(vessel=usvdyn.Vessel(overrides={"m": 1e160, "iz": 1e160})), "vessel.m"),  # det M overflows
        (lambda: S.paper(vessel=usvdyn.Vessel(overrides={"x_uuu": -1e300})), "vessel.x_uuu"),
        (lambda: S.paper(reference=usvdyn.PaperReference(w=1e300)), "reference"),  # x_d'' = ax w^2 overflows
        (lambda: S.paper(reference=usvdyn.CircleReference(radius=1e300, omega=1e10)), "reference"),
    ],
)
def test_values_whose_squares_or_products_overflow_are_refused_by_name(make: Callable[[], object], field: str) -> None:
    with pytest.raises(usvdyn.InvalidParameterError) as info:
        make()
    assert info.value.field == field


@pytest.mark.parametrize(
    ("overrides", "field"),
    [
        ({"m": 1e300}, "vessel.m"),
        ({"xg": 1e90}, "vessel.xg"),
        ({"y_dv": 1e3}, "vessel.y_dv"),
        ({"y_dr": -2.0}, "vessel.y_dr"),
    ],
)
def test_a_failed_inertia_check_names_the_coefficient_the_user_set(overrides: dict[str, float], field: str) -> None:
    # The core's checks name n_dr (sway-yaw block) or n_dv (symmetry); the user set another one.
    with pytest.raises(usvdyn.InvalidParameterError) as info:
        S.paper(vessel=usvdyn.Vessel(overrides=overrides))
    assert info.value.field == field, str(info.value)
    with pytest.raises(usvdyn.InvalidParameterError) as info2:
        usvdyn.Vessel(overrides=overrides).dissipativity()
    assert info2.value.field == field


def test_dissipativity_is_right_on_tiny_and_refuses_huge_boxes() -> None:
    v = usvdyn.Vessel.paper()  # anti-damped in yaw near nu = 0: d33(0) = -4
    tiny = v.dissipativity(half_width=(1e-200, 1e-200, 1e-200), n=5)
    assert tiny["dissipative"] is False and tiny["min_ratio"] == pytest.approx(-4.0, abs=1e-6)
    small = v.dissipativity(half_width=(1e-3, 1e-3, 1e-3), n=5)
    assert tiny["min_ratio"] == pytest.approx(small["min_ratio"], abs=1e-2)
    with pytest.raises(usvdyn.InvalidParameterError) as info:
        usvdyn.Vessel.skjetne2004().dissipativity(half_width=(1e200, 1e200, 1e200))
    assert info.value.field == "half_width" and "overflows" in info.value.reason


@pytest.mark.parametrize("omega_n", [-1.0, 0.0, 1e200])
def test_pid_tuned_blames_omega_n_not_a_gain(omega_n: float) -> None:
    with pytest.raises(usvdyn.InvalidParameterError) as info:
        S.paper(controller=usvdyn.PidController.tuned(omega_n))
    assert info.value.field == "omega_n"


@pytest.mark.parametrize(
    "disturbance",
    [
        usvdyn.SeaDisturbance(wind=usvdyn.Wind(mean=1e160)),  # q = rho V^2 / 2 overflows
        usvdyn.SeaDisturbance(waves=usvdyn.Waves(hs=1e200)),
    ],
)
def test_an_overflowing_disturbance_is_named_not_the_algebraic_loop(disturbance: Any) -> None:
    with pytest.raises(usvdyn.NonFiniteError) as info:
        usvdyn.simulate(S.paper(duration=0.1, disturbance=disturbance))
    assert info.value.what == "disturbance force H" and info.value.t == 0.0


# ---- 6. Parsers fail as ScenarioFileError naming the file; messages are bounded ------------


def deep_toml(depth: int) -> str:
    text, n = re.subn(r"k1 = \[[^\]]*\]", "k1 = " + "[" * depth + "1.0" + "]" * depth, S.paper().to_toml())
    assert n == 1, "the k1 array was found and replaced"
    return text


@pytest.mark.parametrize("depth", [5_000, 100_000])
def test_a_deeply_nested_toml_array_is_a_scenario_file_error(tmp_path: Path, depth: int) -> None:
    f = tmp_path / "deep.toml"
    f.write_text(deep_toml(depth), encoding="utf-8")
    with pytest.raises(usvdyn.ScenarioFileError) as info:
        S.from_toml(f)
    assert str(f) in str(info.value) and len(str(info.value)) < 400


def test_cli_on_a_deeply_nested_file_prints_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "deep.toml"
    f.write_text(deep_toml(50_000), encoding="utf-8")
    assert cli.main(["run", str(f), "--out", str(tmp_path / "out")]) == 2
    assert "deep.toml" in one_line_error(capsys)


def test_a_moderately_nested_value_is_reported_with_a_bounded_repr() -> None:
    deep: Any = 1.0
    for _ in range(20_000):
        deep = [deep]
    with pytest.raises(usvdyn.InvalidParameterError) as info:
        BC(k1=deep)
    assert info.value.field == "controller.k1" and len(str(info.value)) < 300


@pytest.mark.parametrize(
    "edit_line",
    [
        ("dt = 0.001", 'dt = "' + "x" * 10_000_000 + '"'),  # a 10 MB bad value
        ('name = "paper"', "name = 1\n" + "k" * 1_000_000 + " = 1"),  # a 1 MB unknown key
        ('kind = "paper"', 'kind = "' + "p" * 1_000_000 + '"'),  # a 1 MB bad kind
    ],
)
def test_a_huge_bad_value_is_shown_by_its_beginning(tmp_path: Path, edit_line: tuple[str, str]) -> None:
    f = tmp_path / "huge.toml"
    f.write_text(S.paper().to_toml().replace(*edit_line, 1), encoding="utf-8")
    with pytest.raises(
        usvdyn.ScenarioFileError if "kind" in edit_line[0] or "k" * 9 in edit_line[1] else ValueError
    ) as info:
        S.from_toml(f)
    msg = str(info.value)
    assert len(msg) < 500 and str(f) in msg and "..." in msg
    assert len(getattr(info.value, "value", "")) <= 80


@pytest.mark.parametrize("extra", [17 << 20, 40 << 20])
def test_a_scenario_file_is_not_read_beyond_16_mib(tmp_path: Path, extra: int) -> None:
    # (Not /dev/zero: were the limit ever lost, that test would eat the machine's memory.)
    f = tmp_path / "big.toml"
    with open(f, "w", encoding="utf-8") as fh:
        fh.write(S.paper().to_toml() + "# ")
        fh.write("x" * extra)
    with pytest.raises(usvdyn.ScenarioFileError, match="larger than 16 MiB") as info:
        S.from_toml(f)
    assert str(f) in str(info.value)


def test_a_bad_value_in_a_file_names_the_file(tmp_path: Path) -> None:
    f = tmp_path / "neg.toml"
    f.write_text(S.paper().to_toml().replace("dt = 0.001", "dt = -0.001"), encoding="utf-8")
    with pytest.raises(usvdyn.InvalidParameterError) as info:
        S.from_toml(f)
    assert info.value.field == "dt" and str(f) in str(info.value)
    f.write_text(S.paper().to_toml().replace("duration = 40.0", "duration = 1e300"), encoding="utf-8")
    with pytest.raises(usvdyn.ResourceLimitError) as info2:
        S.from_toml(f)
    assert str(f) in str(info2.value) and info2.value.what.startswith("steps")


def test_parser_errors_give_the_line(tmp_path: Path) -> None:
    f = tmp_path / "syntax.toml"
    lines = S.paper().to_toml().splitlines()
    lines[2] = "dt = = 1"
    f.write_text("\n".join(lines), encoding="utf-8")
    with pytest.raises(usvdyn.ScenarioFileError, match="line 3") as info:
        S.from_toml(f)
    assert str(f) in str(info.value)
    f.write_bytes(b'name = "a"\nduration = 1\n\xff\n')
    with pytest.raises(usvdyn.ScenarioFileError, match="line 3"):
        S.from_toml(f)


# ---- 7. Messages say what is true -----------------------------------------------------------


@pytest.mark.parametrize("below", [("out",), ("a", "b", "out")])
def test_out_under_a_regular_file_says_so(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], below: tuple[str, ...]
) -> None:
    blocker = tmp_path / "notes.txt"
    blocker.write_text("x")
    out = blocker.joinpath(*below)
    assert cli.main(["reproduce", "--out", str(out), "--duration", "0.1"]) == 2
    err = one_line_error(capsys)
    assert "is a file, not a directory" in err and "notes.txt" in err and "does not exist" not in err


def test_out_under_a_missing_parent_says_so(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["reproduce", "--out", str(tmp_path / "no" / "out"), "--duration", "0.1"]) == 2
    assert "does not exist" in one_line_error(capsys)


@pytest.mark.parametrize(
    ("initial", "field", "value", "signal"),
    [
        (usvdyn.Initial(eta=(0.01, 1.0, 0.5)), "initial.eta[2]", 0.5, "z1[2]"),
        (usvdyn.Initial(eta=(0.01, 3.0, -0.012)), "initial.eta[1]", 3.0, "z1[1]"),
        (usvdyn.Initial(nu=(50.0, 0.08, -0.1)), "initial.nu[0]", 50.0, "z2[0]"),
    ],
)
def test_a_strict_initial_state_outside_is_named_with_its_index_and_value(
    initial: usvdyn.Initial, field: str, value: float, signal: str
) -> None:
    with pytest.raises(usvdyn.InvalidParameterError) as info:
        S.paper(controller=BC(barrier="strict"), initial=initial)
    assert info.value.field == field and float(info.value.value) == value
    assert signal in info.value.reason and "strict" in info.value.reason


@pytest.mark.parametrize(
    ("make", "what"),
    [
        (lambda: S.paper(duration=1e300, dt=1e-300), "steps"),
        (lambda: S.paper(duration=1e15, dt=1e-15), "steps"),
        (lambda: S.paper(disturbance=usvdyn.GaussMarkovDisturbance(dt_knot=1e-300)), "random-disturbance knots"),
    ],
)
def test_a_count_beyond_64_bits_is_not_shown_as_the_largest_integer(make: Callable[[], object], what: str) -> None:
    with pytest.raises(usvdyn.ResourceLimitError) as info:
        make()
    msg = str(info.value)
    assert info.value.what.startswith(what) and str(2**64 - 1) not in msg and "more than 1.8e19" in msg
    assert len(msg) < 300


def test_numbers_in_core_messages_are_short() -> None:
    with pytest.raises(usvdyn.InvalidParameterError) as info:
        S.paper(controller=BC(b1=(1e200, 0.57, 0.14)))
    assert "= 1e200:" in str(info.value) and len(str(info.value)) < 200


def test_a_long_path_in_a_message_keeps_its_file_name() -> None:
    from usvdyn._fields import MAX_REPR, clip

    path = "/" + "deep/" * 40 + "fig4.png"
    shown = clip(path)
    assert len(shown) == MAX_REPR
    assert shown.endswith("/fig4.png") and shown.startswith("/deep/") and "..." in shown
    assert clip("/short/fig4.png") == "/short/fig4.png"
