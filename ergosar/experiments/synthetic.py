"""The seeded synthetic suite: Gaussian-mixture information maps with "arbitrarily chosen" start areas.

This reproduces the synthetic dataset of Rao, Hargis, Wettergreen & Choset (information maps from
Gaussian mixture models, areas of potential starting locations chosen arbitrarily) as planning problems
(:class:`planner.spec.ProblemSpec`). Everything is drawn from one :class:`numpy.random.Generator`
seeded by ``(seed, map_index)``, so a map is the same on every machine and independent of how many other
maps are drawn.

The domain is the unit square ``[0, 1] x [0, 1]`` (domain units). The ranges the draws come from are the
fields of :class:`SyntheticConfig` (defaults documented there):

* number of components ``n`` uniform in ``components``;
* weights ``Dirichlet(weight_concentration * 1)``;
* means uniform in ``[mean_margin, 1 - mean_margin]^2``;
* covariances ``R(theta) diag(s1^2, s2^2) R(theta)^T`` with standard deviations ``s1, s2`` uniform in
  ``sigma_range`` (domain units) and ``theta`` uniform in ``[0, pi)``;
* start areas: per robot type, ``regions_per_type`` convex polygons (``polygon_vertices`` vertices at
  radii ``region_radius`` around a centre, centre uniform in the domain inset by ``zone_margin``) and
  ``points_per_type`` isolated candidate points; start areas of all types keep ``min_zone_gap`` apart
  (rejection sampling), so each robot type has its own, separate start zones.

Pure numpy (pydantic only through :class:`~planner.spec.ProblemSpec`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from planner.spec import ProblemSpec

Array = NDArray[np.float64]

__all__ = [
    "HETEROGENEOUS_TEAM",
    "HOMOGENEOUS_TEAM",
    "StartAreas",
    "SyntheticConfig",
    "SyntheticMap",
    "draw_map",
    "draw_suite",
    "synthetic_problem",
]

HOMOGENEOUS_TEAM: tuple[dict[str, Any], ...] = (
    {
        "name": "uav",
        "count": 3,
        "motion": {"model": "integrator", "max_speed": 0.01},
        "sensor": {"model": "gaussian", "sigma": 0.02, "detection_prob": 0.9},
    },
)
"""Default homogeneous team: 3 UAVs, integrators at 0.01 domain units / s, Gaussian sensor sigma 0.02."""

HETEROGENEOUS_TEAM: tuple[dict[str, Any], ...] = (
    {
        "name": "uav",
        "count": 2,
        "motion": {"model": "integrator", "max_speed": 0.012},
        "sensor": {"model": "gaussian", "sigma": 0.06, "detection_prob": 0.6},
    },
    {
        "name": "ugv",
        "count": 2,
        "motion": {"model": "diff_drive", "max_speed": 0.006, "max_curvature": 25.0},
        "sensor": {"model": "gaussian", "sigma": 0.015, "detection_prob": 0.95},
    },
)
"""Default heterogeneous team: 2 UAVs (integrator, 0.012 units / s, wide low-fidelity sensor sigma 0.06,
detection 0.6) and 2 ground robots (diff drive, 0.006 units / s, curvature <= 25 / unit, narrow
high-fidelity sensor sigma 0.015, detection 0.95)."""


@dataclass(frozen=True)
class SyntheticConfig:
    """Ranges the synthetic maps are drawn from (domain: the unit square; lengths in domain units).

    Attributes
    ----------
    components : (int, int)
        Inclusive range of the number of mixture components (default 2..5).
    weight_concentration : float
        Dirichlet concentration of the component weights (default 2.0: uneven but no vanishing component).
    mean_margin : float
        Means are uniform in ``[mean_margin, 1 - mean_margin]^2`` (default 0.15).
    sigma_range : (float, float)
        Range of the per-axis standard deviations of a component (default 0.04..0.14).
    regions_per_type : (int, int)
        Inclusive range of start polygons per robot type (default 2..3).
    points_per_type : (int, int)
        Inclusive range of isolated start candidate points per robot type (default 1..2).
    region_radius : (float, float)
        Range of a start polygon's vertex radii around its centre (default 0.03..0.06).
    polygon_vertices : (int, int)
        Inclusive range of a start polygon's vertex count (default 4..6).
    zone_margin : float
        Start zones lie at least this far inside the domain's edges (default 0.02).
    min_zone_gap : float
        Minimum distance between the centres of two start zones, any types (default 0.15).
    resolution : int
        Cells per side the planner evaluates the mixture on (default 64).
    """

    components: tuple[int, int] = (2, 5)
    weight_concentration: float = 2.0
    mean_margin: float = 0.15
    sigma_range: tuple[float, float] = (0.04, 0.14)
    regions_per_type: tuple[int, int] = (2, 3)
    points_per_type: tuple[int, int] = (1, 2)
    region_radius: tuple[float, float] = (0.03, 0.06)
    polygon_vertices: tuple[int, int] = (4, 6)
    zone_margin: float = 0.02
    min_zone_gap: float = 0.15
    resolution: int = 64

    def to_dict(self) -> dict[str, Any]:
        """The configuration as a JSON-ready dict."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}


