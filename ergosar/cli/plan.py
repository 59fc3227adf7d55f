"""``ergosar plan``: run the planner on a planning-problem JSON file (domain units, no geography).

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

from ergosar.cli.options import Subparsers, fail, planner_progress, show_progress

if TYPE_CHECKING:
    from planner import ProblemSpec


def register(sub: Subparsers) -> None:
    """Add the ``plan`` sub-command."""
    p = sub.add_parser("plan", help="plan start locations and trajectories for a planning-problem file")
    p.add_argument("problem", type=Path, help="planning-problem JSON file (see README)")
    p.add_argument("-o", "--output", type=Path, default=None, help="result JSON (default: standard output)")
    p.add_argument("--method", default=None, help="override the problem's method")
    p.add_argument("--seed", type=int, default=None, help="override the problem's seed")
    p.add_argument("--evaluate", action="store_true", help="add coverage over time and time to detect")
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

    try:
        spec = load_problem(args.problem)
    except BadProblemFileError as exc:
        return fail("plan", str(exc))
    if args.method is not None and args.method not in METHODS:
        return fail("plan", f"--method must be one of {', '.join(METHODS)}")
    if args.method == "fixed" and spec.starts is None:
        return fail("plan", "method 'fixed' needs 'starts' in the problem file")
    try:
        with planner_progress(show_progress(args.no_progress)) as callback:
            result = plan(spec, method=args.method, seed=args.seed, callback=callback)
    except PlannerError as exc:
        return fail("plan", str(exc))
    doc = result.to_dict()
    if args.evaluate:
        doc["evaluation"] = evaluate_plan(spec, result).to_dict()
    text = json.dumps(doc)
    if args.output is None:
        sys.stdout.write(text + "\n")
    else:
        args.output.write_text(text)
        print(
            f"{result.method}: {result.status}, ergodic metric {result.ergodic_metric:.4e} "
            f"(normalised {result.ergodic_metric_normalized:.4e}), "
            f"{result.iterations} iterations, {result.wall_s:.2f} s -> {args.output}",
            file=sys.stderr,
        )
    return 0 if result.success else 1
