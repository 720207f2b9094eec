"""The ``usvdyn`` command line.

``usvdyn reproduce --out DIR`` runs the paper's simulation section; ``usvdyn run FILE.toml --out
DIR`` runs any scenario file; ``usvdyn scenario paper`` prints a complete scenario file to start
from. Outputs are written under temporary names and renamed into place only when everything
succeeded; existing results are never overwritten without ``--force``.

Exit codes: 0 success, 1 the simulation failed (strict-mode constraint exit, non-finite state),
2 a usage or input error, 130 interrupted (Ctrl-C).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from collections.abc import Sequence

from .errors import ConstraintViolation, NumericalError, UsvError
from .run import Run
from .scenario import Scenario

FIGURES = ("fig1", "fig2", "fig3", "fig4", "fig5", "path")
DATA = ("run.npz", "run.csv", "run.columns.csv", "run.scenario.toml", "summary.json", "scenario.toml")


def outputs(fmt: str = "png", animate: str | None = None) -> tuple[str, ...]:
    """The files ``reproduce`` and ``run`` write, for a figure format and an animation format."""
    return (*(f"{f}.{fmt}" for f in FIGURES), *DATA, *((f"run.{animate}",) if animate else ()))


OUTPUTS = outputs()


class UsageError(Exception):
    """A mistake of the user's (printed as one line, exit code 2)."""


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="usvdyn",
        description="Simulate trajectory-tracking controllers of unmanned surface vessels (usv-dyn).",
    )
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    rep = sub.add_parser("reproduce", help="run the paper's simulation and write its figures and summary")
    rep.add_argument("--out", required=True, help="output directory (created if missing)")
    rep.add_argument("--duration", type=float, default=None, help="simulated time in s (default 40)")
    rep.add_argument("--dt", type=float, default=None, help="RK4 step in s (default 1e-3)")
    rep.add_argument("--force", action="store_true", help="overwrite existing results in --out")
    run = sub.add_parser("run", help="run a scenario file and write figures and summary")
    run.add_argument("scenario", help="scenario TOML file (see `usvdyn scenario paper`)")
    run.add_argument("--out", required=True, help="output directory (created if missing)")
    run.add_argument("--force", action="store_true", help="overwrite existing results in --out")
    for sp in (rep, run):
        sp.add_argument("--set", action="append", default=[], metavar="PATH=VALUE", dest="set_values",
                        help="set a scenario field by path, e.g. --set controller.k2[0]=1.0 (repeatable; "
                        "the value is read as TOML, a bare word as a string)")  # fmt: skip
        sp.add_argument("--format", choices=("png", "pdf", "svg"), default="png", help="figure format (default png)")
        sp.add_argument("--dpi", type=int, default=130, help="resolution of raster figures (default 130)")
        sp.add_argument("--animate", nargs="?", const="gif", choices=("gif", "mp4"), default=None,
                        help="also write run.gif (Pillow) or run.mp4 (ffmpeg) of the vessel on its path")  # fmt: skip
    cmp = sub.add_parser("compare", help="compare the BLF law with its baselines; write comparison.md/.csv and figures")
    cmp.add_argument("--out", required=True, help="output directory (created if missing)")
    cmp.add_argument("--seeds", type=int, default=10, help="random-disturbance seeds per case (default 10)")
    cmp.add_argument("--duration", type=float, default=40.0, help="simulated time in s (default 40)")
    cmp.add_argument("--threads", type=int, default=None, help="worker threads (default: one per core)")
    cmp.add_argument("--sea", action="store_true", help="add a sea-state case (current and JONSWAP waves)")
    cmp.add_argument("--force", action="store_true", help="overwrite an existing comparison in --out")
    sc = sub.add_parser("scenario", help="print a complete scenario file to start from")
    sc.add_argument("name", choices=["paper"], help="which built-in scenario")
    return p


