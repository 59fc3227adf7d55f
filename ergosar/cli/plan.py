"""``ergosar plan``: run the planner on a planning-problem JSON file (domain units, no geography).

The result document gets ``evaluation`` (:func:`planner.evaluate_plan`: POS(t), expected time to first
detection, shares detected by 25/50/100% of the horizon, coverage) unless ``--no-evaluation``; the
detection numbers are also printed on standard error.

Exit codes: 0 the plan satisfies every bound, 1 it does not (``success`` false: the message says which
bound), 2 a bad problem file or argument.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from pydantic import ValidationError

from ergosar.cli.options import Subparsers, add_objective_options, fail, planner_progress, show_progress

if TYPE_CHECKING:
    from planner import ProblemSpec


def register(sub: Subparsers) -> None:
    """Add the ``plan`` sub-command."""
    p = sub.add_parser("plan", help="plan start locations and trajectories for a planning-problem file")
    p.add_argument("problem", type=Path, help="planning-problem JSON file (see README)")
    p.add_argument("-o", "--output", type=Path, default=None, help="result JSON (default: standard output)")
    p.add_argument("--method", default=None, help="override the problem's method")
    p.add_argument("--seed", type=int, default=None, help="override the problem's seed")
    add_objective_options(p, None)
    p.add_argument(
        "--no-evaluation",
        action="store_true",
        help="skip the evaluation (POS(t), time to detect, coverage) of the result",
    )
    p.add_argument("--evaluate", action="store_true", help=argparse.SUPPRESS)  # the default now; kept for scripts
    p.add_argument("--no-progress", action="store_true", help="no progress bar even on a terminal")
    p.set_defaults(func=run)


class BadProblemFileError(Exception):
    """A problem file that cannot be read or validated; the message names the file and the field."""


def load_problem(path: Path) -> ProblemSpec:
    """Read and validate a planning-problem file.

    Raises
    ------
    BadProblemFileError
        The file is missing, not JSON, or not a valid problem (the message names the field).
    """
    from planner import ProblemSpec, format_validation_error

    try:
        raw = json.loads(path.read_text())
    except FileNotFoundError:
        raise BadProblemFileError(f"{path}: no such file") from None
    except json.JSONDecodeError as exc:
        raise BadProblemFileError(
            f"{path}: not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})"
        ) from None
    try:
        return ProblemSpec.model_validate(raw)
    except ValidationError as exc:
        raise BadProblemFileError(f"{path}: invalid problem: {format_validation_error(exc)}") from None


def run(args: argparse.Namespace) -> int:
    """Run ``ergosar plan``; returns 0 on success, 1 when the plan misses a bound, 2 on a bad problem file."""
    from planner import METHODS, PlannerError, evaluate_plan, plan
    from planner.runtime import keep_freed_memory

    keep_freed_memory()  # planning runs as the workers' processes do (planner/runtime.py)
    try:
        spec = load_problem(args.problem)
    except BadProblemFileError as exc:
        return fail("plan", str(exc))
    if args.method is not None and args.method not in METHODS:
        return fail("plan", f"--method must be one of {', '.join(METHODS)}")
    if args.method == "fixed" and spec.starts is None:
        return fail("plan", "method 'fixed' needs 'starts' in the problem file")
    overrides = {k: v for k, v in (("objective", args.objective), ("n_coefficients", args.n_coefficients)) if v}
    if overrides:
        from planner import ProblemSpec, format_validation_error

        try:
            spec = ProblemSpec.model_validate({**spec.model_dump(mode="json"), **overrides})
        except ValidationError as exc:
            return fail("plan", f"--objective / --n-coefficients: {format_validation_error(exc)}")
    try:
        with planner_progress(show_progress(args.no_progress)) as callback:
            result = plan(spec, method=args.method, seed=args.seed, callback=callback)
    except PlannerError as exc:
        return fail("plan", str(exc))
    doc = result.to_dict()
    summary = (
        f"{result.method} (objective {spec.objective}, K = {result.n_coefficients}): {result.status}, "
        f"ergodic metric {result.ergodic_metric:.4e} (normalised {result.ergodic_metric_normalized:.4e}), "
        f"{result.iterations} iterations, {result.wall_s:.2f} s"
    )
    if not args.no_evaluation:
        ev = evaluate_plan(spec, result)
        doc["evaluation"] = ev.to_dict()
        summary += (
            f"; detected {ev.detected_25:.1%} / {ev.detected_50:.1%} / {ev.detected_100:.1%} by 25/50/100% of the "
            f"horizon, expected time to detect {ev.time_to_detect_s:.1f} s of {ev.horizon_s:.0f} s"
        )
    text = json.dumps(doc)
    if args.output is None:
        sys.stdout.write(text + "\n")
        print(summary, file=sys.stderr)
    else:
        args.output.write_text(text)
        print(f"{summary} -> {args.output}", file=sys.stderr)
    return 0 if result.success else 1
