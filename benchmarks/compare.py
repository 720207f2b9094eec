"""Side-by-side speed comparison of the usv-dyn engine with plain-Python re-implementations.

Run from the repository root (with the package installed, e.g. in the dev venv)::

    python benchmarks/compare.py              # full run, a few minutes at most on 2 cores
    python benchmarks/compare.py --quick      # smoke run (used by tests/test_compare_quick.py)
    python benchmarks/compare.py --json out.json

The same closed loop -- plant (4)/(5), saturation (1), the adaptive BLF law (9), (10), (15), (16)
with the options of ``Scenario.paper()`` (ImplicitNominal algebraic loop solved by
Sherman-Morrison, exact or damped pseudo-inverse, guarded or strict barrier, printed or corrected
eps/delta sign, leakage), the closed-form reference psi_d = atan(f) -- is implemented here three
more times, independently of the engine's code:

1. ``numpy``: what an ordinary scientific Python user would write: numpy arrays of shape (3,),
   ``np.array`` matrices and ``@`` products, a classical RK4 loop in Python with the control law
   evaluated at every stage (like ``ControlTiming::Continuous``);
2. ``numba``: the same loop as an expert would write it with ``@njit`` (scalar code, preallocated
   buffers, no allocation inside the loop, ``fastmath=False`` so the results match to round-off);
3. ``scipy``: ``scipy.integrate.solve_ivp`` (adaptive RK45, optionally DOP853) on the NumPy
   right-hand side.

Before timing anything the script checks that every implementation reproduces the engine on runs
that stay inside the constraint set (the paper run itself leaves it on z1[2] at t = 0.059 s, where
the guard clamp engages and results become sensitive to round-off). It exits with status 1 if a
fixed-step implementation differs from the engine by more than 1e-8 (relative to each signal's
largest magnitude) or solve_ivp by more than 1e-3.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np

import usvdyn
from usvdyn import Initial, Saturation, Scenario, Vessel

FIXED_STEP_RTOL = 1e-8  # fail above this (fixed-step implementations vs the engine)
ADAPTIVE_GROSS_RTOL = 1e-3  # fail above this (solve_ivp vs the engine)
COMPARED = ("eta", "nu", "xc", "tau", "z1", "z2", "alpha")  # recorded signals compared with the engine
STATE_SIGNALS = ("eta", "nu", "xc")  # the ODE state (all that solve_ivp has)


# ===================================================================================== the model
@dataclasses.dataclass(frozen=True)
class Model:
    """Everything the re-implementations need, read from a :class:`usvdyn.Scenario`."""

    params: dict[str, float]
    k1: np.ndarray
    k2: np.ndarray
    b1: np.ndarray
    b2: np.ndarray
    gamma0: float
    beta0: float
    eps: float
    delta: float
    damped: bool
    rho: float
    guarded: bool
    margin: float
    sign: float  # -1: printed "- eps^2/2 - delta^2/2"; +1: corrected
    leakage: float
    tau_max: np.ndarray
    ax: float
    ay: float
    w: float
    x0: np.ndarray  # [x, y, psi, u, v, r, kappa_hat, mu_hat]
    t0: float
    dt: float
    steps: int
    record_every: int

    @classmethod
    def from_scenario(cls, sc: Scenario) -> Model:
        c = sc.controller
        unsupported = []
        if sc.vessel.coriolis != "skew_symmetric":
            unsupported.append(f"vessel.coriolis = {sc.vessel.coriolis!r}")
        if not isinstance(sc.reference, usvdyn.PaperReference):
            unsupported.append(f"reference = {type(sc.reference).__name__}")
        if not isinstance(sc.disturbance, usvdyn.NoDisturbance):
            unsupported.append(f"disturbance = {type(sc.disturbance).__name__}")
        if c.law != "blf":
            unsupported.append(f"controller.kind = {c.law!r}")
        if c.algebraic_loop != "implicit_nominal":
            unsupported.append(f"controller.algebraic_loop = {c.algebraic_loop!r}")
        if sc.timing != "continuous":
            unsupported.append(f"timing = {sc.timing!r}")
        if unsupported:
            raise SystemExit("compare.py re-implements only part of the engine; unsupported: " + ", ".join(unsupported))
        return cls(
            params=sc.vessel.params(),
            k1=np.array(c.k1),
            k2=np.array(c.k2),
            b1=np.array(c.b1),
            b2=np.array(c.b2),
            gamma0=c.gamma0,
            beta0=c.beta0,
            eps=c.eps,
            delta=c.delta,
            damped=c.pseudo_inverse == "damped",
            rho=c.rho,
            guarded=c.barrier == "guarded",
            margin=c.margin,
            sign=-1.0 if c.eps_delta_sign == "printed" else 1.0,
            leakage=c.leakage,
            tau_max=np.array(sc.saturation.tau_max),
            ax=sc.reference.ax,
            ay=sc.reference.ay,
            w=sc.reference.w,
            x0=np.array([*sc.initial.eta, *sc.initial.nu, c.kappa_hat0, c.mu_hat0]),
            t0=0.0,
            dt=sc.dt,
            steps=max(1, round(sc.duration / sc.dt)),
            record_every=sc.record_every,
        )

    def mass_matrix(self) -> np.ndarray:
        p = self.params
        return np.array(
            [
                [p["m"] - p["x_du"], 0.0, 0.0],
                [0.0, p["m"] - p["y_dv"], p["m"] * p["xg"] - p["y_dr"]],
                [0.0, p["m"] * p["xg"] - p["n_dv"], p["iz"] - p["n_dr"]],
            ]
        )

    def n_samples(self) -> int:
        n, k = self.steps, self.record_every
        return n // k + 1 + (1 if n % k else 0)


def empty_recording(n: int) -> dict[str, np.ndarray]:
    rec = {name: np.zeros((n, 3)) for name in ("eta", "nu", "tau", "z1", "z2", "alpha")}
    rec["t"] = np.zeros(n)
    rec["xc"] = np.zeros((n, 2))
    return rec


# ============================================================ 1. NumPy, as an ordinary user writes it
S_SKEW = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])


def rotation(psi: float) -> np.ndarray:
    c, s = np.cos(psi), np.sin(psi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class NumpyClosedLoop:
    """Plant + saturation + BLF controller with numpy (3,) vectors and 3x3 matrices."""

    def __init__(self, model: Model) -> None:
        self.model = model
        self.p = model.params
        self.M = model.mass_matrix()
        self.Minv = np.linalg.inv(self.M)

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """x_d, x_d', x_d'' of eq. (21). psi_d = atan(y_d'/x_d') is evaluated as atan(f) with the
        ratio simplified in closed form (y_d'/x_d' is 0/0 at t = pi), as the engine does."""
        ax, ay, w = self.model.ax, self.model.ay, self.model.w
        s1, c1 = np.sin(w * t), np.cos(w * t)
        s2, c2 = np.sin(2 * w * t), np.cos(2 * w * t)
        s4, c4 = np.sin(4 * w * t), np.cos(4 * w * t)
        c = 16 * ay / ax
        f = -c * s1 * c2
        fd = -c * w * (c1 * c2 - 2 * s1 * s2)
        fdd = c * w**2 * (5 * s1 * c2 + 4 * c1 * s2)
        g = 1 + f**2
        pos = np.array([ax * s1, ay * c4, np.arctan(f)])
        vel = np.array([ax * w * c1, -4 * ay * w * s4, fd / g])
        acc = np.array([-ax * w**2 * s1, -16 * ay * w**2 * c4, fdd / g - 2 * f * fd**2 / g**2])
        return pos, vel, acc

    def coriolis(self, nu: np.ndarray) -> np.ndarray:
        u, v, r = nu
        M = self.M
        a = M[1, 1] * v + M[1, 2] * r
        return np.array([[0.0, 0.0, -a], [0.0, 0.0, M[0, 0] * u], [a, -M[0, 0] * u, 0.0]])

    def damping(self, nu: np.ndarray) -> np.ndarray:
        p = self.p
        u, v, r = nu
        d11 = -p["x_u"] - p["x_uu"] * abs(u) - p["x_uuu"] * u**2
        d22 = -p["y_v"] - p["y_vv"] * abs(v) - p["y_rv"] * abs(r)
        d23 = -p["y_r"] - p["y_vr"] * abs(v) - p["y_rr"] * abs(r)
        d32 = -p["n_v"] - p["n_vv"] * abs(v) - p["n_rv"] * abs(r)
        d33 = -p["n_r"] - p["n_vr"] * abs(v) - p["n_rr"] * abs(r)
        return np.array([[d11, 0.0, 0.0], [0.0, d22, d23], [0.0, d32, d33]])

    def barrier_arg(self, z: np.ndarray, b: np.ndarray, name: str, t: float) -> tuple[np.ndarray, np.ndarray]:
        """The error the barrier terms are evaluated at (clamped in guarded mode) and which
        components are clamped."""
        m = self.model
        if m.guarded:
            lim = (1 - m.margin) * b
            clamped = np.abs(z) > lim
            return np.where(clamped, np.copysign(lim, z), z), clamped
        if np.any(np.isnan(z) | (np.abs(z) >= b)):
            raise RuntimeError(f"{name} left its bound at t = {t}: {z} vs {b}")
        return z, np.zeros(3, dtype=bool)

    def control(self, t: float, eta: np.ndarray, nu: np.ndarray, xc: np.ndarray) -> tuple[np.ndarray, ...]:
        m = self.model
        kh, mh = xc
        pos, vel, acc = self.reference(t)
        J = rotation(eta[2])
        r = nu[2]
        # Step 1: z1, virtual control alpha (9)-(10) and its time derivative.
        z1 = eta - pos
        z1_dot = J @ nu - vel
        z1c, clamped = self.barrier_arg(z1, m.b1, "z1", t)
        gap1 = m.b1**2 - z1c**2
        Q1 = gap1 * m.k1 * z1c
        Q1_dot = m.k1 * (m.b1**2 - 3 * z1c**2) * np.where(clamped, 0.0, z1_dot)
        w1 = z1c / gap1
        alpha = J.T @ (vel - Q1)
        alpha_dot = r * (S_SKEW.T @ alpha) + J.T @ (acc - Q1_dot)
        # Step 2: z2 and the control (15).
        z2 = nu - alpha
        z2c, _ = self.barrier_arg(z2, m.b2, "z2", t)
        w2 = z2c / (m.b2**2 - z2c**2)
        n2 = z2 @ z2
        if m.damped:
            p = z2 / (n2 + m.rho**2)
        else:
            p = z2 / n2 if n2 != 0.0 else np.zeros(3)
        e2, d2 = m.eps**2, m.delta**2
        adaptive_sum = n2 * (kh / (2 * e2) + mh / (2 * d2)) + m.sign * 3 * (e2 / 2 + d2 / 2)
        n_forces = self.coriolis(nu) @ nu + self.damping(nu) @ nu
        base = n_forces + self.M @ alpha_dot - J.T @ w1 - m.k2 * z2 - p * adaptive_sum
        # The acceleration a in (15) is the nominal-model one, a = M^-1 (tau - n): solve
        # (I + p q^T) tau = base + p (q.n + w2.alpha') with q = M^-T w2 (Sherman-Morrison).
        q = self.Minv.T @ w2
        rhs = base + p * (q @ n_forces + w2 @ alpha_dot)
        tau = rhs - p * (q @ rhs) / (1 + q @ p)
        # Adaptive laws (16).
        dxc = np.array([m.gamma0 * (n2 / (2 * e2) - m.leakage * kh), m.beta0 * (n2 / (2 * d2) - m.leakage * mh)])
        return tau, dxc, z1, z2, alpha

    def deriv(self, t: float, x: np.ndarray) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
        eta, nu, xc = x[:3], x[3:6], x[6:]
        tau, dxc, z1, z2, alpha = self.control(t, eta, nu, xc)
        tau_sat = np.clip(tau, -self.model.tau_max, self.model.tau_max)
        eta_dot = rotation(eta[2]) @ nu
        nu_dot = self.Minv @ (tau_sat - self.coriolis(nu) @ nu - self.damping(nu) @ nu)
        return np.concatenate([eta_dot, nu_dot, dxc]), (tau, z1, z2, alpha)

    def rhs(self, t: float, x: np.ndarray) -> np.ndarray:
        """f(t, x) for solve_ivp."""
        return self.deriv(t, x)[0]


def run_numpy(model: Model) -> dict[str, np.ndarray]:
    """Classical RK4 with the controller evaluated at every stage; records like the engine."""
    loop = NumpyClosedLoop(model)
    dt, n, k = model.dt, model.steps, model.record_every
    rec = empty_recording(model.n_samples())
    x = model.x0.copy()
    j = 0
    for i in range(n + 1):
        t = model.t0 + i * dt
        k1, (tau, z1, z2, alpha) = loop.deriv(t, x)
        if i % k == 0 or i == n:
            rec["t"][j] = t
            rec["eta"][j], rec["nu"][j], rec["xc"][j] = x[:3], x[3:6], x[6:]
            rec["tau"][j], rec["z1"][j], rec["z2"][j], rec["alpha"][j] = tau, z1, z2, alpha
            j += 1
        if i == n:
            break
        k2 = loop.deriv(t + dt / 2, x + dt / 2 * k1)[0]
        k3 = loop.deriv(t + dt / 2, x + dt / 2 * k2)[0]
        k4 = loop.deriv(t + dt, x + dt * k3)[0]
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return rec


# ============================================================== 2. numba, as an expert writes it
try:
    import numba

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - depends on the environment
    numba = None
    HAVE_NUMBA = False

# Layout of the flat parameter vector passed to the compiled code (module constants are
# compile-time constants for numba).
(P_M11, P_M22, P_M23, P_M32, P_M33) = range(5)
P_MINV = 5  # 9 entries, row-major
P_DAMP = 14  # x_u x_uu x_uuu y_v y_vv y_rv y_r y_vr y_rr n_v n_vv n_rv n_r n_vr n_rr
P_K1, P_K2, P_B1, P_B2 = 29, 32, 35, 38
P_GAMMA0, P_BETA0, P_EPS, P_DELTA = 41, 42, 43, 44
P_TAUMAX = 45
P_AX, P_AY, P_W = 48, 49, 50
P_DAMPED, P_RHO, P_GUARDED, P_MARGIN, P_SIGN, P_LEAK = 51, 52, 53, 54, 55, 56
P_LEN = 57
DAMPING_NAMES = (
    "x_u", "x_uu", "x_uuu", "y_v", "y_vv", "y_rv", "y_r", "y_vr", "y_rr",
    "n_v", "n_vv", "n_rv", "n_r", "n_vr", "n_rr",
)  # fmt: skip


def numba_params(model: Model) -> np.ndarray:
    P = np.zeros(P_LEN)
    M = model.mass_matrix()
    P[P_M11], P[P_M22], P[P_M23], P[P_M32], P[P_M33] = M[0, 0], M[1, 1], M[1, 2], M[2, 1], M[2, 2]
    P[P_MINV : P_MINV + 9] = np.linalg.inv(M).ravel()
    P[P_DAMP : P_DAMP + 15] = [model.params[k] for k in DAMPING_NAMES]
    P[P_K1 : P_K1 + 3], P[P_K2 : P_K2 + 3] = model.k1, model.k2
    P[P_B1 : P_B1 + 3], P[P_B2 : P_B2 + 3] = model.b1, model.b2
    P[P_GAMMA0], P[P_BETA0], P[P_EPS], P[P_DELTA] = model.gamma0, model.beta0, model.eps, model.delta
    P[P_TAUMAX : P_TAUMAX + 3] = model.tau_max
    P[P_AX], P[P_AY], P[P_W] = model.ax, model.ay, model.w
    P[P_DAMPED], P[P_RHO] = float(model.damped), model.rho
    P[P_GUARDED], P[P_MARGIN] = float(model.guarded), model.margin
    P[P_SIGN], P[P_LEAK] = model.sign, model.leakage
    return P


if HAVE_NUMBA:
    _jit = numba.njit(cache=False, fastmath=False, nogil=True, error_model="numpy")

    @_jit
    def _nb_clamp(z: float, b: float, guarded: bool, margin: float) -> tuple[float, bool]:
        if guarded:
            lim = (1.0 - margin) * b
            if abs(z) > lim:
                return math.copysign(lim, z), True
            return z, False
        if not abs(z) < b:  # also catches NaN
            raise ValueError("constraint violated (strict barrier mode)")
        return z, False

    @_jit
    def _nb_sat(x: float, lim: float) -> float:
        return min(max(x, -lim), lim)

    @_jit
    def _nb_deriv(t: float, x: np.ndarray, P: np.ndarray, dx: np.ndarray, out: np.ndarray) -> None:
        """dx = f(t, x); out = [tau, z1, z2, alpha] (12 values)."""
        eta0, eta1, psi, u, v, r, kh, mh = x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7]
        guarded = P[P_GUARDED] != 0.0
        margin = P[P_MARGIN]
        # Reference (21), psi_d = atan(f) in closed form.
        ax, ay, w = P[P_AX], P[P_AY], P[P_W]
        s1, c1 = math.sin(w * t), math.cos(w * t)
        s2, c2 = math.sin(2.0 * w * t), math.cos(2.0 * w * t)
        s4, c4 = math.sin(4.0 * w * t), math.cos(4.0 * w * t)
        cc = 16.0 * ay / ax
        f = -cc * s1 * c2
        fd = -cc * w * (c1 * c2 - 2.0 * s1 * s2)
        fdd = cc * w * w * (5.0 * s1 * c2 + 4.0 * c1 * s2)
        g = 1.0 + f * f
        xd0, xd1, xd2 = ax * s1, ay * c4, math.atan(f)
        vd0, vd1, vd2 = ax * w * c1, -4.0 * ay * w * s4, fd / g
        ad0, ad1, ad2 = -ax * w * w * s1, -16.0 * ay * w * w * c4, fdd / g - 2.0 * f * fd * fd / (g * g)
        # J(psi) nu.
        sp, cp = math.sin(psi), math.cos(psi)
        jn0 = cp * u - sp * v
        jn1 = sp * u + cp * v
        jn2 = r
        # Step 1.
        z10, z11, z12 = eta0 - xd0, eta1 - xd1, psi - xd2
        zd0, zd1, zd2 = jn0 - vd0, jn1 - vd1, jn2 - vd2
        zc0, cl0 = _nb_clamp(z10, P[P_B1], guarded, margin)
        zc1, cl1 = _nb_clamp(z11, P[P_B1 + 1], guarded, margin)
        zc2, cl2 = _nb_clamp(z12, P[P_B1 + 2], guarded, margin)
        if cl0:
            zd0 = 0.0
        if cl1:
            zd1 = 0.0
        if cl2:
            zd2 = 0.0
        k10, k11, k12 = P[P_K1], P[P_K1 + 1], P[P_K1 + 2]
        bb0, bb1, bb2 = P[P_B1] * P[P_B1], P[P_B1 + 1] * P[P_B1 + 1], P[P_B1 + 2] * P[P_B1 + 2]
        gap0, gap1, gap2 = bb0 - zc0 * zc0, bb1 - zc1 * zc1, bb2 - zc2 * zc2
        q10, q11, q12 = gap0 * k10 * zc0, gap1 * k11 * zc1, gap2 * k12 * zc2
        qd0 = k10 * (bb0 - 3.0 * zc0 * zc0) * zd0
        qd1 = k11 * (bb1 - 3.0 * zc1 * zc1) * zd1
        qd2 = k12 * (bb2 - 3.0 * zc2 * zc2) * zd2
        w10, w11, w12 = zc0 / gap0, zc1 / gap1, zc2 / gap2
        # alpha = J^T (x_d' - Q1); alpha' = r S^T alpha + J^T (x_d'' - Q1').
        vr0, vr1, vr2 = vd0 - q10, vd1 - q11, vd2 - q12
        al0 = cp * vr0 + sp * vr1
        al1 = -sp * vr0 + cp * vr1
        al2 = vr2
        ar0, ar1, ar2 = ad0 - qd0, ad1 - qd1, ad2 - qd2
        ald0 = r * al1 + cp * ar0 + sp * ar1
        ald1 = -r * al0 - sp * ar0 + cp * ar1
        ald2 = ar2
        # Step 2.
        z20, z21, z22 = u - al0, v - al1, r - al2
        y0, _ = _nb_clamp(z20, P[P_B2], guarded, margin)
        y1, _ = _nb_clamp(z21, P[P_B2 + 1], guarded, margin)
        y2, _ = _nb_clamp(z22, P[P_B2 + 2], guarded, margin)
        w20 = y0 / (P[P_B2] * P[P_B2] - y0 * y0)
        w21 = y1 / (P[P_B2 + 1] * P[P_B2 + 1] - y1 * y1)
        w22 = y2 / (P[P_B2 + 2] * P[P_B2 + 2] - y2 * y2)
        n2 = z20 * z20 + z21 * z21 + z22 * z22
        if P[P_DAMPED] != 0.0:
            den = n2 + P[P_RHO] * P[P_RHO]
            p0, p1, p2 = z20 / den, z21 / den, z22 / den
        elif n2 == 0.0:
            p0, p1, p2 = 0.0, 0.0, 0.0
        else:
            p0, p1, p2 = z20 / n2, z21 / n2, z22 / n2
        e2, d2 = P[P_EPS] * P[P_EPS], P[P_DELTA] * P[P_DELTA]
        asum = n2 * (kh / (2.0 * e2) + mh / (2.0 * d2)) + P[P_SIGN] * 3.0 * (0.5 * e2 + 0.5 * d2)
        # n(nu) = C nu + D nu.
        m11, m22, m23, m32, m33 = P[P_M11], P[P_M22], P[P_M23], P[P_M32], P[P_M33]
        au, av, arr = abs(u), abs(v), abs(r)
        dp = P_DAMP
        d11 = -P[dp] - P[dp + 1] * au - P[dp + 2] * u * u
        d22 = -P[dp + 3] - P[dp + 4] * av - P[dp + 5] * arr
        d23 = -P[dp + 6] - P[dp + 7] * av - P[dp + 8] * arr
        d32 = -P[dp + 9] - P[dp + 10] * av - P[dp + 11] * arr
        d33 = -P[dp + 12] - P[dp + 13] * av - P[dp + 14] * arr
        a = m22 * v + m23 * r
        nf0 = -a * r + d11 * u
        nf1 = m11 * u * r + d22 * v + d23 * r
        nf2 = a * u - m11 * u * v + d32 * v + d33 * r
        # base = n + M alpha' - J^T w1 - K2 z2 - p * asum.
        jw0 = cp * w10 + sp * w11
        jw1 = -sp * w10 + cp * w11
        jw2 = w12
        b0 = nf0 + m11 * ald0 - jw0 - P[P_K2] * z20 - p0 * asum
        b1 = nf1 + m22 * ald1 + m23 * ald2 - jw1 - P[P_K2 + 1] * z21 - p1 * asum
        b2 = nf2 + m32 * ald1 + m33 * ald2 - jw2 - P[P_K2 + 2] * z22 - p2 * asum
        # Sherman-Morrison: q = M^-T w2, tau = rhs - p (q.rhs) / (1 + q.p).
        mi = P_MINV
        q0 = P[mi + 0] * w20 + P[mi + 3] * w21 + P[mi + 6] * w22
        q1 = P[mi + 1] * w20 + P[mi + 4] * w21 + P[mi + 7] * w22
        q2 = P[mi + 2] * w20 + P[mi + 5] * w21 + P[mi + 8] * w22
        sc = q0 * nf0 + q1 * nf1 + q2 * nf2 + w20 * ald0 + w21 * ald1 + w22 * ald2
        r0, r1, r2 = b0 + p0 * sc, b1 + p1 * sc, b2 + p2 * sc
        fac = (q0 * r0 + q1 * r1 + q2 * r2) / (1.0 + q0 * p0 + q1 * p1 + q2 * p2)
        tau0, tau1, tau2 = r0 - p0 * fac, r1 - p1 * fac, r2 - p2 * fac
        # Plant.
        e0 = _nb_sat(tau0, P[P_TAUMAX]) - nf0
        e1 = _nb_sat(tau1, P[P_TAUMAX + 1]) - nf1
        e2_ = _nb_sat(tau2, P[P_TAUMAX + 2]) - nf2
        dx[0] = jn0
        dx[1] = jn1
        dx[2] = jn2
        dx[3] = P[mi + 0] * e0 + P[mi + 1] * e1 + P[mi + 2] * e2_
        dx[4] = P[mi + 3] * e0 + P[mi + 4] * e1 + P[mi + 5] * e2_
        dx[5] = P[mi + 6] * e0 + P[mi + 7] * e1 + P[mi + 8] * e2_
        leak = P[P_LEAK]
        dx[6] = P[P_GAMMA0] * (n2 / (2.0 * e2) - leak * kh)
        dx[7] = P[P_BETA0] * (n2 / (2.0 * d2) - leak * mh)
        out[0], out[1], out[2] = tau0, tau1, tau2
        out[3], out[4], out[5] = z10, z11, z12
        out[6], out[7], out[8] = z20, z21, z22
        out[9], out[10], out[11] = al0, al1, al2

    @_jit
    def _nb_run(
        P: np.ndarray, x0: np.ndarray, t0: float, dt: float, n: int, k: int, rec_t: np.ndarray, rec: np.ndarray
    ) -> int:
        """RK4, controller at every stage; rec[j] = [x (8), tau, z1, z2, alpha (12)]."""
        x = x0.copy()
        k1 = np.empty(8)
        k2 = np.empty(8)
        k3 = np.empty(8)
        k4 = np.empty(8)
        tmp = np.empty(8)
        out = np.empty(12)
        scratch = np.empty(12)
        h2 = 0.5 * dt
        h6 = dt / 6.0
        j = 0
        for step in range(n + 1):
            t = t0 + step * dt
            _nb_deriv(t, x, P, k1, out)
            if step % k == 0 or step == n:
                rec_t[j] = t
                for i in range(8):
                    rec[j, i] = x[i]
                for i in range(12):
                    rec[j, 8 + i] = out[i]
                j += 1
            if step == n:
                break
            for i in range(8):
                tmp[i] = x[i] + h2 * k1[i]
            _nb_deriv(t + h2, tmp, P, k2, scratch)
            for i in range(8):
                tmp[i] = x[i] + h2 * k2[i]
            _nb_deriv(t + h2, tmp, P, k3, scratch)
            for i in range(8):
                tmp[i] = x[i] + dt * k3[i]
            _nb_deriv(t + dt, tmp, P, k4, scratch)
            for i in range(8):
                x[i] += h6 * k1[i]
                x[i] += 2.0 * h6 * k2[i]
                x[i] += 2.0 * h6 * k3[i]
                x[i] += h6 * k4[i]
        return j


def run_numba(model: Model) -> dict[str, np.ndarray]:
    n_rec = model.n_samples()
    rec_t = np.zeros(n_rec)
    raw = np.zeros((n_rec, 20))
    got = _nb_run(numba_params(model), model.x0, model.t0, model.dt, model.steps, model.record_every, rec_t, raw)
    assert got == n_rec, (got, n_rec)
    return {
        "t": rec_t,
        "eta": raw[:, 0:3],
        "nu": raw[:, 3:6],
        "xc": raw[:, 6:8],
        "tau": raw[:, 8:11],
        "z1": raw[:, 11:14],
        "z2": raw[:, 14:17],
        "alpha": raw[:, 17:20],
    }


def compile_numba() -> float:
    """Compile the numba code (one tiny run); return the compile time in seconds."""
    t0 = time.perf_counter()
    run_numba(Model.from_scenario(Scenario.paper(duration=2e-3)))
    return time.perf_counter() - t0


# ================================================================================ 3. solve_ivp
try:
    import scipy
    from scipy.integrate import solve_ivp

    HAVE_SCIPY = True
except ImportError:  # pragma: no cover - depends on the environment
    scipy = None
    solve_ivp = None
    HAVE_SCIPY = False


class TooManyEvaluations(Exception):
    pass


def run_solve_ivp(model: Model, method: str, rtol: float, atol: float, max_nfev: int | None = None) -> dict[str, Any]:
    """solve_ivp on the NumPy right-hand side, output at the engine's recording times. Stops
    (``finished = False``) after ``max_nfev`` right-hand-side evaluations."""
    loop = NumpyClosedLoop(model)
    nfev = 0
    t_reached = model.t0

    def fun(t: float, x: np.ndarray) -> np.ndarray:
        nonlocal nfev, t_reached
        nfev += 1
        if max_nfev is not None and nfev > max_nfev:
            raise TooManyEvaluations
        t_reached = max(t_reached, t)
        return loop.rhs(t, x)

    t_end = model.t0 + model.steps * model.dt
    idx = list(range(0, model.steps + 1, model.record_every))
    if idx[-1] != model.steps:
        idx.append(model.steps)
    t_eval = model.t0 + np.array(idx) * model.dt
    t_eval[-1] = min(t_eval[-1], t_end)
    wall0 = time.perf_counter()
    try:
        sol = solve_ivp(fun, (model.t0, t_end), model.x0, method=method, rtol=rtol, atol=atol, t_eval=t_eval)
    except TooManyEvaluations:
        return {"finished": False, "nfev": nfev, "t_reached": t_reached, "wall": time.perf_counter() - wall0}
    wall = time.perf_counter() - wall0
    if not sol.success:
        return {"finished": False, "nfev": nfev, "t_reached": t_reached, "wall": wall, "message": sol.message}
    y = sol.y.T
    return {
        "finished": True,
        "nfev": nfev,
        "nfev_solver": int(sol.nfev),
        "t_reached": t_end,
        "wall": wall,
        "rec": {"t": sol.t, "eta": y[:, 0:3], "nu": y[:, 3:6], "xc": y[:, 6:8]},
    }


# ================================================================================== comparison
def engine_recording(run: usvdyn.Run) -> dict[str, np.ndarray]:
    return {
        "t": run.t,
        "eta": run.eta,
        "nu": run.nu,
        "xc": np.column_stack([run.kappa_hat, run.mu_hat]),
        "tau": run.tau,
        "z1": run.z1,
        "z2": run.z2,
        "alpha": run.alpha,
    }


def differences(rec: dict[str, np.ndarray], ref: dict[str, np.ndarray], names: tuple[str, ...]) -> dict[str, Any]:
    """Max |a - b| per signal over the whole recording and at the final sample, absolute and
    relative to the signal's largest magnitude in the engine's recording."""
    if rec["t"].shape != ref["t"].shape or np.max(np.abs(rec["t"] - ref["t"])) > 1e-12:
        raise SystemExit("recording time grids differ between an implementation and the engine")
    per: dict[str, dict[str, float]] = {}
    for name in names:
        a, b = rec[name], ref[name]
        scale = max(float(np.max(np.abs(b))), 1e-300)
        d = np.abs(a - b)
        per[name] = {
            "abs": float(np.max(d)),
            "rel": float(np.max(d)) / scale,
            "final_abs": float(np.max(d[-1])),
            "final_rel": float(np.max(d[-1])) / scale,
        }
    worst = max(per, key=lambda n: per[n]["rel"])
    return {
        "per_signal": per,
        "max_abs": max(v["abs"] for v in per.values()),
        "max_rel": per[worst]["rel"],
        "worst_signal": worst,
        "final_max_abs": max(v["final_abs"] for v in per.values()),
        "final_max_rel": max(v["final_rel"] for v in per.values()),
    }


def smooth_scenario(duration: float) -> Scenario:
    """A run that stays well inside the constraint set: the published CyberShip II model, started
    on the reference (eta(0) = x_d(0) + small offset, nu(0) = nu_d(0)), no saturation, damped
    pseudo-inverse (rho = 1); otherwise Scenario.paper()."""
    probe = usvdyn.simulate(Scenario.paper(duration=0.01))
    eta0 = probe.eta_d[0] + np.array([0.02, 0.01, 0.005])
    nu0 = probe.nu_d[0]
    base = Scenario.paper()
    return dataclasses.replace(
        base,
        name="smooth",
        duration=duration,
        vessel=Vessel.skjetne2004(),
        initial=Initial(eta=tuple(float(v) for v in eta0), nu=tuple(float(v) for v in nu0)),
        saturation=Saturation(tau_max=(math.inf, math.inf, math.inf)),
        controller=dataclasses.replace(base.controller, pseudo_inverse="damped", rho=1.0),
    )


def inside_constraints(sc: Scenario, run: usvdyn.Run) -> tuple[bool, str]:
    """No violation and, in guarded mode, the guard clamp never engaged at a step start."""
    c = sc.controller
    frac = (1.0 - c.margin) if c.barrier == "guarded" else 1.0
    m = run.metrics()
    head1 = min(frac * b - z for b, z in zip(c.b1, m.max_abs_z1, strict=True))
    head2 = min(frac * b - z for b, z in zip(c.b2, m.max_abs_z2, strict=True))
    ok = run.violations == () and head1 > 0 and head2 > 0
    return ok, f"violations={[e.signal for e in run.violations]}, headroom to the guard: z1 {head1:.3g}, z2 {head2:.3g}"


def agreement(quick: bool, have_numba: bool, have_scipy: bool) -> tuple[bool, dict[str, Any]]:
    print("== Agreement with the engine (runs that stay inside the constraint set)")
    ok = True
    results: dict[str, Any] = {}
    checks = [
        (
            "smooth",
            smooth_scenario(1.0 if quick else 5.0),
            "skjetne2004 vessel, eta0 = x_d(0) + [0.02, 0.01, 0.005], nu0 = nu_d(0), no saturation, damped p (rho 1)",
        ),
        (
            "paper_prefix",
            Scenario.paper(duration=0.05),
            "Scenario.paper() for its first 0.05 s (before the guard clamps at 0.059 s; surge saturated)",
        ),
    ]
    for name, sc, what in checks:
        model = Model.from_scenario(sc)
        run = usvdyn.simulate(sc)
        ref = engine_recording(run)
        inside, why = inside_constraints(sc, run)
        print(f"-- {name}: {what}; {sc.duration:g} s, {model.steps} RK4 steps, {len(run)} recorded samples")
        print(f"   stays inside: {inside} ({why})")
        if not inside:
            print("   FAIL: the agreement scenario must stay inside the constraint set")
            ok = False
        entry: dict[str, Any] = {"scenario": name, "duration": sc.duration, "steps": model.steps, "inside": inside}
        impls: list[tuple[str, Callable[[Model], dict[str, np.ndarray]]]] = [("numpy", run_numpy)]
        if have_numba:
            impls.append(("numba", run_numba))
        for impl, fn in impls:
            d = differences(fn(model), ref, COMPARED)
            passed = d["max_rel"] <= FIXED_STEP_RTOL
            ok &= passed
            entry[impl] = d
            print(
                f"   AGREEMENT {impl:<6} vs engine ({name}): max |diff| = {d['max_abs']:.3e}, "
                f"max rel = {d['max_rel']:.3e} ({d['worst_signal']}), final state rel = {d['final_max_rel']:.3e}"
                f"  [{'ok' if passed else 'FAIL'}: limit {FIXED_STEP_RTOL:g}]"
            )
        if have_scipy and name == "smooth":
            for method, rtol, atol in (("RK45", 1e-8, 1e-10), ("DOP853", 1e-10, 1e-12)):
                s = run_solve_ivp(model, method, rtol, atol)
                key = f"solve_ivp_{method}"
                if not s["finished"]:
                    print(f"   AGREEMENT {key} vs engine ({name}): did not finish ({s.get('message')})  [FAIL]")
                    ok = False
                    continue
                d = differences(s["rec"], ref, STATE_SIGNALS)
                d.update(nfev=s["nfev"], rtol=rtol, atol=atol)
                passed = d["max_rel"] <= ADAPTIVE_GROSS_RTOL
                ok &= passed
                entry[key] = d
                print(
                    f"   AGREEMENT {key} (rtol {rtol:g}, atol {atol:g}) vs engine RK4 ({name}, states only): "
                    f"max |diff| = {d['max_abs']:.3e}, max rel = {d['max_rel']:.3e} ({d['worst_signal']}), "
                    f"{s['nfev']} RHS evaluations  [{'ok' if passed else 'FAIL'}: informative, gross limit "
                    f"{ADAPTIVE_GROSS_RTOL:g}]"
                )
        results[name] = entry
    return ok, results


def paper_sensitivity(have_numba: bool, engine_paper: usvdyn.Run) -> dict[str, Any]:
    """Informative: runs through the guard clamp (z1[2] outside its bound for 0.059 s <= t <= 0.09 s)."""
    out: dict[str, Any] = {}
    sc = Scenario.paper(duration=0.2)
    d = differences(run_numpy(Model.from_scenario(sc)), engine_recording(usvdyn.simulate(sc)), COMPARED)
    out["numpy_paper_first_0.2s"] = d
    print(
        f"-- informative: paper run, first 0.2 s (through the guard clamp), numpy vs engine: "
        f"max |diff| = {d['max_abs']:.3e}, max rel = {d['max_rel']:.3e} ({d['worst_signal']})  [not checked]"
    )
    if have_numba:
        d = differences(run_numba(Model.from_scenario(Scenario.paper())), engine_recording(engine_paper), COMPARED)
        out["numba_paper_full"] = d
        print(
            f"-- informative: full paper run (40 s, through the guard clamp), numba vs engine: "
            f"max |diff| = {d['max_abs']:.3e}, max rel = {d['max_rel']:.3e} ({d['worst_signal']}), "
            f"final state rel = {d['final_max_rel']:.3e}  [not checked]"
        )
    return out


# ===================================================================================== timing
def timed(fn: Callable[[], Any], repeat: int) -> list[float]:
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def summarize(name: str, what: str, times: list[float], steps: int) -> dict[str, Any]:
    best, med = min(times), statistics.median(times)
    return {
        "implementation": name,
        "what": what,
        "steps_timed": steps,
        "repeats": len(times),
        "times_s": times,
        "best_s": best,
        "median_s": med,
        "us_per_step_best": 1e6 * best / steps,
        "us_per_step_median": 1e6 * med / steps,
        "steps_per_s_best": steps / best,
        "steps_per_s_median": steps / med,
    }


def interleaved(fns: dict[str, Callable[[], Any]], repeat: int) -> dict[str, list[float]]:
    """Time each function ``repeat`` times, round-robin, so that a change of machine load during
    the run affects every implementation alike."""
    out: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(repeat):
        for k, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            out[k].append(time.perf_counter() - t0)
    return out


def benchmarks(
    quick: bool, have_numba: bool, have_scipy: bool, numba_compile_s: float | None, engine_paper: usvdyn.Run
) -> list[dict[str, Any]]:
    sc = Scenario.paper()
    model = Model.from_scenario(sc)
    n = model.steps
    rows: list[dict[str, Any]] = []
    print(f"\n== Timing: Scenario.paper(), {sc.duration:g} s at dt = {sc.dt:g} ({n} RK4 steps, record_every = 10)")

    # The compiled implementations, interleaved.
    n_batch = 2 if quick else 10
    batch = [sc] * n_batch
    fast: dict[str, Callable[[], Any]] = {
        "simulate": lambda: usvdyn.simulate(sc),
        "simulate_many": lambda: usvdyn.simulate_many(batch, threads=1, record="metrics", progress=False),
    }
    # The SIMD lanes across runs: a batch of 16 different runs (initial x 1 mm apart) per path.
    n_lanes = 16
    lane_batch = [
        dataclasses.replace(
            sc, initial=dataclasses.replace(sc.initial, eta=(sc.initial.eta[0] + 1e-3 * k, *sc.initial.eta[1:]))
        )
        for k in range(n_lanes)
    ]
    lane_paths = ["off", *usvdyn.cpu_paths()]
    for p in lane_paths:
        fast[f"lanes {p}"] = lambda p=p: usvdyn.simulate_many(
            lane_batch, threads=1, record="metrics", progress=False, lanes=p
        )
    if have_numba:
        fast["numba"] = lambda: run_numba(model)
    for fn in fast.values():  # warm-up
        fn()
    times = interleaved(fast, 2 if quick else 15)
    rows.append(summarize("engine simulate", "usvdyn.simulate(paper), recorded", times["simulate"], n))
    rows.append(
        summarize(
            "engine simulate_many",
            f"simulate_many([paper]*{n_batch}, threads=1, record='metrics')",
            times["simulate_many"],
            n * n_batch,
        )
    )
    for p in lane_paths:
        rows.append(
            summarize(
                f"engine lanes={p}",
                f"simulate_many({n_lanes} runs, threads=1, record='metrics', lanes={p!r})",
                times[f"lanes {p}"],
                n * n_lanes,
            )
        )
    if have_numba:
        rows.append(summarize("numba @njit", "RK4 + law, scalar code, recorded", times["numba"], n))
        rows[-1]["compile_s"] = numba_compile_s

    np_dur = 0.2 if quick else 4.0
    np_model = Model.from_scenario(Scenario.paper(duration=np_dur))
    t_np = timed(lambda: run_numpy(np_model), 1 if quick else 5)
    rows.append(
        summarize(
            "numpy (pure Python loop)",
            f"first {np_dur:g} s of the paper run ({np_model.steps} steps), per step",
            t_np,
            np_model.steps,
        )
    )

    if have_scipy:
        ivp_sc = Scenario.paper(duration=0.2) if quick else sc
        ivp_model = Model.from_scenario(ivp_sc)
        ref = engine_recording(engine_paper if not quick else usvdyn.simulate(ivp_sc))
        max_nfev = 20_000 if quick else 1_000_000
        for method, rtol, atol in (("RK45", 1e-8, 1e-10), ("DOP853", 1e-8, 1e-10)):
            walls = []
            for _ in range(1 if quick else 2):
                s = run_solve_ivp(ivp_model, method, rtol, atol, max_nfev=max_nfev)
                walls.append(s["wall"])
            steps_equiv = round((s["t_reached"] - ivp_model.t0) / ivp_model.dt)
            what = f"rtol {rtol:g}, atol {atol:g}; paper run, {ivp_sc.duration:g} s"
            if not s["finished"]:
                what += f" (stopped at t = {s['t_reached']:.3g} s after {max_nfev} RHS evaluations)"
            row = summarize(f"solve_ivp {method}", what, walls, max(steps_equiv, 1))
            row.update(nfev=s["nfev"], finished=s["finished"], simulated_s=s["t_reached"] - ivp_model.t0)
            row["nfev_per_simulated_s"] = s["nfev"] / max(row["simulated_s"], 1e-300)
            if s["finished"]:
                d = differences(s["rec"], ref, STATE_SIGNALS)
                row["vs_engine_max_rel"] = d["max_rel"]
                row["vs_engine_final_rel"] = d["final_max_rel"]
                # The paper run's law is discontinuous (guard clamp, saturation, exact pseudo-inverse),
                # so fixed-step RK4 loses its order there: show the gap shrinks with dt.
                fine = dataclasses.replace(ivp_sc, dt=ivp_sc.dt / 4, record_every=4 * ivp_sc.record_every)
                d4 = differences(s["rec"], engine_recording(usvdyn.simulate(fine)), STATE_SIGNALS)
                row["vs_engine_dt_over_4_max_rel"] = d4["max_rel"]
                print(
                    f"-- informative: solve_ivp {method} vs the engine on this paper run: max rel = "
                    f"{d['max_rel']:.3e} ({d['worst_signal']}), final state rel = {d['final_max_rel']:.3e}; "
                    f"vs the engine at dt/4: max rel = {d4['max_rel']:.3e}, final state rel = "
                    f"{d4['final_max_rel']:.3e} [not checked]"
                )
            rows.append(row)

    base = rows[0]["us_per_step_best"]
    for r in rows:
        r["ratio_to_engine_simulate"] = r["us_per_step_best"] / base
    return rows


def print_table(rows: list[dict[str, Any]]) -> None:
    print(
        "\nsteps/s = RK4 steps of the paper scenario (dt = 1e-3) per wall-clock second, BEST of the repeats"
        " (median in brackets);\n'x engine' = time per step / that of usvdyn.simulate. For solve_ivp, a"
        " 'step' is 1 ms of simulated time (it chooses its own steps); nfev = RHS evaluations."
    )
    hdr = f"{'implementation':<26} {'steps/s':>12} {'(median)':>12} {'us/step':>10} {'x engine':>10}  notes"
    print(hdr)
    print("-" * len(hdr))
    for r in rows:
        notes = f"{r['what']}; {r['repeats']} repeat(s)"
        if "compile_s" in r:
            notes += f"; compile {r['compile_s']:.2f} s (excluded)"
        if "nfev" in r:
            notes += f"; nfev = {r['nfev']} ({r['nfev_per_simulated_s']:.0f} per simulated s)"
        print(
            f"{r['implementation']:<26} {r['steps_per_s_best']:>12,.0f} {r['steps_per_s_median']:>12,.0f} "
            f"{r['us_per_step_best']:>10.3f} {r['ratio_to_engine_simulate']:>10.2f}  {notes}"
        )


# ============================================================================ the speed anchors
# Independent ports of the same closed loop kept beside the checkout (never copied into this
# repository): an expert's numba port and C ports. Path relative to the repository root, as CI and
# the development sessions have `shared/` beside the checkout.
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEFAULT_ANCHORS = os.path.join(ROOT, "..", "shared", "anchors", "speed")
# name -> (source file, extra gcc flags, what it is)
C_ANCHORS: dict[str, tuple[str, list[str], str]] = {
    "C op-for-op": ("loop.c", [], "loop.c: the numba port op for op"),
    "C optimised": ("loop_opt.c", [], "loop_opt.c: redundant work removed"),
    "C optimised + trig reuse": (
        "loop_opt.c",
        ["-DREUSE", "-DSHIFT", "-DSM", "-DPSI"],
        "loop_opt.c -DREUSE -DSHIFT -DSM -DPSI: plus sin/cos by angle addition",
    ),
}
C_FLAGS = ["-O3", "-march=native", "-ffp-contract=off"]
ANCHOR_MARGIN = 1e-3  # the anchors' guard margin (Scenario.paper() uses 0.01; the cost is the same)


def load_expert_numba(anchors: str) -> Any | None:
    """The anchors' ``paper_loop_numba`` module, or None (with the reason printed)."""
    if not HAVE_NUMBA:
        print("   numba is not installed: no expert-numba row")
        return None
    if anchors not in sys.path:
        sys.path.insert(0, anchors)
    try:
        import paper_loop_numba  # type: ignore[import-not-found]
    except Exception as e:  # report any import failure and go on
        print(f"   cannot import paper_loop_numba from {anchors}: {e!r}: no expert-numba row")
        return None
    return paper_loop_numba


