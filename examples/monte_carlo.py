"""Monte Carlo: the paper's law under many seeded random disturbances, with a histogram.

    python examples/monte_carlo.py --runs 200 --out mc

Runs ``--runs`` scenarios that differ only in the seed of a bounded Gauss-Markov force (|H| <= 10),
on Rust threads, keeps only metrics (no recordings), and writes ``mc/monte_carlo.csv`` (one row per
run, flat columns) and ``mc/monte_carlo.png`` (histograms of the heading error's peak and of the
second-half RMS of y). Prints the quantiles it plots.
"""

from __future__ import annotations

import argparse
import os

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

import usvdyn


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--out", default="mc")
    args = ap.parse_args()

    base = usvdyn.Scenario.paper(duration=args.duration)
    seeds = list(range(args.runs))
    scenarios = [
        base.with_values({"disturbance": {"kind": "gauss_markov", "seed": s, "h_m": 10.0,
                                          "sigma": [5.0, 5.0, 1.0], "t_corr": 2.0, "dt_knot": 0.05}})
        for s in seeds
    ]  # fmt: skip
    runs = usvdyn.simulate_many(scenarios, record="metrics")
    frame = usvdyn.to_frame(runs, params=[{"seed": s} for s in seeds])
    os.makedirs(args.out, exist_ok=True)
    frame.to_csv(os.path.join(args.out, "monte_carlo.csv"), index=False)

    ok = frame[frame["ok"]]
    fig = Figure(figsize=(9.0, 3.6), layout="constrained")
    left, right = fig.subplots(1, 2)
    peak = ok["max_abs_z1_2"].to_numpy()
    left.hist(peak, bins=20, color="tab:blue", alpha=0.8)
    left.axvline(base.controller.b1[2], color="tab:green", ls="--", label="bound $b_{13}$ = 0.14 rad")
    left.set_xlabel(r"max $|z_{13}|$ = max |z1[2]| (rad)")
    left.set_ylabel("runs")
    left.xaxis.set_major_locator(MaxNLocator(5))
    left.legend(fontsize=8, loc="upper left")
    rms = ok["rms_z1_second_half_1"].to_numpy()
    right.hist(rms, bins=20, color="tab:orange", alpha=0.8)
    right.set_xlabel(r"second-half RMS of $z_{12}$ = z1[1] (m)")
    right.xaxis.set_major_locator(MaxNLocator(5))
    fig.suptitle(f"{len(ok)} runs, |H| <= 10, {args.duration:g} s each ({len(frame) - len(ok)} failed)")
    fig.savefig(os.path.join(args.out, "monte_carlo.png"), dpi=110)

    q = np.quantile(peak, [0.05, 0.5, 0.95])
    print(f"{len(ok)}/{len(frame)} runs completed; "
          f"max|z1[2]| quantiles 5/50/95 %: {q[0]:.4f} {q[1]:.4f} {q[2]:.4f} rad")  # fmt: skip
    print(f"runs that left the heading bound: {int((ok['time_outside_z1_2'] > 0).sum())}")
    print(f"wrote {args.out}/monte_carlo.csv and {args.out}/monte_carlo.png")


if __name__ == "__main__":
    main()
