"""What a motion model is: the protocol every module of :mod:`planner.motion` implements.

A motion model says how the controls the optimiser varies become sample positions with the robot's bounds
held exactly (by reparametrisation, never by penalties), and everything else the planner has to know about
how the robot moves. Its subclass holds, in the manner of scipy's ``BaseQuadraticSubproblem`` and its
``DoglegSubproblem``:

- the problem-file schema of its ``team[i].motion`` entry (:attr:`MotionModel.spec`, a pydantic model whose
  ``model`` literal is the registry name) and how an entry becomes a model (:meth:`MotionModel.from_spec`);
- the parameters: their layout per block of ``n`` robots and ``m`` steps (:meth:`~MotionModel.param_shape`),
  the rollout and its adjoint (:meth:`~MotionModel.rollout`, :meth:`~MotionModel.backward`), the refinement
  to a finer time level (:meth:`~MotionModel.refine`), random initial controls and controls that follow
  given positions (:meth:`~MotionModel.random_controls`, :meth:`~MotionModel.controls_from_positions`);
- how the domain is held: :attr:`~MotionModel.folds` (paths reflected into the domain at its walls) or, if
  not, the boundary penalty (:attr:`~MotionModel.needs_boundary`);
- the lawnmower's path follower and turn rule (:meth:`~MotionModel.follow`,
  :attr:`~MotionModel.turn_margin`, :attr:`~MotionModel.stops_at_path_end`);
- the bound check of finished paths (:meth:`~MotionModel.violations`), whether finished paths may be repaired
  exactly (:attr:`~MotionModel.repairable`, :mod:`planner.repair`), and whether the robot drives on the
  ground rather than flies (:attr:`~MotionModel.ground`, for exports and vehicle defaults).

Conventions: positions are ``(2, n, M+1)`` arrays (axis 0 is x then y, domain units, sample 0 the start);
``d`` is the largest step of a level (domain units; a scalar, or one per step ``(M,)`` under an endurance
limit, zero once the robot has stopped); headings are radians counter-clockwise from +x.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

Array = NDArray[np.float64]
Cache = tuple[Array, ...]
"""What a rollout keeps for its adjoint (model-specific intermediate arrays)."""


class MotionSpec(BaseModel):
    """Base of a motion model's problem-file entry (``team[i].motion``): the model's name and top speed."""

    model_config = ConfigDict(extra="forbid")

    model: str
    max_speed: float = Field(gt=0, description="domain units per second")


class MotionModel(ABC):
    """One robot type's motion: bounds, rollout, adjoint, initial controls, follower and checks.

    An instance holds the type's parameters (``step``: the largest distance per fine sample,
    ``max_speed * dt``, domain units; a subclass adds its own, e.g. the diff drive's curvature bound).
    """

    name: ClassVar[str]
    """The registry name, the problem file's ``motion.model``."""
    spec: ClassVar[type[MotionSpec]]
    """The pydantic model of the problem file's ``motion`` entry for this model."""
    ground: ClassVar[bool]
    """Whether the robot drives on the ground (True) or flies (False)."""
    folds: ClassVar[bool]
    """Whether paths are optimised unfolded and reflected into the domain at its walls (folding never
    lengthens a step, so it must also keep every other bound of the model). Models that do not fold are held
    inside by the boundary penalty (:class:`~planner.objective.BoundaryTerm`)."""
    repairable: ClassVar[bool]
    """Whether finished paths are made exact for zones and return-to-start by :mod:`planner.repair` (a
    route of straight segments must then be drivable). Models that are not repaired keep a clearance from
    their zones and have their penalties raised until they hold."""
    stops_at_path_end: ClassVar[bool]
    """Whether :meth:`follow` holds the robot at the end of a short polyline (False: it drives on at full
    speed, so a caller must give it a polyline long enough for the horizon)."""

    def __init__(self, step: float) -> None:
        self.step = float(step)

    @classmethod
    @abstractmethod
    def from_spec(cls, motion: MotionSpec, dt: float) -> MotionModel:
        """The model of a validated problem-file entry ``motion`` at sample interval ``dt`` seconds."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}(step={self.step!r})"

    # ---- derived properties ---------------------------------------------------------------------
    @property
    def needs_boundary(self) -> bool:
        """Whether the optimiser needs the boundary penalty to keep this model's paths in the domain."""
        return not self.folds

    @property
    def turn_margin(self) -> float:
        """Distance from the domain's edges (domain units) a planned pattern keeps so that the robot's
        turns stay inside (0: turns anywhere).
        """
        return 0.0

    def param_width(self, m: int) -> int:
        """Parameters per robot for ``m`` steps."""
        return math.prod(self.param_shape(1, m))

    # ---- parameters and rollouts ------------------------------------------------------------------
    @abstractmethod
    def param_shape(self, n: int, m: int) -> tuple[int, ...]:
        """Shape of the parameter array of a block of ``n`` robots and ``m`` steps."""

    @abstractmethod
    def rollout(self, params: Array, d: float | Array, start: Array) -> tuple[Array, Cache]:
        """Positions ``(2, n, M+1)`` from ``params`` (:meth:`param_shape`) and starts ``(n, 2)``; and the
        cache :meth:`backward` needs.
        """

    @abstractmethod
    def backward(self, g: Array, params: Array, cache: Cache, d: float | Array) -> tuple[Array, Array]:
        """Gradients w.r.t. ``params`` and the starts ``(n, 2)``, from ``g = dE/dpos`` ``(2, n, M+1)``."""

    @abstractmethod
    def refine(self, params: Array, m_new: int, ratio: int) -> Array:
        """Parameters at a level ``ratio`` times finer (``m_new`` steps) driving the same path.

        Each control is repeated ``ratio`` times; since the step of the finer level is ``1/ratio`` of the
        coarser one, every bound still holds.
        """

    @abstractmethod
    def random_controls(self, rngs: Sequence[np.random.Generator], headings: Sequence[float], m: int) -> Array:
        """Small random controls of ``m`` steps for a block, one generator and drift heading per robot."""

    @abstractmethod
    def controls_from_positions(self, xy: Array, m: int, factor: int) -> Array:
        """Parameters whose rollout follows fine paths ``xy`` ``(n, T, 2)`` at a level of ``m`` steps of
        ``factor`` fine samples (steps and turns clipped inside their bounds, so corners are cut a little).
        """

    # ---- finished paths ---------------------------------------------------------------------------
    @abstractmethod
    def follow(self, poly: Array, n: int) -> Array:
        """``n`` samples ``(n, 2)`` driving the polyline ``poly`` ``(k, 2)`` from its first vertex within the
        model's bounds (the lawnmower's and the tour's path follower).
        """

    def drive(self, poly: Array, start: Array, n: int) -> Array:
        """``n`` samples ``(n, 2)`` following the polyline ``poly`` ``(k, 2)`` with :meth:`follow`, its repeated
        vertices dropped; ``n`` copies of ``start`` ``(2,)`` when fewer than two distinct vertices are left.
        """
        keep = np.r_[True, np.any(np.abs(np.diff(poly, axis=0)) > 0, axis=1)]
        poly = poly[keep]
        if len(poly) < 2:
            return np.repeat(np.asarray(start, dtype=np.float64).reshape(1, 2), n, axis=0)
        return self.follow(poly, n)

    def violations(self, xy: Array, tol: float) -> list[str]:
        """Which motion bounds a finished path ``(T, 2)`` breaks, as phrases ("exceeds its speed", ...).

        ``tol`` is an absolute tolerance in domain units. The base class checks the step length against
        :attr:`step`.
        """
        steps = np.linalg.norm(np.diff(xy, axis=0), axis=1)
        return ["exceeds its speed"] if steps.size and steps.max() > self.step * (1 + 1e-9) + tol else []


def sampled_steps(xy: Array, m: int, factor: int) -> Array:
    """The displacements ``(n, m, 2)`` between the samples ``0, factor, 2 factor, ...`` of paths ``(n, T, 2)``
    (the last sample repeated past the end).
    """
    idx = np.minimum(np.arange(m + 1) * factor, xy.shape[1] - 1)
    pts = xy[:, idx, :]
    out: Array = np.diff(pts, axis=1)
    return out


def tail_sums(g: Array) -> tuple[Array, Array]:
    """``G[..., s] = sum_{t >= s+1} g[..., t]`` over the last axis, and ``sum_t g[..., t]``."""
    total = g.sum(axis=-1)
    out: Array = total[..., None] - np.cumsum(g[..., :-1], axis=-1)
    return out, total
