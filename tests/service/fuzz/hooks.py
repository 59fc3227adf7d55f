"""schemathesis hooks of the API fuzz runs: real data half of the time, so the stateful runs get past the gates.

Random bytes are never a GeoTIFF and random JSON is never a damage layer that parses, so without help every
upload and almost every execution is refused and the operations behind them (a raster, a job, its results)
are reached only with ids that do not exist. Just before a positive case is sent, half of them get a
real small GeoTIFF (``POST /rasters``) or valid inputs around whatever raster the generated (or linked)
body names (``POST /processes/*/execution``).

``ERGOSAR_FUZZ_GEOTIFF`` names the GeoTIFF (written by :func:`write_geotiff`).
"""

from __future__ import annotations

import os
import zlib
from pathlib import Path
from typing import Any

import schemathesis
from schemathesis import GenerationMode

UTM_ORIGIN = (740_000.0, 3_740_000.0)  # EPSG:32616, west and north edges, metres
SIZE = 64
CELL_M = 2.0


def write_geotiff(path: Path) -> Path:
    """Write a small georeferenced GeoTIFF (``SIZE`` x ``SIZE``, ``CELL_M`` metres, EPSG:32616)."""
    import numpy as np
    import rasterio
    from affine import Affine

    x0, y0 = UTM_ORIGIN
    data = (np.arange(SIZE * SIZE, dtype=np.uint16).reshape(SIZE, SIZE) % 251).astype("uint8")
    profile = {
        "driver": "GTiff", "width": SIZE, "height": SIZE, "count": 1, "dtype": "uint8",
        "crs": "EPSG:32616", "transform": Affine(CELL_M, 0.0, x0, 0.0, -CELL_M, y0),
    }  # fmt: skip
    with rasterio.open(path, "w", **profile) as ds:
        ds.write(data, 1)
    return path


def _lonlat_box(fx0: float, fy0: float, fx1: float, fy1: float) -> list[list[list[float]]]:
    from pyproj import Transformer

    to_ll = Transformer.from_crs("EPSG:32616", "EPSG:4326", always_xy=True)
    x0, y0 = UTM_ORIGIN
    extent = SIZE * CELL_M
    ring = [(fx0, fy0), (fx1, fy0), (fx1, fy1), (fx0, fy1), (fx0, fy0)]
    return [[list(to_ll.transform(x0 + fx * extent, y0 - extent + fy * extent)) for fx, fy in ring]]


def _fc(features: list[tuple[dict[str, Any], list[list[list[float]]]]]) -> dict[str, Any]:
    return {
        "type": "FeatureCollection",
        "features": [
            {"type": "Feature", "properties": props, "geometry": {"type": "Polygon", "coordinates": coords}}
            for props, coords in features
        ],
    }


def valid_inputs(process: str, href: str) -> dict[str, Any]:
    """Inputs of ``process`` that pass every check, on the raster at ``href`` (the fuzz GeoTIFF)."""
    damage = _fc([({"damage": "destroyed"}, _lonlat_box(0.5, 0.5, 0.8, 0.8))])
    zones = _fc([({"name": "z", "robot_types": ["uav"]}, _lonlat_box(0.1, 0.1, 0.3, 0.3))])
    inputs: dict[str, Any] = {"orthomosaic": {"href": href}, "damage": damage, "start_zones": zones}
    if process == "plan-search":
        inputs.update(
            team=[{"name": "uav", "count": 1, "motion": {"model": "integrator", "max_speed": 2.0}}],
            horizon_s=10,
            options={"planning_grid": 16, "n_coefficients": 4, "max_iterations": 3, "screen_budget": 2,
                     "screen_iterations": 2, "refine_top": 1, "levels": 1, "baseline": False},
        )  # fmt: skip
    return inputs


def _tiff() -> bytes:
    return Path(os.environ["ERGOSAR_FUZZ_GEOTIFF"]).read_bytes()


def _positive(case: Any) -> bool:
    meta = case.meta
    return (
        meta is not None
        and meta.generation.mode == GenerationMode.POSITIVE
        and all(c.mode == GenerationMode.POSITIVE for c in meta.components.values())
    )


@schemathesis.hook
def before_call(context: schemathesis.HookContext, case: Any, kwargs: dict[str, Any]) -> None:
    """Half of the positive uploads and executions carry real data (negative cases never)."""
    body = case.body
    if not isinstance(body, dict) or not _positive(case) or zlib.crc32(str(case.id).encode()) % 2:
        return
    label = case.operation.label
    if label == "POST /rasters" and isinstance(body.get("file"), bytes | str):
        body["file"] = _tiff()
        # schemathesis would revalidate the changed body and count one holding bytes as invalid (a negative
        # case); this is a real GeoTIFF in the documented part, so it stays a positive case
        case._sync_validated_hashes()
        return
    for process in ("plan-search", "information-map"):
        if label == f"POST /processes/{process}/execution":
            generated = body.get("inputs") if isinstance(body.get("inputs"), dict) else {}
            ortho = generated.get("orthomosaic")
            href = str(ortho.get("href", "/rasters/unknown")) if isinstance(ortho, dict) else "/rasters/unknown"
            body["inputs"] = valid_inputs(process, href)