@dataclass
class StartAreas:
    """One robot type's start areas: candidate points and convex polygons (domain units)."""

    candidates: list[list[float]] = field(default_factory=list)
    regions: list[list[list[float]]] = field(default_factory=list)


@dataclass
class SyntheticMap:
    """One drawn map: the mixture and the start areas per robot type name."""

    index: int
    seed: int
    weights: list[float]
    means: list[list[float]]
    covariances: list[list[list[float]]]
    start_areas: dict[str, StartAreas]
    resolution: int

    def information_map(self) -> dict[str, Any]:
        """The ``information_map`` member of a planning-problem file."""
        return {
            "gmm": {"weights": self.weights, "means": self.means, "covariances": self.covariances},
            "resolution": self.resolution,
        }


def _polygon(rng: np.random.Generator, centre: Array, cfg: SyntheticConfig) -> list[list[float]]:
    """A convex polygon: vertices at sorted random angles and radii around ``centre`` (counter-clockwise)."""
    n = int(rng.integers(cfg.polygon_vertices[0], cfg.polygon_vertices[1] + 1))
    # evenly spread angles jittered by up to 30% of their spacing (no gap reaches pi: the centre stays inside)
    step = 2 * math.pi / n
    angles = rng.uniform(0.0, 2 * math.pi) + step * (np.arange(n) + rng.uniform(-0.3, 0.3, n))
    radii = rng.uniform(cfg.region_radius[0], cfg.region_radius[1], n)
    pts = centre[None, :] + radii[:, None] * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    pts = np.clip(pts, 0.0, 1.0)
    hull = _convex_hull(pts)
    return [[round(float(x), 6), round(float(y), 6)] for x, y in hull]


def _convex_hull(pts: Array) -> Array:
    """Monotone-chain convex hull, counter-clockwise, no repeated closing vertex."""
    p = sorted({(float(x), float(y)) for x, y in pts})
    if len(p) < 3:
        return np.array(p)

    def cross(o: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[tuple[float, float]] = []
    for q in p:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], q) <= 0:
            lower.pop()
        lower.append(q)
    upper: list[tuple[float, float]] = []
    for q in reversed(p):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], q) <= 0:
            upper.pop()
        upper.append(q)
    return np.array(lower[:-1] + upper[:-1])


