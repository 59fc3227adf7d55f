"""The IAMSAR patterns as the baseline to beat: the detection plan against every pattern from its starts.

    python benchmarks/bench_patterns.py --out bench-results/patterns.md [--maps 5] [--no-doc]

Real site (benchmarks/detection_problems.py, Lahaina): the detection plan (multi_optimized) and each of
the four patterns (parallel track, creeping line, expanding square, sector) from the plan's own starts;
POS at 25, 50, 75 and 100% of the horizon. Synthetic maps: E[TTD] of the detection plan against the best
pattern's, each from the plan's starts. Every figure from ``planner.evaluate_plan`` (10,000 targets, the
same draw for every plan of a map). Writes the ``patterns`` section of docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from detection_problems import lahaina_doc, synthetic_doc
from report import Section

from planner import ProblemSpec, build_problem, evaluate_plan, plan
from planner.evaluate import Evaluation
from planner.patterns.plan import plan_pattern
from planner.runtime import keep_freed_memory
from planner.spec import PATTERNS

SECTION = Section()
emit, target, table = SECTION.emit, SECTION.target, SECTION.table
FRACTIONS = (0.25, 0.5, 0.75, 1.0)


def pos_at(ev: Evaluation, fraction: float) -> float:
    """POS at ``fraction`` of the horizon (the sample nearest it)."""
    pos = np.asarray(ev.pos, dtype=np.float64)
    return float(pos[int(round(fraction * (len(pos) - 1)))])


def compare(doc: dict[str, Any]) -> tuple[Any, Evaluation, float, dict[str, tuple[Any, Evaluation]]]:
    """The detection plan of ``doc`` and every pattern from its starts, evaluated on the same targets."""
    spec = ProblemSpec.model_validate(doc)
    problem = build_problem(spec)
    t0 = time.perf_counter()
    result = plan(problem)
    wall = time.perf_counter() - t0
    ev = evaluate_plan(problem, result)
    patterns = {}
    for name in PATTERNS:
        r = plan_pattern(problem, name, result.starts)
        patterns[name] = (r, evaluate_plan(problem, r))
    return result, ev, wall, patterns


def bench_real() -> None:
    emit("### Real site: Lahaina, 2 UAVs + 2 UGVs, 600 s, detection multi_optimized against every pattern")
    emit()
    result, ev, wall, patterns = compare(lahaina_doc(objective="detection"))
    horizon = ev.horizon_s
    headers = ["plan", *(f"POS by {f * horizon:.0f} s" for f in FRACTIONS), "E[TTD] s", "wall s", "status"]
    rows = [
        ["detection, multi_optimized", *(f"{pos_at(ev, f):.3f}" for f in FRACTIONS)]
        + [f"{ev.time_to_detect_s:.1f}", f"{wall:.1f}", result.status]
    ]
    for name, (r, e) in patterns.items():
        rows.append(
            [f"{name}, same starts", *(f"{pos_at(e, f):.3f}" for f in FRACTIONS)]
            + [f"{e.time_to_detect_s:.1f}", f"{r.wall_s:.2f}", r.status]
        )
    table(headers, rows)
    worst = min(pos_at(ev, f) - max(pos_at(e, f) for _, e in patterns.values()) for f in FRACTIONS)
    detail = ", ".join(
        f"{f:.0%}: {pos_at(ev, f):.3f} vs best pattern {max(pos_at(e, f) for _, e in patterns.values()):.3f}"
        for f in FRACTIONS
    )
    target("real site: the detection plan's POS >= every pattern's at 25/50/75/100% of the horizon", worst >= 0, detail)
    emit()


def bench_synthetic(n_maps: int) -> None:
    emit(
        f"### Synthetic maps ({n_maps}): 4 integrator robots, point sensors, T = 800, detection multi_optimized "
        "against the best pattern"
    )
    emit()
    rows = []
    ratios = []
    for i in range(n_maps):
        result, ev, wall, patterns = compare(synthetic_doc(i, objective="detection"))
        best_name = min(patterns, key=lambda n: patterns[n][1].time_to_detect_s)
        best = patterns[best_name][1]
        ratio = ev.time_to_detect_s / best.time_to_detect_s
        ratios.append(ratio)
        rows.append(
            [
                f"map {i}",
                f"{ev.time_to_detect_s:.1f}",
                *(f"{patterns[n][1].time_to_detect_s:.1f}" for n in PATTERNS),
                best_name,
                f"{ratio:.3f}",
                f"{wall:.1f}",
            ]
        )
    table(["map", "detection plan E[TTD] (steps)", *PATTERNS, "best pattern", "plan / best", "plan wall s"], rows)
    target(
        "synthetic: detection E[TTD] <= 0.75 x the best pattern's on every map",
        max(ratios) <= 0.75,
        f"worst {max(ratios):.3f} x, mean {float(np.mean(ratios)):.3f} x",
    )
    emit()


def main() -> int:
    keep_freed_memory()  # plans as the CLI and the workers' processes do (planner/runtime.py)
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--maps", type=int, default=5)
    ap.add_argument("--only", default="", help="real, synthetic (default: both)")
    ap.add_argument("--no-doc", action="store_true", help="do not write docs/benchmarks.md")
    args = ap.parse_args()
    only = {x for x in args.only.split(",") if x}
    t0 = time.perf_counter()
    if not only or "real" in only:
        bench_real()
    if not only or "synthetic" in only:
        bench_synthetic(args.maps)
    emit(f"Total wall time: {time.perf_counter() - t0:.0f} s")
    SECTION.publish(
        "patterns",
        "## IAMSAR patterns as the baseline",
        heading="### Targets (issue 21, patterns)",
        command="make bench-patterns",
        out=args.out,
        to_doc=not args.no_doc and not only,
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
