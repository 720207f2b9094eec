"""A gain sweep to one DataFrame and a heat map.

    python examples/sweep_heatmap.py --n 6 --out sweep

Sweeps the surge gain ``controller.k2[0]`` against the sway gain ``controller.k1[1]`` (an ``n x n``
cartesian grid, log-spaced), keeps the metrics of each run in one frame (the swept parameters as
columns), writes ``sweep/sweep.csv`` and ``sweep/heatmap.png`` (second-half RMS of the sway error),
and prints the best cell.
"""

from __future__ import annotations

import argparse
import os

import numpy as np
from matplotlib.figure import Figure

import usvdyn


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=6)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--out", default="sweep")
    args = ap.parse_args()

    k2 = [float(x) for x in np.geomspace(0.1, 10.0, args.n)]
    k1 = [float(x) for x in np.geomspace(1.0, 30.0, args.n)]
    base = usvdyn.Scenario.paper(duration=args.duration)
    table = usvdyn.sweep(base, {"controller.k2[0]": k2, "controller.k1[1]": k1})
    frame = usvdyn.to_frame(table)
    os.makedirs(args.out, exist_ok=True)
    frame.to_csv(os.path.join(args.out, "sweep.csv"), index=False)

    grid = frame.pivot(index="controller.k1[1]", columns="controller.k2[0]", values="rms_z1_second_half_1")
    fig = Figure(figsize=(6.5, 5.0), layout="constrained")
    ax = fig.subplots()
    image = ax.imshow(np.log10(grid.to_numpy()), origin="lower", cmap="viridis", aspect="auto")
    ax.set_xticks(range(len(grid.columns)), [f"{v:.2g}" for v in grid.columns])
    ax.set_yticks(range(len(grid.index)), [f"{v:.2g}" for v in grid.index])
    ax.set_xlabel("controller.k2[0] (surge gain of K2)")
    ax.set_ylabel("controller.k1[1] (sway gain of K1)")
    fig.colorbar(image, ax=ax, label=r"log$_{10}$ second-half RMS of z1[1] (m)")
    ax.set_title(f"{len(frame)} runs, {args.duration:g} s each")
    fig.savefig(os.path.join(args.out, "heatmap.png"), dpi=110)

    best = frame.loc[frame["rms_z1_second_half_1"].idxmin()]
    print(f"{len(frame)} runs ({int((~frame['ok']).sum())} failed); lowest RMS of z1[1] = "
          f"{best['rms_z1_second_half_1']:.3g} m at k2[0] = {best['controller.k2[0]']:.3g}, "
          f"k1[1] = {best['controller.k1[1]']:.3g}")  # fmt: skip
    print(f"wrote {args.out}/sweep.csv and {args.out}/heatmap.png")


if __name__ == "__main__":
    main()
