"""No-go zones as plain numpy geometry: containment, segment crossing, rasters and signed distances.

A zone is an exterior ring and any number of hole rings (``(V, 2)`` arrays of vertices in domain units,
simple, either orientation, no closing vertex needed). The zone is the *open* interior of the exterior
ring minus the closed holes: a point on a boundary is outside, so a path may run along an edge. Even-odd
ray casting over all rings' edges gives containment (holes need no special case), and a point counts as
inside only when it is also farther than ``tol`` from every edge, so the tests are robust to rounding.

Everything here is exact up to ``tol`` and vectorised; the signed-distance field on a grid (positive
outside, negative inside, domain units) is a cell-accurate raster for the optimiser's smooth penalty,
never used for the final checks.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.ndimage import distance_transform_edt

from planner.geometry import cell_centres

Array = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def _clean_ring(ring: ArrayLike) -> Array:
    pts = np.asarray(ring, dtype=np.float64).reshape(-1, 2)
    if len(pts) > 1 and np.array_equal(pts[0], pts[-1]):
        pts = pts[:-1]
    if len(pts) > 1:
        keep = np.r_[True, np.any(np.diff(pts, axis=0) != 0, axis=1)]
        pts = pts[keep]
        if len(pts) > 1 and np.array_equal(pts[0], pts[-1]):
            pts = pts[:-1]
    return pts


def _segments_intersect(a: Array, b: Array, c: Array, d: Array) -> BoolArray:
    """Whether segments ``a-b`` and ``c-d`` (broadcast ``(..., 2)``) share a point (touching counts)."""

    def orient(p: Array, q: Array, r: Array) -> Array:
        out: Array = (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (
            r[..., 0] - p[..., 0]
        )
        return out

    o1, o2, o3, o4 = orient(a, b, c), orient(a, b, d), orient(c, d, a), orient(c, d, b)
    proper = (o1 * o2 < 0) & (o3 * o4 < 0)

    def on(p: Array, q: Array, r: Array, o: Array) -> BoolArray:
        within = (
            (np.minimum(p[..., 0], q[..., 0]) <= r[..., 0])
            & (r[..., 0] <= np.maximum(p[..., 0], q[..., 0]))
            & (np.minimum(p[..., 1], q[..., 1]) <= r[..., 1])
            & (r[..., 1] <= np.maximum(p[..., 1], q[..., 1]))
        )
        out: BoolArray = (o == 0) & within
        return out

    result: BoolArray = proper | on(a, b, c, o1) | on(a, b, d, o2) | on(c, d, a, o3) | on(c, d, b, o4)
    return result


def ring_problem(ring: ArrayLike) -> str:
    """Why a ring cannot be a zone boundary ('' when it can): too few vertices, no area, edges crossing."""
    pts = _clean_ring(ring)
    if len(pts) < 3:
        return "needs at least 3 distinct vertices"
    x, y = pts[:, 0], pts[:, 1]
    area = 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))
    scale = float(np.ptp(pts, axis=0).max())
    if area <= 1e-12 * scale * scale:
        return "has zero area"
    n = len(pts)
    if n <= 3 or n > 4000:
        return ""  # a triangle is simple; very long rings are geo's to validate (shapely)
    a, b = pts, np.roll(pts, -1, axis=0)
    i, j = np.triu_indices(n, k=2)
    adjacent = (i == 0) & (j == n - 1)
    i, j = i[~adjacent], j[~adjacent]
    hit = _segments_intersect(a[i], b[i], a[j], b[j])
    if np.any(hit):
        k = int(np.flatnonzero(hit)[0])
        return f"is not simple: edges {int(i[k])} and {int(j[k])} cross"
    return ""


@dataclass
class ZoneGeometry:
    """One zone's rings and edge arrays (domain units).

    ``closed_to`` holds the indices (team order) of the types the zone is closed to.
    """

    name: str
    closed_to: frozenset[int]
    rings: list[Array]
    a: Array = field(init=False)
    b: Array = field(init=False)
    lo: Array = field(init=False)
    hi: Array = field(init=False)

    def __post_init__(self) -> None:
        self.rings = [_clean_ring(r) for r in self.rings]
        self.a = np.concatenate(self.rings)
        self.b = np.concatenate([np.roll(r, -1, axis=0) for r in self.rings])
        self.lo = self.rings[0].min(axis=0)
        self.hi = self.rings[0].max(axis=0)

    @classmethod
    def of(
        cls, name: str, polygon: ArrayLike, holes: Sequence[ArrayLike] = (), closed_to: Sequence[int] = ()
    ) -> ZoneGeometry:
        """A zone from its exterior ring and holes."""
        return cls(name, frozenset(closed_to), [np.asarray(polygon, dtype=np.float64), *map(np.asarray, holes)])

    @property
    def scale(self) -> float:
        """Longest side of the zone's bounding box (domain units)."""
        return float(np.max(self.hi - self.lo))

    def area(self) -> float:
        """Area of the zone, holes removed (domain units^2)."""

        def ring_area(r: Array) -> float:
            return 0.5 * abs(float(np.dot(r[:, 0], np.roll(r[:, 1], -1)) - np.dot(r[:, 1], np.roll(r[:, 0], -1))))

        return ring_area(self.rings[0]) - sum(ring_area(r) for r in self.rings[1:])

    def distance_to_boundary(self, pts: ArrayLike) -> Array:
        """Distance of each point ``(n, 2)`` to the nearest edge of any ring (domain units)."""
        p = np.atleast_2d(np.asarray(pts, dtype=np.float64))
        out = np.full(len(p), np.inf)
        ab = self.b - self.a
        denom = np.maximum(np.sum(ab * ab, axis=1), 1e-300)
        for s in range(0, len(self.a), 256):
            a, e, dn = self.a[s : s + 256], ab[s : s + 256], denom[s : s + 256]
            ap = p[:, None, :] - a[None]
            t = np.clip(np.sum(ap * e[None], axis=2) / dn[None], 0.0, 1.0)
            d = np.hypot(ap[..., 0] - t * e[None, :, 0], ap[..., 1] - t * e[None, :, 1])
            np.minimum(out, d.min(axis=1), out=out)
        return out

    def nearest_boundary_point(self, p: ArrayLike) -> tuple[Array, Array]:
        """The boundary point nearest ``p`` ``(2,)`` and the unit normal from it towards ``p``'s outside."""
        q = np.asarray(p, dtype=np.float64)
        ab = self.b - self.a
        t = np.clip(np.sum((q - self.a) * ab, axis=1) / np.maximum(np.sum(ab * ab, axis=1), 1e-300), 0.0, 1.0)
        c = self.a + t[:, None] * ab
        k = int(np.argmin(np.hypot(*(q - c).T)))
        e = ab[k] / max(float(np.hypot(*ab[k])), 1e-300)
        normal = np.array([-e[1], e[0]])
        near = c[k]
        probe = near + normal * 1e-7 * max(self.scale, 1e-300)
        if self.contains(probe[None], tol=0.0)[0]:
            normal = -normal
        return near, normal

    def _parity(self, p: Array) -> BoolArray:
        inside = np.zeros(len(p), dtype=bool)
        x, y = p[:, 0], p[:, 1]
        for s in range(0, len(self.a), 512):
            a, b = self.a[s : s + 512], self.b[s : s + 512]
            cond = (a[None, :, 1] > y[:, None]) != (b[None, :, 1] > y[:, None])
            with np.errstate(divide="ignore", invalid="ignore"):
                xint = a[None, :, 0] + (y[:, None] - a[None, :, 1]) * (b[None, :, 0] - a[None, :, 0]) / (
                    b[None, :, 1] - a[None, :, 1]
                )
            inside ^= (np.count_nonzero(cond & (x[:, None] < xint), axis=1) % 2).astype(bool)
        return inside

    def contains(self, pts: ArrayLike, tol: float = 1e-9) -> BoolArray:
        """Whether each point ``(n, 2)`` lies in the zone's interior by more than ``tol`` (domain units)."""
        p = np.atleast_2d(np.asarray(pts, dtype=np.float64))
        out = np.zeros(len(p), dtype=bool)
        box = np.all((p > self.lo) & (p < self.hi), axis=1)
        if not box.any():
            return out
        idx = np.flatnonzero(box)
        inside = self._parity(p[idx])
        if tol > 0 and inside.any():
            j = idx[inside]
            inside[inside] = self.distance_to_boundary(p[j]) > tol
        out[idx] = inside
        return out

    def crosses(self, a: ArrayLike, b: ArrayLike, tol: float = 1e-9) -> BoolArray:
        """Whether each segment ``a[i]-b[i]`` (``(n, 2)`` each) has a point in the zone's interior (``tol``).

        Exact: a segment whose ends are outside enters the interior only through the boundary, so it is cut
        at every point where it meets an edge and the middle of every piece is tested.
        """
        p0 = np.atleast_2d(np.asarray(a, dtype=np.float64))
        p1 = np.atleast_2d(np.asarray(b, dtype=np.float64))
        out = np.zeros(len(p0), dtype=bool)
        lo, hi = np.minimum(p0, p1), np.maximum(p0, p1)
        near = np.all((hi > self.lo) & (lo < self.hi), axis=1)
        if not near.any():
            return out
        idx = np.flatnonzero(near)
        out[idx] = self.contains(p0[idx], tol) | self.contains(p1[idx], tol)
        rest = idx[~out[idx]]
        if rest.size == 0:
            return out
        ea, eb = self.a, self.b
        for i in rest:
            s0, s1 = p0[i], p1[i]
            hit = _segments_intersect(s0[None], s1[None], ea, eb)
            if not hit.any():
                continue
            d = s1 - s0
            ts = [0.0, 1.0]
            ca, cb = ea[hit], eb[hit]
            e = cb - ca
            den = d[0] * e[:, 1] - d[1] * e[:, 0]
            dd = float(d @ d)
            for k in range(len(ca)):
                if abs(den[k]) > 1e-300:
                    t = ((ca[k, 0] - s0[0]) * e[k, 1] - (ca[k, 1] - s0[1]) * e[k, 0]) / den[k]
                    ts.append(float(t))
                elif dd > 0:  # collinear overlap: cut at the edge's ends
                    ts.append(float((ca[k] - s0) @ d / dd))
                    ts.append(float((cb[k] - s0) @ d / dd))
            t_arr = np.unique(np.clip(np.array(ts), 0.0, 1.0))
            mids = 0.5 * (t_arr[:-1] + t_arr[1:])
            if mids.size and self.contains(s0[None] + mids[:, None] * d[None], tol).any():
                out[i] = True
        return out