def build_c_anchors(anchors: str, outdir: str) -> dict[str, str]:
    """Compile the C anchors with gcc (the anchors' own flags); {} (said so) without gcc."""
    import shutil
    import subprocess

    gcc = shutil.which("gcc")
    if gcc is None:
        print("   gcc not found: no C rows (install gcc to build ../shared/anchors/speed/*.c)")
        return {}
    built = {}
    for name, (src, extra, _) in C_ANCHORS.items():
        exe = os.path.join(outdir, src.replace(".c", "") + "".join(f.lower().replace("-d", "_") for f in extra))
        cmd = [gcc, *C_FLAGS, *extra, "-o", exe, os.path.join(anchors, src), "-lm"]
        r = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if r.returncode != 0:
            print(f"   building {name} failed ({' '.join(cmd)}): {r.stderr.strip()[:200]}")
            continue
        built[name] = exe
    print(f"   built {len(built)} C anchors with {gcc} {' '.join(C_FLAGS)} into {outdir}")
    return built


def run_c_anchor(exe: str, duration: float) -> float:
    """Seconds of one run, as the program times itself (process start-up excluded)."""
    import subprocess

    out = subprocess.run([exe, repr(duration), "1"], capture_output=True, text=True, check=True).stdout
    # "run 0: 0.123456 s  rows ..."
    return float(out.split("run 0:")[1].split()[0])