COMPARE_OUTPUTS = ("comparison.md", "comparison.csv", "z1_overlay.png", "tau_overlay.png")


def _prepare_out(out: str, force: bool, outputs: Sequence[str] = OUTPUTS) -> None:
    if os.path.exists(out) and not os.path.isdir(out):
        raise UsageError(f"--out {out!r} exists and is not a directory")
    existing = [f for f in outputs if os.path.exists(os.path.join(out, f))]
    if existing and not force:
        raise UsageError(
            f"{out!r} already holds results ({', '.join(existing)}); refusing to overwrite them (use --force)"
        )
    parent = os.path.dirname(os.path.abspath(out))
    if not os.path.isdir(out) and not os.path.isdir(parent):
        raise UsageError(f"cannot create output directory {out!r}: its parent {parent!r} does not exist")
    if not os.access(out if os.path.isdir(out) else parent, os.W_OK):
        raise UsageError(f"output directory {out!r} is not writable")


def _make_out(out: str) -> None:
    """Create the output directory, only once there is something to write into it."""
    try:
        os.makedirs(out, exist_ok=True)
    except OSError as e:
        raise UsageError(f"cannot create output directory {out!r}: {e.strerror}") from None


def _write_outputs(run: Run, out: str, args: argparse.Namespace) -> None:
    """Write everything into a staging directory inside ``out``, then rename each file into place."""
    from . import plot

    _make_out(out)
    staging = tempfile.mkdtemp(prefix=".usvdyn-staging-", dir=out)
    try:
        plot.save_all(run, staging, dpi=args.dpi, format=args.format)
        if args.animate:
            plot.animate(run, os.path.join(staging, f"run.{args.animate}"))
        run.save(os.path.join(staging, "run.npz"))
        run.save(os.path.join(staging, "run.csv"))
        with open(os.path.join(staging, "scenario.toml"), "w", encoding="utf-8") as fh:
            fh.write(run.scenario.to_toml())
        with open(os.path.join(staging, "summary.json"), "w", encoding="utf-8") as fh:
            json.dump(run.summary(), fh, indent=2)
            fh.write("\n")
        # summary.json last: its presence means the set is complete.
        for name in sorted(outputs(args.format, args.animate), key=lambda n: n == "summary.json"):
            os.replace(os.path.join(staging, name), os.path.join(out, name))
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def fmt(xs: Sequence[float]) -> str:
    return "[" + ", ".join(f"{x:.3g}" for x in xs) + "]"


def _print_summary(run: Run, out: str, written: Sequence[str] = OUTPUTS) -> None:
    s = run.summary()
    print(f"usvdyn: scenario {s['scenario']!r}: {s['duration']:g} s at dt = {s['dt']:g} s "
          f"({run.steps} RK4 steps, {s['wall_time_s']:.3f} s wall)")  # fmt: skip
    if s["violations"]:
        for v in s["violations"]:
            print(
                f"  constraint {v['signal']} (bound {v['bound']:g}) left at t = {v['first_t']:.3f} s, "
                f"last outside at t = {v['last_t']:.3f} s, max |value| = {v['max_abs']:.4g}"
            )
    else:
        print("  no constraint left")
    print(f"  max |z1| = {fmt(s['max_abs']['z1'])}   max |z2| = {fmt(s['max_abs']['z2'])}")
    rms = s["rms_second_half"]
    print(f"  RMS over the second half: z1 = {fmt(rms['z1'])}   z2 = {fmt(rms['z2'])}")
    print(f"  saturation fraction = {fmt(s['saturation_fraction'])}   "
          f"kappa_hat = {s['kappa_hat_final']:.4g}, mu_hat = {s['mu_hat_final']:.4g}")  # fmt: skip
    print(f"  wrote {', '.join(written)} to {out}")


