"""Small planar geometry: a map grid's cell centres; for start regions, triangulation, containment, sampling,
nearest points.

Polygons are ``(V, 2)`` arrays of vertices in domain units, simple (no self-intersections), no holes;
either orientation. ``geo`` hands the planner such polygons (it splits anything more complex).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from planner.errors import InvalidProblemError

Array = NDArray[np.float64]


def cell_centres(width: float, height: float, shape: tuple[int, ...]) -> tuple[Array, Array]:
    """The cell centres of a ``(ny, nx)`` grid laid over ``width x height`` (domain units): ``xs (nx,)`` along x
    and ``ys (ny,)`` along y, row ``j`` of the grid at ``ys[j]``, column ``i`` at ``xs[i]``.
    """
    ny, nx = shape[0], shape[1]
    xs = (np.arange(nx, dtype=np.float64) + 0.5) * (width / nx)
    ys = (np.arange(ny, dtype=np.float64) + 0.5) * (height / ny)
    return xs, ys


def signed_area(poly: Array) -> float:
    """Shoelace area, positive for counter-clockwise vertex order (domain units^2)."""
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def _cross(o: Array, a: Array, b: Array) -> float:
    return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))


def triangulate(poly: Array) -> Array:
    """Ear-clipping triangulation of a simple polygon; returns ``(V-2, 3, 2)`` counter-clockwise triangles.

    Raises
    ------
    InvalidProblemError
        If the polygon has (nearly) zero area or is not simple enough to be ear-clipped.
    """
    pts = np.asarray(poly, dtype=np.float64)
    if len(pts) > 3 and np.allclose(pts[0], pts[-1]):
        pts = pts[:-1]
    # drop repeated consecutive vertices
    keep = np.ones(len(pts), dtype=bool)
    keep[1:] = np.any(np.abs(np.diff(pts, axis=0)) > 0, axis=1)
    pts = pts[keep]
    if len(pts) < 3:
        raise InvalidProblemError("a start region needs at least 3 distinct vertices")
    area = signed_area(pts)
    scale = float(np.ptp(pts, axis=0).max()) or 1.0
    if abs(area) <= 1e-12 * scale * scale:
        raise InvalidProblemError("a start region has zero area (degenerate or self-intersecting)")
    if area < 0:
        pts = pts[::-1]
    idx = list(range(len(pts)))
    tris: list[Array] = []
    guard = 0
    while len(idx) > 3 and guard < 10 * len(pts) ** 2:
        guard += 1
        n = len(idx)
        clipped = False
        for j in range(n):
            i0, i1, i2 = idx[(j - 1) % n], idx[j], idx[(j + 1) % n]
            a, b, c = pts[i0], pts[i1], pts[i2]
            if _cross(a, b, c) <= 1e-15 * scale * scale:
                continue  # reflex or degenerate corner
            inside = False
            for k in idx:
                if k in (i0, i1, i2):
                    continue
                p = pts[k]
                if _cross(a, b, p) >= 0 and _cross(b, c, p) >= 0 and _cross(c, a, p) >= 0:
                    inside = True
                    break
            if inside:
                continue
            tris.append(np.stack([a, b, c]))
            del idx[j]
            clipped = True
            break
        if not clipped:
            # collinear leftovers: drop the flattest vertex and continue
            n = len(idx)
            flat = min(range(n), key=lambda j: abs(_cross(pts[idx[j - 1]], pts[idx[j]], pts[idx[(j + 1) % n]])))
            if abs(_cross(pts[idx[flat - 1]], pts[idx[flat]], pts[idx[(flat + 1) % n]])) > 1e-9 * scale * scale:
                raise InvalidProblemError("a start region is not a simple polygon (edges cross)")
            del idx[flat]
    if len(idx) == 3:
        a, b, c = pts[idx[0]], pts[idx[1]], pts[idx[2]]
        if abs(_cross(a, b, c)) > 1e-15 * scale * scale:
            tris.append(np.stack([a, b, c]))
    out = np.array(tris, dtype=np.float64).reshape(-1, 3, 2)
    total = float(np.sum(triangle_areas(out)))
    if not np.isclose(total, abs(area), rtol=1e-6, atol=1e-12 * scale * scale):
        raise InvalidProblemError("a start region is not a simple polygon (edges cross)")
    return out


def triangle_areas(tris: Array) -> Array:
    """Areas of ``(n, 3, 2)`` triangles (domain units^2)."""
    a, b, c = tris[:, 0], tris[:, 1], tris[:, 2]
    out: Array = 0.5 * np.abs((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))
    return out


def subdivide(tris: Array, at_least: int) -> tuple[Array, NDArray[np.intp]]:
    """Split triangles into four at their edge midpoints until there are ``at_least`` of them.

    Returns the small triangles and, for each, the index of the input triangle it came from.
    """
    parent = np.arange(len(tris))
    while len(tris) < at_least:
        a, b, c = tris[:, 0], tris[:, 1], tris[:, 2]
        ab, bc, ca = (a + b) / 2, (b + c) / 2, (c + a) / 2
        tris = np.concatenate([np.stack(t, axis=1) for t in ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))])
        parent = np.tile(parent, 4)
    return tris, parent


def sample_in_triangles(tris: Array, n: int, rng: np.random.Generator) -> Array:
    """``n`` points uniform (by area) in the union of triangles ``(m, 3, 2)``."""
    areas = triangle_areas(tris)
    pick = rng.choice(len(tris), size=n, p=areas / areas.sum())
    u = rng.random((n, 2))
    flip = u.sum(axis=1) > 1
    u[flip] = 1 - u[flip]
    t = tris[pick]
    out: Array = t[:, 0] + u[:, :1] * (t[:, 1] - t[:, 0]) + u[:, 1:] * (t[:, 2] - t[:, 0])
    return out


def contains(poly: Array, pts: Array, tol: float = 1e-9) -> NDArray[np.bool_]:
    """Whether each point of ``pts`` (``(n, 2)``) lies in the closed polygon (boundary within ``tol``)."""
    pts = np.atleast_2d(np.asarray(pts, dtype=np.float64))
    x, y = pts[:, 0], pts[:, 1]
    inside = np.zeros(len(pts), dtype=bool)
    v = np.asarray(poly, dtype=np.float64)
    for i in range(len(v)):
        x1, y1 = v[i]
        x2, y2 = v[(i + 1) % len(v)]
        cond = (y1 > y) != (y2 > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            xint = x1 + (y - y1) * (x2 - x1) / (y2 - y1)
        inside ^= cond & (x < xint)
    on_edge = distance_to_boundary(v, pts) <= tol
    result: NDArray[np.bool_] = inside | on_edge
    return result


def _closest_on_segments(v: Array, pts: Array) -> tuple[Array, Array]:
    a = v
    b = np.roll(v, -1, axis=0)
    ab = b - a  # (E, 2)
    ap = pts[:, None, :] - a[None, :, :]  # (n, E, 2)
    denom = np.maximum(np.sum(ab * ab, axis=1), 1e-300)
    t = np.clip(np.sum(ap * ab[None], axis=2) / denom[None], 0.0, 1.0)
    closest = a[None] + t[..., None] * ab[None]
    d = np.linalg.norm(pts[:, None, :] - closest, axis=2)
    return closest, d


def distance_to_boundary(poly: Array, pts: Array) -> Array:
    """Distance of each point to the polygon's boundary (domain units)."""
    _, d = _closest_on_segments(np.asarray(poly, dtype=np.float64), np.atleast_2d(pts))
    out: Array = d.min(axis=1)
    return out


def nearest_point_in(poly: Array, p: Array) -> Array:
    """The point of the closed polygon nearest to ``p`` (``p`` itself when inside)."""
    p = np.asarray(p, dtype=np.float64)
    if contains(poly, p[None])[0]:
        return p.copy()
    closest, d = _closest_on_segments(np.asarray(poly, dtype=np.float64), p[None])
    out: Array = closest[0, int(np.argmin(d[0]))]
    return out
