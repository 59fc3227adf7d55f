"""Damage polygons: reading CRASAR-U-DROIDs, GeoJSON and xBD labels, repairing, and rasterising them.

Everything here is a pure function on parsed JSON and arrays; files are read in :mod:`geo.io`.

Label vocabularies are mapped to six damage classes through :data:`DEFAULT_LABEL_TABLE` (overridable per
call): labels are compared after :func:`normalise_label` (lower case, ``-`` and ``_`` read as spaces).

=====================  ==================
label (normalised)     class
=====================  ==================
destroyed              ``destroyed``
major damage           ``major_damage``
damaged building       ``major_damage``
damaged                ``major_damage``
minor damage           ``minor_damage``
un classified          ``unclassified``
unclassified           ``unclassified``
obscured               ``unclassified``
unknown                ``unclassified``
no damage              ``no_damage``
building               ``no_damage``
undamaged / intact     ``no_damage``
background             ``background``
=====================  ==================

A polygon with no label, or a label not in the table, counts as ``unclassified`` (and is reported).
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
import pyproj
import shapely
from affine import Affine
from rasterio.enums import MergeAlg
from rasterio.features import rasterize as _rio_rasterize
from shapely.geometry import shape as _shape

from geo.errors import CRSError, InvalidGeometryError
from geo.georef import crs_string, is_geographic, transform_xy

DAMAGE_CLASSES: tuple[str, ...] = (
    "destroyed",
    "major_damage",
    "minor_damage",
    "unclassified",
    "no_damage",
    "background",
)
"""The damage classes, most severe first."""

DEFAULT_LABEL_TABLE: dict[str, str] = {
    "destroyed": "destroyed",
    "major damage": "major_damage",
    "damaged building": "major_damage",
    "damaged": "major_damage",
    "minor damage": "minor_damage",
    "un classified": "unclassified",
    "unclassified": "unclassified",
    "obscured": "unclassified",
    "unknown": "unclassified",
    "no damage": "no_damage",
    "building": "no_damage",
    "undamaged": "no_damage",
    "intact": "no_damage",
    "background": "background",
}
"""Normalised label -> damage class (CRASAR, xBD and the ``Building`` / ``Damaged Building`` vocabulary)."""

DEFAULT_LABEL_PROPERTIES: tuple[str, ...] = ("label", "damage", "subtype", "class", "damage_class", "Damage")
"""GeoJSON properties tried, in order, for the label when no ``label_property`` is given."""

GeometryArray = npt.NDArray[np.object_]


def normalise_label(label: object) -> str:
    """Normalise a label: lower case, ``-`` / ``_`` read as spaces (``"No-Damage"`` -> ``"no damage"``)."""
    s = str(label).strip().lower().replace("-", " ").replace("_", " ")
    return " ".join(s.split())


def classify_labels(
    labels: Sequence[object | None], table: Mapping[str, str] | None = None
) -> tuple[list[str], Counter[str], int]:
    """Map raw labels to damage classes.

    Parameters
    ----------
    labels
        Raw labels, ``None`` for a polygon without one.
    table
        Entries merged over :data:`DEFAULT_LABEL_TABLE` (keys are normalised here, values must be in
        :data:`DAMAGE_CLASSES`).

    Returns
    -------
    classes, unknown, unlabelled
        The class of each label, the count of each label not in the table, the number without a label.
    """
    merged = dict(DEFAULT_LABEL_TABLE)
    for k, v in (table or {}).items():
        if v not in DAMAGE_CLASSES:
            raise InvalidGeometryError(
                f"label table maps {k!r} to {v!r}, which is not a damage class; use one of {list(DAMAGE_CLASSES)}"
            )
        merged[normalise_label(k)] = v
    out: list[str] = []
    unknown: Counter[str] = Counter()
    unlabelled = 0
    for lab in labels:
        if lab is None or (isinstance(lab, str) and not lab.strip()):
            unlabelled += 1
            out.append("unclassified")
            continue
        cls = merged.get(normalise_label(lab))
        if cls is None:
            unknown[str(lab)[:64]] += 1
            cls = "unclassified"
        out.append(cls)
    return out, unknown, unlabelled


@dataclass
class DamageSet:
    """Damage polygons in one CRS, with their classes and how many were read, repaired and dropped.

    Attributes
    ----------
    geometries
        Object array of shapely (Multi)Polygons, valid, in :attr:`crs`.
    classes
        Damage class of each geometry (one of :data:`DAMAGE_CLASSES`).
    crs
        CRS of :attr:`geometries`.
    report
        Counts: ``format``, ``read``, ``repaired``, ``dropped_invalid``, ``dropped_malformed``,
        ``dropped_non_polygon``, ``dropped_out_of_range``, ``unlabelled``, ``unknown_labels``, ``classes``.
    """

    geometries: GeometryArray
    classes: npt.NDArray[np.str_]
    crs: str
    report: dict[str, Any] = field(default_factory=dict)


def detect_format(obj: Any) -> str:
    """Return ``"crasar"`` (JSON array), ``"geojson"`` (FeatureCollection / Feature) or ``"xbd"``."""
    if isinstance(obj, list):
        return "crasar"
    if isinstance(obj, dict):
        t = obj.get("type")
        if t in ("FeatureCollection", "Feature"):
            return "geojson"
        feats = obj.get("features")
        if isinstance(feats, dict) and ("lng_lat" in feats or "xy" in feats):
            return "xbd"
    raise InvalidGeometryError(
        "damage annotations must be a CRASAR-U-DROIDs JSON array, a GeoJSON FeatureCollection, or an xBD "
        "label file (features.lng_lat[].wkt); got something else"
    )


def robot_types_property(value: Any, *, non_empty: bool = False) -> tuple[str, ...] | None:
    """A zone feature's ``properties.robot_types``: ``None`` (every type), one name, or a list of names.

    ``non_empty``: refuse an empty list and empty names. Raises ``ValueError`` when malformed (the caller
    names the feature).
    """
    if value is None:
        return None
    if isinstance(value, str):
        return (value,)
    if isinstance(value, list) and all(isinstance(t, str) for t in value):
        if non_empty and not (value and all(value)):
            raise ValueError("robot_types: an empty list or name")
        return tuple(value)
    raise ValueError("robot_types: not a list of names")


def outside_lonlat(geometry: Any, crs: str) -> bool:
    """Whether ``geometry`` (in ``crs``) is in a geographic CRS with bounds outside [-180, 180] x [-90, 90]."""
    if not is_geographic(crs):
        return False
    x0, y0, x1, y1 = geometry.bounds
    return bool(x0 < -180 or x1 > 180 or y0 < -90 or y1 > 90)


def geojson_crs(obj: Mapping[str, Any], default: str = "EPSG:4326") -> str:
    """The CRS of a GeoJSON object: its legacy ``crs`` member, else CRS84 (as ``EPSG:4326``, lon first).

    Raises
    ------
    CRSError
        When the ``crs`` member is malformed or names an unknown CRS.
    """
    member = obj.get("crs")
    if member is None:
        return default
    try:
        name = member["properties"]["name"]
    except (KeyError, TypeError) as exc:
        raise CRSError(
            'the GeoJSON \'crs\' member must look like {"type": "name", "properties": {"name": '
            '"urn:ogc:def:crs:EPSG::32616"}}; remove it for lon/lat (CRS84)'
        ) from exc
    if "CRS84" in str(name).upper():
        return "EPSG:4326"
    try:
        return crs_string(str(name))
    except (pyproj.exceptions.CRSError, CRSError) as exc:
        raise CRSError(f"the GeoJSON 'crs' member names an unknown CRS {str(name)[:80]!r}; use an EPSG URN") from exc


def _ring_from_points(points: Any, kx: str, ky: str) -> list[tuple[float, float]] | None:
    if not isinstance(points, list) or len(points) < 3:
        return None
    ring: list[tuple[float, float]] = []
    for p in points:
        if not isinstance(p, dict):
            return None
        try:
            x, y = float(p[kx]), float(p[ky])
        except (KeyError, TypeError, ValueError):
            return None
        if not (math.isfinite(x) and math.isfinite(y)):
            return None
        ring.append((x, y))
    return ring


def _parse_crasar(
    items: list[Any], pixel_transform: Affine | None, pixel_crs: str | None, prefer_pixels: bool
) -> tuple[list[tuple[Any, str, object]], Counter[str]]:
    """CRASAR array -> ``[(polygon, crs, label)]``; pixels go through the mosaic affine (pixel -> CRS)."""
    out: list[tuple[Any, str, object]] = []
    drops: Counter[str] = Counter()
    for item in items:
        if not isinstance(item, dict):
            drops["dropped_malformed"] += 1
            continue
        label = item.get("label")
        poly = None
        if prefer_pixels and pixel_transform is not None and pixel_crs is not None and "pixels" in item:
            ring = _ring_from_points(item["pixels"], "x", "y")
            if ring is not None:
                a = np.asarray(ring)
                t = pixel_transform
                xs = t.a * a[:, 0] + t.b * a[:, 1] + t.c
                ys = t.d * a[:, 0] + t.e * a[:, 1] + t.f
                poly = (shapely.Polygon(np.column_stack([xs, ys])), pixel_crs, label)
        if poly is None and "EPSG:4326" in item:
            ring = _ring_from_points(item["EPSG:4326"], "lon", "lat")
            if ring is not None:
                poly = (shapely.Polygon(ring), "EPSG:4326", label)
        if poly is None:
            drops["dropped_malformed"] += 1
            continue
        out.append(poly)
    return out, drops


_SHAPE_ERRORS = (ValueError, TypeError, AttributeError, IndexError, KeyError, shapely.errors.GEOSException)
"""What ``shapely.geometry.shape`` raises on malformed GeoJSON coordinates."""


def safe_shape(g: Mapping[str, Any]) -> Any:
    """``shapely.geometry.shape`` that returns ``None`` instead of raising on malformed coordinates."""
    try:
        with np.errstate(invalid="ignore"):  # NaN coordinates: refused below, not warned about
            geom = _shape(g)
    except _SHAPE_ERRORS:
        return None
    try:
        bad = not np.isfinite(shapely.get_coordinates(geom)).all()
    except _SHAPE_ERRORS:
        return None
    return None if bad else geom


def _fast_polygon(g: Mapping[str, Any]) -> Any:
    """A hole-free GeoJSON Polygon built straight from its coordinate array (``None``: use ``shape``)."""
    coords = g.get("coordinates")
    if g.get("type") != "Polygon" or not isinstance(coords, list) or len(coords) != 1:
        return None
    try:
        ring = np.asarray(coords[0], dtype=np.float64)
    except (ValueError, TypeError):
        return None
    if ring.ndim != 2 or ring.shape[0] < 4 or ring.shape[1] not in (2, 3) or not np.isfinite(ring).all():
        return None
    return shapely.polygons(ring[:, :2])


def _simple_rings(feats: list[Any]) -> list[Any] | None:
    """Every feature's exterior ring when all are hole-free GeoJSON Polygons of finite 2-D or 3-D points
    (``None`` otherwise: the caller parses feature by feature).

    A damage file is usually just that, and one ``linearrings`` call for all of them costs a tenth of one
    call per polygon (a submission's check parses the whole file).
    """
    rings = []
    for f in feats:
        g = f.get("geometry") if isinstance(f, dict) else None
        coords = g.get("coordinates") if isinstance(g, dict) and g.get("type") == "Polygon" else None
        if not isinstance(coords, list) or len(coords) != 1 or not isinstance(coords[0], list) or len(coords[0]) < 4:
            return None
        rings.append(coords[0])
    return rings


def _polygons_of_rings(rings: list[Any]) -> list[Any] | None:
    """Shapely polygons of GeoJSON rings (lists of ``[x, y]`` or ``[x, y, z]``), or ``None`` when the points
    are not all finite numbers of one dimension.
    """
    try:
        points = np.asarray([p for ring in rings for p in ring], dtype=np.float64)
    except (ValueError, TypeError):
        return None
    if points.ndim != 2 or points.shape[1] not in (2, 3) or not np.isfinite(points).all():
        return None
    indices = np.repeat(np.arange(len(rings)), [len(r) for r in rings])
    try:
        polys = shapely.polygons(shapely.linearrings(points[:, :2], indices=indices))
    except (ValueError, shapely.errors.GEOSException):
        return None
    return list(polys)


def _parse_geojson(
    obj: Mapping[str, Any], crs: str, label_property: str | None
) -> tuple[list[tuple[Any, str, object]], Counter[str]]:
    feats = [obj] if obj.get("type") == "Feature" else obj.get("features")
    if not isinstance(feats, list):
        raise InvalidGeometryError("the GeoJSON FeatureCollection has no 'features' array")
    rings = _simple_rings(feats)
    batch = _polygons_of_rings(rings) if rings else None
    out: list[tuple[Any, str, object]] = []
    drops: Counter[str] = Counter()
    for i, f in enumerate(feats):
        if batch is not None:
            geom = batch[i]
        else:
            if not isinstance(f, dict) or not isinstance(f.get("geometry"), dict):
                drops["dropped_malformed"] += 1
                continue
            g = f["geometry"]
            if g.get("type") not in ("Polygon", "MultiPolygon"):
                drops["dropped_non_polygon"] += 1
                continue
            geom = _fast_polygon(g)
            if geom is None:
                geom = safe_shape(g)
            if geom is None:
                drops["dropped_malformed"] += 1
                continue
        props = f.get("properties")
        props = props if isinstance(props, dict) else {}
        label: object = None
        if label_property is not None:
            label = props.get(label_property)
        else:
            for key in DEFAULT_LABEL_PROPERTIES:
                if props.get(key) not in (None, ""):
                    label = props[key]
                    break
        out.append((geom, crs, label))
    return out, drops


def _parse_xbd(obj: Mapping[str, Any]) -> tuple[list[tuple[Any, str, object]], Counter[str]]:
    feats = obj["features"]
    items = feats.get("lng_lat")
    crs = "EPSG:4326"
    if not items:
        raise InvalidGeometryError(
            "the xBD label file has no 'features.lng_lat' entries; only georeferenced xBD labels are accepted"
        )
    out: list[tuple[Any, str, object]] = []
    drops: Counter[str] = Counter()
    for it in items:
        if not isinstance(it, dict) or not isinstance(it.get("wkt"), str):
            drops["dropped_malformed"] += 1
            continue
        props = it.get("properties")
        props = props if isinstance(props, dict) else {}
        if props.get("feature_type", "building") != "building":
            drops["dropped_non_polygon"] += 1
            continue
        try:
            geom = shapely.from_wkt(it["wkt"])
        except shapely.errors.GEOSException:
            drops["dropped_malformed"] += 1
            continue
        if geom.geom_type not in ("Polygon", "MultiPolygon"):
            drops["dropped_non_polygon"] += 1
            continue
        out.append((geom, crs, props.get("subtype")))
    return out, drops


def _make_valid_or_empty(geom: shapely.Geometry) -> shapely.Geometry:
    """``make_valid`` of one geometry, or an empty polygon when GEOS cannot repair it (e.g. a ring of one point)."""
    try:
        return shapely.make_valid(geom, method="structure", keep_collapsed=False)
    except shapely.errors.GEOSException:
        return shapely.Polygon()


def repair_polygons(
    geoms: GeometryArray,
) -> tuple[GeometryArray, npt.NDArray[np.bool_], npt.NDArray[np.bool_]]:
    """Repair invalid polygons with ``make_valid(method="structure")``, keeping only polygonal parts.

    Returns
    -------
    geoms, repaired, keep
        The repaired geometries, which ones were invalid and repaired, and which are usable (non-empty
        polygonal area > 0). A bowtie becomes its two triangles.
    """
    geoms = np.asarray(geoms, dtype=object)
    invalid = ~shapely.is_valid(geoms)
    out = geoms.copy()
    if invalid.any():
        try:
            fixed = shapely.make_valid(geoms[invalid], method="structure", keep_collapsed=False)
        except shapely.errors.GEOSException:  # one degenerate ring fails the whole batch: repair one by one
            fixed = np.asarray([_make_valid_or_empty(g) for g in geoms[invalid]] + [None], dtype=object)[:-1]
        polys = []
        for g in fixed:
            parts = [p for p in shapely.get_parts(g) if p.geom_type in ("Polygon", "MultiPolygon")]
            polys.append(shapely.union_all(parts) if parts else shapely.Polygon())
        out[invalid] = np.asarray(polys + [None], dtype=object)[:-1]
    keep = ~shapely.is_empty(out) & (shapely.area(out) > 0)
    return out, invalid & keep, keep


def read_damage(
    obj: Any,
    *,
    target_crs: str,
    pixel_transform: Affine | None = None,
    pixel_crs: str | None = None,
    label_property: str | None = None,
    label_table: Mapping[str, str] | None = None,
    crs: str | None = None,
    prefer_pixels: bool = True,
) -> DamageSet:
    """Parse damage annotations into valid polygons in ``target_crs``.

    Parameters
    ----------
    obj
        Parsed JSON: a CRASAR-U-DROIDs array, a GeoJSON FeatureCollection, or an xBD label file.
    target_crs
        CRS of the output polygons (the scene's working CRS).
    pixel_transform, pixel_crs
        The orthomosaic's affine ``pixel (col, row) -> CRS`` and its CRS, used for CRASAR ``pixels``.
    label_property
        GeoJSON property holding the label (default: the first of :data:`DEFAULT_LABEL_PROPERTIES`).
    label_table
        Overrides merged over :data:`DEFAULT_LABEL_TABLE`.
    crs
        Force the CRS of GeoJSON coordinates (else the legacy ``crs`` member, else CRS84).
    prefer_pixels
        CRASAR: use ``pixels`` (when a mosaic is given) rather than the ``EPSG:4326`` ring.

    Raises
    ------
    InvalidGeometryError
        Not a recognised format, or no polygon could be read.
    CRSError
        Every lon/lat polygon is out of range (projected coordinates without a ``crs`` member).
    """
    fmt = detect_format(obj)
    if fmt == "crasar":
        items, drops = _parse_crasar(obj, pixel_transform, pixel_crs, prefer_pixels)
    elif fmt == "geojson":
        items, drops = _parse_geojson(obj, crs or geojson_crs(obj), label_property)
    else:
        items, drops = _parse_xbd(obj)
    n_read = len(items) + sum(drops.values())
    if not items:
        raise InvalidGeometryError(
            f"no polygon could be read from the {fmt} damage annotations ({n_read} entries); check the format"
        )
    geoms = np.asarray([g for g, _, _ in items] + [None], dtype=object)[:-1]
    srcs = np.asarray([c for _, c, _ in items])
    labels = [lab for _, _, lab in items]
    keep = np.ones(len(geoms), dtype=bool)
    for src in np.unique(srcs):
        sel = srcs == src
        if is_geographic(str(src)):
            b = shapely.bounds(geoms[sel])
            ok = (b[:, 0] >= -180) & (b[:, 2] <= 180) & (b[:, 1] >= -90) & (b[:, 3] <= 90)
            if not ok.any():
                raise CRSError(
                    "the damage polygons are declared lon/lat (CRS84) but their coordinates are out of range "
                    "(projected metres?); add a GeoJSON 'crs' member naming their CRS, e.g. "
                    "urn:ogc:def:crs:EPSG::32616, or pass the damage CRS"
                )
            idx = np.flatnonzero(sel)
            keep[idx[~ok]] = False
            drops["dropped_out_of_range"] += int((~ok).sum())
        geoms[sel] = _reproject_geoms(geoms[sel], str(src), target_crs)
    geoms = geoms[keep]
    labels = [lab for lab, k in zip(labels, keep, strict=True) if k]
    geoms, repaired, usable = repair_polygons(geoms)
    drops["dropped_invalid"] += int((~usable).sum())
    geoms = geoms[usable]
    labels = [lab for lab, k in zip(labels, usable, strict=True) if k]
    classes, unknown, unlabelled = classify_labels(labels, label_table)
    report: dict[str, Any] = {
        "format": fmt,
        "read": n_read,
        "repaired": int(repaired.sum()),
        "dropped_invalid": 0,
        "dropped_malformed": 0,
        "dropped_non_polygon": 0,
        "dropped_out_of_range": 0,
        "unlabelled": unlabelled,
        "unknown_labels": dict(unknown),
        "classes": dict(Counter(classes)),
    }
    report.update({k: int(v) for k, v in drops.items()})
    return DamageSet(geometries=geoms, classes=np.asarray(classes, dtype=str), crs=target_crs, report=report)


def _reproject_geoms(geoms: GeometryArray, src: str, dst: str) -> GeometryArray:
    """Reproject shapely geometries (x / lon first) from ``src`` to ``dst`` in one vectorised call."""
    if src == dst or len(geoms) == 0:
        return geoms
    fn: Callable[[npt.NDArray[np.float64]], npt.NDArray[np.float64]] = lambda xy: transform_xy(src, dst, xy)  # noqa: E731
    return np.asarray(shapely.transform(geoms, fn), dtype=object)


def _clip_halfplane(
    pts: npt.NDArray[np.float64], dist: npt.NDArray[np.float64]
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.bool_]]:
    """One Sutherland-Hodgman step for a batch of rings.

    ``pts`` is ``(N, K, 2)``, each ring padded by repeating its first vertex; ``dist`` is ``(N, K)``, the
    signed distance of each vertex to the clip line (>= 0 is kept). Returns the clipped rings, padded the
    same way, and a ``(N, K')`` validity mask (all False for a ring clipped away).
    """
    prev = np.roll(pts, 1, axis=1)
    dprev = np.roll(dist, 1, axis=1)
    inside, inside_prev = dist >= 0, dprev >= 0
    cross = inside != inside_prev
    tpar = np.zeros_like(dist)
    np.divide(dprev, dprev - dist, out=tpar, where=cross)
    inter = prev + (pts - prev) * tpar[..., None]
    n, k = dist.shape
    out = np.empty((n, 2 * k, 2))
    out[:, 0::2], out[:, 1::2] = inter, pts
    valid = np.empty((n, 2 * k), dtype=bool)
    valid[:, 0::2], valid[:, 1::2] = cross, inside
    count = valid.sum(axis=1)
    width = max(1, int(count.max()))
    pos = np.cumsum(valid, axis=1) - 1
    rows_i, cols_i = np.nonzero(valid)
    packed = np.zeros((n, width, 2))
    packed[rows_i, pos[rows_i, cols_i]] = out[rows_i, cols_i]
    kept = np.arange(width)[None, :] < count[:, None]
    packed = np.where(kept[..., None], packed, packed[:, :1])  # pad with the first kept vertex
    return packed, kept


def _exact_areas(
    geoms: GeometryArray, rows: int, cols: int, out: npt.NDArray[np.float64], chunk: int = 100_000
) -> None:
    """Add each polygon's exact covered area per unit cell to ``out`` (geometries in pixel coordinates).

    Every ring is clipped to every cell its bounding box touches (vectorised Sutherland-Hodgman: exact
    for any simple ring against a convex window); exterior rings add their area, holes subtract theirs.
    """
    parts, _ = shapely.get_parts(geoms, return_index=True)
    rings, ring_part = shapely.get_rings(parts, return_index=True)
    sign = np.where(np.r_[True, ring_part[1:] != ring_part[:-1]], 1.0, -1.0)
    coords, ring_of = shapely.get_coordinates(rings, return_index=True)
    counts = np.bincount(ring_of, minlength=len(rings)) - 1  # without the closing vertex
    first = np.r_[0, np.cumsum(counts + 1)[:-1]]
    k = int(counts.max())
    slot = np.minimum(np.arange(k)[None, :], counts[:, None] - 1)
    slot = np.where(np.arange(k)[None, :] < counts[:, None], slot, 0)
    padded = coords[first[:, None] + slot]  # (R, K, 2), padded with vertex 0
    lo, hi = padded.min(axis=1), padded.max(axis=1)
    c0 = np.clip(np.floor(lo[:, 0]), 0, cols - 1).astype(np.int64)
    c1 = np.clip(np.ceil(hi[:, 0]) - 1, -1, cols - 1).astype(np.int64)
    r0 = np.clip(np.floor(lo[:, 1]), 0, rows - 1).astype(np.int64)
    r1 = np.clip(np.ceil(hi[:, 1]) - 1, -1, rows - 1).astype(np.int64)
    ncol, nrow = np.maximum(c1 - c0 + 1, 0), np.maximum(r1 - r0 + 1, 0)
    ncell = ncol * nrow
    ri = np.repeat(np.arange(len(rings)), ncell)
    kk = np.arange(ri.size) - np.repeat(np.cumsum(ncell) - ncell, ncell)
    cc = c0[ri] + kk % np.maximum(ncol[ri], 1)
    rr = r0[ri] + kk // np.maximum(ncol[ri], 1)
    for s0 in range(0, ri.size, chunk):
        sl = slice(s0, s0 + chunk)
        pts, cx, cy = padded[ri[sl]], cc[sl].astype(np.float64), rr[sl].astype(np.float64)
        valid = np.ones(pts.shape[:2], dtype=bool)
        for axis, edge, direction in ((0, cx, 1.0), (0, cx + 1.0, -1.0), (1, cy, 1.0), (1, cy + 1.0, -1.0)):
            dist = direction * (pts[..., axis] - edge[:, None])
            inside = dist >= 0
            cut = ~inside.all(axis=1) & valid.any(axis=1)  # only rings that cross this line need clipping
            if cut.any():
                cpts, cvalid = _clip_halfplane(pts[cut], dist[cut])
                width = max(pts.shape[1], cpts.shape[1])
                if width > pts.shape[1]:
                    extra = width - pts.shape[1]
                    pts = np.concatenate([pts, np.repeat(pts[:, :1], extra, axis=1)], axis=1)
                    valid = np.concatenate([valid, np.zeros((len(valid), extra), dtype=bool)], axis=1)
                if cpts.shape[1] < width:
                    extra = width - cpts.shape[1]
                    cpts = np.concatenate([cpts, np.repeat(cpts[:, :1], extra, axis=1)], axis=1)
                    cvalid = np.concatenate([cvalid, np.zeros((len(cvalid), extra), dtype=bool)], axis=1)
                pts[cut], valid[cut] = cpts, cvalid
        x, y = pts[..., 0], pts[..., 1]
        area = 0.5 * np.abs(np.sum(x * np.roll(y, -1, axis=1) - np.roll(x, -1, axis=1) * y, axis=1))
        area = np.where(valid.any(axis=1), area, 0.0)
        np.add.at(out, (rr[sl], cc[sl]), sign[ri[sl]] * area)


def rasterize_damage(
    polygons: Sequence[Any] | GeometryArray,
    *,
    transform: Affine,
    out_shape: tuple[int, int],
    max_cells_exact: int = 4096,
    supersample: int = 8,
) -> npt.NDArray[np.float64]:
    """Fraction of each raster cell's area covered by the polygons (summed over polygons).

    Parameters
    ----------
    polygons
        Shapely polygons in the CRS of ``transform``.
    transform
        North-up affine ``pixel (col, row) -> CRS (X, Y)``; row 0 is the top row.
    out_shape
        ``(rows, cols)``.
    max_cells_exact
        A polygon whose bounding box spans at most this many cells gets exact polygon-cell intersection
        areas; larger ones are burnt on a ``supersample``-times finer grid and averaged.
    supersample
        Refinement factor of that burn.

    Returns
    -------
    numpy.ndarray
        ``float64 (rows, cols)``, row 0 at the top as in the raster. Each polygon adds the fraction of the
        cell it covers (1 for a cell it contains); overlapping polygons add up.
    """
    rows, cols = int(out_shape[0]), int(out_shape[1])
    out = np.zeros((rows, cols), dtype=np.float64)
    geoms = np.asarray(list(polygons) + [None], dtype=object)[:-1]
    if len(geoms) == 0:
        return out
    if transform.b != 0 or transform.d != 0 or transform.a <= 0 or transform.e >= 0:
        raise ValueError("rasterize_damage needs a north-up transform (a > 0, e < 0, no rotation)")
    a, c, e, f = transform.a, transform.c, transform.e, transform.f
    b = shapely.bounds(geoms)
    ok = np.all(np.isfinite(b), axis=1) & ~shapely.is_empty(geoms)
    ok &= (b[:, 2] > c) & (b[:, 0] < c + a * cols) & (b[:, 1] < f) & (b[:, 3] > f + e * rows)
    ncell = np.where(ok, (np.ceil((b[:, 2] - b[:, 0]) / a) + 1) * (np.ceil((b[:, 3] - b[:, 1]) / -e) + 1), 0)
    small = ok & (ncell <= max_cells_exact)
    big = ok & ~small
    if small.any():
        # pixel space: u = (x - c) / a (column), v = (y - f) / e (row, growing southwards)
        pix = shapely.transform(geoms[small], lambda xy: np.column_stack([(xy[:, 0] - c) / a, (xy[:, 1] - f) / e]))
        _exact_areas(np.asarray(pix, dtype=object), rows, cols, out)
    if big.any():
        s = int(supersample)
        fine = _rio_rasterize(
            [(g, 1) for g in geoms[big]],
            out_shape=(rows * s, cols * s),
            transform=transform @ Affine.scale(1 / s),
            fill=0,
            dtype="uint16",
            merge_alg=MergeAlg.add,
        )
        out += fine.reshape(rows, s, cols, s).mean(axis=(1, 3))
    return out
