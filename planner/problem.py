"""From a validated :class:`~planner.spec.ProblemSpec` to the arrays the optimiser works on."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from planner.basis import Basis, auto_n_coefficients
from planner.detection import DetectionModel, SensorKernel
from planner.errors import InfeasibleTeamError, InvalidProblemError, ZoneInfeasibleError
from planner.geometry import cell_centres, contains, nearest_point_in, subdivide, triangle_areas, triangulate
from planner.motion import MotionModel, motion_of
from planner.searched import SearchedUpdate
from planner.sensors import pass_sweep_width
from planner.spec import (
    GaussianMixture,
    ProblemSpec,
    sensor_footprint_of,
    zone_names,
)
from planner.zones import DistanceField, ZoneGeometry, any_contains, rasterize, signed_distance

MIN_REACHABLE_MASS = 0.05
"""A type whose starts reach less than this share of the information (grid flood fill around the zones
closed to it) is refused with :class:`~planner.errors.ZoneInfeasibleError`."""

Array = NDArray[np.float64]


@dataclass
class StartOption:
    """One place a robot of a type may be screened at.

    ``kind`` is ``"candidate"`` (a given point), ``"region"`` (a sample inside a start region, refined
    continuously inside ``triangle``) or ``"domain"`` (anywhere: the type has no start set).
    ``index`` is the candidate's or region's index in the problem file.
    """

    kind: str
    index: int
    point: Array
    triangle: Array | None = None


@dataclass
class StartPlace:
    """A candidate point or a whole region, for random draws (each place equally likely)."""

    kind: str
    index: int
    point: Array | None = None
    triangles: Array | None = None
    polygon: Array | None = None

    zones: list[ZoneGeometry] = field(default_factory=list)
    fallback: Array | None = None

    def draw(self, rng: np.random.Generator) -> Array:
        """A start drawn from this place (uniform by area inside a region, outside the type's zones)."""
        if self.point is not None:
            return self.point.copy()
        from planner.geometry import sample_in_triangles

        assert self.triangles is not None
        for _ in range(200):
            out: Array = sample_in_triangles(self.triangles, 1, rng)[0]
            if not self.zones or not any_contains(self.zones, out[None])[0]:
                return out
        assert self.fallback is not None
        return self.fallback.copy()

    def nearest(self, p: Array) -> Array:
        """The point of this place nearest to ``p`` (outside the type's zones: else a screening point)."""
        if self.point is not None:
            return self.point.copy()
        assert self.polygon is not None
        q = nearest_point_in(self.polygon, p)
        if self.zones and any_contains(self.zones, q[None])[0]:
            assert self.fallback is not None
            return self.fallback.copy()
        return q

    def contains(self, p: Array, tol: float) -> bool:
        """Whether ``p`` lies in this place (within ``tol`` domain units)."""
        if self.point is not None:
            return bool(np.linalg.norm(p - self.point) <= tol)
        assert self.polygon is not None
        return bool(contains(self.polygon, p[None], tol=tol)[0])


@dataclass
class AgentTypeModel:
    """One robot type, resolved: motion model (its bounds per sample), sensor, start options.

    ``radius`` and ``detection_prob`` are the evaluator's sensor model (:mod:`planner.sensors`: a disc of
    ``2 sigma`` with ``detection_prob`` per sample; a point sensor: ``coverage_radius`` with probability 1;
    a camera: half its swath with the Johnson probability of its pixels on the target); ``filter`` is the
    footprint's low-pass filter of the ergodic metric.
    """

    name: str
    count: int
    motion: MotionModel
    sigma: float | None
    detection_prob: float
    filter: Array
    places: list[StartPlace]
    options: list[StartOption]
    radius: float = 0.0
    active: int = 0
    return_to_start: bool = False
    zones: list[ZoneGeometry] = field(default_factory=list)
    sdf: DistanceField | None = None

    @property
    def step(self) -> float:
        """Largest distance per fine sample, ``max_speed * dt`` (domain units)."""
        return self.motion.step

    @property
    def kernel(self) -> SensorKernel:
        """The type's kernel in the detection model, matched to the evaluator's sensor."""
        return SensorKernel.matched(self.radius, self.detection_prob, self.step)


@dataclass
class Problem:
    """A planning problem in arrays (domain units, seconds).

    ``grid`` is the map the plan is made and scored on: the prior (the problem file's map, normalised:
    ``prior``) updated by ``spec.searched`` (``searched``, :mod:`planner.searched`; ``None`` without
    effort already spent), with the information no robot may reach dropped.
    """

    spec: ProblemSpec
    basis: Basis
    grid: Array
    phi: Array
    types: list[AgentTypeModel]
    horizon_steps: int
    dt: float
    seed: int
    centre: Array
    robot_type: list[int] = field(default_factory=list)
    zones: list[ZoneGeometry] = field(default_factory=list)
    dropped_mass: float = 0.0
    reachable: dict[str, float] = field(default_factory=dict)
    prior: Array | None = None
    searched: SearchedUpdate | None = None
    _detection: DetectionModel | None = field(default=None, repr=False)

    @property
    def objective(self) -> str:
        """``"ergodic"`` or ``"detection"`` (the problem file's ``objective``)."""
        return str(self.spec.objective)

    def detection_model(self) -> DetectionModel:
        """The detection model of this map and team (built on first use)."""
        if self._detection is None:
            self._detection = DetectionModel(
                self.grid, self.basis.width, self.basis.height, [t.kernel for t in self.types]
            )
        return self._detection

    @property
    def n_robots(self) -> int:
        """Number of robots in the team."""
        return sum(t.count for t in self.types)

    @property
    def total_detection(self) -> float:
        """Sum over robots of their detection probability times their active share of the horizon
        (normalises the team coefficients: the team's time average is over its active robot-samples).
        """
        return sum(t.count * t.detection_prob * t.active / self.horizon_steps for t in self.types)

    def no_go_report(self) -> dict[str, object]:
        """What the zones did to the problem: zone names and types, mass dropped, reachable shares."""
        return {
            "zones": [
                {"name": z.name, "robot_types": sorted(self.types[i].name for i in z.closed_to)} for z in self.zones
            ],
            "dropped_mass": self.dropped_mass,
            "reachable_mass": dict(self.reachable),
        }

    def weight(self, t: AgentTypeModel) -> Array:
        """Coefficient weight of one robot of type ``t`` in the team metric: ``F_t / sum_i p_i``."""
        out: Array = t.filter / self.total_detection
        return out


def gmm_grid(gmm: GaussianMixture, width: float, height: float, resolution: int) -> Array:
    """Evaluate a Gaussian mixture at the centres of a ``resolution x resolution`` grid (rows bottom-up)."""
    xs = (np.arange(resolution) + 0.5) * (width / resolution)
    ys = (np.arange(resolution) + 0.5) * (height / resolution)
    X, Y = np.meshgrid(xs, ys)
    pts = np.stack([X, Y], axis=-1)
    out = np.zeros((resolution, resolution))
    for w, mu, cov in zip(gmm.weights, gmm.means, gmm.covariances, strict=True):
        c = np.asarray(cov, dtype=np.float64)
        d = pts - np.asarray(mu, dtype=np.float64)
        ci = np.linalg.inv(c)
        q = np.einsum("...i,ij,...j->...", d, ci, d)
        out += w * np.exp(-0.5 * q) / (2 * np.pi * np.sqrt(np.linalg.det(c)))
    return out


def _type_places(
    t_index: int, spec: ProblemSpec, region_samples: int, zones: list[ZoneGeometry]
) -> tuple[list[StartPlace], list[StartOption]]:
    """The type's start places and screening options, without anything inside the zones closed to it.

    A region's screening points inside a zone are dropped, a region triangle that meets a zone gives fixed
    screening points (no continuous refinement that could move a start into the zone), and a region left
    without screening points is dropped.

    Raises
    ------
    ZoneInfeasibleError
        If nothing of the type's start set lies outside its zones.
    """
    places, options = _raw_places(t_index, spec, region_samples)
    if not zones:
        return places, options
    t = spec.team[t_index]
    tol = 1e-9 * max(spec.domain.width, spec.domain.height)
    keep_opts = [o for o in options if not any_contains(zones, o.point[None], tol)[0]]
    for o in keep_opts:
        if o.triangle is not None and any(_triangle_meets(o.triangle, z) for z in zones):
            o.triangle = None
    keep_places = []
    for pl in places:
        if pl.point is not None:
            if not any_contains(zones, pl.point[None], tol)[0]:
                keep_places.append(pl)
            continue
        mine = [o for o in keep_opts if o.kind == pl.kind and o.index == pl.index]
        if not mine:
            assert pl.triangles is not None
            # denser probe before giving the region up
            small, _ = subdivide(pl.triangles, 256)
            cents = small.mean(axis=1)
            free = cents[~any_contains(zones, cents, tol)]
            if free.size == 0:
                continue
            pt = free[0]
            keep_opts.append(StartOption(pl.kind, pl.index, pt))
            pl.fallback = pt
        else:
            pl.fallback = mine[0].point.copy()
        pl.zones = zones
        keep_places.append(pl)
    if not keep_places or not keep_opts:
        names = sorted({z.name for z in zones for o in options if z.contains(o.point[None], tol)[0]})
        which = ", ".join(names) or ", ".join(z.name for z in zones)
        raise ZoneInfeasibleError(
            f"every start of type '{t.name}' lies inside no-go zone(s) closed to it ({which}): give the type a "
            "start candidate or region outside them, or open the zone to the type",
            zones=zone_names(names or [z.name for z in zones]),
            type_name=t.name,
        )
    return keep_places, keep_opts


def _triangle_meets(tri: Array, z: ZoneGeometry) -> bool:
    """Whether a triangle and a zone's interior overlap (any edge crosses, or a vertex is inside either)."""
    a = tri
    b = np.roll(tri, -1, axis=0)
    if z.crosses(a, b, tol=0.0).any():
        return True
    return bool(contains(tri, z.rings[0][:1], tol=0.0)[0])


def _raw_places(t_index: int, spec: ProblemSpec, region_samples: int) -> tuple[list[StartPlace], list[StartOption]]:
    t = spec.team[t_index]
    w, h = spec.domain.width, spec.domain.height
    places: list[StartPlace] = []
    options: list[StartOption] = []
    for ci, (x, y) in enumerate(t.start_candidates):
        pt = np.array([x, y], dtype=np.float64)
        places.append(StartPlace("candidate", ci, point=pt))
        options.append(StartOption("candidate", ci, pt))
    polys: list[tuple[str, int, Array]] = []
    for ri, ring in enumerate(t.start_regions):
        polys.append(("region", ri, np.asarray(ring, dtype=np.float64)))
    if not t.start_candidates and not t.start_regions:
        polys.append(("domain", 0, np.array([[0.0, 0.0], [w, 0.0], [w, h], [0.0, h]])))
    for kind, ri, poly in polys:
        try:
            tris = triangulate(poly)
        except InvalidProblemError as exc:
            raise InvalidProblemError(f"team[{t_index}].start_regions[{ri}]: {exc}") from None
        places.append(StartPlace(kind, ri, triangles=tris, polygon=poly))
        small, parent = subdivide(tris, region_samples)
        # keep the largest small triangles, then order them spatially for determinism
        areas = triangle_areas(small)
        keep = np.argsort(-areas, kind="stable")[:region_samples]
        for j in sorted(keep.tolist()):
            centroid = small[j].mean(axis=0)
            options.append(StartOption(kind, ri, centroid, triangle=tris[parent[j]]))
    return places, options


def sweep_width(spec: ProblemSpec, type_index: int) -> float:
    """Effective sweep width of team entry ``type_index`` at full speed (domain units: metres for a site).

    Any sensor model: :func:`planner.sensors.pass_sweep_width` of its footprint (radius, detection
    probability per sample) at ``motion.max_speed * dt`` per sample; ``2 x radius`` when every sample
    inside the disc detects. A camera's altitude must be fixed (a range: plan it first, or
    :func:`planner.altitude.with_altitudes`). This is the track spacing of a sweep whose every pass sees new
    ground.
    """
    t = spec.team[type_index]
    fp = sensor_footprint_of(spec, t.sensor)
    return pass_sweep_width(fp.radius, fp.detection_prob, float(t.motion.max_speed) * float(spec.dt))


def build_problem(spec: ProblemSpec) -> Problem:
    """Resolve a problem file: evaluate the map, its coefficients, the sensor filters and start sets.

    Raises
    ------
    InvalidProblemError
        If the map has no mass or a start region is degenerate.
    """
    w, h = spec.domain.width, spec.domain.height
    footprints = [sensor_footprint_of(spec, t.sensor) for t in spec.team]
    radii = [fp.radius for fp in footprints]
    k = spec.n_coefficients
    if not isinstance(k, int):
        k = auto_n_coefficients(w, h, min(radii))
    basis = Basis.make(w, h, k)
    im = spec.information_map
    if im.gmm is not None:
        grid = gmm_grid(im.gmm, w, h, im.resolution)
    else:
        assert im.grid is not None
        grid = np.asarray(im.grid, dtype=np.float64)
    total = float(grid.sum())
    if not np.isfinite(total) or total <= 0:
        raise InvalidProblemError("information_map has no mass inside the domain")
    grid = grid / total
    prior = grid
    update = None
    if spec.searched:
        from planner.searched import update_map

        update = update_map(spec, grid)
        grid = update.posterior
    zones = [
        ZoneGeometry.of(
            z.name,
            z.polygon,
            z.holes,
            [i for i, t in enumerate(spec.team) if z.robot_types is None or t.name in z.robot_types],
        )
        for z in spec.no_go_zones
    ]
    all_types = frozenset(range(len(spec.team)))
    closed_all = [z for z in zones if z.closed_to == all_types]
    dropped = 0.0
    if closed_all:
        gy, gx = grid.shape
        inside = rasterize(closed_all, w, h, gx, gy)
        dropped = float(grid[inside].sum())
        if dropped >= 1.0 - 1e-12:
            raise ZoneInfeasibleError(
                "the no-go zones closed to every type ("
                + ", ".join(z.name for z in closed_all)
                + ") cover all the information: there is nothing left to search",
                zones=zone_names([z.name for z in closed_all]),
                type_name="every type",
            )
        grid = np.where(inside, 0.0, grid)
        grid = grid / grid.sum()
    phi = basis.map_coefficients(grid)
    xs, ys = cell_centres(w, h, grid.shape)
    centre = np.array([float(grid.sum(axis=0) @ xs), float(grid.sum(axis=1) @ ys)])
    types: list[AgentTypeModel] = []
    robot_type: list[int] = []
    for ti, t in enumerate(spec.team):
        tz = [z for z in zones if ti in z.closed_to]
        places, options = _type_places(ti, spec, spec.options.region_samples, tz)
        sigma, pd = footprints[ti].sigma, footprints[ti].detection_prob
        motion = motion_of(t.motion, spec.dt)
        types.append(
            AgentTypeModel(
                name=t.name,
                count=t.count,
                motion=motion,
                sigma=sigma,
                detection_prob=float(pd),
                filter=basis.footprint_filter(sigma, pd),
                places=places,
                options=options,
                radius=radii[ti],
                active=t.active_steps(spec.horizon_steps, spec.dt),
                return_to_start=t.return_to_start,
                zones=tz,
                sdf=zone_field(tz, w, h, motion.step) if tz else None,
            )
        )
        robot_type.extend([ti] * t.count)
    problem = Problem(
        spec, basis, grid, phi, types, spec.horizon_steps, spec.dt, spec.seed, centre, robot_type, zones, dropped
    )
    problem.prior = prior
    problem.searched = update
    reach = [reached_cells(problem, ti) if tm.zones else None for ti, tm in enumerate(types)]
    if all(r is not None for r in reach):
        # information no type can reach (an island inside a zone, the far side of a wall) is not asked of
        # anyone either
        anyone = np.logical_or.reduce([r for r in reach if r is not None])
        lost = float(problem.grid[~anyone].sum())
        if lost > 0:
            kept = np.where(anyone, problem.grid, 0.0)
            problem.dropped_mass = 1.0 - (1.0 - dropped) * (1.0 - lost)
            problem.grid = kept / kept.sum()
            problem.phi = basis.map_coefficients(problem.grid)
            gy, gx = problem.grid.shape
            xs = (np.arange(gx) + 0.5) * (w / gx)
            ys = (np.arange(gy) + 0.5) * (h / gy)
            problem.centre = np.array([float(problem.grid.sum(axis=0) @ xs), float(problem.grid.sum(axis=1) @ ys)])
    if spec.starts is not None:
        check_starts(problem, np.asarray(spec.starts, dtype=np.float64))
    return problem


def zone_grid_shape(width: float, height: float, step: float) -> tuple[int, int]:
    """``(ny, nx)`` of a type's zone raster: cells about half a step, 64 to 1024 per side."""
    cell = max(0.5 * step, max(width, height) / 1024)
    nx = int(np.clip(np.ceil(width / cell), 64, 1024))
    ny = int(np.clip(np.ceil(height / cell), 64, 1024))
    return ny, nx


def zone_field(zones: list[ZoneGeometry], width: float, height: float, step: float) -> DistanceField:
    """The signed-distance raster of ``zones`` (positive outside) on a type's zone grid."""
    ny, nx = zone_grid_shape(width, height, step)
    mask = rasterize(zones, width, height, nx, ny, touching=True)
    return DistanceField(signed_distance(mask, width, height), width, height)


def reached_cells(problem: Problem, ti: int) -> NDArray[np.bool_]:
    """The information-map cells type ``ti``'s starts reach around its zones; a type that reaches less than
    :data:`MIN_REACHABLE_MASS` of the information open to it is refused.

    Flood fill, 8-connected, over the cells of the type's zone raster outside its zones, from the cells of
    its screening points; the share of the information open to the type inside the component is recorded
    in ``problem.reachable`` (by type name).

    Raises
    ------
    ZoneInfeasibleError
        Naming the type and the zones that bound its component.
    """
    from scipy.ndimage import binary_dilation, label

    t = problem.types[ti]
    assert t.sdf is not None
    w, h = problem.basis.width, problem.basis.height
    blocked = t.sdf.values < 0
    ny, nx = blocked.shape
    lab, _ = label(~blocked, structure=np.ones((3, 3), dtype=bool))
    pts = np.array([o.point for o in t.options])
    ii = np.clip((pts[:, 0] / (w / nx)).astype(int), 0, nx - 1)
    jj = np.clip((pts[:, 1] / (h / ny)).astype(int), 0, ny - 1)
    seeds = np.zeros_like(blocked)
    seeds[jj, ii] = True
    # a start on a zone's edge may sit in a cell marked blocked: its neighbours' components count
    ids = np.unique(lab[binary_dilation(seeds, iterations=2)])
    comp = np.isin(lab, ids[ids > 0])
    g = problem.grid
    gy, gx = g.shape
    ci = np.minimum(((np.arange(gx) + 0.5) * (nx / gx)).astype(int), nx - 1)
    cj = np.minimum(((np.arange(gy) + 0.5) * (ny / gy)).astype(int), ny - 1)
    reach = comp[np.ix_(cj, ci)]
    free = ~blocked[np.ix_(cj, ci)]
    own = float(g[free].sum())
    share = float(g[reach].sum() / own) if own > 0 else 0.0
    problem.reachable[t.name] = share
    if share < MIN_REACHABLE_MASS:
        edge = binary_dilation(comp, iterations=2) & blocked
        rows, cols = np.nonzero(edge)
        probe = np.stack([(cols + 0.5) * (w / nx), (rows + 0.5) * (h / ny)], axis=1)[:: max(1, len(rows) // 500)]
        names = [z.name for z in t.zones if len(probe) and z.contains(probe, tol=0.0).any()]
        names = names or [z.name for z in t.zones]
        raise ZoneInfeasibleError(
            f"type '{t.name}' can reach only {100 * share:.1f}% of the information open to it from its starts: "
            f"no-go zone(s) {', '.join(names)} cut it off; give it starts on the other side or open a passage",
            zones=zone_names(names),
            type_name=t.name,
        )
    # the reached cells, with the zone-edge cells next to them (their centres may lie outside the zone)
    near: NDArray[np.bool_] = binary_dilation(comp, iterations=2)[np.ix_(cj, ci)]
    return near


def check_starts(problem: Problem, starts: Array) -> None:
    """Refuse starts that do not lie in their robot's allowed set.

    Raises
    ------
    InfeasibleTeamError
        Naming the first robot whose start is outside its type's candidates and regions.
    """
    tol = 1e-6 * max(problem.basis.width, problem.basis.height)
    for i, ti in enumerate(problem.robot_type):
        t = problem.types[ti]
        if not any(pl.contains(starts[i], tol) for pl in t.places):
            raise InfeasibleTeamError(
                f"starts[{i}] = {starts[i].tolist()} is not an allowed start for type '{t.name}': "
                "use one of its start_candidates or a point inside one of its start_regions"
            )
        for z in t.zones:
            if z.contains(starts[i][None], tol)[0]:
                raise ZoneInfeasibleError(
                    f"starts[{i}] = {starts[i].tolist()} lies inside no-go zone '{z.name}', closed to type "
                    f"'{t.name}': move it out of the zone",
                    zones=zone_names([z.name]),
                    type_name=t.name,
                )
