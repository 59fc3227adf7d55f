"""Trajectory optimisation: rollouts with exact motion bounds, analytic gradients, L-BFGS-B.

Motion bounds are held by reparametrisation, never by penalties:

- ``integrator``: step ``u = d r / sqrt(1 + |r|^2)``, so ``|u| < d = max_speed * dt`` for any ``r``.
  Positions are ``x_t = x_0 + sum_{s<t} u_s``. The cosine basis is even about both walls of each axis,
  so the metric of a path equals the metric of the path folded back into the domain (reflection at the
  walls), and folding never lengthens a step: the optimiser works on the unfolded path, the result is
  folded, and it lies inside the domain exactly with every step bound kept.
- ``diff_drive``: ``v = d sigmoid(a)`` in ``[0, d]``, heading change ``w = kappa v tanh(b)``, so
  ``|w| <= kappa v`` (curvature bound); ``theta_s = theta_0 + sum_{r<=s} w_r`` and
  ``x_{s+1} = x_s + v_s (cos theta_s, sin theta_s)``. Reflection would break the curvature bound at the wall,
  so the domain is held by a penalty on a slightly shrunk domain, raised until the path is inside.

A :class:`Program` optimises the trajectories of several robots (blocks of robots that share a motion
model and a coefficient weight) against a target spectrum, optionally with start variables confined to
triangles (barycentric softmax: exact containment). Time is coarse-to-fine: a level with factor ``f``
uses one sample every ``f`` fine samples and steps ``f`` times longer; moving to a finer level repeats each
control, which keeps every bound exactly.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize

from planner.basis import Basis, cos_sin_tables

Array = NDArray[np.float64]


def fold(x: Array, length: float) -> Array:
    """Reflect coordinates into ``[0, length]`` at both walls (a 1-Lipschitz map; metric invariant)."""
    two = 2.0 * length
    out: Array = length - np.abs(np.mod(x, two) - length)
    return out


def n_steps(horizon_steps: int, factor: int) -> int:
    """Number of (coarse) steps at a level with the given time factor."""
    return max(1, math.ceil((horizon_steps - 1) / factor))


# --------------------------------------------------------------------------------------------------
# rollouts and their adjoints
# --------------------------------------------------------------------------------------------------


def integrator_rollout(r: Array, d: float, start: Array) -> tuple[Array, Array]:
    """Positions ``(2, n, M+1)`` of integrator robots from ``r`` ``(2, n, M)``; returns ``(pos, 1/q)``.

    ``start`` is ``(n, 2)``; axis 0 of ``pos`` and ``r`` is (x, y).
    """
    inv_q = 1.0 / np.sqrt(1.0 + r[0] * r[0] + r[1] * r[1])
    pos = np.empty((2, r.shape[1], r.shape[2] + 1))
    for a in range(2):
        pos[a, :, 0] = start[:, a]
        np.cumsum(r[a] * inv_q, axis=1, out=pos[a, :, 1:])
        pos[a, :, 1:] *= d
        pos[a, :, 1:] += start[:, a, None]
    return pos, inv_q


def _tail_sums(g: Array) -> tuple[Array, Array]:
    """``G[..., s] = sum_{t >= s+1} g[..., t]`` over the last axis, and ``sum_t g[..., t]``."""
    total = g.sum(axis=-1)
    out: Array = total[..., None] - np.cumsum(g[..., :-1], axis=-1)
    return out, total


def integrator_backward(g: Array, r: Array, inv_q: Array, d: float) -> tuple[Array, Array]:
    """Gradients w.r.t. ``r`` ``(2, n, M)`` and the starts ``(n, 2)``, from ``g = dE/dpos`` ``(2, n, M+1)``."""
    G, total = _tail_sums(g)
    rg = (r[0] * G[0] + r[1] * G[1]) * inv_q * inv_q
    dr: Array = (d * inv_q) * (G - r * rg)
    return dr, total.T


def diffdrive_rollout(p: Array, d: float, kappa: float, start: Array) -> tuple[Array, tuple[Array, ...]]:
    """Positions ``(2, n, M+1)`` of diff-drive robots from ``p = [theta0, a_1..a_M, b_1..b_M]`` ``(n, 1+2M)``."""
    n, width = p.shape
    m = (width - 1) // 2
    theta0 = p[:, 0]
    a = p[:, 1 : 1 + m]
    b = p[:, 1 + m :]
    sig = 0.5 * (1.0 + np.tanh(0.5 * a))  # sigmoid, overflow-free
    v = d * sig
    tb = np.tanh(b)
    w = kappa * v * tb
    th = theta0[:, None] + np.cumsum(w, axis=1)
    ct, st = np.cos(th), np.sin(th)
    pos = np.empty((2, n, m + 1))
    pos[0, :, 0] = start[:, 0]
    pos[1, :, 0] = start[:, 1]
    pos[0, :, 1:] = np.cumsum(v * ct, axis=1) + start[:, 0, None]
    pos[1, :, 1:] = np.cumsum(v * st, axis=1) + start[:, 1, None]
    return pos, (sig, v, tb, ct, st)


def diffdrive_backward(g: Array, cache: tuple[Array, ...], d: float, kappa: float) -> tuple[Array, Array]:
    """Gradients w.r.t. ``[theta0, a, b]`` and the starts, from ``g = dE/dpos`` ``(2, n, M+1)``."""
    sig, v, tb, ct, st = cache
    G, total = _tail_sums(g)
    dv = ct * G[0] + st * G[1]
    dth = v * (ct * G[1] - st * G[0])
    H = np.cumsum(dth[:, ::-1], axis=1)[:, ::-1]  # H_r = sum_{s >= r} dth_s
    dv = dv + H * kappa * tb
    db = H * kappa * v * (1.0 - tb * tb)
    da = dv * d * sig * (1.0 - sig)
    out = np.concatenate([H[:, :1], da, db], axis=1)
    return out, total.T


def fast_tables(pos: Array, width: float, height: float, k: int) -> tuple[Array, Array]:
    """Cosine and sine tables of all x then all y coordinates of ``pos`` ``(2, ...)``: each ``(K, 2P)``.

    Columns ``0..P-1`` hold ``cos(k pi x / W)``, columns ``P..2P-1`` hold ``cos(k pi y / H)``; both tables
    are C-contiguous so the matrix products that follow run in BLAS without copies.
    """
    theta = pos.reshape(2, -1) * np.array([[np.pi / width], [np.pi / height]])
    cos_t, sin_t = cos_sin_tables(theta.ravel(), k)
    return np.ascontiguousarray(cos_t), np.ascontiguousarray(sin_t)


# --------------------------------------------------------------------------------------------------
# the program
# --------------------------------------------------------------------------------------------------


@dataclass
class Block:
    """Robots of one type planned together.

    Attributes
    ----------
    motion : {"integrator", "diff_drive"}
    step : float
        Largest distance per fine sample, ``max_speed * dt`` (domain units).
    curvature : float
        Largest ``|dtheta/ds|`` (1 / domain unit); unused by the integrator.
    weight : (K, K) array
        What one robot's *time-averaged* basis coefficients contribute to the team's coefficients
        (``F(k) / sum_i p_i``: sensor filter over the team's detection probability).
    starts : (n, 2) array
        Start of each robot (domain units); for robots linked to a start variable, its initial value.
    start_link : list of int or None
        Index of the start variable each robot uses, or None for a fixed start.
    """

    motion: str
    step: float
    curvature: float
    weight: Array
    starts: Array
    start_link: list[int | None] = field(default_factory=list)

    @property
    def n(self) -> int:
        """Number of robots in the block."""
        return int(self.starts.shape[0])

    def param_width(self, m: int) -> int:
        """Parameters per robot for ``m`` steps."""
        return 2 * m if self.motion == "integrator" else 1 + 2 * m


@dataclass
class StartVar:
    """A start constrained to a triangle ``(3, 2)``: ``x0 = sum_v softmax(z)_v V_v`` (exactly inside)."""

    triangle: Array
    z: Array

    @classmethod
    def at(cls, triangle: Array, point: Array) -> StartVar:
        """A start variable in ``triangle`` whose initial value is (close to) ``point``."""
        t = np.asarray(triangle, dtype=np.float64)
        m = np.array([[t[0, 0], t[1, 0], t[2, 0]], [t[0, 1], t[1, 1], t[2, 1]], [1.0, 1.0, 1.0]])
        bary = np.linalg.solve(m, np.array([point[0], point[1], 1.0]))
        bary = np.clip(bary, 1e-6, None)
        bary /= bary.sum()
        return cls(t, np.log(bary))

    def value(self, z: Array | None = None) -> Array:
        """The start point for parameters ``z`` (default: the stored ones)."""
        zz = self.z if z is None else z
        w = np.exp(zz - zz.max())
        w /= w.sum()
        out: Array = w @ self.triangle
        return out


ProgressFn = Callable[[int, float], None]


@dataclass
class LevelResult:
    """Outcome of one L-BFGS-B run."""

    x: Array
    metric: float
    nit: int
    nfev: int
    status: int
    message: str
    cancelled: bool
    nonfinite: bool = False


class Program:
    """The ergodic objective of a set of robots at one time level, with its analytic gradient.

    Parameters
    ----------
    basis : Basis
    target : (K, K) array
        The spectrum the blocks must reproduce together (``phi_k``, or a band of it).
    blocks : list of Block
    start_vars : list of StartVar
    horizon_steps : int
        Fine samples per robot, start included.
    factor : int
        Time factor of this level (1 = finest).
    boundary_weight : float
        Weight of the diff-drive domain penalty.
    """

    def __init__(
        self,
        basis: Basis,
        target: Array,
        blocks: list[Block],
        start_vars: list[StartVar],
        horizon_steps: int,
        factor: int,
        boundary_weight: float = 50.0,
    ) -> None:
        self.basis = basis
        self.target = target
        self.blocks = blocks
        self.start_vars = start_vars
        self.T = horizon_steps
        self.factor = factor
        self.m = n_steps(horizon_steps, factor)
        self.boundary_weight = boundary_weight
        self.margin = 0.005 * min(basis.width, basis.height)
        # E scales as 1 / (W H) (h_k carries sqrt(W H)): the optimiser minimises E * W * H, which does not
        # depend on the domain's unit, so tolerances and the penalty weight mean the same on a unit square
        # and on a 500 m site
        self.scale = basis.width * basis.height
        self.n_robots = sum(b.n for b in blocks)
        self._offsets: list[int] = []
        off = 0
        for b in blocks:
            self._offsets.append(off)
            off += b.n * b.param_width(self.m)
        self._start_offset = off
        self.size = off + 3 * len(start_vars)
        kk = np.arange(basis.K, dtype=np.float64)
        self._dkx = -kk * np.pi / basis.width
        self._dky = -kk * np.pi / basis.height

    # ---- packing -----------------------------------------------------------------------------
    def block_params(self, x: Array, i: int) -> Array:
        """The parameter array of block ``i``: ``(2, n, M)`` (integrator) or ``(n, 1+2M)`` (diff drive)."""
        b = self.blocks[i]
        w = b.param_width(self.m)
        flat = x[self._offsets[i] : self._offsets[i] + b.n * w]
        if b.motion == "integrator":
            return flat.reshape(2, b.n, self.m)
        return flat.reshape(b.n, w)

    def starts_of(self, x: Array, i: int) -> Array:
        """Start points ``(n, 2)`` of block ``i`` for parameters ``x``."""
        b = self.blocks[i]
        s = b.starts.copy()
        for j, link in enumerate(b.start_link):
            if link is not None:
                z = x[self._start_offset + 3 * link : self._start_offset + 3 * link + 3]
                s[j] = self.start_vars[link].value(z)
        return s

    def pack(self, params: list[Array]) -> Array:
        """Concatenate block parameters and the start variables' ``z`` into one vector."""
        parts = [p.ravel() for p in params] + [sv.z for sv in self.start_vars]
        return np.concatenate(parts) if parts else np.zeros(0)

    # ---- rollouts ------------------------------------------------------------------------------
    def _roll(self, x: Array, i: int) -> tuple[Array, Array, Array, tuple[Array, ...]]:
        """Block ``i``'s parameters, starts, positions ``(2, n, M+1)`` and the rollout's cache."""
        b = self.blocks[i]
        p = self.block_params(x, i)
        s = self.starts_of(x, i)
        d = b.step * self.factor
        if b.motion == "integrator":
            pos, inv_q = integrator_rollout(p, d, s)
            return p, s, pos, (inv_q,)
        pos, cache = diffdrive_rollout(p, d, b.curvature, s)
        return p, s, pos, cache

    def rollout(self, x: Array) -> list[Array]:
        """Positions ``(2, n, M+1)`` of each block (unfolded for integrators)."""
        return [self._roll(x, i)[2] for i in range(len(self.blocks))]

    def coefficients(self, x: Array) -> Array:
        """Team coefficients ``c_k`` of the blocks for parameters ``x``."""
        c = np.zeros_like(self.target)
        for b, pos in zip(self.blocks, self.rollout(x), strict=True):
            flat = pos.reshape(2, -1).T
            c += b.weight * self.basis.coefficients(flat) / (self.m + 1)
        return c

    def metric(self, x: Array) -> float:
        """Ergodic metric of the blocks against the target (no penalty)."""
        return self.basis.metric(self.coefficients(x), self.target)

    # ---- objective -------------------------------------------------------------------------------
    def __call__(self, x: Array) -> tuple[float, Array]:
        """Objective ``E * W * H`` (scale-free) plus the diff-drive domain penalty, and its gradient."""
        basis = self.basis
        grad = np.zeros_like(x)
        caches = []
        c = np.zeros_like(self.target)
        inv_t = 1.0 / (self.m + 1)
        for i, b in enumerate(self.blocks):
            p, s, pos, cache_t = self._roll(x, i)
            cos_t, sin_t = fast_tables(pos, basis.width, basis.height, basis.K)
            npts = cos_t.shape[1] // 2
            cx, cy = cos_t[:, :npts], cos_t[:, npts:]
            c += b.weight * (cx @ cy.T) * (inv_t / basis.h)
            caches.append((p, s, pos, cache_t, cos_t, sin_t, npts))
        diff = c - self.target
        value = self.scale * float(np.sum(basis.lam * diff * diff))
        gc = (2.0 * self.scale) * basis.lam * diff
        pen_total = 0.0
        for i, b in enumerate(self.blocks):
            p, s, pos, cache_t, cos_t, sin_t, npts = caches[i]
            cx, cy = cos_t[:, :npts], cos_t[:, npts:]
            sx, sy = sin_t[:, :npts], sin_t[:, npts:]
            a = gc * b.weight * (inv_t / basis.h)
            g = np.empty_like(pos)
            g2 = g.reshape(2, -1)
            g2[0] = np.einsum("kp,kp->p", (a * self._dkx[:, None]) @ cy, sx)
            g2[1] = np.einsum("kp,kp->p", (a.T * self._dky[:, None]) @ cx, sy)
            d = b.step * self.factor
            if b.motion == "diff_drive":
                pen, gpen = self._penalty(pos)
                pen_total += pen
                g = g + gpen
                dp, dstart = diffdrive_backward(g, cache_t, d, b.curvature)
            else:
                dp, dstart = integrator_backward(g, p, cache_t[0], d)
            w = b.param_width(self.m)
            grad[self._offsets[i] : self._offsets[i] + b.n * w] = dp.ravel()
            for j, link in enumerate(b.start_link):
                if link is None:
                    continue
                sv = self.start_vars[link]
                o = self._start_offset + 3 * link
                z = x[o : o + 3]
                wz = np.exp(z - z.max())
                wz /= wz.sum()
                # d x0 / d z_u = w_u (V_u - x0)
                grad[o : o + 3] += wz * ((sv.triangle - s[j]) @ dstart[j])
        return value + pen_total, grad

    def _penalty(self, pos: Array) -> tuple[float, Array]:
        """Quadratic penalty for leaving the domain shrunk by ``margin`` (diff drive only)."""
        lo = self.margin
        hi = np.array([self.basis.width, self.basis.height])[:, None, None] - self.margin
        below = np.minimum(pos - lo, 0.0)
        above = np.maximum(pos - hi, 0.0)
        viol = below + above
        scale = self.boundary_weight / (self.n_robots * (self.m + 1) * min(self.basis.width, self.basis.height) ** 2)
        return float(scale * np.sum(viol * viol)), 2.0 * scale * viol

    # ---- optimisation --------------------------------------------------------------------------
    def optimize(
        self,
        x0: Array,
        max_iterations: int,
        progress: ProgressFn | None = None,
        gtol: float = 1e-12,
        ftol: float = 1e-13,
    ) -> LevelResult:
        """Minimise with L-BFGS-B from ``x0``; ``progress(iteration, objective)`` may raise StopIteration."""
        cancelled = False
        nit = 0

        def cb(intermediate_result: object) -> None:
            nonlocal nit, cancelled
            nit += 1
            if progress is not None:
                try:
                    progress(nit, float(getattr(intermediate_result, "fun", np.nan)))
                except StopIteration:
                    cancelled = True
                    raise

        nonfinite = False

        def fun(x: Array) -> tuple[float, Array]:
            nonlocal nonfinite
            value, grad = self(x)
            if not (math.isfinite(value) and np.all(np.isfinite(grad))):
                nonfinite = True
            return value, grad

        res = minimize(
            fun,
            x0,
            jac=True,
            method="L-BFGS-B",
            callback=cb,
            options={"maxiter": max_iterations, "maxcor": 20, "gtol": gtol, "ftol": ftol},
        )
        x = np.asarray(res.x, dtype=np.float64)
        return LevelResult(
            x, self.metric(x), int(res.nit), int(res.nfev), int(res.status), str(res.message), cancelled, nonfinite
        )

    def max_violation(self, x: Array) -> float:
        """Largest distance outside the true domain of any diff-drive sample (0 when all inside)."""
        worst = 0.0
        for b, pos in zip(self.blocks, self.rollout(x), strict=True):
            if b.motion != "diff_drive":
                continue
            hi = np.array([self.basis.width, self.basis.height])[:, None, None]
            worst = max(worst, float(np.max(-pos)), float(np.max(pos - hi)))
        return max(worst, 0.0)


# --------------------------------------------------------------------------------------------------
# level changes
# --------------------------------------------------------------------------------------------------


def refine_params(block: Block, p: Array, m_new: int, ratio: int = 2) -> Array:
    """Controls of a block at a finer level (time factor divided by ``ratio``): each control repeated.

    Dividing the step of a repeated control keeps every bound: the integrator's ``r`` gives ``1/ratio`` of
    the step at ``1/ratio`` of the limit, the diff drive's ``a`` and ``b`` the same fraction of speed and turn.
    """
    if block.motion == "integrator":
        out: Array = np.repeat(p, ratio, axis=2)[:, :, :m_new]
        return out
    m = (p.shape[1] - 1) // 2
    a = np.repeat(p[:, 1 : 1 + m], ratio, axis=1)[:, :m_new]
    b = np.repeat(p[:, 1 + m :], ratio, axis=1)[:, :m_new]
    return np.concatenate([p[:, :1], a, b], axis=1)