def anchor_agreement(nb: Any, quick: bool) -> dict[str, Any]:
    """The expert numba port against the engine on the paper prefix (before the guard clamp)."""
    dur = 0.05
    sc = Scenario.paper(duration=dur)
    ctrl = sc.controller
    assert isinstance(ctrl, usvdyn.BacksteppingController)
    sc = dataclasses.replace(sc, controller=dataclasses.replace(ctrl, margin=ANCHOR_MARGIN))
    eng = usvdyn.simulate(sc)
    log = nb.simulate(T=dur, record_every=sc.record_every)
    cols = ["x", "y", "psi", "u", "v", "r", "kap", "mu"]
    idx = [nb.COLS.index(c) for c in cols]
    ref = np.column_stack([eng.eta, eng.nu, eng.kappa_hat, eng.mu_hat])
    n = min(len(log), len(ref))
    a, b = log[:n, idx], ref[:n]
    scale = np.maximum(np.max(np.abs(b), axis=0), 1e-300)
    rel = float(np.max(np.abs(a - b) / scale))
    ok = rel <= FIXED_STEP_RTOL and np.array_equal(log[:n, 0], np.asarray(eng.t)[:n])
    print(
        f"   AGREEMENT expert numba vs engine (paper prefix, {dur:g} s, margin {ANCHOR_MARGIN:g}): "
        f"max rel = {rel:.3e} over {n} samples  [{'ok' if ok else 'FAIL'}]"
    )
    return {"max_rel": rel, "samples": n, "ok": bool(ok)}