def zones_for_type(zones: Sequence[ZoneGeometry], type_index: int) -> list[ZoneGeometry]:
    """The zones closed to a type."""
    return [z for z in zones if type_index in z.closed_to]


def any_contains(zones: Sequence[ZoneGeometry], pts: ArrayLike, tol: float = 1e-9) -> BoolArray:
    """Whether each point lies inside any of ``zones`` (see :meth:`ZoneGeometry.contains`)."""
    p = np.atleast_2d(np.asarray(pts, dtype=np.float64))
    out = np.zeros(len(p), dtype=bool)
    for z in zones:
        out |= z.contains(p, tol)
    return out


def any_crosses(zones: Sequence[ZoneGeometry], a: ArrayLike, b: ArrayLike, tol: float = 1e-9) -> BoolArray:
    """Whether each segment crosses any of ``zones`` (see :meth:`ZoneGeometry.crosses`)."""
    p0 = np.atleast_2d(np.asarray(a, dtype=np.float64))
    out = np.zeros(len(p0), dtype=bool)
    for z in zones:
        out |= z.crosses(p0, b, tol)
    return out


def rasterize(
    zones: Sequence[ZoneGeometry], width: float, height: float, nx: int, ny: int, *, touching: bool = False
) -> BoolArray:
    """``(ny, nx)`` mask of the cells (rows bottom-up) whose centre lies inside any zone (scan lines,
    even-odd); with ``touching``, also every cell a zone's boundary passes through, so that the mask covers
    even zones thinner than a cell.
    """
    mask = np.zeros((ny, nx), dtype=bool)
    if touching:
        cw, ch = width / nx, height / ny
        for z in zones:
            e = z.b - z.a
            n = np.maximum(1, np.ceil(np.maximum(np.abs(e[:, 0]) / cw, np.abs(e[:, 1]) / ch) * 4)).astype(int)
            for a, d, m in zip(z.a, e, n, strict=True):
                f = np.arange(m + 1)[:, None] / m
                p = a[None] + f * d[None]
                i = np.clip((p[:, 0] / cw).astype(int), 0, nx - 1)
                j = np.clip((p[:, 1] / ch).astype(int), 0, ny - 1)
                mask[j, i] = True
    xs, ys = cell_centres(width, height, (ny, nx))
    for z in zones:
        a, b = z.a, z.b
        j0 = max(0, int(np.searchsorted(ys, z.lo[1])))
        j1 = min(ny, int(np.searchsorted(ys, z.hi[1], side="right")))
        for j in range(j0, j1):
            y = ys[j]
            cond = (a[:, 1] > y) != (b[:, 1] > y)
            if not cond.any():
                continue
            xa, ya, xb, yb = a[cond, 0], a[cond, 1], b[cond, 0], b[cond, 1]
            xint = np.sort(xa + (y - ya) * (xb - xa) / (yb - ya))
            for k in range(0, len(xint) - 1, 2):
                i0 = int(np.searchsorted(xs, xint[k], side="right"))
                i1 = int(np.searchsorted(xs, xint[k + 1], side="left"))
                mask[j, i0:i1] = True
    return mask


