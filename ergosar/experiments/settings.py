"""The experiment's problem sizes and solver settings, and the paper's reported improvements."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

METHODS: tuple[str, ...] = ("single_random", "multi_random", "single_optimized", "multi_optimized")
"""The four compared start-location methods, baseline first."""

BASELINE = "single_random"

DETECTION_METHOD = "multi_optimized_detection"
"""Row name of ``multi_optimized`` planned with ``objective: "detection"`` (the protocol rows are ergodic)."""
LAWNMOWER = "lawnmower"
"""Row name of the lawnmower sweep of the 90%-mass box, from the starts of the detection row's plan."""
COMPARISONS: tuple[str, ...] = (DETECTION_METHOD, LAWNMOWER)
"""Rows beside the paper's protocol: what a response team would compare the plans with."""

PAPER_IMPROVEMENTS: dict[tuple[str, str, str], float] = {
    ("homogeneous", "synthetic", "multi_random"): 7.69,
    ("homogeneous", "synthetic", "single_optimized"): 34.91,
    ("homogeneous", "synthetic", "multi_optimized"): 39.35,
    ("homogeneous", "real", "multi_random"): 9.77,
    ("homogeneous", "real", "single_optimized"): 29.69,
    ("homogeneous", "real", "multi_optimized"): 32.6,
    ("heterogeneous", "synthetic", "multi_random"): 5.52,
    ("heterogeneous", "synthetic", "single_optimized"): 13.81,
    ("heterogeneous", "synthetic", "multi_optimized"): 34.33,
    ("heterogeneous", "real", "multi_random"): 9.62,
    ("heterogeneous", "real", "single_optimized"): 18.2,
    ("heterogeneous", "real", "multi_optimized"): 29.5,
}
"""Improvement (%) of the ergodic metric over ``single_random`` reported by Rao, Hargis, Wettergreen &
Choset (arXiv 2507.02708), keyed by ``(team, suite, method)``."""

DEFAULT_MAPS: dict[tuple[str, str], int] = {
    ("synthetic", "homogeneous"): 10,
    ("synthetic", "heterogeneous"): 5,
    ("real", "homogeneous"): 10,
    ("real", "heterogeneous"): 5,
}
"""Maps per suite as in the paper (the real suite has as many maps as sites, see :mod:`.real`)."""


def _default_solver() -> dict[str, Any]:
    return {
        "max_iterations": 250,
        "levels": 3,
        "screen_iterations": 60,
        "screen_budget": 60,
        "refine_top": 3,
        "region_samples": 4,
    }


@dataclass(frozen=True)
class ExperimentSettings:
    """Problem sizes and solver options shared by every run of an experiment.

    Attributes
    ----------
    horizon_steps : int
        Samples per robot, the start included (default 300).
    dt : float
        Seconds between samples (default 1.0).
    n_coefficients : int
        Cosine coefficients per axis, K (default 10).
    solver : dict
        :class:`planner.spec.SolverOptions` fields (default: 250 L-BFGS iterations at the finest of 3
        time levels, 60 screened start assignments of 60 coarse iterations each, the best 3 optimised in
        full, 4 screening points per start region).
    real_grid : int
        Planning cells on the long side of a real-world map (default 96).
    real_site_units : bool
        Plan real-world maps in site units (lengths divided by the site's long side; default True), see
        :func:`ergosar.experiments.real.rescale_problem`.
    own_single_random : bool
        For one-type teams, draw the ``single_random`` start here (uniform over every start place) and plan
        it as method ``fixed`` (default False: the planner's own ``single_random``, which draws from the
        same distribution); see :func:`ergosar.experiments.suites.protocol_tasks`.
    exhaustive_maps : int
        Homogeneous synthetic maps on which ``multi_optimized`` is compared with an exhaustive
        enumeration of start multisets (candidate points only; default 10, 0 to skip).
    seed : int
        Suite seed of the synthetic maps (default 0).
    real_data_dir, real_zones_dir : str or None
        The real data sets and the folder of ``<site>_zones.geojson`` (default None: ``../shared/data/real``
        beside the checkout and its ``experiments/real``), see :mod:`ergosar.experiments.real`.
    comparisons : bool
        Besides the protocol's four methods (objective ``ergodic``), plan :data:`DETECTION_METHOD`
        (``multi_optimized`` with objective ``detection``, same solver settings) and derive the
        :data:`LAWNMOWER` row from its starts, for every map, run and planner mode (default True).
    """

    horizon_steps: int = 300
    dt: float = 1.0
    n_coefficients: int = 10
    solver: dict[str, Any] = field(default_factory=_default_solver)
    real_grid: int = 96
    real_site_units: bool = True
    own_single_random: bool = False
    exhaustive_maps: int = 10
    seed: int = 0
    real_data_dir: str | None = None
    real_zones_dir: str | None = None
    comparisons: bool = True

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready settings (written to ``settings.json`` next to the results)."""
        return asdict(self)
