"""An animation of the paper's run: the hull with its heading, the reference point and a trail.

    python examples/animation.py --duration 20 --out run.gif

Writes a GIF (Pillow) or, with a ``.mp4`` name and ffmpeg installed, an MP4; north is up and east
to the right. ``--speed`` is simulated seconds per second of animation.
"""

from __future__ import annotations

import argparse

import usvdyn
from usvdyn import plot


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--speed", type=float, default=4.0)
    ap.add_argument("--fps", type=int, default=15)
    ap.add_argument("--out", default="run.gif")
    args = ap.parse_args()

    run = usvdyn.simulate(usvdyn.Scenario.paper(duration=args.duration))
    frames = plot.animate(run, args.out, fps=args.fps, speed=args.speed)
    print(f"wrote {args.out}: {frames} frames, {frames / args.fps:.1f} s at {args.fps} fps")


if __name__ == "__main__":
    main()