def signed_distance(mask: BoolArray, width: float, height: float) -> Array:
    """Signed distance (domain units) of every cell centre to the zones of a raster ``mask``.

    Positive outside the zones (distance to the nearest inside cell's edge, approximately), negative
    inside; cell-accurate (about half a cell). All zero-free when the mask is empty: ``+inf``.
    """
    ny, nx = mask.shape
    if not mask.any():
        return np.full((ny, nx), np.inf)
    cw, ch = width / nx, height / ny
    outside = distance_transform_edt(~mask, sampling=(ch, cw))
    inside = distance_transform_edt(mask, sampling=(ch, cw))
    half = 0.5 * min(cw, ch)
    out: Array = np.where(mask, -(inside - half), outside - half)
    return out


@dataclass
class DistanceField:
    """A signed-distance raster with bilinear lookups and gradients (domain units)."""

    values: Array
    width: float
    height: float

    def sample(self, pts: Array) -> tuple[Array, Array]:
        """Bilinear value ``(n,)`` and gradient ``(n, 2)`` at points ``(n, 2)`` (clamped at the edges)."""
        ny, nx = self.values.shape
        cw, ch = self.width / nx, self.height / ny
        fx = np.clip(pts[:, 0] / cw - 0.5, 0.0, nx - 1.000001)
        fy = np.clip(pts[:, 1] / ch - 0.5, 0.0, ny - 1.000001)
        i = np.minimum(fx.astype(np.int64), nx - 2) if nx > 1 else np.zeros(len(pts), dtype=np.int64)
        j = np.minimum(fy.astype(np.int64), ny - 2) if ny > 1 else np.zeros(len(pts), dtype=np.int64)
        u, v = fx - i, fy - j
        v00 = self.values[j, i]
        v10 = self.values[j, i + 1]
        v01 = self.values[j + 1, i]
        v11 = self.values[j + 1, i + 1]
        val = (1 - u) * (1 - v) * v00 + u * (1 - v) * v10 + (1 - u) * v * v01 + u * v * v11
        gx = ((1 - v) * (v10 - v00) + v * (v11 - v01)) / cw
        gy = ((1 - u) * (v01 - v00) + u * (v11 - v10)) / ch
        return val, np.stack([gx, gy], axis=1)
