"""Errors raised by the planner. None of them knows about HTTP; ``service.problems`` maps them."""

from __future__ import annotations


class PlannerError(Exception):
    """Base class of every error the planner raises on purpose."""


class InvalidProblemError(PlannerError, ValueError):
    """The problem is well-formed JSON but cannot be planned (e.g. a degenerate start region)."""


class InfeasibleTeamError(PlannerError, ValueError):
    """The team cannot be placed: a type has no usable start, or starts were given for the wrong robots."""
