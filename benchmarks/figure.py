"""ns per trajectory-step against batch size, with the speed anchors as reference lines.

    pip install matplotlib numba           # optional: without them the figure / numba line is skipped
    python benchmarks/figure.py [--anchors DIR] [--out benchmarks/speed.png] [--json PATH]

For batch sizes 1, 2, 4, ..., 64 of the paper scenario (40 s, metrics only), times
``usvdyn.simulate_many(batch, threads=T, record="metrics", lanes=P)`` for T = 1 and 2 and every
lane path P this CPU has (``"off"``: each run alone in the scalar driver; ``"baseline"``: 2 lanes
of SSE2; ``"avx2"``: 4 lanes; ``"avx512"``: 8 lanes; ``"auto"``: the default, which runs a lone
run alone and up to 4 runs in 4 lanes) and divides the wall time by
(runs x steps). The runs of a batch differ in their initial x (by 1 mm steps), so no two lanes
compute the same trajectory. The expert numba port and the C ports of ``../shared/anchors/speed``
run one trajectory at a time (their time per step does not depend on a batch size): they are
drawn as horizontal lines. Each point is the best of ``--repeats`` round-robin repeats.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import tempfile
import time
from typing import Any

import usvdyn

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import compare  # the anchors' loader and builder live there


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--anchors", default=compare.DEFAULT_ANCHORS, help="../shared/anchors/speed by default")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "speed.png"))
    ap.add_argument("--json", default=None)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--duration", type=float, default=40.0)
    args = ap.parse_args()

    sc = usvdyn.Scenario.paper(duration=args.duration)
    steps = round(args.duration / sc.dt)
    sizes = [1, 2, 4, 8, 16, 32, 64]
    paths = ["off", *usvdyn.cpu_paths(), "auto"]
    fns: dict[str, Any] = {}
    for path in paths:
        for threads in (1, 2):
            for n in sizes:
                batch = [
                    dataclasses.replace(
                        sc,
                        initial=dataclasses.replace(
                            sc.initial, eta=(sc.initial.eta[0] + 1e-3 * k, *sc.initial.eta[1:])
                        ),
                    )
                    for k in range(n)
                ]
                fns[f"{path} t{threads} n{n}"] = (
                    lambda b=batch, th=threads, p=path: usvdyn.simulate_many(
                        b, threads=th, record="metrics", progress=False, lanes=p
                    ),
                    n,
                )
    anchors_found = os.path.isfile(os.path.join(args.anchors, "paper_loop_numba.py"))
    c_exes: dict[str, str] = {}
    tmp = tempfile.TemporaryDirectory(prefix="usv-anchors-")
    if anchors_found:
        nb = compare.load_expert_numba(os.path.abspath(args.anchors))
        if nb is not None:
            nb.simulate(T=0.05)
            fns["expert numba"] = (lambda: nb.simulate(T=args.duration), 1)
        c_exes = compare.build_c_anchors(os.path.abspath(args.anchors), tmp.name)
    else:
        print(f"anchors not found at {args.anchors}: no numba / C lines")
    for fn, _ in fns.values():
        fn()  # warm-up
    best: dict[str, float] = {}
    for _ in range(args.repeats):
        for k, (fn, n) in fns.items():
            t0 = time.perf_counter()
            fn()
            dt = (time.perf_counter() - t0) / (n * steps)
            best[k] = min(best.get(k, float("inf")), dt)
        for k, exe in c_exes.items():
            dt = compare.run_c_anchor(exe, args.duration) / steps
            best[k] = min(best.get(k, float("inf")), dt)
    tmp.cleanup()
    ns = {k: 1e9 * v for k, v in best.items()}
    for k, v in ns.items():
        print(f"{k:<28} {v:8.0f} ns per trajectory-step")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(
                {"duration_s": args.duration, "sizes": sizes, "paths": paths, "ns_per_trajectory_step": ns},
                fh,
                indent=2,
            )
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib is not installed: no figure (pip install matplotlib)")
        return 0
    fig, ax = plt.subplots(figsize=(8.5, 4.8))
    names = {
        "off": "scalar driver",
        "baseline": "lanes: baseline (2)",
        "avx2": "lanes: AVX2 (4)",
        "avx512": "lanes: AVX-512 (8)",
        "auto": "default (lanes='auto')",
    }
    colors = {"off": "tab:blue", "baseline": "tab:green", "avx2": "tab:orange", "avx512": "tab:purple", "auto": "black"}
    for path in paths:
        for threads, style in ((1, "o-"), (2, "s--")):
            ax.plot(
                sizes,
                [ns[f"{path} t{threads} n{n}"] for n in sizes],
                style,
                color=colors[path],
                label=f"{names[path]}, {threads} thread(s)",
                ms=4,
            )
    for k, style in (("expert numba", "--"), *((c, ":") for c in c_exes)):
        if k in ns:
            ax.axhline(ns[k], linestyle=style, color="grey" if k != "expert numba" else "tab:red", lw=1)
            ax.text(
                sizes[-1] * 1.15,
                ns[k] * (1.04 if k == "expert numba" else 0.97),
                f"{k} ({ns[k]:.0f})",
                va="center",
                fontsize=7,
            )
    ax.set_xscale("log", base=2)
    ax.set_xlim(0.8, sizes[-1] * 8)
    ax.set_xlabel("batch size (runs of the paper scenario)")
    ax.set_ylabel("ns per trajectory-step (wall / (runs x steps))")
    ax.set_title(f"Paper scenario, {args.duration:g} s, metrics only; best of {args.repeats}")
    ax.set_yscale("log")
    ax.legend(fontsize=7, loc="upper right", ncol=2)
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"figure written to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
