"""Differential drive (unicycle): forward speed ``0 <= v <= max_speed``, curvature ``|dtheta/ds| <= max_curvature``.

Controls per robot ``[theta_0, a_1..a_M, b_1..b_M]`` ``(n, 1+2M)``: the step is ``v = d sigmoid(a)`` in
``[0, d]``, the heading change ``w = kappa v tanh(b)``, so ``|w| <= kappa v`` (the curvature bound);
``theta_s = theta_0 + sum_{r<=s} w_r`` and ``x_{s+1} = x_s + v_s (cos theta_s, sin theta_s)``. Reflection
at a wall would break the curvature bound, so these paths are not folded: the domain is held by the
boundary penalty on a slightly shrunk domain, raised until the path is inside. A route of straight
segments is not drivable either, so finished paths are not repaired (:mod:`planner.repair`): their
penalties are raised until they hold, and the final checks report any violation.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal

import numpy as np
from pydantic import Field

from planner.motion.base import Array, Cache, MotionModel, MotionSpec, sampled_steps, tail_sums


class DiffDriveMotion(MotionSpec):
    """Differential drive (unicycle): ``0 <= v <= max_speed``, curvature ``|dtheta/ds| <= max_curvature``."""

    model: Literal["diff_drive"]
    max_curvature: float = Field(gt=0, description="1 / domain unit (1 / turning radius)")


class DiffDrive(MotionModel):
    """A differential drive of step ``step`` (domain units per fine sample) and curvature bound
    ``curvature`` (1 / domain unit).
    """

    name = "diff_drive"
    spec = DiffDriveMotion
    ground = True
    folds = False
    repairable = False
    stops_at_path_end = False

    def __init__(self, step: float, curvature: float) -> None:
        super().__init__(step)
        self.curvature = float(curvature)

    @classmethod
    def from_spec(cls, motion: MotionSpec, dt: float) -> DiffDrive:
        """See :meth:`MotionModel.from_spec`."""
        if not isinstance(motion, DiffDriveMotion):
            raise TypeError(f"a diff_drive model needs a DiffDriveMotion entry, not {type(motion).__name__}")
        return cls(float(motion.max_speed * dt), float(motion.max_curvature))

    def __repr__(self) -> str:
        return f"DiffDrive(step={self.step!r}, curvature={self.curvature!r})"

    @property
    def turn_margin(self) -> float:
        """Two turning radii, ``2 / max_curvature`` (domain units)."""
        return 2.0 / self.curvature

    def param_shape(self, n: int, m: int) -> tuple[int, ...]:
        """``(n, 1 + 2m)``: initial heading, then ``a`` and ``b`` of every step, per robot."""
        return (n, 1 + 2 * m)

    def rollout(self, params: Array, d: float | Array, start: Array) -> tuple[Array, Cache]:
        """Positions ``(2, n, M+1)`` from ``params = [theta0, a_1..a_M, b_1..b_M]`` ``(n, 1+2M)``."""
        n, width = params.shape
        m = (width - 1) // 2
        theta0 = params[:, 0]
        a = params[:, 1 : 1 + m]
        b = params[:, 1 + m :]
        sig = 0.5 * (1.0 + np.tanh(0.5 * a))  # sigmoid, overflow-free
        v = d * sig
        tb = np.tanh(b)
        w = self.curvature * v * tb
        th = theta0[:, None] + np.cumsum(w, axis=1)
        ct, st = np.cos(th), np.sin(th)
        pos = np.empty((2, n, m + 1))
        pos[0, :, 0] = start[:, 0]
        pos[1, :, 0] = start[:, 1]
        pos[0, :, 1:] = np.cumsum(v * ct, axis=1) + start[:, 0, None]
        pos[1, :, 1:] = np.cumsum(v * st, axis=1) + start[:, 1, None]
        return pos, (sig, v, tb, ct, st)

    def backward(
        self,
        g: Array,
        params: Array,  # noqa: ARG002 (the MotionModel protocol's signature; the cache holds what it needs)
        cache: Cache,
        d: float | Array,
    ) -> tuple[Array, Array]:
        """Gradients w.r.t. ``[theta0, a, b]`` and the starts, from ``g = dE/dpos`` ``(2, n, M+1)``."""
        kappa = self.curvature
        sig, v, tb, ct, st = cache
        G, total = tail_sums(g)
        dv = ct * G[0] + st * G[1]
        dth = v * (ct * G[1] - st * G[0])
        H = np.cumsum(dth[:, ::-1], axis=1)[:, ::-1]  # H_r = sum_{s >= r} dth_s
        dv = dv + H * kappa * tb
        db = H * kappa * v * (1.0 - tb * tb)
        da = dv * d * sig * (1.0 - sig)
        out = np.concatenate([H[:, :1], da, db], axis=1)
        return out, total.T

    def refine(self, params: Array, m_new: int, ratio: int) -> Array:
        """See :meth:`MotionModel.refine`: ``a`` and ``b`` repeated give the same fraction of speed and turn."""
        m = (params.shape[1] - 1) // 2
        a = np.repeat(params[:, 1 : 1 + m], ratio, axis=1)[:, :m_new]
        b = np.repeat(params[:, 1 + m :], ratio, axis=1)[:, :m_new]
        return np.concatenate([params[:, :1], a, b], axis=1)

    def random_controls(self, rngs: Sequence[np.random.Generator], headings: Sequence[float], m: int) -> Array:
        """Each robot heading its way, normal ``a`` (sd 0.1, about half speed) and ``b`` (sd 0.3)."""
        out = []
        for rng, heading in zip(rngs, headings, strict=True):
            a = rng.normal(0.0, 0.1, m)
            b = rng.normal(0.0, 0.3, m)
            out.append(np.concatenate([[heading], a, b]))
        return np.stack(out)

    def controls_from_positions(self, xy: Array, m: int, factor: int) -> Array:
        """See :meth:`MotionModel.controls_from_positions` (speed within 2-99% of the bound, turns within 95%)."""
        n = xy.shape[0]
        u = sampled_steps(xy, m, factor)
        d = self.step * factor
        v = np.linalg.norm(u, axis=2)
        heading = np.arctan2(u[:, :, 1], u[:, :, 0])
        # hold the last heading where the path stands still
        for robot in range(n):
            for step in range(1, m):
                if v[robot, step] < 1e-9 * d:
                    heading[robot, step] = heading[robot, step - 1]
        w = np.zeros((n, m))
        w[:, 1:] = np.angle(np.exp(1j * np.diff(heading, axis=1)))
        frac = np.clip(v / d, 0.02, 0.99)
        a = np.log(frac / (1.0 - frac))
        vv = d * frac
        ratio = np.clip(w / np.maximum(self.curvature * vv, 1e-300), -0.95, 0.95)
        b = np.arctanh(ratio)
        return np.concatenate([heading[:, :1], a, b], axis=1)

    def follow(self, poly: Array, n: int) -> Array:
        """Pure pursuit of the polyline at full speed, every heading change within ``curvature x step``."""
        step, kappa = self.step, self.curvature
        seg = np.linalg.norm(np.diff(poly, axis=0), axis=1)
        s = np.r_[0.0, np.cumsum(seg)]
        dense_s = np.arange(0.0, s[-1] + 0.25 * step, 0.5 * step)
        dense = np.stack([np.interp(dense_s, s, poly[:, 0]), np.interp(dense_s, s, poly[:, 1])], axis=1)
        look = max(1.5 / kappa, 3.0 * step)
        look_i = max(1, int(round(look / (0.5 * step))))
        out = np.empty((n, 2))
        pos = poly[0].copy()
        out[0] = pos
        k = 0
        target = dense[min(len(dense) - 1, look_i)]
        theta = math.atan2(target[1] - pos[1], target[0] - pos[0])
        first = True
        last_turn = 1.0
        for t in range(1, n):
            # progress along the polyline: at most 1.5 steps a sample (the robot drives one), so that the
            # projection never jumps to a later pass over the same ground
            hi = min(len(dense), k + 4)
            d2 = np.sum((dense[k:hi] - pos) ** 2, axis=1)
            k = k + int(np.argmin(d2))
            target = dense[min(len(dense) - 1, k + look_i)]
            want = math.atan2(target[1] - pos[1], target[0] - pos[0])
            turn = math.remainder(want - theta, 2.0 * math.pi)
            if abs(turn) > 0.9 * math.pi:
                # the target is (nearly) behind: keep turning the way the last turn went, so that rounding at
                # +-pi cannot flip a U-turn from one side to the other
                turn = math.copysign(abs(turn), last_turn)
            if not first:
                turn = max(-kappa * step, min(kappa * step, turn))
                if turn != 0.0:
                    last_turn = turn
            theta += 0.0 if first else turn
            first = False
            pos = pos + step * np.array([math.cos(theta), math.sin(theta)])
            out[t] = pos
        return out

    def violations(self, xy: Array, tol: float) -> list[str]:
        """The speed check, and every heading change within ``curvature`` times the step (where moving).

        A heading is only known to the positions' round-off over its segment's length: a robot that barely
        moves (a step of 1e-8 at coordinates near 1) has headings good to about 1e-8 rad, so each turn is
        allowed that round-off of its two segments on top of the bound.
        """
        out = super().violations(xy, tol)
        seg = np.diff(xy, axis=0)
        steps = np.linalg.norm(seg, axis=1)
        if steps.size > 1:
            heading = np.arctan2(seg[:, 1], seg[:, 0])
            turn = np.abs(np.angle(np.exp(1j * np.diff(heading))))
            moving = steps[1:] > 1e-9 * self.step
            ulp = 4.0 * np.finfo(np.float64).eps * max(1.0, float(np.max(np.abs(xy))))  # position round-off
            with np.errstate(divide="ignore"):
                slack = 2.0 * ulp * (1.0 / steps[:-1] + 1.0 / steps[1:])  # heading round-off, radians
            allowed = self.curvature * steps[1:] * (1 + 1e-6) + 1e-9 + slack
            if np.any(turn[moving] > allowed[moving]):
                out.append("turns tighter than its max_curvature")
        return out
