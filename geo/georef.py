"""The georeference: domain metres <-> raster CRS <-> WGS84.

The planner works on the rectangle ``[0, width_m] x [0, height_m]`` in metres, x east, y north, origin at
the lower-left corner of the planning grid. The planning grid has ``shape = (ny, nx)`` cells; grids handed
to the planner have row 0 at the bottom (y = 0), while rasters (GeoTIFF) have row 0 at the top, so
:meth:`Georeference.grid_to_raster` flips rows.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
import numpy.typing as npt
import pyproj
from affine import Affine
from pyproj.aoi import AreaOfInterest
from pyproj.database import query_utm_crs_info

from geo.errors import CRSError

FloatArray = npt.NDArray[np.float64]


@lru_cache(maxsize=64)
def _transformer(src: str, dst: str) -> pyproj.Transformer:
    """A cached ``always_xy`` transformer (x = easting / longitude first)."""
    return pyproj.Transformer.from_crs(pyproj.CRS.from_user_input(src), pyproj.CRS.from_user_input(dst), always_xy=True)


def crs_string(crs: Any) -> str:
    """Return ``"EPSG:<code>"`` when the CRS has an exact EPSG code, else its WKT.

    Parameters
    ----------
    crs
        Anything :func:`pyproj.CRS.from_user_input` accepts (a rasterio CRS, ``"EPSG:32615"``, WKT, ...).
        Text is looked up in a cache: every job submission names the same few CRSs, and building a
        :class:`pyproj.CRS` costs about 0.1 ms.
    """
    return _crs_string_of_text(crs if isinstance(crs, str) else crs.to_wkt() if hasattr(crs, "to_wkt") else str(crs))


@lru_cache(maxsize=256)
def _crs_string_of_text(text: str) -> str:
    try:
        c = pyproj.CRS.from_user_input(text)
    except pyproj.exceptions.CRSError as exc:
        raise CRSError(f"unknown coordinate reference system {text[:80]!r}: give an EPSG code") from exc
    code = c.to_epsg(min_confidence=100)
    if code is not None:
        return f"EPSG:{code}"
    return str(c.to_wkt())


@lru_cache(maxsize=256)
def is_geographic(crs: str) -> bool:
    """Whether ``crs`` (text pyproj reads: ``"EPSG:4326"``, WKT, a URN) is geographic (degrees); cached.

    Raises
    ------
    pyproj.exceptions.CRSError
        When pyproj does not know the CRS.
    """
    return bool(pyproj.CRS.from_user_input(crs).is_geographic)


def metres_per_unit(crs: str) -> float:
    """Metres per linear unit of a projected CRS (1.0 for metre CRSs, 0.3048 for international feet)."""
    c = pyproj.CRS.from_user_input(crs)
    if not c.is_projected:
        raise CRSError(f"{crs[:80]} is not a projected CRS; the planning grid needs metres")
    factor = c.axis_info[0].unit_conversion_factor
    return float(factor)


def utm_crs_for(lon: float, lat: float) -> str:
    """The WGS84 UTM zone CRS containing ``(lon, lat)`` (degrees), e.g. ``"EPSG:32604"`` for Maui."""
    infos = query_utm_crs_info(datum_name="WGS 84", area_of_interest=AreaOfInterest(lon, lat, lon, lat), contains=False)
    for info in infos:
        if info.code.startswith(("326", "327")):
            return f"EPSG:{info.code}"
    zone = int((lon + 180.0) // 6.0) % 60 + 1
    return f"EPSG:{(32600 if lat >= 0 else 32700) + zone}"


def transform_xy(src: str, dst: str, xy: npt.ArrayLike) -> FloatArray:
    """Transform points ``(N, 2)`` (x/easting/longitude first) from CRS ``src`` to CRS ``dst``."""
    a = np.asarray(xy, dtype=np.float64)
    if src == dst:
        return a.copy()
    flat = a.reshape(-1, 2)
    x, y = _transformer(src, dst).transform(flat[:, 0], flat[:, 1])
    return np.column_stack([x, y]).reshape(a.shape)


@dataclass(frozen=True)
class Georeference:
    """Affine link between domain metres, the working CRS and WGS84.

    Attributes
    ----------
    crs
        The working (projected) CRS, ``"EPSG:<code>"`` or WKT. It is the mosaic's CRS, or the local UTM
        zone when the mosaic is in a geographic CRS.
    origin
        ``(x0, y0)``: the CRS coordinates of the domain origin (lower-left corner of the planning grid).
    width_m, height_m
        Extent of the domain in metres along x (east) and y (north).
    shape
        ``(ny, nx)``: planning-grid rows and columns.
    unit_m
        Metres per CRS linear unit (1 for UTM).

    Notes
    -----
    Domain -> CRS is ``X = x0 + x / unit_m``, ``Y = y0 + y / unit_m``; the inverse is exact up to float
    rounding. CRS <-> WGS84 goes through pyproj with ``always_xy=True`` (lon first).
    """

    crs: str
    origin: tuple[float, float]
    width_m: float
    height_m: float
    shape: tuple[int, int]
    unit_m: float = 1.0

    @property
    def cell_size_m(self) -> tuple[float, float]:
        """``(dx, dy)``: planning cell size in metres along x and y."""
        ny, nx = self.shape
        return self.width_m / nx, self.height_m / ny

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """``(left, bottom, right, top)`` of the domain in the working CRS."""
        x0, y0 = self.origin
        return x0, y0, x0 + self.width_m / self.unit_m, y0 + self.height_m / self.unit_m

    @property
    def grid_transform(self) -> Affine:
        """Affine of the planning grid as a north-up raster: pixel ``(col, row)`` -> CRS ``(X, Y)``.

        Row 0 is the top (north) row, as in a GeoTIFF; the planner's grid is the same array flipped.
        """
        ny, nx = self.shape
        left, _bottom, right, top = self.bounds
        return Affine((right - left) / nx, 0.0, left, 0.0, -(top - _bottom) / ny, top)

    def domain_to_crs(self, xy: npt.ArrayLike) -> FloatArray:
        """Domain metres ``(..., 2)`` (x east, y north, origin lower-left) -> working-CRS coordinates."""
        a = np.asarray(xy, dtype=np.float64)
        out = np.empty_like(a)
        out[..., 0] = self.origin[0] + a[..., 0] / self.unit_m
        out[..., 1] = self.origin[1] + a[..., 1] / self.unit_m
        return out

    def crs_to_domain(self, xy: npt.ArrayLike) -> FloatArray:
        """Working-CRS coordinates ``(..., 2)`` -> domain metres (inverse of :meth:`domain_to_crs`)."""
        a = np.asarray(xy, dtype=np.float64)
        out = np.empty_like(a)
        out[..., 0] = (a[..., 0] - self.origin[0]) * self.unit_m
        out[..., 1] = (a[..., 1] - self.origin[1]) * self.unit_m
        return out

    def domain_to_wgs84(self, xy: npt.ArrayLike) -> FloatArray:
        """Domain metres ``(..., 2)`` -> WGS84 ``(lon, lat)`` degrees."""
        return transform_xy(self.crs, "EPSG:4326", self.domain_to_crs(xy))

    def wgs84_to_domain(self, lonlat: npt.ArrayLike) -> FloatArray:
        """WGS84 ``(lon, lat)`` degrees ``(..., 2)`` -> domain metres."""
        return self.crs_to_domain(transform_xy("EPSG:4326", self.crs, lonlat))

    def grid_to_raster(self, grid: npt.ArrayLike) -> npt.NDArray[Any]:
        """A planner grid (row 0 at y = 0, the south edge) -> a raster array (row 0 at the north edge)."""
        return np.flipud(np.asarray(grid))

    def raster_to_grid(self, raster: npt.ArrayLike) -> npt.NDArray[Any]:
        """A raster array (row 0 north) -> a planner grid (row 0 south); inverse of :meth:`grid_to_raster`."""
        return np.flipud(np.asarray(raster))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description (CRS, origin, extent, grid shape, cell size, WGS84 bounds)."""
        left, bottom, right, top = self.bounds
        corners = self.domain_to_wgs84(
            np.array([[0.0, 0.0], [self.width_m, 0.0], [self.width_m, self.height_m], [0.0, self.height_m]])
        )
        return {
            "crs": self.crs,
            "origin": [self.origin[0], self.origin[1]],
            "width_m": self.width_m,
            "height_m": self.height_m,
            "shape": [self.shape[0], self.shape[1]],
            "cell_size_m": list(self.cell_size_m),
            "unit_m": self.unit_m,
            "bounds": [left, bottom, right, top],
            "bounds_wgs84": [
                float(corners[:, 0].min()),
                float(corners[:, 1].min()),
                float(corners[:, 0].max()),
                float(corners[:, 1].max()),
            ],
        }