def draw_map(
    index: int,
    *,
    seed: int = 0,
    type_names: Sequence[str] = ("uav",),
    config: SyntheticConfig | None = None,
) -> SyntheticMap:
    """Draw synthetic map ``index`` of the suite seeded by ``seed``.

    Parameters
    ----------
    index : int
        Map number (0-based); maps are independent of each other.
    seed : int
        Suite seed; the generator is ``numpy.random.default_rng([seed, index, 31337])``.
    type_names : sequence of str
        Robot types that get their own start areas (one entry: a homogeneous team).
    config : SyntheticConfig, optional
        Parameter ranges (default :class:`SyntheticConfig`).

    Returns
    -------
    SyntheticMap
    """
    cfg = config or SyntheticConfig()
    rng = np.random.default_rng([seed, index, 31337])
    n = int(rng.integers(cfg.components[0], cfg.components[1] + 1))
    weights = rng.dirichlet(np.full(n, cfg.weight_concentration))
    means = rng.uniform(cfg.mean_margin, 1.0 - cfg.mean_margin, (n, 2))
    covs = []
    for _ in range(n):
        s = rng.uniform(cfg.sigma_range[0], cfg.sigma_range[1], 2)
        th = rng.uniform(0.0, math.pi)
        r = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
        c = r @ np.diag(s**2) @ r.T
        c = 0.5 * (c + c.T)
        covs.append([[float(c[0, 0]), float(c[0, 1])], [float(c[0, 1]), float(c[1, 1])]])
    centres: list[Array] = []
    inset = cfg.zone_margin + cfg.region_radius[1]

    def new_centre(margin: float) -> Array:
        for _ in range(1000):
            c = rng.uniform(margin, 1.0 - margin, 2)
            if all(float(np.linalg.norm(c - o)) >= cfg.min_zone_gap for o in centres):
                centres.append(c)
                return c
        c = rng.uniform(margin, 1.0 - margin, 2)  # crowded: accept an overlap rather than loop forever
        centres.append(c)
        return c

    areas: dict[str, StartAreas] = {}
    for name in type_names:
        a = StartAreas()
        for _ in range(int(rng.integers(cfg.regions_per_type[0], cfg.regions_per_type[1] + 1))):
            a.regions.append(_polygon(rng, new_centre(inset), cfg))
        for _ in range(int(rng.integers(cfg.points_per_type[0], cfg.points_per_type[1] + 1))):
            c = new_centre(cfg.zone_margin)
            a.candidates.append([round(float(c[0]), 6), round(float(c[1]), 6)])
        areas[name] = a
    return SyntheticMap(
        index=index,
        seed=seed,
        weights=[float(w) for w in weights],
        means=[[float(x), float(y)] for x, y in means],
        covariances=covs,
        start_areas=areas,
        resolution=cfg.resolution,
    )


def synthetic_problem(
    smap: SyntheticMap,
    team: Sequence[Mapping[str, Any]],
    *,
    horizon_steps: int,
    dt: float = 1.0,
    n_coefficients: int = 10,
    method: str = "multi_optimized",
    seed: int = 0,
    options: Mapping[str, Any] | None = None,
    candidates_only: bool = False,
) -> ProblemSpec:
    """Compose a drawn map and a team into a validated planning problem.

    Parameters
    ----------
    smap : SyntheticMap
        From :func:`draw_map`; must have start areas for every team entry's ``name``.
    team : sequence of dict
        Team entries as in the problem file, without start sets.
    horizon_steps : int
        Samples per robot, the start included.
    dt : float
        Seconds between samples.
    n_coefficients : int
        Cosine coefficients per axis (K).
    method : str
        Start-location method stored in the problem.
    seed : int
        Planner seed (random starts and initial controls).
    options : mapping, optional
        :class:`planner.spec.SolverOptions` fields.
    candidates_only : bool
        Replace each polygon by its vertex centroid as a candidate point (a "few candidates" problem
        whose start multisets can be enumerated exhaustively).

    Returns
    -------
    ProblemSpec
    """
    entries = []
    for t in team:
        name = str(t["name"])
        if name not in smap.start_areas:
            raise KeyError(f"map {smap.index} has no start areas for robot type {name!r}")
        a = smap.start_areas[name]
        entry = dict(t)
        if candidates_only:
            cents = [np.mean(np.asarray(r), axis=0) for r in a.regions]
            entry["start_candidates"] = [[float(c[0]), float(c[1])] for c in cents] + [list(p) for p in a.candidates]
            entry["start_regions"] = []
        else:
            entry["start_candidates"] = [list(p) for p in a.candidates]
            entry["start_regions"] = [[list(v) for v in r] for r in a.regions]
        entries.append(entry)
    doc: dict[str, Any] = {
        "domain": {"width": 1.0, "height": 1.0},
        "information_map": smap.information_map(),
        "n_coefficients": n_coefficients,
        "horizon_steps": horizon_steps,
        "dt": dt,
        "team": entries,
        "method": method,
        "seed": seed,
    }
    if options is not None:
        doc["options"] = dict(options)
    return ProblemSpec.model_validate(doc)


def draw_suite(
    n_maps: int,
    *,
    seed: int = 0,
    type_names: Sequence[str] = ("uav",),
    config: SyntheticConfig | None = None,
) -> list[SyntheticMap]:
    """Maps ``0 .. n_maps - 1`` of the suite seeded by ``seed`` (see :func:`draw_map`)."""
    return [draw_map(i, seed=seed, type_names=type_names, config=config) for i in range(n_maps)]
