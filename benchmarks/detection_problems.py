"""Problems for the detection benchmarks: five synthetic maps and a Lahaina-like real site.

Synthetic (as in ../shared/docs/detection-objective.md): Gaussian mixtures of 2-5 components on the unit
square, three start areas on the edges, 4 integrator robots at step 0.005, T = 800, point sensors (the
planner's default coverage radius, 0.02 x sqrt 2).

Real site: the Lahaina damage labels (../shared/data/real/lahaina/damage_labels.geojson) over a
2.2 x 1.8 km canvas in UTM 4N centred on the labelled buildings, rasterised at 5 m with shapely and
pyproj (no geo): a uniform background holding 75% of the mass, the buildings 25% (damaged ones four times
the weight per square metre of undamaged ones). Team: 2 UAVs (integrator 8 m/s, Gaussian sigma 25 m,
p 0.6) + 2 UGVs (diff drive 2 m/s, curvature <= 0.2 / m, sigma 6 m, p 0.95), 600 s at dt 2 s, start
zones on the edges of the canvas.
"""

from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
LAHAINA = ROOT.parent / "shared" / "data" / "real" / "lahaina" / "damage_labels.geojson"
SITE_W, SITE_H, CELL = 2200.0, 1800.0, 5.0


def synthetic_doc(i: int, **over: Any) -> dict[str, Any]:
    """Synthetic map ``i`` (seeded) as a problem document; ``over`` replaces top-level fields."""
    rng = np.random.default_rng([2026, i])
    n = int(rng.integers(2, 6))
    w = rng.dirichlet(np.ones(n) * 2)
    means, covs = [], []
    for _ in range(n):
        means.append(rng.uniform(0.15, 0.85, 2).tolist())
        s1, s2 = rng.uniform(0.04, 0.12, 2)
        th = rng.uniform(0, np.pi)
        rot = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
        covs.append((rot @ np.diag([s1**2, s2**2]) @ rot.T).tolist())
    regions = []
    for edge in rng.permutation(4)[:3]:
        c = float(rng.uniform(0.2, 0.8))
        if edge == 0:
            r = [[c - 0.08, 0.0], [c + 0.08, 0.0], [c + 0.08, 0.05], [c - 0.08, 0.05]]
        elif edge == 1:
            r = [[c - 0.08, 0.95], [c + 0.08, 0.95], [c + 0.08, 1.0], [c - 0.08, 1.0]]
        elif edge == 2:
            r = [[0.0, c - 0.08], [0.05, c - 0.08], [0.05, c + 0.08], [0.0, c + 0.08]]
        else:
            r = [[0.95, c - 0.08], [1.0, c - 0.08], [1.0, c + 0.08], [0.95, c + 0.08]]
        regions.append(r)
    doc: dict[str, Any] = {
        "domain": {"width": 1.0, "height": 1.0},
        "information_map": {"gmm": {"weights": w.tolist(), "means": means, "covariances": covs}, "resolution": 200},
        "n_coefficients": 10,
        "horizon_steps": 800,
        "dt": 1.0,
        "team": [
            {
                "name": "uav",
                "count": 4,
                "motion": {"model": "integrator", "max_speed": 0.005},
                "sensor": {"model": "point"},
                "start_regions": regions,
            }
        ],
        "method": "multi_optimized",
        "seed": 0,
    }
    doc.update(over)
    return doc


@lru_cache(maxsize=1)
def lahaina_grid() -> tuple[tuple[tuple[float, ...], ...], float]:
    """The site's map (rows bottom-up, 5 m cells) and the share of its mass on buildings."""
    import pyproj
    import shapely
    from shapely.geometry import shape

    doc = json.loads(LAHAINA.read_text())
    to_utm = pyproj.Transformer.from_crs("EPSG:4326", "EPSG:32604", always_xy=True)

    def project(xy: np.ndarray) -> np.ndarray:
        x, y = to_utm.transform(xy[:, 0], xy[:, 1])
        return np.column_stack([x, y])

    buildings: list[tuple[Any, float]] = []
    for f in doc["features"]:
        cls = f["properties"].get("class", "")
        if cls not in ("Building", "Damaged Building"):
            continue
        g = shapely.make_valid(shapely.transform(shape(f["geometry"]), project))
        buildings.append((g, 1.0 if cls == "Damaged Building" else 0.25))
    b = np.array([g.bounds for g, _ in buildings])
    cx, cy = 0.5 * (b[:, 0].min() + b[:, 2].max()), 0.5 * (b[:, 1].min() + b[:, 3].max())
    x0, y0 = cx - SITE_W / 2, cy - SITE_H / 2
    nx, ny = int(SITE_W / CELL), int(SITE_H / CELL)
    weight = np.zeros((ny, nx))
    for g, w in buildings:
        gx0, gy0, gx1, gy1 = g.bounds
        i0, i1 = max(0, int((gx0 - x0) // CELL)), min(nx, int((gx1 - x0) // CELL) + 1)
        j0, j1 = max(0, int((gy0 - y0) // CELL)), min(ny, int((gy1 - y0) // CELL) + 1)
        if i1 <= i0 or j1 <= j0:
            continue
        ii, jj = np.meshgrid(np.arange(i0, i1), np.arange(j0, j1))
        cells = shapely.box(x0 + ii * CELL, y0 + jj * CELL, x0 + (ii + 1) * CELL, y0 + (jj + 1) * CELL)
        area = shapely.area(shapely.intersection(cells, g))
        weight[j0:j1, i0:i1] += w * area / (CELL * CELL)
    background = np.full((ny, nx), 1.0)
    grid = 0.75 * background / background.sum() + 0.25 * weight / weight.sum()
    share = 0.25
    return tuple(tuple(float(v) for v in row) for row in np.round(grid, 12)), share


def lahaina_doc(**over: Any) -> dict[str, Any]:
    """The real-site problem document; ``over`` replaces top-level fields."""
    grid, _ = lahaina_grid()
    doc: dict[str, Any] = {
        "domain": {"width": SITE_W, "height": SITE_H},
        "information_map": {"grid": [list(r) for r in grid]},
        "n_coefficients": "auto",
        "horizon_steps": 301,
        "dt": 2.0,
        "team": [
            {
                "name": "uav",
                "count": 2,
                "motion": {"model": "integrator", "max_speed": 8.0},
                "sensor": {"model": "gaussian", "sigma": 25.0, "detection_prob": 0.6},
                "start_regions": [
                    [[0.0, 700.0], [60.0, 700.0], [60.0, 1100.0], [0.0, 1100.0]],
                    [[900.0, 0.0], [1300.0, 0.0], [1300.0, 60.0], [900.0, 60.0]],
                ],
            },
            {
                "name": "ugv",
                "count": 2,
                "motion": {"model": "diff_drive", "max_speed": 2.0, "max_curvature": 0.2},
                "sensor": {"model": "gaussian", "sigma": 6.0, "detection_prob": 0.95},
                "start_regions": [
                    [[300.0, 0.0], [600.0, 0.0], [600.0, 40.0], [300.0, 40.0]],
                    [[2160.0, 600.0], [2200.0, 600.0], [2200.0, 900.0], [2160.0, 900.0]],
                ],
            },
        ],
        "method": "multi_optimized",
        "seed": 0,
    }
    doc.update(over)
    return doc
