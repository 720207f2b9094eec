"""Speed of the open loop from Python (issue 10), side by side in one process.

    python benchmarks/open_loop.py            # about a minute on 2 cores
    python benchmarks/open_loop.py --quick    # smoke run
    python benchmarks/open_loop.py --json out.json

Rows:

- ``Plant.step``: one vessel, one RK4 step per Python call (the published CyberShip II model).
- ``PlantBatch.step``: n = 1024 vessels per call, 1 and 2 threads, in vessel-steps per second.
- vector env: ``usvdyn.gym.TrackingVectorEnv`` against gymnasium's ``SyncVectorEnv`` over
  ``TrackingEnv``, the same n and seeds (they agree step for step, see tests/test_gym.py).
- closed loop with a NumPy PD: ``simulate(scenario, controller=pd)`` over 40 s, beside the
  built-in PID (``simulate`` with ``PidController``) and a pure-NumPy loop (plant (4)-(5) from
  ``compare.py``'s NumPy port, the same PD, RK4 with the force held over each step).

- anchor (optional, ``--tud-rl PATH``): one step of TUD_RL's pure-Python CyberShip II
  (``tud_rl/envs/_envs/CybershipII.py``, its own first-order integrator) from a checkout of that
  project at PATH, loaded without the rest of the package (its plotting import is stubbed; needs
  scipy). Nothing of it is copied here.

Every figure is the best of a few repeats; the load average is printed.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np

import usvdyn

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from compare import Model, NumpyClosedLoop, rotation

KP = np.array([40.0, 40.0, 20.0])
KD = np.array([30.0, 30.0, 5.0])


def pd(t: float, eta: np.ndarray, nu: np.ndarray, ref: Any) -> np.ndarray:
    c, s = np.cos(eta[2]), np.sin(eta[2])
    jt = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    e = ref.pos - eta
    e[2] = (e[2] + np.pi) % (2 * np.pi) - np.pi
    return jt @ (KP * e) + KD * (ref.nu_d - nu)


def best(fn: Callable[[], Any], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def plant_step(steps: int, repeat: int) -> float:
    p = usvdyn.Plant(usvdyn.Scenario.paper(vessel=usvdyn.Vessel.skjetne2004()))
    tau = np.array([10.0, 0.0, 1.0])

    def go() -> None:
        p.reset(eta=[0.0, 0.0, 0.0], nu=[0.0, 0.0, 0.0])
        step = p.step
        for _ in range(steps):
            step(tau)

    return best(go, repeat) / steps


def batch_step(n: int, steps: int, threads: int, repeat: int) -> float:
    b = usvdyn.PlantBatch(n, usvdyn.Scenario.paper(vessel=usvdyn.Vessel.skjetne2004()), threads=threads)
    taus = np.random.default_rng(0).normal(scale=20.0, size=(n, 3))

    def go() -> None:
        b.reset(eta=[0.0, 0.0, 0.0], nu=[0.0, 0.0, 0.0])
        for _ in range(steps):
            b.step(taus)

    return best(go, repeat) / (steps * n)


def vector_env(n: int, steps: int, repeat: int) -> tuple[float, float]:
    import gymnasium

    from usvdyn.gym import TrackingEnv, TrackingVectorEnv

    sc = usvdyn.Scenario.paper(dt=0.05, duration=1e4, vessel=usvdyn.Vessel.skjetne2004())
    kw: dict[str, Any] = {"terminate_on_constraint": False, "control_dt": sc.dt}  # one RK4 step per action
    sync = gymnasium.vector.SyncVectorEnv([lambda: TrackingEnv(sc, **kw) for _ in range(n)])
    vec = TrackingVectorEnv(n, sc, **kw)
    a = np.zeros((n, 3), dtype=np.float32)

    def run(env: Any, k: int) -> Callable[[], None]:
        def go() -> None:
            env.reset(seed=0)
            for _ in range(k):
                env.step(a)

        return go

    t_sync = best(run(sync, max(1, steps // 20)), repeat) / max(1, steps // 20)
    t_vec = best(run(vec, steps), repeat) / steps
    return t_sync / n, t_vec / n


def numpy_pd_loop(sc: usvdyn.Scenario) -> None:
    """The PD on the plant, all in NumPy: RK4 with tau held over each step."""
    loop = NumpyClosedLoop(Model.from_scenario(dataclasses.replace(sc, disturbance=usvdyn.NoDisturbance())))
    ref = sc.reference
    tau_max = np.array(sc.saturation.tau_max)
    x = np.array([*sc.initial.eta, *sc.initial.nu])
    dt, n = sc.dt, round(sc.duration / sc.dt)

    def f(x: np.ndarray, tau_sat: np.ndarray) -> np.ndarray:
        eta, nu = x[:3], x[3:]
        nu_dot = loop.Minv @ (tau_sat - loop.coriolis(nu) @ nu - loop.damping(nu) @ nu)
        return np.concatenate([rotation(eta[2]) @ nu, nu_dot])

    class R:
        pass

    for i in range(n):
        t = i * dt
        s = ref.sample(t)
        r = R()
        r.pos, r.vel, r.acc = s.pos, s.vel, s.acc  # type: ignore[attr-defined]
        r.nu_d = rotation(s.pos[2]).T @ s.vel  # type: ignore[attr-defined]
        tau = np.clip(pd(t, x[:3], x[3:], r), -tau_max, tau_max)
        k1 = f(x, tau)
        k2 = f(x + dt / 2 * k1, tau)
        k3 = f(x + dt / 2 * k2, tau)
        k4 = f(x + dt * k3, tau)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def tud_rl_step(path: str, steps: int, repeat: int) -> float:
    """Seconds per ``_upd_dynamics()`` of TUD_RL's CyberShip II (a step of its RL environment)."""
    import importlib.util
    import types

    base = os.path.join(path, "tud_rl", "envs", "_envs")
    for name in ("tud_rl", "tud_rl.envs", "tud_rl.envs._envs"):
        sys.modules.setdefault(name, types.ModuleType(name))
    sys.modules.setdefault("mycolorpy", types.ModuleType("mycolorpy"))
    sys.modules["mycolorpy"].colorlist = types.SimpleNamespace(gen_color=lambda cmap, n: ["k"] * n)  # type: ignore[attr-defined]

    def load(mod: str, file: str) -> Any:
        spec = importlib.util.spec_from_file_location(mod, os.path.join(base, file))
        assert spec is not None and spec.loader is not None
        m = importlib.util.module_from_spec(spec)
        sys.modules[mod] = m
        spec.loader.exec_module(m)
        return m

    load("tud_rl.envs._envs.VesselFnc", "VesselFnc.py")
    cs2 = load("tud_rl.envs._envs.CybershipII", "CybershipII.py")
    ship = cs2.CyberShipII(0.0, 0.0, 0.0, 0.3, 0.0, 0.0, 0.01, 100.0, 100.0)
    ship.tau = np.array([10.0, 0.0, 1.0])

    def go() -> None:
        for _ in range(steps):
            ship._upd_dynamics()

    return best(go, repeat) / steps


