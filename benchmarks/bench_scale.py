"""Teams of real size: the planner's wall time against robots x samples x site, and its speed-up with processes.

    python benchmarks/bench_scale.py --out bench-results/scale.md [--parts curve,speedup,team24]

On the Lahaina-like site of benchmarks/detection_problems.py (detection objective, multi_optimized):

- ``curve``: for a few teams (robots, samples per robot, site scale) the cost of one screening (wall and
  CPU seconds), of one fine-level iteration, and the screening budget the planner sizes for a 600 s budget;
- ``speedup``: one problem planned with 1 process, then with 2 (:class:`planner.parallel.ProcessMap`),
  side by side in this run: wall times, their ratio (target >= 1.7x) and whether the plans are equal;
- ``team24``: the 24-robot team (16 UAV + 8 UGV) over 1800 s at dt 2 s with 2 processes under a time
  budget, detected by the horizon against the 4-robot 600 s plan's (its detected share from the same run).

Run it under ``flock /work/notes/bench.lock nice -n 0`` on a shared machine; the load before and after is
in the section's header.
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
from detection_problems import lahaina_doc

from planner import ProblemSpec, build_problem, evaluate_plan, plan
from planner.methods import sized_screen_budget
from planner.parallel import ProcessMap
from planner.progress import Tracker
from planner.runner import Runner
from planner.starts import single_random_starts


def load() -> str:
    """The 1, 5 and 15 minute load averages."""
    return " ".join(Path("/proc/loadavg").read_text().split()[:3])


def team_doc(uav: int, ugv: int, steps: int, scale: float = 1.0, **over: Any) -> dict[str, Any]:
    """The Lahaina problem with ``uav`` + ``ugv`` robots, ``steps`` samples (dt 2 s), the site scaled by
    ``scale`` (domain and start zones; the map resampled by the planner's grid reader)."""
    doc = lahaina_doc(objective="detection", horizon_steps=steps, **over)
    doc["team"][0]["count"] = uav
    doc["team"][1]["count"] = ugv
    if scale != 1.0:
        doc["domain"] = {"width": doc["domain"]["width"] * scale, "height": doc["domain"]["height"] * scale}
        for member in doc["team"]:
            member["start_regions"] = [[[x * scale, y * scale] for x, y in r] for r in member["start_regions"]]
    return doc


def curve_point(uav: int, ugv: int, steps: int, scale: float) -> dict[str, Any]:
    """One screening and one fine iteration's cost for a team (single process)."""
    spec = ProblemSpec.model_validate(team_doc(uav, ugv, steps, scale))
    problem = build_problem(spec)
    runner = Runner(problem, Tracker(None, 1.0))
    runner.tracker.cap = 10**12
    t0, c0 = time.perf_counter(), time.process_time()
    runner.screen(runner.groups(single_random_starts(problem)))
    screen_wall, screen_cpu = time.perf_counter() - t0, time.process_time() - c0
    prog, x = runner.timing_program(runner.groups(single_random_starts(problem))[0], 1)
    prog.evaluate(x)
    t0 = time.perf_counter()
    for _ in range(3):
        prog.evaluate(x)
    fine_eval = (time.perf_counter() - t0) / 3
    budgeted = build_problem(
        ProblemSpec.model_validate(team_doc(uav, ugv, steps, scale, options={"time_budget_s": 600.0}))
    )
    return {
        "robots": uav + ugv,
        "samples": steps,
        "site": f"{2.2 * scale:.1f} x {1.8 * scale:.1f} km",
        "screen_wall": screen_wall,
        "screen_cpu": screen_cpu,
        "fine_eval": fine_eval,
        "budget_1": sized_screen_budget(budgeted, "multi_optimized", 1),
        "budget_2": sized_screen_budget(budgeted, "multi_optimized", 2),
    }


def same_plan(a: Any, b: Any) -> bool:
    return bool(
        a.objective_value == b.objective_value
        and np.array_equal(np.asarray(a.starts), np.asarray(b.starts))
        and all(
            np.array_equal(np.asarray(p.positions), np.asarray(q.positions))
            for p, q in zip(a.trajectories, b.trajectories, strict=True)
        )
    )


def speedup(doc: dict[str, Any]) -> dict[str, Any]:
    """The same plan with 1 and with 2 processes (the pool's start-up counted)."""
    spec = ProblemSpec.model_validate(doc)
    t0 = time.perf_counter()
    one = plan(spec)
    t_one = time.perf_counter() - t0
    t0 = time.perf_counter()
    with ProcessMap(2) as executor:
        two = plan(spec, executor=executor)
    t_two = time.perf_counter() - t0
    same = same_plan(one, two)
    return {"one": t_one, "two": t_two, "same": same, "screened": one.screened, "obj": one.objective_value}


def team24(budget_s: float) -> dict[str, Any]:
    """The 24-robot 1800 s plan with 2 processes under ``budget_s``, and the 4-robot 600 s plan's detection."""
    spec = ProblemSpec.model_validate(team_doc(16, 8, 901, options={"time_budget_s": budget_s}))
    problem = build_problem(spec)
    t0 = time.perf_counter()
    with ProcessMap(2) as executor:
        big = plan(problem, executor=executor)
    wall = time.perf_counter() - t0
    ev = evaluate_plan(problem, big)
    small_spec = ProblemSpec.model_validate(team_doc(2, 2, 301))
    small_problem = build_problem(small_spec)
    t0 = time.perf_counter()
    with ProcessMap(2) as executor:
        small = plan(small_problem, executor=executor)
    small_wall = time.perf_counter() - t0
    ev_small = evaluate_plan(small_problem, small)
    return {
        "wall": wall,
        "status": big.status,
        "screened": big.screened,
        "screen_budget": big.info.get("screen_budget"),
        "timings": big.timings,
        "detected": ev.detected_100,
        "small_detected": ev_small.detected_100,
        "small_wall": small_wall,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("bench-results/scale.md"))
    ap.add_argument("--parts", default="curve,speedup,team24")
    ap.add_argument("--speedup-steps", type=int, default=151)
    ap.add_argument("--team24-budget", type=float, default=540.0)
    ap.add_argument("--no-doc", action="store_true", help="do not write docs/benchmarks.md")
    args = ap.parse_args(argv)
    parts = set(args.parts.split(","))
    before = load()
    lines: list[str] = [f"Load average (1, 5, 15 min) before: {before}."]
    if "curve" in parts:
        lines += [
            "",
            "**Cost against team size** (one process; one screening = the coarse optimisation of one start "
            "assignment; the screening budget sized for a 600 s `time_budget_s`, with 1 and 2 processes):",
            "",
            "| robots | samples per robot | site | one screening, wall s | CPU s | one fine evaluation, s "
            "| screenings (1 / 2 processes) |",
            "|---|---|---|---|---|---|---|",
        ]
        for uav, ugv, steps, scale in [
            (2, 2, 151, 0.5),
            (2, 2, 301, 1.0),
            (4, 4, 301, 1.0),
            (8, 4, 601, 1.0),
            (16, 8, 451, 1.0),
            (16, 8, 901, 1.0),
        ]:
            r = curve_point(uav, ugv, steps, scale)
            row = (
                f"| {r['robots']} | {r['samples']} | {r['site']} | {r['screen_wall']:.1f} | {r['screen_cpu']:.1f} "
                f"| {r['fine_eval']:.3f} | {r['budget_1']} / {r['budget_2']} |"
            )
            print(row, flush=True)
            lines.append(row)
    if "speedup" in parts:
        doc = team_doc(2, 2, args.speedup_steps)
        r = speedup(doc)
        ratio = r["one"] / r["two"]
        verdict = "met" if ratio >= 1.7 else f"missed by {1.7 - ratio:.2f}x"
        lines += [
            "",
            f"**1 against 2 processes** (4 robots, {args.speedup_steps} samples, the full site, "
            f"multi_optimized, {r['screened']} assignments screened):",
            "",
            "| processes | wall s | plan |",
            "|---|---|---|",
            f"| 1 | {r['one']:.1f} | objective {r['obj']:.6e} |",
            f"| 2 | {r['two']:.1f} | {'the same (starts, paths, objective)' if r['same'] else 'DIFFERENT'} |",
            "",
            f"Speed-up {ratio:.2f}x (target >= 1.7x: {verdict}).",
        ]
        print(lines[-5:], flush=True)
    if "team24" in parts:
        r = team24(args.team24_budget)
        ok_time = r["wall"] <= 600
        ok_det = r["detected"] >= r["small_detected"]
        lines += [
            "",
            f"**24 robots (16 UAV + 8 UGV), 1800 s at dt 2 s**, 2 processes, `time_budget_s` {args.team24_budget:g}:"
            f" {r['wall']:.0f} s wall (target <= 600 s: {'met' if ok_time else 'missed'}), status {r['status']}, "
            f"{r['screened']} assignments screened (budget {r['screen_budget']}); detected by the horizon "
            f"{r['detected']:.3f} against the 4-robot 600 s plan's {r['small_detected']:.3f} "
            f"({r['small_wall']:.0f} s with 2 processes): {'met' if ok_det else 'missed'}. Stage seconds: "
            + ", ".join(f"{k} {v:.0f}" for k, v in r["timings"].items()),
        ]
        print(lines[-1], flush=True)
    lines.append("")
    lines.append(f"Load average after: {load()}.")
    text = "\n".join(lines)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text + "\n")
    if not args.no_doc:
        from report import write_section

        write_section("scale", text, command=f"python benchmarks/bench_scale.py --parts {args.parts}")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
