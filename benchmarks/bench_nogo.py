"""No-go zones benchmark (issue 12, planner side) on the Lahaina-like real-sized site.

    python benchmarks/bench_nogo.py [--out bench-results/nogo.md] [--no-doc]

The site of benchmarks/detection_problems.py (2.2 x 1.8 km, 5 m cells, 2 UAVs + 2 UGVs, 600 s at dt 2 s)
with three additions, all in domain metres:

- a fire front across the middle, closed to every type: a bent band 80-120 m thick from x = 350 to
  x = 1850 m around y = 950 m (the robots go round its ends);
- a debris field closed to ground robots: a concave block of 350 x 300 m south-east of the centre, with
  a hole (an open square the UAVs and the UGVs may use, reachable only from the air);
- the UAVs return to base (``return_to_start``).

Runs, side by side in one process: the detection objective with ``multi_optimized`` starts with the zones
and without them (the same problem otherwise: the wall-time ratio), and the unconstrained ergodic
``single_random`` plan (the detection baseline). Every plan is evaluated on the problem with the zones
(its map has the fire's mass dropped: nobody may look for targets there), 10,000 targets. Zone checks are
shapely's on the final paths (0.5 m tolerance: a sample or a step within the zone shrunk by 0.5 m counts).
Writes the ``nogo`` section of docs/benchmarks.md unless ``--no-doc``.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
import shapely

sys.path.insert(0, str(Path(__file__).resolve().parent))
from detection_problems import lahaina_doc
from report import Section

from planner import PlanResult, ProblemSpec, build_problem, evaluate_plan, plan

SECTION = Section(inline_targets=False)
emit, target, table = SECTION.emit, SECTION.target, SECTION.table

FIRE = [
    [350.0, 900.0],
    [800.0, 930.0],
    [1100.0, 880.0],
    [1500.0, 940.0],
    [1850.0, 900.0],
    [1850.0, 1020.0],
    [1500.0, 1050.0],
    [1100.0, 990.0],
    [800.0, 1030.0],
    [350.0, 990.0],
]
DEBRIS = [
    [1250.0, 250.0],
    [1600.0, 250.0],
    [1600.0, 550.0],
    [1450.0, 550.0],
    [1450.0, 420.0],
    [1380.0, 420.0],
    [1380.0, 550.0],
    [1250.0, 550.0],
]
DEBRIS_HOLE = [[1300.0, 300.0], [1360.0, 300.0], [1360.0, 360.0], [1300.0, 360.0]]
TOLERANCE_M = 0.5


def nogo_doc(zones: bool, **over: Any) -> dict[str, Any]:
    doc = lahaina_doc(**over)
    if zones:
        doc["no_go_zones"] = [
            {"name": "fire front", "robot_types": None, "polygon": FIRE},
            {"name": "debris field", "robot_types": ["ugv"], "polygon": DEBRIS, "holes": [DEBRIS_HOLE]},
        ]
        doc["team"][0]["return_to_start"] = True
    return doc


def violations(spec: ProblemSpec, result: PlanResult) -> tuple[int, int]:
    """Samples inside and steps across the zones closed to each robot (shapely, zones shrunk by 0.5 m)."""
    names = {t.name for t in spec.team}
    inside = crossing = 0
    for z in spec.no_go_zones:
        core = shapely.Polygon(z.polygon, z.holes).buffer(-TOLERANCE_M)
        closed = set(z.robot_types or names)
        for tr in result.trajectories:
            if tr.type_name not in closed:
                continue
            xy = tr.positions[: tr.active_steps]
            inside += int(shapely.contains(core, shapely.points(xy)).sum())
            segs = shapely.linestrings(np.stack([xy[:-1], xy[1:]], axis=1))
            crossing += int(shapely.intersects(core, segs).sum())
    return inside, crossing


def run(label: str, doc: dict[str, Any], judge: ProblemSpec) -> tuple[list[Any], PlanResult, Any, float]:
    spec = ProblemSpec.model_validate(doc)
    t0 = time.perf_counter()
    r = plan(spec)
    wall = time.perf_counter() - t0
    ev = evaluate_plan(judge, r)
    inside, crossing = violations(judge, r)
    uav_end = [tr.end_to_start / (8.0 * 2.0) for tr in r.trajectories if tr.type_name == "uav"]
    row = [
        label,
        f"{ev.time_to_detect_s:.1f}",
        f"{ev.detected_50:.3f}",
        f"{ev.detected_100:.3f}",
        inside,
        crossing,
        " / ".join(f"{e:.2f}" for e in uav_end),
        f"{wall:.1f}",
        "yes" if r.success else "no",
        r.status,
    ]
    return row, r, ev, wall


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--no-doc", action="store_true")
    args = ap.parse_args()
    emit(
        f"`python benchmarks/bench_nogo.py` on {platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}"
    )
    emit()
    emit(
        "Lahaina-like site (2.2 x 1.8 km, 2 UAVs + 2 UGVs, 600 s at dt 2 s, benchmarks/detection_problems.py) "
        "with a fire front across the middle closed to all (a bent band 80-120 m thick, x 350-1850 m), a "
        "concave debris field with a hole closed to the UGVs (350 x 300 m), and the UAVs returning to base. "
        "Every plan is evaluated on the problem with the zones (10,000 targets; the fire's mass is not "
        "searched for). Zone checks: shapely on the final paths, zones shrunk by 0.5 m."
    )
    emit()
    judge = ProblemSpec.model_validate(nogo_doc(True, objective="detection"))
    problem = build_problem(judge)
    rows = []
    row_z, res_z, ev_z, wall_z = run(
        "detection, multi_optimized, with zones", nogo_doc(True, objective="detection"), judge
    )
    rows.append(row_z)
    row_n, res_n, ev_n, wall_n = run(
        "detection, multi_optimized, no zones", nogo_doc(False, objective="detection"), judge
    )
    rows.append(row_n)
    row_b, res_b, ev_b, wall_b = run(
        "ergodic, single_random, no zones", nogo_doc(False, objective="ergodic", method="single_random"), judge
    )
    rows.append(row_b)
    headers = [
        "plan",
        "E[TTD] s",
        "by 300 s",
        "by 600 s",
        "samples inside",
        "steps across",
        "UAV end / step",
        "wall s",
        "success",
        "status",
    ]
    table(headers, rows)
    nz = res_z.no_go
    emit(
        f"Mass dropped (inside the fire front): {nz['dropped_mass']:.4f}; reachable share per type: "
        + ", ".join(f"{k} {v:.3f}" for k, v in nz["reachable_mass"].items())
        + f"; repaired paths: {res_z.info.get('repaired') or 'none'}; "
        f"repair time {res_z.timings.get('repair_s', 0):.2f} s; K = {problem.basis.K}."
    )
    emit()
    inside, crossing = violations(judge, res_z)
    target("zero samples inside a zone", inside == 0, f"{inside} samples")
    target("zero steps across a zone", crossing == 0, f"{crossing} steps")
    ends = [tr.end_to_start / (8.0 * 2.0) for tr in res_z.trajectories if tr.type_name == "uav"]
    target("every UAV ends within two steps of its start", max(ends) <= 2.0, f"max {max(ends):.2f} steps")
    target(
        "detected by the horizon >= unconstrained ergodic single_random",
        ev_z.detected_100 >= ev_b.detected_100,
        f"{ev_z.detected_100:.3f} vs {ev_b.detected_100:.3f}, {ev_z.detected_100 / ev_b.detected_100:.2f} x",
    )
    target(
        "wall time with zones <= 1.3 x without",
        wall_z <= 1.3 * wall_n,
        f"{wall_z:.1f} s vs {wall_n:.1f} s, {wall_z / wall_n:.2f} x",
    )
    target("the plan with zones is accepted (success)", res_z.success, res_z.message[:200])
    SECTION.publish(
        "nogo",
        "## No-go zones, return to base (planner)",
        heading="## Targets (issue 12, planner side)",
        command="make bench-nogo",
        out=args.out,
        to_doc=not args.no_doc,
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