def closed_loop(quick: bool, repeat: int) -> dict[str, float]:
    sc = usvdyn.Scenario.paper(vessel=usvdyn.Vessel.skjetne2004(), duration=4.0 if quick else 40.0)
    steps = round(sc.duration / sc.dt)
    pid = dataclasses.replace(sc, controller=usvdyn.PidController.tuned(5.0))
    out = {
        "python_pd": best(lambda: usvdyn.simulate(sc, controller=pd), repeat) / steps,
        "builtin_pid": best(lambda: usvdyn.simulate(pid), repeat) / steps,
    }
    short = dataclasses.replace(sc, duration=0.4 if quick else 4.0)
    out["numpy_pd_loop"] = best(lambda: numpy_pd_loop(short), 1) / round(short.duration / sc.dt)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json")
    ap.add_argument("--tud-rl", metavar="PATH", help="a checkout of TUD_RL, to time its CyberShip II step beside")
    args = ap.parse_args(argv)
    q = args.quick
    repeat = 1 if q else 5
    print(f"load average at start: {os.getloadavg()}")
    res: dict[str, Any] = {"plant_step_s": plant_step(2_000 if q else 200_000, repeat)}
    if args.tud_rl:
        res["tud_rl_cs2_step_s"] = tud_rl_step(args.tud_rl, 1_000 if q else 20_000, repeat)
    n = 1024
    for size in (n, 16 * n):
        for threads in (1, 2):
            k = f"batch_{size}_threads{threads}_s_per_vessel_step"
            res[k] = batch_step(size, (20 if q else 500) * n // size, threads, repeat)
    try:
        s, v = vector_env(64 if q else n, 20 if q else 400, 1 if q else 3)
        res["vector_env_sync_s_per_env_step"], res["vector_env_usvdyn_s_per_env_step"] = s, v
    except ImportError:
        print("gymnasium missing: vector env rows skipped (pip install '.[rl]')")
    res.update({f"closed_loop_{k}_s_per_step": v for k, v in closed_loop(q, 1 if q else 3).items()})
    print(f"load average at end: {os.getloadavg()}")
    print(f"Plant.step from Python:            {res['plant_step_s'] * 1e6:8.3f} us per call (RK4)")
    if "tud_rl_cs2_step_s" in res:
        a = res["tud_rl_cs2_step_s"]
        print(
            f"TUD_RL CyberShipII step (Euler):   {a * 1e6:8.3f} us per call ({a / res['plant_step_s']:.0f}x Plant.step)"
        )
    for size in (n, 16 * n):
        for threads in (1, 2):
            v = res[f"batch_{size}_threads{threads}_s_per_vessel_step"]
            print(f"PlantBatch n={size:5d}, {threads} thread(s): {1 / v / 1e6:8.2f} M vessel-steps/s")
        t1, t2 = (res[f"batch_{size}_threads{k}_s_per_vessel_step"] for k in (1, 2))
        print(f"  2 threads / 1 thread:             {t1 / t2:8.2f}x")
    if "vector_env_sync_s_per_env_step" in res:
        s, v = res["vector_env_sync_s_per_env_step"], res["vector_env_usvdyn_s_per_env_step"]
        print(f"SyncVectorEnv(TrackingEnv):        {s * 1e6:8.2f} us per env-step")
        print(f"TrackingVectorEnv:                 {v * 1e6:8.3f} us per env-step  ({s / v:.0f}x)")
    pdt, pidt, npt_ = (res[f"closed_loop_{k}_s_per_step"] for k in ("python_pd", "builtin_pid", "numpy_pd_loop"))
    print(f"simulate(controller=NumPy PD):     {1 / pdt:10.0f} steps/s")
    print(f"simulate(PidController), built-in: {1 / pidt:10.0f} steps/s ({pdt / pidt:.0f}x the Python law's speed)")
    print(f"pure-NumPy PD loop:                {1 / npt_:10.0f} steps/s ({npt_ / pdt:.1f}x the Python law's time)")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(res, fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
