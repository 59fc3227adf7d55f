"""From a validated :class:`~planner.spec.ProblemSpec` to the arrays the optimiser works on."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from planner.basis import Basis, auto_n_coefficients
from planner.detection import DetectionModel, SensorKernel
from planner.errors import InfeasibleTeamError, InvalidProblemError
from planner.geometry import contains, nearest_point_in, subdivide, triangle_areas, triangulate
from planner.spec import GaussianMixture, GaussianSensor, PointSensor, ProblemSpec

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

    def draw(self, rng: np.random.Generator) -> Array:
        """A start drawn from this place (uniform by area inside a region)."""
        if self.point is not None:
            return self.point.copy()
        from planner.geometry import sample_in_triangles

        assert self.triangles is not None
        out: Array = sample_in_triangles(self.triangles, 1, rng)[0]
        return out

    def nearest(self, p: Array) -> Array:
        """The point of this place nearest to ``p``."""
        if self.point is not None:
            return self.point.copy()
        assert self.polygon is not None
        return nearest_point_in(self.polygon, p)

    def contains(self, p: Array, tol: float) -> bool:
        """Whether ``p`` lies in this place (within ``tol`` domain units)."""
        if self.point is not None:
            return bool(np.linalg.norm(p - self.point) <= tol)
        assert self.polygon is not None
        return bool(contains(self.polygon, p[None], tol=tol)[0])


@dataclass
class AgentTypeModel:
    """One robot type, resolved: motion bounds per sample, sensor, start options.

    ``radius`` and ``detection_prob`` are the evaluator's sensor model (a disc of ``2 sigma`` with
    ``detection_prob`` per sample; a point sensor: ``coverage_radius`` with probability 1); ``filter`` is
    the footprint's low-pass filter of the ergodic metric.
    """

    name: str
    count: int
    motion: str
    step: float
    curvature: float
    sigma: float | None
    detection_prob: float
    filter: Array
    places: list[StartPlace]
    options: list[StartOption]
    radius: float = 0.0

    @property
    def kernel(self) -> SensorKernel:
        """The type's kernel in the detection model, matched to the evaluator's sensor."""
        return SensorKernel.matched(self.radius, self.detection_prob, self.step)


@dataclass
class Problem:
    """A planning problem in arrays (domain units, seconds)."""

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
        """Sum over robots of their detection probability (normalises the team coefficients)."""
        return sum(t.count * t.detection_prob for t in self.types)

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


def _type_places(t_index: int, spec: ProblemSpec, region_samples: int) -> tuple[list[StartPlace], list[StartOption]]:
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


def sensor_radius(spec: ProblemSpec, sensor: PointSensor | GaussianSensor) -> float:
    """The evaluator's detection radius of a sensor: ``2 sigma``, or ``coverage_radius`` for a point sensor
    (default 2% of the domain's diagonal), domain units.
    """
    if sensor.model == "gaussian":
        return 2.0 * float(sensor.sigma)
    r = spec.options.coverage_radius
    if r is None:
        r = 0.02 * float(np.hypot(spec.domain.width, spec.domain.height))
    return float(r)


def build_problem(spec: ProblemSpec) -> Problem:
    """Resolve a problem file: evaluate the map, its coefficients, the sensor filters and start sets.

    Raises
    ------
    InvalidProblemError
        If the map has no mass or a start region is degenerate.
    """
    w, h = spec.domain.width, spec.domain.height
    pending = [f"no_go_zones ({len(spec.no_go_zones)})"] if spec.no_go_zones else []
    pending += [f"team '{t.name}'.return_to_start" for t in spec.team if t.return_to_start]
    pending += [f"team '{t.name}'.endurance_s" for t in spec.team if t.endurance_s is not None]
    if pending:
        raise InvalidProblemError(
            "this planner build validates but does not yet honour " + ", ".join(pending) + "; remove them to plan"
        )
    radii = [sensor_radius(spec, t.sensor) for t in spec.team]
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
    phi = basis.map_coefficients(grid)
    ny, nx = grid.shape
    xs = (np.arange(nx) + 0.5) * (w / nx)
    ys = (np.arange(ny) + 0.5) * (h / ny)
    centre = np.array([float(grid.sum(axis=0) @ xs), float(grid.sum(axis=1) @ ys)])
    types: list[AgentTypeModel] = []
    robot_type: list[int] = []
    for ti, t in enumerate(spec.team):
        places, options = _type_places(ti, spec, spec.options.region_samples)
        if t.sensor.model == "gaussian":
            sigma: float | None = t.sensor.sigma
            pd = t.sensor.detection_prob
        else:
            sigma, pd = None, 1.0
        motion = t.motion.model
        curvature = float(t.motion.max_curvature) if t.motion.model == "diff_drive" else 0.0
        types.append(
            AgentTypeModel(
                name=t.name,
                count=t.count,
                motion=motion,
                step=float(t.motion.max_speed * spec.dt),
                curvature=curvature,
                sigma=sigma,
                detection_prob=float(pd),
                filter=basis.footprint_filter(sigma, pd),
                places=places,
                options=options,
                radius=radii[ti],
            )
        )
        robot_type.extend([ti] * t.count)
    problem = Problem(spec, basis, grid, phi, types, spec.horizon_steps, spec.dt, spec.seed, centre, robot_type)
    if spec.starts is not None:
        check_starts(problem, np.asarray(spec.starts, dtype=np.float64))
    return problem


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
