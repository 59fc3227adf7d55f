"""Benchmark of ``ergosar prepare`` on large generated orthomosaics.

Generates (once, into a cache directory outside the repository: ``$ERGOSAR_BENCH_CACHE`` or
``<tmp>/ergosar-bench-geo``) 3-band, tiled, deflate-compressed GeoTIFFs of 20,000 x 20,000 px (with and
without internal overviews) at 0.1 m/px and 5,000 x 5,000 px at 0.4 m/px (the same 2 km x 2 km of
ground), in UTM 15N, whose corners are nodata (an octagonal footprint), and GeoJSON (CRS84) files of
1,000 / 10,000 / 40,000 building polygons with CRASAR labels. Each measurement runs ``ergosar prepare``
in a fresh subprocess and reports the prepare wall time and the process's peak resident memory
(:func:`peak_rss_mb`, imports included).

Target: the 20,000 x 20,000 mosaic with 10,000 polygons prepares in under 10 s with a peak under 500 MB;
the cost follows the planning grid and the polygon count, not the mosaic's pixel count.

Usage: ``python benchmarks/bench_geo.py --out bench-results/geo.md``
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CRS = "EPSG:32615"
X0, Y0 = 500000.0, 5000000.0  # north-west corner
RES = 0.1  # m / px


def cache_dir() -> Path:
    d = Path(os.environ.get("ERGOSAR_BENCH_CACHE", Path(tempfile.gettempdir()) / "ergosar-bench-geo"))
    d.mkdir(parents=True, exist_ok=True)
    return d


def make_mosaic(path: Path, size: int, overviews: bool, res: float = RES) -> Path:
    """A size x size RGB GeoTIFF at ``res`` m/px, 512 px deflate tiles; outside an octagon nodata (0)."""
    if path.exists():
        return path
    import rasterio
    from affine import Affine
    from rasterio.enums import Resampling

    tmp = path.with_suffix(".part.tif")
    cut = size // 4  # corners cut at 45 degrees: an octagon
    profile = {
        "driver": "GTiff",
        "width": size,
        "height": size,
        "count": 3,
        "dtype": "uint8",
        "crs": CRS,
        "transform": Affine(res, 0.0, X0, 0.0, -res, Y0),
        "tiled": True,
        "blockxsize": 512,
        "blockysize": 512,
        "compress": "deflate",
        "zlevel": 1,
        "nodata": 0,
        "BIGTIFF": "IF_SAFER",
    }
    cols = np.arange(size)
    with rasterio.open(tmp, "w", **profile) as dst:
        for r0 in range(0, size, 512):
            rows = np.arange(r0, min(size, r0 + 512))[:, None]
            base = ((cols[None, :] // 7 + rows // 11) % 200 + 30).astype(np.uint8)
            d = np.minimum(np.minimum(rows, size - 1 - rows), 10**9)
            inside = (np.minimum(cols, size - 1 - cols)[None, :] + d) >= cut
            block = np.where(inside, base, 0).astype(np.uint8)
            win = ((r0, r0 + block.shape[0]), (0, size))
            for b in range(3):
                dst.write(block, b + 1, window=win)
        if overviews:
            dst.build_overviews([2, 4, 8, 16, 32, 64], Resampling.nearest)
    tmp.rename(path)
    return path


def make_buildings(path: Path, n: int, size_px: int, seed: int = 0) -> Path:
    """``n`` rotated rectangular buildings (6-20 m) inside the octagon, CRS84 GeoJSON with CRASAR labels."""
    if path.exists():
        return path
    from geo.georef import transform_xy

    rng = np.random.default_rng(seed)
    side = size_px * RES
    labels = ["no damage", "minor damage", "major damage", "destroyed", "un-classified"]
    feats: list[dict[str, Any]] = []
    cx = rng.uniform(0.3 * side, 0.7 * side, n) + rng.normal(0, 0.1 * side, n)
    cy = rng.uniform(0.3 * side, 0.7 * side, n) + rng.normal(0, 0.1 * side, n)
    cx, cy = np.clip(cx, 0.26 * side, 0.74 * side), np.clip(cy, 0.26 * side, 0.74 * side)
    w, h, a = rng.uniform(6, 20, n), rng.uniform(6, 20, n), rng.uniform(0, np.pi, n)
    corners = np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5], [-0.5, -0.5]])
    for i in range(n):
        c, s = np.cos(a[i]), np.sin(a[i])
        local = corners * [w[i], h[i]]
        xy = np.column_stack([c * local[:, 0] - s * local[:, 1] + cx[i], s * local[:, 0] + c * local[:, 1] + cy[i]])
        utm = np.column_stack([X0 + xy[:, 0], Y0 - side + xy[:, 1]])
        ll = np.round(transform_xy(CRS, "EPSG:4326", utm), 8)
        feats.append(
            {
                "type": "Feature",
                "properties": {"label": labels[i % 5]},
                "geometry": {"type": "Polygon", "coordinates": [ll.tolist()]},
            }
        )
    path.write_text(json.dumps({"type": "FeatureCollection", "features": feats}))
    return path


def make_zones(path: Path, size_px: int) -> Path:
    from geo.georef import transform_xy

    side = size_px * RES
    box = np.array([[0.45, 0.45], [0.55, 0.45], [0.55, 0.55], [0.45, 0.55], [0.45, 0.45]]) * side
    ll = transform_xy(CRS, "EPSG:4326", np.column_stack([X0 + box[:, 0], Y0 - side + box[:, 1]]))
    fc = {
        "type": "FeatureCollection",
        "features": [
            {
                "type": "Feature",
                "properties": {"name": "staging"},
                "geometry": {"type": "Polygon", "coordinates": [ll.tolist()]},
            }
        ],
    }
    path.write_text(json.dumps(fc))
    return path


def peak_rss_mb() -> float:
    """Peak resident set of this process in MB: ``VmHWM`` on Linux (``ru_maxrss`` carries the parent's
    peak across fork + exec there), ``getrusage`` elsewhere."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / 1024 / (1024 if sys.platform == "darwin" else 1)


