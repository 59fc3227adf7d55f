"""Altitude benchmark: the altitude the planner chooses in a camera's range against the fixed altitudes
min, middle and max of that range, every plan made the same way and scored on the same targets.

    python benchmarks/bench_altitude.py --out bench-results/altitude.md [--quick]

Target (issue 21): detected by the horizon with the chosen altitude >= the best of the three fixed altitudes
minus 0.01. Detection figures from ``planner.evaluate_plan`` (10,000 targets, the same draw for every plan of
a case). The table of a full run is the ``altitude`` section of docs/benchmarks.md.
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

sys.path.insert(0, str(Path(__file__).resolve().parent))
from report import Section

from planner import ProblemSpec, evaluate_plan, plan_spec
from planner.altitude import with_altitudes

SECTION = Section()
LINES, TARGETS = SECTION.lines, SECTION.targets
emit = SECTION.emit


def case_doc(
    preset: str, lo: float, hi: float, dt: float, concentrated: bool, quick: bool, target_m: float = 0.5
) -> dict[str, Any]:
    """A 1200 x 900 m site, two UAVs at 8 m/s with a camera whose altitude is a range, from one corner."""
    if concentrated:
        means = [[300, 250], [850, 600], [500, 700]]
        covs = [[[2500, 0], [0, 2500]], [[3600, 0], [0, 1600]], [[1600, 0], [0, 1600]]]
    else:
        means = [[400, 400], [800, 500]]
        covs = [[[40000, 0], [0, 30000]], [[50000, 10000], [10000, 40000]]]
    horizon_s = 240.0 if quick else 400.0
    return {
        "domain": {"width": 1200, "height": 900},
        "information_map": {
            "gmm": {"means": means, "covariances": covs, "weights": [1.0 / len(means)] * len(means)},
            "resolution": 96,
        },
        "horizon_steps": int(horizon_s / dt) + 1,
        "dt": dt,
        "objective": "detection",
        "method": "multi_optimized",
        "team": [
            {
                "name": "uav",
                "count": 2,
                "motion": {"model": "integrator", "max_speed": 8.0},
                "sensor": {
                    "model": "camera",
                    "preset": preset,
                    "altitude_m": {"min": lo, "max": hi},
                    "target_size_m": target_m,
                },
                "start_regions": [[[0, 0], [150, 0], [150, 150], [0, 150]]],
            }
        ],
        "options": {"max_iterations": 60 if quick else 200, "screen_budget": 8 if quick else 24, "refine_top": 2},
    }


CASES = [
    ("m30t_thermal 20-120 m, dt 2 s, spread map", "m30t_thermal", 20.0, 120.0, 2.0, False, 0.5),
    ("m30t_thermal 20-120 m, dt 2 s, clustered map", "m30t_thermal", 20.0, 120.0, 2.0, True, 0.5),
    ("m4t_thermal 40-300 m, dt 4 s, clustered map", "m4t_thermal", 40.0, 300.0, 4.0, True, 0.5),
    ("m30t_thermal 20-300 m, dt 4 s, 0.3 m target (a child), spread map", "m30t_thermal", 20.0, 300.0, 4.0, False, 0.3),
]


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    emit("## altitude")
    emit()
    emit(f"`python benchmarks/bench_altitude.py{' --quick' if args.quick else ''}` on {platform.processor() or 'cpu'}")
    emit()
    emit("| case | altitude (m) | detected by the horizon | E[TTD] (s) | wall (s) |")
    emit("|---|---|---|---|---|")
    for label, preset, lo, hi, dt, concentrated, target_m in CASES[:2] if args.quick else CASES:
        spec = ProblemSpec.model_validate(case_doc(preset, lo, hi, dt, concentrated, args.quick, target_m))
        fixed: list[float] = []
        for h in (lo, 0.5 * (lo + hi), hi):
            s = with_altitudes(spec, {"uav": h})
            t0 = time.perf_counter()
            r = plan_spec(s)
            ev = evaluate_plan(s, r)
            fixed.append(ev.detected_100)
            emit(
                f"| {label} | fixed {h:g} | {ev.detected_100:.3f} | {ev.time_to_detect_s:.0f} | "
                f"{time.perf_counter() - t0:.0f} |"
            )
        t0 = time.perf_counter()
        r = plan_spec(spec)
        chosen = r.sensor_altitudes_m["uav"]
        ev = evaluate_plan(with_altitudes(spec, r.sensor_altitudes_m), r)
        emit(
            f"| {label} | **chosen {chosen:g}** | **{ev.detected_100:.3f}** | {ev.time_to_detect_s:.0f} | "
            f"{time.perf_counter() - t0:.0f} |"
        )
        ok = ev.detected_100 >= max(fixed) - 0.01
        TARGETS.append(
            f"- [{'x' if ok else ' '}] {label}: chosen {ev.detected_100:.3f} >= best fixed {max(fixed):.3f} - 0.01"
        )
    emit()
    emit("Targets (detected by the horizon, chosen altitude >= best of min / middle / max - 0.01):")
    emit()
    for t in TARGETS:
        emit(t)
    text = "\n".join(LINES) + "\n"
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text)
    return 0 if all("[x]" in t for t in TARGETS) else 1


if __name__ == "__main__":
    raise SystemExit(main())
