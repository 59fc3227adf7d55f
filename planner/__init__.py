"""ergosar's optimiser: multi-agent ergodic trajectories with optimised start locations.

Pure numpy/scipy (pydantic only validates the problem file), domain coordinates in metres (or any
length unit), no geography and no I/O. See :func:`plan` and DESIGN.md for the contract.
"""

from planner.basis import Basis, ergodic_metric, footprint_metric
from planner.errors import InfeasibleTeamError, InvalidProblemError, PlannerError
from planner.evaluate import Evaluation, evaluate_plan
from planner.methods import plan, plan_spec, spectral_targets
from planner.problem import Problem, build_problem
from planner.result import PlanProgress, PlanResult, Trajectory
from planner.spec import METHODS, ProblemSpec, format_validation_error

__all__ = [
    "METHODS",
    "Basis",
    "Evaluation",
    "InfeasibleTeamError",
    "InvalidProblemError",
    "PlanProgress",
    "PlanResult",
    "PlannerError",
    "Problem",
    "ProblemSpec",
    "Trajectory",
    "build_problem",
    "ergodic_metric",
    "evaluate_plan",
    "footprint_metric",
    "format_validation_error",
    "plan",
    "plan_spec",
    "spectral_targets",
]
