"""``ergosar plan``: run the planner on a planning-problem JSON file."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from pydantic import ValidationError


def register(sub: Any) -> None:
    """Add the ``plan`` sub-command."""
    p = sub.add_parser("plan", help="plan start locations and trajectories for a planning-problem file")
    p.add_argument("problem", type=Path, help="planning-problem JSON file (see README)")
    p.add_argument("-o", "--output", type=Path, default=None, help="result JSON (default: standard output)")
    p.add_argument("--method", default=None, help="override the problem's method")
    p.add_argument("--seed", type=int, default=None, help="override the problem's seed")
    p.add_argument("--evaluate", action="store_true", help="add coverage over time and time to detect")
    p.add_argument("--no-progress", action="store_true", help="no progress bar even on a terminal")
    p.set_defaults(func=run)


def load_problem(path: Path) -> Any:
    """Read and validate a planning-problem file; raises ``SystemExit(2)`` with a message naming the field."""
    from planner import ProblemSpec, format_validation_error

    try:
        raw = json.loads(path.read_text())
    except FileNotFoundError:
        print(f"ergosar plan: {path}: no such file", file=sys.stderr)
        raise SystemExit(2) from None
    except json.JSONDecodeError as exc:
        print(
            f"ergosar plan: {path}: not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})",
            file=sys.stderr,
        )
        raise SystemExit(2) from None
    try:
        return ProblemSpec.model_validate(raw)
    except ValidationError as exc:
        print(f"ergosar plan: {path}: invalid problem: {format_validation_error(exc)}", file=sys.stderr)
        raise SystemExit(2) from None


def run(args: argparse.Namespace) -> int:
    """Run ``ergosar plan``; returns 0 on success, 1 when planning failed, 2 on a bad problem file."""
    from planner import METHODS, PlannerError, evaluate_plan, plan

    spec = load_problem(args.problem)
    if args.method is not None and args.method not in METHODS:
        print(f"ergosar plan: --method must be one of {', '.join(METHODS)}", file=sys.stderr)
        return 2
    if args.method == "fixed" and spec.starts is None:
        print("ergosar plan: method 'fixed' needs 'starts' in the problem file", file=sys.stderr)
        return 2
    show = sys.stderr.isatty() and not args.no_progress
    try:
        if show:
            from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

            with Progress(
                TextColumn("{task.description}"),
                BarColumn(),
                TextColumn("{task.percentage:>3.0f}%"),
                TimeElapsedColumn(),
                transient=True,
            ) as bar:
                task = bar.add_task("planning", total=1.0)

                def cb(pr: Any) -> None:
                    metric = "" if pr.metric is None else f" E={pr.metric:.3e}"
                    bar.update(task, completed=pr.fraction, description=f"{pr.stage}{metric}")

                result = plan(spec, method=args.method, seed=args.seed, callback=cb)
        else:
            result = plan(spec, method=args.method, seed=args.seed)
    except PlannerError as exc:
        print(f"ergosar plan: {exc}", file=sys.stderr)
        return 2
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