def anchor_benchmarks(quick: bool, anchors: str | None, outdir: str) -> tuple[bool, dict[str, Any]]:
    """Engine vs the anchors on one long paper run, timed round-robin in this process."""
    print("\n== Speed anchors (independent ports of the same loop, ../shared/anchors/speed)")
    if anchors is None or not os.path.isfile(os.path.join(anchors, "paper_loop_numba.py")):
        print(f"   anchors not found at {anchors or DEFAULT_ANCHORS}: skipping the expert-numba and C rows")
        return True, {"found": False}
    anchors = os.path.abspath(anchors)
    nb = load_expert_numba(anchors)
    agree: dict[str, Any] = {}
    ok = True
    if nb is not None:
        nb.simulate(T=0.05)  # compile
        agree = anchor_agreement(nb, quick)
        ok = agree["ok"]
    c_exes = build_c_anchors(anchors, outdir)
    duration = 4.0 if quick else 400.0
    steps = round(duration / 1e-3)
    sc = dataclasses.replace(Scenario.paper(duration=duration))
    fns: dict[str, Callable[[], Any]] = {
        "engine simulate_many (1 run)": lambda: usvdyn.simulate_many([sc], threads=1, record="metrics", progress=False)
    }
    if nb is not None:
        fns["expert numba"] = lambda: nb.simulate(T=duration)
    for fn in fns.values():  # warm-up
        fn()
    repeat = 2 if quick else 5
    times: dict[str, list[float]] = {k: [] for k in [*fns, *c_exes]}
    for _ in range(repeat):
        for k, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            times[k].append(time.perf_counter() - t0)
        for k, exe in c_exes.items():
            times[k].append(run_c_anchor(exe, duration))
    whats = {
        "engine simulate_many (1 run)": "simulate_many([paper], threads=1, record='metrics')",
        "expert numba": "paper_loop_numba.simulate: scalar @njit, no fastmath, records every 10th step",
        **{k: C_ANCHORS[k][2] + " (" + " ".join(C_FLAGS) + ")" for k in c_exes},
    }
    rows = [summarize(k, whats[k], v, steps) for k, v in times.items()]
    base = rows[0]["best_s"]
    print(f"   {duration:g} s paper run ({steps} RK4 steps), best of {repeat}, round-robin:")
    print(f"   {'implementation':<30} {'ns/step':>8} {'(median)':>9} {'engine speed-up':>16}")
    for r in rows:
        r["engine_speedup"] = r["best_s"] / base  # > 1: the engine is faster
        print(
            f"   {r['implementation']:<30} {1e3 * r['us_per_step_best']:>8.0f} {1e3 * r['us_per_step_median']:>9.0f} "
            f"{r['engine_speedup']:>15.2f}x"
        )
    return ok, {"found": True, "path": anchors, "agreement": agree, "duration_s": duration, "rows": rows}


