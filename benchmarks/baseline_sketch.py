"""The plain numpy sketch of the reference doc, written here as the baseline the planner is measured against.

What the doc describes: cosine tables by the Chebyshev recurrence (points x coefficients layout), the
trajectory coefficients as one matrix product, a hand-written gradient through the integrator rollout
(reverse cumulative sum), L-BFGS-B, exact speed bound by ``u = d r / sqrt(1 + |r|^2)``, an initial path
inside the domain (small random steps from the start). The metric is reflection-invariant at the walls,
so its unconstrained paths score exactly as their folded (inside) copies; it is re-scored with the
reference metric of ``planner.basis`` after the run.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from scipy.optimize import minimize


def _tables(x: np.ndarray, K: int, L: float) -> tuple[np.ndarray, np.ndarray]:
    t = np.pi * x / L
    c = np.empty((x.size, K))
    s = np.empty((x.size, K))
    c[:, 0], s[:, 0] = 1.0, 0.0
    c[:, 1], s[:, 1] = np.cos(t), np.sin(t)
    for k in range(2, K):
        c[:, k] = 2 * c[:, 1] * c[:, k - 1] - c[:, k - 2]
        s[:, k] = 2 * c[:, 1] * s[:, k - 1] - s[:, k - 2]
    return c, s


def sketch_plan(
    phi: np.ndarray,
    starts: np.ndarray,
    T: int,
    d: float,
    K: int = 10,
    maxiter: int = 300,
    seed: int = 0,
    threshold: float | None = None,
) -> dict[str, Any]:
    """Optimise N integrator paths of T samples from ``starts`` against ``phi`` on the unit square.

    Returns the positions ``(N, T, 2)``, iterations, wall time and, when ``threshold`` is given, the wall
    time at which the objective first reached it (None if never).
    """
    N = starts.shape[0]
    k = np.arange(K)
    half = np.where(k == 0, 1.0, 0.5)
    h = np.sqrt(np.outer(half, half))
    lam = (1.0 + k[:, None] ** 2 + k[None, :] ** 2) ** -1.5
    dk = -k * np.pi

    def rollout(r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r = r.reshape(N, T - 1, 2)
        q = np.sqrt(1 + np.sum(r * r, axis=2, keepdims=True))
        u = d * r / q
        pos = np.concatenate([starts[:, None, :], starts[:, None, :] + np.cumsum(u, axis=1)], axis=1)
        return pos, q

    def fun(z: np.ndarray) -> tuple[float, np.ndarray]:
        r = z.reshape(N, T - 1, 2)
        pos, q = rollout(z)
        p = pos.reshape(-1, 2)
        cx, sx = _tables(p[:, 0], K, 1.0)
        cy, sy = _tables(p[:, 1], K, 1.0)
        c = (cx.T @ cy) / h / (N * T)
        diff = c - phi
        e = float(np.sum(lam * diff * diff))
        a = 2 * lam * diff / h / (N * T)
        gx = np.sum((sx * dk) @ a * cy, axis=1)
        gy = np.sum(cx @ a * (sy * dk), axis=1)
        g = np.stack([gx, gy], axis=1).reshape(N, T, 2)
        G = np.cumsum(g[:, :0:-1], axis=1)[:, ::-1]
        rg = np.sum(r * G, axis=2, keepdims=True)
        dr = d * (G / q - r * rg / q**3)
        return e, dr.ravel()

    rng = np.random.default_rng(seed)
    z0 = rng.normal(0.0, 0.1, N * (T - 1) * 2)
    t0 = time.perf_counter()
    reached: list[float] = []

    def timed(z: np.ndarray) -> tuple[float, np.ndarray]:
        out = fun(z)
        if threshold is not None and not reached and out[0] <= threshold:
            reached.append(time.perf_counter() - t0)
        return out

    res = minimize(
        timed, z0, jac=True, method="L-BFGS-B", options={"maxiter": maxiter, "maxcor": 10, "gtol": 1e-12, "ftol": 1e-13}
    )
    wall = time.perf_counter() - t0
    pos, _ = rollout(res.x)
    return {
        "positions": pos,
        "nit": int(res.nit),
        "wall_s": wall,
        "time_to_threshold_s": reached[0] if reached else None,
    }
