"""Errors raised by the geo layer.

Every error carries a user-safe message: it says what is wrong with the input and how to fix it, and
never contains a traceback, a server path the user did not give, or library internals. The service maps
these classes to problem documents (``service/problems.py``); ``geo`` itself never imports the service.
"""

from __future__ import annotations


class GeoError(Exception):
    """Base class of every error raised by :mod:`geo`."""


class RasterError(GeoError, ValueError):
    """The orthomosaic cannot be used: not a GeoTIFF, corrupt, truncated, too large, not georeferenced."""


class InvalidGeometryError(GeoError, ValueError):
    """A polygon or point input is malformed (bad JSON structure, coordinates out of range, ...)."""


class CRSError(GeoError, ValueError):
    """A coordinate reference system is missing, unknown, or does not match the data."""


class EmptySceneError(GeoError, ValueError):
    """Nothing is left to plan on: no valid footprint, or every damage polygon was dropped."""


class NoStartZoneError(GeoError, ValueError):
    """A robot type has no allowed start zone inside the mosaic's valid footprint.

    Parameters
    ----------
    robot_type
        The name of the robot type that has nowhere to start.
    message
        The full user-safe message.
    """

    def __init__(self, robot_type: str, message: str) -> None:
        super().__init__(message)
        self.robot_type = robot_type
