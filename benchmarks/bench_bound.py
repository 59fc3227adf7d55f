"""Detected by the horizon against the capacity bound, on the real site with other start zones and priors.

    python benchmarks/bench_bound.py --out bench-results/bound.md [--cases edges-75,corner-75,...] [--no-doc]

The Lahaina site of benchmarks/detection_problems.py (same team, 600 s) with the start zones of a layout
and a share of the mass on the uniform background (the rest on the buildings, damaged four times the weight
per m^2 of undamaged ones); the detection plan (multi_optimized) against the capacity bound
(:func:`planner.bound.capacity_bound`). Each case's row is printed as soon as it is done; a run of every
case writes the ``bound`` section of docs/benchmarks.md (``make bench-bound``).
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
from detection_problems import lahaina_doc, lahaina_grid

from planner import ProblemSpec, build_problem, evaluate_plan, plan
from planner.bound import capacity_bound
from planner.runtime import keep_freed_memory

LAYOUTS: dict[str, tuple[list[Any], list[Any]]] = {
    "edges": (
        [
            [[0.0, 700.0], [60.0, 700.0], [60.0, 1100.0], [0.0, 1100.0]],
            [[900.0, 0.0], [1300.0, 0.0], [1300.0, 60.0], [900.0, 60.0]],
        ],
        [
            [[300.0, 0.0], [600.0, 0.0], [600.0, 40.0], [300.0, 40.0]],
            [[2160.0, 600.0], [2200.0, 600.0], [2200.0, 900.0], [2160.0, 900.0]],
        ],
    ),
    "corner": (
        [[[0.0, 0.0], [150.0, 0.0], [150.0, 150.0], [0.0, 150.0]]],
        [[[0.0, 0.0], [100.0, 0.0], [100.0, 100.0], [0.0, 100.0]]],
    ),
    "north": (
        [[[800.0, 1740.0], [1400.0, 1740.0], [1400.0, 1800.0], [800.0, 1800.0]]],
        [[[1000.0, 1760.0], [1200.0, 1760.0], [1200.0, 1800.0], [1000.0, 1800.0]]],
    ),
}
CASES = ("edges-75", "corner-75", "north-75", "edges-50", "edges-95")


def grid_with_background(share: float) -> list[list[float]]:
    """The site's map with ``share`` of the mass on the uniform background, the rest on the buildings."""
    g = np.asarray(lahaina_grid()[0], dtype=np.float64)
    n = g.size
    buildings = np.clip((g - 0.75 / n) / 0.25, 0.0, None)
    buildings /= buildings.sum()
    out = share / n + (1.0 - share) * buildings
    rows: list[list[float]] = out.tolist()
    return rows


def case_doc(case: str) -> dict[str, Any]:
    layout, pct = case.rsplit("-", 1)
    uav, ugv = LAYOUTS[layout]
    doc = lahaina_doc(objective="detection", information_map={"grid": grid_with_background(int(pct) / 100.0)})
    doc["team"][0]["start_regions"] = uav
    doc["team"][1]["start_regions"] = ugv
    return doc


INTRO = """The real site of the planner section (Lahaina, 2 UAVs + 2 UGVs, 600 s) with other start zones (`edges`: the
benchmark's; `corner`: every type from the south-west corner; `north`: every type from the middle of the
north edge) and another share of the mass on the uniform background (0.75 the benchmark's; the rest on the
buildings); detection plan multi_optimized (default options) against `planner.bound.capacity_bound` (how it
is computed: docs/planner.md, "The capacity bound"). Every figure from `planner.evaluate_plan` (10,000
targets)."""


def main() -> int:
    keep_freed_memory()  # plans as the CLI and the workers' processes do (planner/runtime.py)
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--cases", default=",".join(CASES))
    ap.add_argument("--no-doc", action="store_true", help="do not write docs/benchmarks.md")
    args = ap.parse_args()
    cases = [c for c in args.cases.split(",") if c]
    lines = [
        "| start zones | background share | detected by 600 s | bound | plan / bound | E[TTD] s | bound E[TTD] s "
        "| initial path kept | wall s |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    print("\n".join(lines), flush=True)
    ratios: dict[str, float] = {}
    t_start = time.perf_counter()
    for case in cases:
        spec = ProblemSpec.model_validate(case_doc(case))
        problem = build_problem(spec)
        t0 = time.perf_counter()
        result = plan(problem)
        wall = time.perf_counter() - t0
        ev = evaluate_plan(problem, result)
        bound = capacity_bound(problem)
        dt = problem.dt
        bound_ttd = float(np.sum(1.0 - bound[:-1]) * dt)
        layout, pct = case.rsplit("-", 1)
        ratios[case] = ev.detected_100 / bound[-1]
        kept = ", ".join(str(k) for k in result.info.get("initial_paths", []))
        row = (
            f"| {layout} | {int(pct) / 100:.2f} | {ev.detected_100:.3f} | {bound[-1]:.3f} | "
            f"{ratios[case]:.3f} | {ev.time_to_detect_s:.1f} | {bound_ttd:.1f} | {kept} | {wall:.0f} |"
        )
        lines.append(row)
        print(row, flush=True)
        if args.out:
            args.out.parent.mkdir(parents=True, exist_ok=True)
            args.out.write_text("\n".join(lines) + "\n")
    targets = []
    if ratios:
        worst = min(ratios, key=lambda c: ratios[c])
        ok = all(r >= 0.95 for r in ratios.values())
        missed = ", ".join(f"{c} by {0.95 - r:.3f}" for c, r in ratios.items() if r < 0.95)
        targets.append(
            f"- within 5% of the bound on every layout and background share: **{'met' if ok else 'MISSED'}** "
            f"(plan / bound {min(ratios.values()):.3f} ({worst}) to {max(ratios.values()):.3f}"
            + (f"; short of 0.95: {missed})" if missed else ")")
        )
    if "edges-75" in ratios:
        r = ratios["edges-75"]
        verdict = "met" if r >= 0.98 else "MISSED"
        targets.append(
            f"- within 2% of the bound on the real-site benchmark (edges, 0.75): **{verdict}** "
            f"(plan / bound {r:.3f}" + (f", short of 0.98 by {0.98 - r:.3f})" if r < 0.98 else ")")
        )
    total = time.perf_counter() - t_start
    body = (
        "## Detected by the horizon against the capacity bound (issue 21)\n\n"
        + INTRO
        + "\n\n"
        + "\n".join(lines)
        + "\n\n"
        + "\n".join(targets)
        + f"\n\nTotal wall time: {total:.0f} s\n"
    )
    print("\n".join(targets), flush=True)
    if not args.no_doc and len(cases) == len(CASES):
        from report import write_section

        write_section("bound", body, command="make bench-bound")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
