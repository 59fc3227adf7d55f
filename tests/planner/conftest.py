"""Small planning problems for the planner's tests (fast: short horizons, coarse maps)."""

from __future__ import annotations

from typing import Any

import pytest

REF_GMM3: dict[str, Any] = {
    "weights": [0.5, 0.2, 0.3],
    "means": [[0.35, 0.38], [0.68, 0.25], [0.56, 0.64]],
    "covariances": [
        [[0.01, 0.004], [0.004, 0.01]],
        [[0.005, -0.003], [-0.003, 0.005]],
        [[0.008, 0], [0, 0.004]],
    ],
}
CANDIDATES = [[0.05, 0.05], [0.95, 0.05], [0.05, 0.95], [0.95, 0.95], [0.5, 0.05]]


def small_problem(**over: Any) -> dict[str, Any]:
    """REF-GMM3 shrunk: 2 robots, 120 steps, a 48-cell map, 6 coefficients, few iterations."""
    doc: dict[str, Any] = {
        "domain": {"width": 1.0, "height": 1.0},
        "information_map": {"gmm": REF_GMM3, "resolution": 48},
        "n_coefficients": 6,
        "horizon_steps": 120,
        "dt": 1.0,
        "team": [
            {
                "name": "uav",
                "count": 2,
                "motion": {"model": "integrator", "max_speed": 0.02},
                "sensor": {"model": "point"},
                "start_candidates": CANDIDATES[:3],
            }
        ],
        "method": "multi_optimized",
        "seed": 3,
        "options": {"max_iterations": 40, "levels": 2, "screen_iterations": 15, "refine_top": 2},
    }
    doc.update(over)
    return doc


def hetero_problem(**over: Any) -> dict[str, Any]:
    """Two types: integrator UAVs with a wide sensor, diff-drive UGVs with a narrow one, own start sets."""
    doc = small_problem()
    doc["team"] = [
        {
            "name": "uav",
            "count": 1,
            "motion": {"model": "integrator", "max_speed": 0.02},
            "sensor": {"model": "gaussian", "sigma": 0.08, "detection_prob": 0.8},
            "start_candidates": [[0.05, 0.05], [0.95, 0.95]],
        },
        {
            "name": "ugv",
            "count": 2,
            "motion": {"model": "diff_drive", "max_speed": 0.015, "max_curvature": 12.0},
            "sensor": {"model": "gaussian", "sigma": 0.01, "detection_prob": 0.95},
            "start_regions": [[[0.4, 0.02], [0.7, 0.02], [0.7, 0.12], [0.4, 0.12]]],
        },
    ]
    doc.update(over)
    return doc


@pytest.fixture
def small() -> dict[str, Any]:
    return small_problem()


@pytest.fixture
def hetero() -> dict[str, Any]:
    return hetero_problem()
