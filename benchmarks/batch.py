"""Batch throughput, side by side in one process: the pure-Rust batch runner
(`usv_dyn::batch::run_batch`, timed inside Rust) against the Python call `usvdyn.simulate_many`,
on 1 and 2 threads, for 200 copies of the paper scenario (metrics only).

    python benchmarks/batch.py [--runs 200] [--repeats 5] [--json PATH]

Prints per-step times, the Python/Rust ratio per thread count and the 2-thread speed-up. Timings
alternate between the two implementations so that a change in machine load hits both alike.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

import usvdyn
from usvdyn import _core


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    scenario = usvdyn.Scenario.paper()
    spec = scenario._to_core()
    steps = args.runs * round(scenario.duration / scenario.dt)
    batch = [scenario] * args.runs
    print(f"machine: {os.cpu_count()} cores; {args.runs} paper runs x {steps // args.runs} steps, metrics only")
    times: dict[str, list[float]] = {}
    for _ in range(args.repeats):
        for threads in (1, 2):
            times.setdefault(f"rust_{threads}", []).append(_core._bench_rust_batch(spec, args.runs, threads))
            t0 = time.perf_counter()
            usvdyn.simulate_many(batch, threads=threads, record="metrics", progress=False)
            times.setdefault(f"python_{threads}", []).append(time.perf_counter() - t0)
    best = {k: min(v) for k, v in times.items()}
    print(f"{'implementation':28s} {'ns/step (best)':>15s} {'ns/step (median)':>17s} {'Msteps/s':>9s}")
    for k, v in times.items():
        print(
            f"{k:28s} {1e9 * min(v) / steps:15.1f} {1e9 * statistics.median(v) / steps:17.1f} "
            f"{steps / min(v) / 1e6:9.2f}"
        )
    for threads in (1, 2):
        print(f"python / rust, {threads} thread(s): {best[f'python_{threads}'] / best[f'rust_{threads}']:.3f}")
    print(f"speed-up 2 threads vs 1 (rust): {best['rust_1'] / best['rust_2']:.2f}")
    print(f"speed-up 2 threads vs 1 (python): {best['python_1'] / best['python_2']:.2f}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"steps": steps, "times": times}, fh, indent=2)


if __name__ == "__main__":
    main()
