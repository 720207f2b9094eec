"""Figures and animation as a reader gets them: legends off the data, the inset on the short heading
exit, commanded tau in Fig. 5, the NED frame, output formats, the GIF; and the CLI flags for them."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from PIL import Image

import usvdyn
from usvdyn import plot
from usvdyn.cli import main, outputs


@pytest.fixture(scope="module")
def short_run() -> usvdyn.Run:
    return usvdyn.simulate(usvdyn.Scenario.paper(duration=3.0))


@pytest.mark.parametrize("name", list(plot.FIGURES))
def test_legends_sit_outside_every_axes(short_run: usvdyn.Run, name: str) -> None:
    fig = plot.FIGURES[name](short_run)
    FigureCanvasAgg(fig).draw()
    axes = [ax for ax in fig.axes if ax.get_legend() is not None]
    assert axes, "every figure has legends"
    for ax in axes:
        legend = ax.get_legend().get_window_extent()
        box = ax.get_window_extent()
        assert legend.x0 >= box.x1 - 0.5, f"{name}: the legend overlaps the axes"


def test_fig3_zooms_on_the_short_heading_exit(paper_run: usvdyn.Run) -> None:
    e = paper_run.event("z1[2]")
    assert e.first_t is not None and e.last_t is not None
    fig = plot.fig3(paper_run)
    top, middle, psi = fig.axes[:3]
    insets = [c for c in psi.child_axes]
    assert len(insets) == 1 and not top.child_axes and not middle.child_axes
    lo, hi = insets[0].get_xlim()
    assert lo < e.first_t and e.last_t < hi and hi - lo < 0.2  # a window of about 0.1 s around it
    t, z = insets[0].lines[-2].get_data()  # the signal (last line: the points outside)
    outside = np.asarray(t)[np.abs(np.asarray(z)) >= 0.14]
    # recorded every 10 ms, the exit would be 3 samples; the inset has it at every step
    assert len(outside) >= 30
    assert outside.min() == pytest.approx(e.first_t, abs=1e-9) and outside.max() == pytest.approx(e.last_t, abs=1e-9)
    assert not plot.fig3(paper_run, inset=False).axes[2].child_axes
    assert all(not ax.child_axes for ax in plot.fig4(paper_run).axes)  # z2 never leaves its bound


def test_fig5_shows_commanded_tau_beside_sat_tau(short_run: usvdyn.Run) -> None:
    fig = plot.fig5(short_run)
    for i, ax in enumerate(fig.axes[:3]):
        ys = [np.asarray(line.get_ydata()) for line in ax.lines if len(line.get_ydata()) == len(short_run)]
        assert any(np.array_equal(y, short_run.tau[:, i]) for y in ys), "commanded tau drawn"
        assert any(np.array_equal(y, short_run.tau_sat[:, i]) for y in ys), "applied sat(tau) drawn"
    # the commanded surge force exceeds its limit at the start; the axis shows the peak
    peak = float(np.max(np.abs(short_run.tau[:, 0])))
    assert peak > 300.0 and fig.axes[0].get_ylim()[1] >= peak


def test_path_is_north_up_east_right(short_run: usvdyn.Run) -> None:
    fig = plot.path(short_run)
    ax = fig.axes[0]
    vessel = next(line for line in ax.lines if str(line.get_label()).startswith("vessel"))
    assert np.array_equal(vessel.get_xdata(), short_run.eta[:, 1])  # east to the right
    assert np.array_equal(vessel.get_ydata(), short_run.eta[:, 0])  # north up
    assert "east" in ax.get_xlabel() and "north" in ax.get_ylabel()
    assert "clockwise" in fig.get_supxlabel()


def test_hull_outline_points_along_the_heading() -> None:
    east_bound = plot.hull_outline(0.0, 0.0, math.pi / 2)  # psi = 90 deg: heading east
    bow = east_bound[np.argmax(east_bound[:, 0])]
    assert bow == pytest.approx([plot.HULL_LENGTH / 2, 0.0], abs=1e-12)
    north = plot.hull_outline(1.0, 2.0, 0.0)
    assert north[:, 1].max() == pytest.approx(1.0 + plot.HULL_LENGTH / 2)


@pytest.mark.parametrize(("fmt", "magic"), [("png", b"\x89PNG"), ("pdf", b"%PDF"), ("svg", b"<?xml")])
def test_save_all_writes_each_format(short_run: usvdyn.Run, tmp_path: Path, fmt: str, magic: bytes) -> None:
    files = plot.save_all(short_run, tmp_path, dpi=40, format=fmt)
    assert sorted(Path(f).name for f in files) == sorted(f"{n}.{fmt}" for n in plot.FIGURES)
    for f in files:
        assert Path(f).read_bytes()[:5].startswith(magic), f
    with pytest.raises(usvdyn.InvalidParameterError, match="format"):
        plot.save_all(short_run, tmp_path, format="jpeg")


def test_dpi_sets_the_raster_size(short_run: usvdyn.Run, tmp_path: Path) -> None:
    sizes = []
    for dpi in (30, 60):
        (tmp_path / str(dpi)).mkdir()
        plot.save_all(short_run, tmp_path / str(dpi), dpi=dpi)
        with Image.open(tmp_path / str(dpi) / "fig1.png") as im:
            sizes.append(im.size)
    small, large = sizes
    assert large[0] == pytest.approx(2 * small[0], abs=2) and large[1] == pytest.approx(2 * small[1], abs=2)


def test_animate_writes_a_gif_with_the_promised_frames(short_run: usvdyn.Run, tmp_path: Path) -> None:
    target = tmp_path / "run.gif"
    n = plot.animate(short_run, target, fps=10, speed=1.0)
    assert n == 31  # 3 s at 10 frames per simulated second, both ends included
    with Image.open(target) as im:
        assert im.format == "GIF" and im.n_frames == n
        im.seek(0)
        first = np.asarray(im.convert("RGB"), dtype=np.int16)
        im.seek(n - 1)
        last = np.asarray(im.convert("RGB"), dtype=np.int16)
    assert first.shape == last.shape and np.abs(first - last).sum() > 0  # the vessel moved
    assert [p.name for p in tmp_path.iterdir()] == ["run.gif"]  # no temporary file left


def test_animate_rejects_what_it_cannot_write(short_run: usvdyn.Run, tmp_path: Path) -> None:
    with pytest.raises(usvdyn.InvalidParameterError, match="gif"):
        plot.animate(short_run, tmp_path / "run.avi")
    (metrics_only,) = usvdyn.simulate_many([usvdyn.Scenario.paper(duration=1.0)], record="metrics")
    assert isinstance(metrics_only, usvdyn.Run)
    with pytest.raises(usvdyn.InvalidParameterError, match="record='metrics'"):
        plot.animate(metrics_only, tmp_path / "run.gif")
    with pytest.raises(usvdyn.InvalidParameterError, match="speed"):
        plot.animate(short_run, tmp_path / "run.gif", speed=0.0)
    assert not list(tmp_path.iterdir())


@pytest.mark.skipif(shutil.which("ffmpeg") is None, reason="ffmpeg is not installed")
def test_animate_writes_mp4_with_ffmpeg(short_run: usvdyn.Run, tmp_path: Path) -> None:
    plot.animate(short_run, tmp_path / "run.mp4", fps=5, speed=1.0)
    assert b"ftyp" in (tmp_path / "run.mp4").read_bytes()[:32]


def test_cli_set_format_dpi_and_animate(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "o"
    args = ["reproduce", "--out", str(out), "--duration", "2", "--format", "pdf", "--dpi", "60", "--animate"]
    args += ["--set", "controller.k2[0]=1.0", "--set", "controller.eps_delta_sign=corrected"]
    assert main(args) == 0
    assert sorted(p.name for p in out.iterdir()) == sorted(outputs("pdf", "gif"))
    s = usvdyn.Scenario.from_toml(out / "scenario.toml")
    assert s.controller.k2[0] == 1.0 and s.controller.eps_delta_sign == "corrected"  # type: ignore[union-attr]
    assert s.duration == 2.0
    direct = usvdyn.simulate(usvdyn.Scenario.paper(duration=2.0).with_values(
        {"controller.k2[0]": 1.0, "controller.eps_delta_sign": "corrected"}))  # fmt: skip
    summary = json.loads((out / "summary.json").read_text())
    assert summary["max_abs"]["z1"] == list(direct.metrics().max_abs_z1)
    with Image.open(out / "run.gif") as im:
        assert im.n_frames > 2
    assert "run.gif" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("flag", "message"),
    [
        ("controller.k2[0]", "expected PATH=VALUE"),
        ("controller.k9=1", "controller.k9"),
        ("controller.k2[7]=1", "out of range"),
        ("dt=-1", "dt"),
    ],
)
def test_cli_set_errors_name_the_field(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], flag: str, message: str
) -> None:
    assert main(["reproduce", "--out", str(tmp_path / "o"), "--set", flag]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_the_inset_of_a_user_law_uses_the_recorded_samples() -> None:
    # the scenario says BLF, but the run was of another law: re-simulating would draw the wrong one
    def hold(t: float, eta: np.ndarray, nu: np.ndarray, ref: object) -> list[float]:
        return [0.0, 0.0, 0.0]

    run = usvdyn.simulate(usvdyn.Scenario.paper(duration=1.0), controller=hold)
    assert plot._fine(run, 0.5) is run  # never re-simulated with the scenario's own law
    plot.fig3(run)  # and the figure still draws