# ================================================================================ machine info
def machine_info() -> dict[str, Any]:
    cpu = "unknown"
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        affinity = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        affinity = None
    try:
        load = list(os.getloadavg())
    except OSError:  # pragma: no cover
        load = None
    return {
        "nproc": os.cpu_count(),
        "usable_cpus": affinity,
        "cpu_model": cpu,
        "platform": platform.platform(),
        "python": sys.version.split()[0],
        "python_implementation": platform.python_implementation(),
        "numpy": np.__version__,
        "numba": numba.__version__ if HAVE_NUMBA else None,
        "scipy": scipy.__version__ if HAVE_SCIPY else None,
        "usvdyn": usvdyn.__version__,
        "OPENBLAS_CORETYPE": os.environ.get("OPENBLAS_CORETYPE"),
        "loadavg_at_start": load,
    }


def print_machine(info: dict[str, Any]) -> None:
    print("== Machine")
    print(f"   nproc: {info['nproc']} (usable: {info['usable_cpus']}); CPU: {info['cpu_model']}")
    print(f"   platform: {info['platform']}; Python {info['python']} ({info['python_implementation']})")
    print(
        f"   numpy {info['numpy']}; numba {info['numba'] or 'NOT INSTALLED'}; scipy {info['scipy'] or 'NOT INSTALLED'};"
        f" usvdyn {info['usvdyn']}"
    )
    obc = info["OPENBLAS_CORETYPE"]
    print(f"   OPENBLAS_CORETYPE: {'set to ' + repr(obc) if obc is not None else 'not set'}")
    if info["loadavg_at_start"] is not None:
        la = ", ".join(f"{x:.2f}" for x in info["loadavg_at_start"])
        print(f"   load average at start: {la} (timings are noisy if the machine is busy)")


