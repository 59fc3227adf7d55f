"""Errors raised by the planner. None of them knows about HTTP; ``service.problems`` maps them."""

from __future__ import annotations


class PlannerError(Exception):
    """Base class of every error the planner raises on purpose."""


class InvalidProblemError(PlannerError, ValueError):
    """The problem is well-formed JSON but cannot be planned (e.g. a degenerate start region)."""


class InfeasibleTeamError(PlannerError, ValueError):
    """The team cannot be placed: a type has no usable start, or starts were given for the wrong robots."""


class ZoneInfeasibleError(InfeasibleTeamError):
    """No-go zones make a type unplannable: every start of the type lies in a zone closed to it, or the
    part of the site its starts can reach holds almost none of the information.

    ``zone`` names the zone (or zones, comma-separated) responsible, ``type_name`` the team entry.
    """

    def __init__(self, message: str, *, zone: str, type_name: str) -> None:
        super().__init__(message)
        self.zone = zone
        self.type_name = type_name
