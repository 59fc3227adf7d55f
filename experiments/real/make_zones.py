"""Write the real-world suite's start zones (``<site>_zones.geojson``, CRS84) from the rectangles below.

The rectangles are in each site's projected CRS (metres), read off the imagery by eye (see README.md);
Lahaina has no imagery, so its zones are squares inside the labelled ``Background`` polygons (open ground).
Run ``.venv/bin/python experiments/real/make_zones.py`` to regenerate the committed files.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pyproj
import shapely
from shapely.geometry import box, mapping, shape

HERE = Path(__file__).resolve().parent
DATA = HERE.parents[1].parent / "shared" / "data" / "real"

# site -> (CRS of the rectangles, [(name, robot types, (x0, y0, x1, y1), why)])
ZONES: dict[str, tuple[str, list[tuple[str, list[str], tuple[float, float, float, float], str]]]] = {
    "atlanta": (
        "EPSG:32616",
        [
            ("central-clearing", ["uav"], (733800, 3724930, 733830, 3724970), "bright open clearing, no canopy"),
            ("northwest-clearing", ["uav"], (733648, 3725055, 733675, 3725078), "open yard beside the houses"),
            ("west-road", ["ugv"], (733603, 3724895, 733615, 3724955), "the street along the west edge"),
            ("southwest-road", ["ugv"], (733632, 3724695, 733660, 3724708), "the road entering at the south-west"),
            ("east-lot", ["ugv"], (734022, 3724938, 734040, 3724962), "paved patch at the east edge"),
        ],
    ),
    "alexandria": (
        "EPSG:26918",
        [
            ("northwest-open-ground", ["uav"], (321510, 4297950, 321550, 4297995), "low open ground, no buildings"),
            ("southeast-lot", ["uav"], (322005, 4297620, 322045, 4297670), "open lot, no buildings"),
            ("west-street", ["ugv"], (321598, 4297700, 321612, 4297780), "north-south street between blocks"),
            ("south-street", ["ugv"], (321780, 4297556, 321850, 4297568), "east-west street at the south"),
        ],
    ),
    "webodm": (
        "EPSG:32615",
        [
            ("southwest-lawn", ["uav"], (576685, 5188140, 576700, 5188156), "open lawn, clear of trees"),
            ("north-lawn", ["uav"], (576724, 5188194, 576734, 5188204), "open lawn by the road"),
            ("parking-lot", ["ugv"], (576740, 5188152, 576755, 5188162), "the parking lot (cars visible)"),
            ("loop-road", ["ugv"], (576719, 5188174, 576727, 5188180), "the park's loop road"),
        ],
    ),
}

LAHAINA_CRS = "EPSG:32604"
LAHAINA_HALF = 60.0  # half side of a Lahaina zone square, metres


def _lahaina_zones() -> list[tuple[str, list[str], Any, str]]:
    """Squares centred inside the four largest ``Background`` polygons (UAV the two largest)."""
    doc = json.loads((DATA / "lahaina" / "damage_labels.geojson").read_text())
    t = pyproj.Transformer.from_crs("OGC:CRS84", LAHAINA_CRS, always_xy=True)
    polys = []
    for f in doc["features"]:
        if f["properties"].get("class") != "Background":
            continue
        g = shapely.transform(shape(f["geometry"]), lambda xy: np.column_stack(t.transform(xy[:, 0], xy[:, 1])))
        polys.append(shapely.make_valid(g))
    polys.sort(key=lambda g: -g.area)
    out = []
    for i, g in enumerate(polys[:4]):
        c = g.point_on_surface()
        sq = box(c.x - LAHAINA_HALF, c.y - LAHAINA_HALF, c.x + LAHAINA_HALF, c.y + LAHAINA_HALF).intersection(g)
        types = ["uav"] if i < 2 else ["ugv"]
        out.append((f"open-ground-{i}", types, sq, "inside a labelled Background (open ground) polygon"))
    return out


def main() -> None:
    """Write every site's zone file next to this script."""
    sites: dict[str, tuple[str, list[tuple[str, list[str], Any, str]]]] = {
        s: (crs, [(n, t, box(*r), w) for n, t, r, w in zs]) for s, (crs, zs) in ZONES.items()
    }
    sites["lahaina"] = (LAHAINA_CRS, _lahaina_zones())
    for site, (crs, zones) in sites.items():
        t = pyproj.Transformer.from_crs(crs, "OGC:CRS84", always_xy=True)
        feats = []
        for name, types, geom, why in zones:
            g = shapely.transform(geom, lambda xy, t=t: np.column_stack(t.transform(xy[:, 0], xy[:, 1])))
            g = shapely.set_precision(g, 1e-7)
            feats.append(
                {
                    "type": "Feature",
                    "properties": {"name": name, "robot_types": types, "why": why},
                    "geometry": mapping(g),
                }
            )
        path = HERE / f"{site}_zones.geojson"
        path.write_text(json.dumps({"type": "FeatureCollection", "features": feats}, indent=1) + "\n")
        print(path)  # noqa: T201 - a script: say what it wrote


if __name__ == "__main__":
    main()
