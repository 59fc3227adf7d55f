"""Pictures for a web map: the orthomosaic and the information map as PNGs in Web Mercator, with bounds.

A web map (Leaflet, MapLibre) stretches an image overlay linearly between two corners in Web Mercator
(EPSG:3857). An image in UTM put there as it is would be off by the grid convergence (a few metres at the
edge of a few hundred metres), so both previews are warped to EPSG:3857 here and come with their bounds
as ``[[south, west], [north, east]]`` (Leaflet's ``LatLngBounds`` order) and ``[west, south, east,
north]``.

- :func:`orthomosaic_preview`: a decimated colour PNG (at most ``max_side`` pixels on the long side),
  transparent where there is no imagery;
- :func:`information_preview`: the information map as a heat PNG (the ``inferno`` colour map), opacity
  rising with the value, transparent where the map is 0.
"""

from __future__ import annotations

import io as _io
import os
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from affine import Affine
from rasterio.enums import Resampling
from rasterio.transform import array_bounds
from rasterio.warp import reproject, transform_bounds

from geo import io
from geo.georef import Georeference

WEB_MERCATOR = "EPSG:3857"

_INFERNO = np.array(
    [
        [0, 0, 4],
        [40, 11, 84],
        [101, 21, 110],
        [159, 42, 99],
        [212, 72, 66],
        [245, 125, 21],
        [250, 193, 39],
        [252, 255, 164],
    ],
    dtype=np.float64,
)
"""Eight stops of matplotlib's ``inferno`` (RGB 0-255), interpolated linearly (no plotting library needed)."""
_INFERNO_AT = np.linspace(0.0, 1.0, len(_INFERNO))


@dataclass(frozen=True)
class Preview:
    """A PNG and where it goes on the map.

    Attributes
    ----------
    png
        The encoded image.
    bounds_wgs84
        ``(west, south, east, north)`` degrees of the image's Web Mercator extent.
    size
        ``(width, height)`` pixels.
    """

    png: bytes
    bounds_wgs84: tuple[float, float, float, float]
    size: tuple[int, int]

    def to_dict(self, href: str | None = None) -> dict[str, Any]:
        """JSON for a viewer: ``bounds`` ``[[s, w], [n, e]]``, ``bbox`` ``[w, s, e, n]``, size, href."""
        w, s, e, n = self.bounds_wgs84
        out: dict[str, Any] = {"bounds": [[s, w], [n, e]], "bbox": [w, s, e, n], "size": list(self.size)}
        if href is not None:
            out["href"] = href
        return out


def _warp(
    bands: npt.NDArray[np.float32], transform: Affine, crs: str, max_side: int, resampling: Resampling
) -> tuple[npt.NDArray[np.float32], tuple[float, float, float, float]]:
    """Warp ``(b, rows, cols)`` to Web Mercator (NaN outside); returns the array and its WGS84 bounds."""
    b, rows, cols = bands.shape
    left, bottom, right, top = array_bounds(rows, cols, transform)
    # GDAL's calculate_default_transform builds a VRT, which GDAL_SKIP=VRT forbids: size the grid here
    ml, mb, mr, mt = transform_bounds(crs, WEB_MERCATOR, left, bottom, right, top, densify_pts=64)
    res = max(mr - ml, mt - mb) / max(1, min(max_side, max(rows, cols)))
    w, h = max(1, round((mr - ml) / res)), max(1, round((mt - mb) / res))
    dst_tf = Affine(res, 0.0, ml, 0.0, -res, mt)
    out = np.full((b, h, w), np.nan, dtype=np.float32)
    for i in range(b):
        reproject(
            source=bands[i],
            destination=out[i],
            src_transform=transform,
            src_crs=crs,
            dst_transform=dst_tf,
            dst_crs=WEB_MERCATOR,
            resampling=resampling,
            src_nodata=np.nan,
            dst_nodata=np.nan,
        )
    l2, b2, r2, t2 = array_bounds(h, w, dst_tf)
    west, south, east, north = transform_bounds(WEB_MERCATOR, "EPSG:4326", l2, b2, r2, t2)
    return out, (float(west), float(south), float(east), float(north))


def _png(rgba: npt.NDArray[np.uint8]) -> bytes:
    from PIL import Image

    buf = _io.BytesIO()
    Image.fromarray(np.ascontiguousarray(rgba), mode="RGBA").save(buf, format="PNG", optimize=True)
    return buf.getvalue()


def orthomosaic_preview(
    path: str | os.PathLike[str],
    *,
    max_side: int = 1024,
    fill_value: float | None = None,
    fill_tolerance: float = 0.0,
) -> Preview:
    """A decimated colour PNG of a GeoTIFF in Web Mercator, transparent outside the imagery.

    Parameters
    ----------
    path
        Local GeoTIFF (opened through :func:`geo.io.read_preview`).
    max_side
        Largest side of the PNG, pixels.
    fill_value, fill_tolerance
        As :class:`geo.SceneOptions`: a painted collar shown transparent.
    """
    rgb, valid, transform, crs = io.read_preview(
        path, max_side=max_side, fill_value=fill_value, fill_tolerance=fill_tolerance
    )
    bands = np.concatenate([rgb.astype(np.float32), valid[None].astype(np.float32) * 255.0])
    bands[:, ~valid] = np.nan
    warped, bounds = _warp(bands, transform, crs, max_side, Resampling.bilinear)
    ok = np.isfinite(warped).all(axis=0)
    rgba = np.zeros((warped.shape[1], warped.shape[2], 4), dtype=np.uint8)
    rgba[..., :3] = np.clip(np.nan_to_num(warped[:3]), 0, 255).transpose(1, 2, 0).astype(np.uint8)
    rgba[..., 3] = np.where(ok, 255, 0).astype(np.uint8)
    return Preview(_png(rgba), bounds, (rgba.shape[1], rgba.shape[0]))


def information_preview(
    grid: npt.ArrayLike, georef: Georeference, *, max_side: int = 512, max_alpha: float = 0.8
) -> Preview:
    """The information map (planner grid, row 0 south) as a translucent heat PNG in Web Mercator.

    Colour: the ``inferno`` colour map (:data:`_INFERNO`) of the value over the map's maximum; opacity
    ``max_alpha`` times
    the square root of that ratio (low values faint, not invisible); 0 where the map is 0.
    """
    raster = georef.grid_to_raster(np.asarray(grid, dtype=np.float64)).astype(np.float32)
    raster[raster <= 0] = np.nan
    warped, bounds = _warp(
        raster[None], georef.grid_transform, georef.crs, max(max_side, max(raster.shape)), Resampling.nearest
    )
    v = warped[0]
    top = float(np.nanmax(v)) if np.isfinite(v).any() else 1.0
    ratio = np.nan_to_num(v / (top or 1.0), nan=0.0)
    rgba = np.zeros((*ratio.shape, 4), dtype=np.uint8)
    for c in range(3):
        rgba[..., c] = np.interp(ratio, _INFERNO_AT, _INFERNO[:, c]).astype(np.uint8)
    rgba[..., 3] = np.where(np.isfinite(v), np.sqrt(ratio) * max_alpha * 255, 0).astype(np.uint8)
    return Preview(_png(rgba), bounds, (rgba.shape[1], rgba.shape[0]))