# ======================================================================================== main
def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fast smoke run (short runs, few repeats)")
    ap.add_argument("--json", metavar="PATH", help="also write the results as JSON to PATH")
    ap.add_argument("--no-numba", action="store_true", help="skip numba even if it is installed")
    ap.add_argument("--no-scipy", action="store_true", help="skip solve_ivp even if scipy is installed")
    ap.add_argument(
        "--anchors",
        metavar="DIR",
        default=DEFAULT_ANCHORS,
        help="the speed anchors (default: ../shared/anchors/speed beside the repository)",
    )
    ap.add_argument("--no-anchors", action="store_true", help="skip the expert-numba and C anchor rows")
    args = ap.parse_args(argv)
    wall0 = time.perf_counter()

    info = machine_info()
    print_machine(info)
    have_numba = HAVE_NUMBA and not args.no_numba
    have_scipy = HAVE_SCIPY and not args.no_scipy
    if not HAVE_NUMBA:
        print("numba is not installed: skipping the numba implementation (pip install numba)")
    if not HAVE_SCIPY:
        print("scipy is not installed: skipping solve_ivp (pip install scipy)")

    numba_compile_s = None
    if have_numba:
        numba_compile_s = compile_numba()
        print(f"numba compile time: {numba_compile_s:.2f} s (excluded from the timings)")

    ok, agree = agreement(args.quick, have_numba, have_scipy)
    engine_paper = usvdyn.simulate(Scenario.paper())
    sens = paper_sensitivity(have_numba, engine_paper)
    print(f"AGREEMENT SUMMARY: {'PASS' if ok else 'FAIL'}")

    rows = benchmarks(args.quick, have_numba, have_scipy, numba_compile_s, engine_paper)
    print_table(rows)
    import tempfile

    with tempfile.TemporaryDirectory(prefix="usv-anchors-") as tmp:
        anchors_ok, anchors = anchor_benchmarks(args.quick, None if args.no_anchors else args.anchors, tmp)
    if not anchors_ok:
        print("ANCHOR AGREEMENT: FAIL (the expert numba port does not reproduce the engine)")
    ok = ok and anchors_ok
    total = time.perf_counter() - wall0
    try:
        info["loadavg_at_end"] = list(os.getloadavg())
        print("load average at end: " + ", ".join(f"{x:.2f}" for x in info["loadavg_at_end"]))
    except OSError:  # pragma: no cover
        pass
    print(f"\ntotal wall time of this script: {total:.1f} s{' (--quick)' if args.quick else ''}")

    if args.json:
        payload = {
            "mode": "quick" if args.quick else "full",
            "timing_statistic": "best of repeats (median also given)",
            "machine": info,
            "numba_compile_s": numba_compile_s,
            "agreement_ok": ok,
            "agreement": agree,
            "through_guard_clamp_informative": sens,
            "timings": rows,
            "anchors": anchors,
            "total_wall_s": total,
        }
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(payload, fh, indent=2)
            fh.write("\n")
        print(f"results written to {args.json}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