def _execute(args: argparse.Namespace) -> int:
    from ._sim import simulate

    if args.command == "scenario":
        sys.stdout.write(Scenario.paper().to_toml())
        return 0
    if args.command == "compare":
        return _compare(args)
    if args.command == "reproduce":
        changes = {}
        if args.duration is not None:
            changes["duration"] = args.duration
        if args.dt is not None:
            changes["dt"] = args.dt
        scenario = Scenario.paper(**changes)
    else:
        scenario = Scenario.from_toml(args.scenario)
    scenario = _apply_set(scenario, args.set_values)
    if args.dpi < 10 or args.dpi > 2400:
        raise UsageError(f"--dpi must lie in [10, 2400], got {args.dpi}")
    if args.animate == "mp4" and shutil.which("ffmpeg") is None:
        raise UsageError("--animate mp4 needs ffmpeg on the PATH (use --animate gif)")
    written = outputs(args.format, args.animate)
    _prepare_out(args.out, args.force, written)
    steps = round(scenario.duration / scenario.dt)
    print(f"usvdyn: running scenario {scenario.name!r} ({steps} RK4 steps)...", flush=True)
    run = simulate(scenario)
    _write_outputs(run, args.out, args)
    _print_summary(run, args.out, written)
    return 0


def _apply_set(scenario: Scenario, items: Sequence[str]) -> Scenario:
    """Apply ``--set PATH=VALUE`` options; the value is TOML (``1.0``, ``[1, 2, 3]``, ``"x"``), and a
    bare word that is not TOML (``strict``) is taken as a string."""
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover
        import tomli as tomllib

    values: dict[str, object] = {}
    for item in items:
        path, sep, text = item.partition("=")
        if not sep or not path.strip():
            raise UsageError(f"--set {item!r}: expected PATH=VALUE, e.g. --set controller.k2[0]=1.0")
        try:
            value = tomllib.loads(f"v = {text.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            value = text.strip()
        values[path.strip()] = value
    return scenario.with_values(values) if values else scenario


def _compare(args: argparse.Namespace) -> int:
    from . import comparison

    if args.seeds < 0:
        raise UsageError(f"--seeds must be >= 0, got {args.seeds}")
    Scenario.paper(duration=args.duration)  # validates --duration before any work
    _prepare_out(args.out, args.force, COMPARE_OUTPUTS)
    t0 = time.perf_counter()
    table = comparison.compare(seeds=args.seeds, duration=args.duration, threads=args.threads, sea=args.sea)
    _make_out(args.out)
    staging = tempfile.mkdtemp(prefix=".usvdyn-staging-", dir=args.out)
    try:
        comparison.write_report(table, staging, args.seeds, args.duration)
        for name in sorted(COMPARE_OUTPUTS, key=lambda n: n == "comparison.md"):
            os.replace(os.path.join(staging, name), os.path.join(args.out, name))
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    runs = sum(r["runs"] for r in table)
    print(f"usvdyn: compared {len(comparison.CONTROLLERS)} controllers on {len(table)} cases ({runs} runs) "
          f"in {time.perf_counter() - t0:.1f} s")  # fmt: skip
    for r in table:
        if r["disturbance"] == "none":
            print(
                f"  {r['controller']:34s} {r['vessel']:12s} max|z1|/b1 = "
                + fmt([r[f"max_z1_over_b1[{i}]"] for i in range(3)])
                + f"  time outside psi = {r['time_outside_z1[2]']:.3f} s"
                + (f"  FAILED {r['failed']}/{r['runs']}" if r["failed"] else "")
            )
    print(f"  wrote {', '.join(COMPARE_OUTPUTS)} to {args.out}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        return _execute(args)
    except KeyboardInterrupt:
        print("usvdyn: interrupted; no results were written", file=sys.stderr)
        return 130
    except (UsageError, UsvError) as e:
        code = 1 if isinstance(e, (NumericalError, ConstraintViolation)) else 2
        print(f"usvdyn: error: {e}", file=sys.stderr)
        return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
