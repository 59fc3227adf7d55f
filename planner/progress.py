"""Progress of a planning run: work units counted against the declared total, reported to the callback.

Progress is counted in *units*: one unit per budgeted L-BFGS iteration of a time level (a level that stops
early is topped up to its budget when it ends). Each start-location method (:mod:`planner.methods`)
declares the units of each of its stages from the runner's own schedule helpers
(:meth:`~planner.runner.Runner.optimisation_units`, :meth:`~planner.runner.Runner.halving_units`) and runs
every stage under :meth:`Tracker.stage`; so the fraction reported is the work done, and a mismatch between
the declaration and the work shows as ``overflow`` (work beyond a stage's units) or ``shortfall``
(declared work not done), both in ``PlanResult.info["work"]``. A stage whose work depends on what it finds
(a start search by coordinate descent, which stops when no move improves) is *elastic*
(:attr:`Tracker.elastic`): it is declared at its expected units, grows when it does more and shrinks to
what it did when it ends, so its declaration is the work done.

With an :class:`~planner.estimate.Estimate` (:meth:`Tracker.price`) every report also carries the predicted
wall time and the seconds left: each stage's share of the estimate, scaled by the share of its units done.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING

from planner.result import PlanProgress

if TYPE_CHECKING:
    from planner.estimate import Estimate

Callback = Callable[[PlanProgress], None]
"""What :func:`planner.plan` calls with each :class:`~planner.result.PlanProgress`."""


def remaining_seconds(estimate_s: float, elapsed_s: float, fraction: float) -> float:
    """Seconds left of a run estimated at ``estimate_s`` that has run ``elapsed_s`` and done ``fraction``
    (0..1) of its priced work: the estimate's rest, corrected by the pace so far once a tenth is done.
    """
    fraction = min(max(fraction, 0.0), 1.0)
    planned_rest = max(0.0, estimate_s * (1.0 - fraction))
    if fraction < 0.1 or elapsed_s <= 0:
        return max(0.0, estimate_s - elapsed_s)
    pace = elapsed_s / max(1e-9, fraction * estimate_s)  # > 1: slower than estimated
    weight = min(1.0, (fraction - 0.1) / 0.4)  # trust the pace more as more is done
    return float(planned_rest * ((1.0 - weight) + weight * pace))


class Cancelled(Exception):
    """Raised inside the planner when the callback asked to stop (by raising ``StopIteration``)."""


class Tracker:
    """Counts work units against the declared total and calls the user's callback (throttled)."""

    def __init__(self, callback: Callback | None, interval_s: float) -> None:
        self.callback = callback
        self.total = 1
        self.done = 0
        self.cap = 0
        self.overflow = 0
        self.shortfall = 0
        self.interval = interval_s
        self.last = -math.inf
        self.fraction = 0.0
        self.best: float | None = None
        self.iterations = 0
        self.stages: dict[str, int] = {}
        self.seconds: dict[str, float] = {}
        self.stage_done: dict[str, int] = {}
        self.current = ""
        self.estimate: Estimate | None = None
        self.t_start = time.perf_counter()
        self.deadline: float | None = None
        self.elastic: set[str] = set()
        self.resized = 0

    def price(self, estimate: Estimate, t_start: float, deadline: float | None) -> None:
        """Report ``estimate`` and the seconds left from now on (``t_start``: when the run began, a
        ``time.perf_counter`` value, like ``deadline``).
        """
        self.estimate = estimate
        self.t_start = t_start
        self.deadline = deadline

    def priced_fraction(self) -> float:
        """Share of the estimated seconds done: the set-up, then each stage's share by its units done."""
        est = self.estimate
        if est is None or est.seconds <= 0:
            return self.done / max(1, self.total)
        got = est.stages.get("setup", 0.0)
        for name, declared in self.stages.items():
            got += est.stages.get(name, 0.0) * min(1.0, self.stage_done.get(name, 0) / max(1, declared))
        return min(1.0, got / est.seconds)

    def remaining_s(self) -> float | None:
        """Predicted seconds left (never past the deadline), or None without an estimate."""
        if self.estimate is None:
            return None
        now = time.perf_counter()
        left = remaining_seconds(self.estimate.seconds, now - self.t_start, self.priced_fraction())
        if self.deadline is not None:
            left = min(left, max(0.0, self.deadline - now))
        return left

    def report(self, stage: str, message: str, force: bool = False) -> None:
        """Call the callback (at most every ``interval`` seconds unless ``force``)."""
        if self.callback is None:
            return
        now = time.perf_counter()
        if not force and now - self.last < self.interval:
            return
        self.last = now
        self.fraction = max(self.fraction, min(1.0, self.done / max(1, self.total)))
        estimate_s = None if self.estimate is None else self.estimate.seconds
        remaining = 0.0 if stage == "done" and estimate_s is not None else self.remaining_s()
        self.callback(PlanProgress(self.fraction, stage, message, self.best, estimate_s, remaining))

    @contextmanager
    def stage(self, name: str, units: int) -> Iterator[None]:
        """Run a stage declared to cost ``units``; on exit the count is set to the stage's end."""
        self.cap = self.done + units
        self.stages[name] = self.stages.get(name, 0) + units
        self.current = name
        t0 = time.perf_counter()
        try:
            yield
        finally:
            left = max(0, self.cap - self.done)
            if name in self.elastic:  # ended before its expected units: the declaration shrinks to the work
                self.stages[name] -= left
                self.total = max(1, self.total - left)
                self.resized -= left
                self.cap = self.done
            else:
                self.shortfall += left
                self.stage_done[name] = self.stage_done.get(name, 0) + left
                self.done = self.cap
            self.seconds[name] = self.seconds.get(name, 0.0) + time.perf_counter() - t0

    def tick(self, n: int = 1) -> None:
        """Count ``n`` units of work (beyond the stage's declared units they count as overflow, or, in an
        elastic stage, grow its declaration).
        """
        room = max(0, self.cap - self.done)
        if n > room and self.current in self.elastic:
            grow = n - room
            self.cap += grow
            self.total += grow
            self.stages[self.current] = self.stages.get(self.current, 0) + grow
            self.resized += grow
            room = n
        used = min(room, n)
        self.done += used
        self.stage_done[self.current] = self.stage_done.get(self.current, 0) + used
        self.overflow += n - used