def worker(args: argparse.Namespace) -> int:
    """Run one ``ergosar prepare`` in this process and print its time and peak RSS as JSON."""
    sys.path.insert(0, str(ROOT))
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    t_import = time.perf_counter()
    import geo  # noqa: F401  (imports are timed apart: "process s" includes them)
    import planner  # noqa: F401
    from ergosar.cli import main

    t0 = time.perf_counter()
    code = main(
        [
            "prepare",
            "--orthomosaic",
            args.mosaic,
            "--damage",
            args.damage,
            "--start-zones",
            args.zones,
            "--grid",
            str(args.grid),
            "--out",
            args.outdir,
        ]
    )
    t1 = time.perf_counter()
    print(json.dumps({"code": code, "prepare_s": t1 - t0, "import_s": t0 - t_import, "peak_mb": peak_rss_mb()}))
    return 0


def measure(mosaic: Path, damage: Path, zones: Path, grid: int, outdir: Path) -> dict[str, Any]:
    cmd = [
        sys.executable,
        __file__,
        "--worker",
        "--mosaic",
        str(mosaic),
        "--damage",
        str(damage),
        "--zones",
        str(zones),
        "--grid",
        str(grid),
        "--outdir",
        str(outdir),
    ]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, check=False)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(proc.stderr[-2000:])
    res: dict[str, Any] = json.loads(proc.stdout.strip().splitlines()[-1])
    if res["code"] != 0:
        raise RuntimeError(proc.stderr[-2000:])
    res["process_s"] = wall
    return res


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("bench-results/geo.md"))
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--mosaic", help=argparse.SUPPRESS)
    ap.add_argument("--damage", help=argparse.SUPPRESS)
    ap.add_argument("--zones", help=argparse.SUPPRESS)
    ap.add_argument("--grid", type=int, default=256, help=argparse.SUPPRESS)
    ap.add_argument("--outdir", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        return worker(args)
    sys.path.insert(0, str(ROOT))
    cache = cache_dir()
    t0 = time.perf_counter()
    big_ovr = make_mosaic(cache / "mosaic_20000_ovr.tif", 20000, overviews=True)
    big = make_mosaic(cache / "mosaic_20000.tif", 20000, overviews=False)
    small = make_mosaic(cache / "mosaic_5000_0.4m_ovr.tif", 5000, overviews=True, res=0.4)
    polys = {n: make_buildings(cache / f"buildings_{n}.geojson", n, 20000) for n in (1000, 10000, 40000)}
    zones = make_zones(cache / "zones_20000.geojson", 20000)
    gen_s = time.perf_counter() - t0
    runs = [
        ("20,000^2 (4.0e8 px), overviews", big_ovr, 10000, polys[10000], zones, 256, True),
        ("20,000^2 (4.0e8 px), no overviews", big, 10000, polys[10000], zones, 256, True),
        ("5,000^2 (2.5e7 px, same 2 km ground), overviews", small, 10000, polys[10000], zones, 256, False),
        ("20,000^2, overviews", big_ovr, 10000, polys[10000], zones, 128, False),
        ("20,000^2, overviews", big_ovr, 10000, polys[10000], zones, 512, False),
        ("20,000^2, overviews", big_ovr, 1000, polys[1000], zones, 256, False),
        ("20,000^2, overviews", big_ovr, 40000, polys[40000], zones, 256, False),
    ]
    rows = []
    with tempfile.TemporaryDirectory() as td:
        for i, (label, mosaic, n, dmg, zf, grid, target) in enumerate(runs):
            r = measure(mosaic, dmg, zf, grid, Path(td) / f"run{i}")
            ok = ""
            if target:
                ok = "yes" if r["prepare_s"] < 10 and r["peak_mb"] < 500 else "NO"
            rows.append((label, n, grid, r["prepare_s"], r["process_s"], r["peak_mb"], ok))
    head = (
        "| mosaic | polygons | grid (long side) | prepare s | process s (with imports) | peak RSS MB | "
        "target (< 10 s, < 500 MB) |\n|---|---:|---:|---:|---:|---:|---|\n"
    )
    body = "".join(f"| {a} | {b:,} | {c} | {d:.2f} | {e:.2f} | {f:.0f} | {g} |\n" for a, b, c, d, e, f, g in rows)
    note = (
        f"\n3-band uint8 GeoTIFFs, 512 px deflate tiles, nodata corners, 2 km x 2 km of ground; {os.cpu_count()} CPUs; "
        f"inputs generated or reused from the cache in {gen_s:.0f} s ({cache}).\n"
    )
    met = all(r[-1] != "NO" for r in rows)
    verdict = (
        "\nTargets (the 20,000^2 mosaic with 10,000 buildings at grid 256: prepare < 10 s, peak RSS < 500 MB): "
        + ("met." if met else "MISSED (see the rows marked NO).")
        + "\n"
    )
    text = "## Geo: `ergosar prepare` on large mosaics\n\n" + head + body + note + verdict
    print(text)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    from report import write_section

    write_section("geo", text, command="make bench-geo")
    return 0


if __name__ == "__main__":
    sys.exit(main())
