"""Search-loop benchmark (issue 24): re-planning from what has been searched and from where the robots are.

    python benchmarks/bench_replan.py --out bench-results/replan.md [--quick]

On the Lahaina-sized real-site problem of the planner benchmark (benchmarks/detection_problems.py: 2 UAVs +
2 UGVs with Gaussian sensors, dt 2 s, detection objective):

- second sortie: fly a 300 s ``multi_optimized`` plan (sortie 1); UAV 0 is then out and a disc 200 m across
  centred on UAV 1's sortie-1 path is closed to every type; plan 300 s more from where sortie 1 started
  (``method`` fixed at the survivors' positions, warm start from their sortie-1 paths), once with
  ``searched`` = every sortie-1 track and once without. Both plans are scored on the posterior (the map after
  sortie 1): the detection each gains in sortie 2.
- mid-mission: fly 300 s of a 600 s plan, lose UAV 0, re-plan the remaining 300 s from where the survivors
  are (warm start from the rest of their old paths), with and without ``searched``, against the survivors
  continuing the old plan; all scored on the posterior.

Every detection figure is :func:`planner.evaluate_plan`'s (10,000 targets). ``probability_searched`` is
checked against the evaluator's own detection of the flown sortie (a Monte-Carlo estimate on the same
prior). Prints markdown, writes it to --out and (full runs) to the ``replan`` section of docs/benchmarks.md.
``--quick``: shorter horizons and solver budgets (a smoke run, not the targets' numbers).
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

sys.path.insert(0, str(Path(__file__).resolve().parent))
from detection_problems import lahaina_doc
from report import Section

from planner import ProblemSpec, build_problem, evaluate_plan, plan
from planner.result import PlanResult, Trajectory
from planner.zones import ZoneGeometry

SECTION = Section()
emit, target, table = SECTION.emit, SECTION.target, SECTION.table
LOST = ("uav", 0)
"""The robot that is out after the first 300 s (type, index)."""
DISC_DIAMETER_M = 200.0
GAINS: dict[str, float] = {}


def timed_plan(spec: ProblemSpec) -> tuple[PlanResult, float]:
    t0 = time.perf_counter()
    r = plan(spec)
    return r, time.perf_counter() - t0


def disc(centre: np.ndarray, diameter: float, n: int = 64) -> list[list[float]]:
    a = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    r = 0.5 * diameter
    return [[float(centre[0] + r * np.cos(t)), float(centre[1] + r * np.sin(t))] for t in a]


def survivors(result: PlanResult) -> list[Trajectory]:
    """The robots still flying after sortie 1 (team order)."""
    return [tr for tr in result.trajectories if (tr.type_name, tr.index) != LOST]


def tracks(result: PlanResult, upto: int) -> list[dict[str, Any]]:
    """Every robot's flown samples ``0..upto`` as ``searched`` tracks (its type's sensor)."""
    return [
        {"robot_type": tr.type_name, "name": f"{tr.type_name} {tr.index}", "samples": tr.positions[: upto + 1].tolist()}
        for tr in result.trajectories
    ]


def replan_doc(base: dict[str, Any], starts: list[np.ndarray], steps: int, **over: Any) -> dict[str, Any]:
    """Sortie 2's problem: the survivors (one UAV less) at ``starts`` (team order), method fixed."""
    team = []
    i = 0
    for t in base["team"]:
        count = t["count"] - (1 if t["name"] == LOST[0] else 0)
        if count == 0:
            continue
        mine = starts[i : i + count]
        i += count
        entry = {k: v for k, v in t.items() if k not in ("start_regions", "start_candidates")}
        team.append({**entry, "count": count, "start_candidates": [p.tolist() for p in mine]})
    doc = {**base, "team": team, "horizon_steps": steps, "method": "fixed"}
    doc["starts"] = [p.tolist() for p in starts]
    doc.update(over)
    return doc


def as_plan(trajs: list[Trajectory], robots: list[tuple[str, int]], lo: int, hi: int) -> PlanResult:
    """The given robots' old paths from sample ``lo`` to ``hi`` as a plan (robot numbering of sortie 2)."""
    out = []
    for k, tr in enumerate(trajs):
        xy = tr.positions[lo : hi + 1]
        out.append(Trajectory(robots[k][0], robots[k][1], k, xy, {}, len(xy)))
    starts = np.array([t.positions[0] for t in out])
    return PlanResult("continue", True, "ok", "", 0.0, 0.0, 0, 0.0, starts, out, np.arange(hi - lo + 1) * 1.0)


def inside(zone: ZoneGeometry, result: PlanResult) -> int:
    return int(sum(int(zone.contains(tr.positions, tol=0.0).sum()) for tr in result.trajectories))


def start_error(result: PlanResult, starts: list[np.ndarray]) -> float:
    return float(max(np.linalg.norm(tr.positions[0] - starts[k]) for k, tr in enumerate(result.trajectories)))


def bench_second_sortie(quick: bool) -> None:
    steps = 41 if quick else 151
    opts = {"max_iterations": 60, "screen_budget": 8, "refine_top": 1} if quick else {}
    emit("### Second sortie: 300 s flown, one UAV lost, a 200 m disc closed, 300 s more from the same starts")
    emit()
    base = lahaina_doc(objective="detection", horizon_steps=steps, options=opts)
    s1, w1 = timed_plan(ProblemSpec.model_validate(base))
    prior = build_problem(ProblemSpec.model_validate(base))
    ev1 = evaluate_plan(prior, s1)
    other = next(tr for tr in s1.trajectories if tr.type_name == "uav" and tr.index == 1)
    path = other.positions
    starts = [tr.positions[0] for tr in survivors(s1)]
    # the disc on UAV 1's path, away from every start
    k = next(
        j
        for j in list(range(int(0.6 * len(path)), len(path))) + list(range(int(0.6 * len(path)) - 1, 0, -1))
        if min(np.linalg.norm(path[j] - s) for s in starts) > DISC_DIAMETER_M
    )
    ring = disc(path[k], DISC_DIAMETER_M)
    zone = ZoneGeometry.of("fire", ring)
    zones = [{"name": "fire", "polygon": ring}]
    flown = tracks(s1, steps - 1)
    warm = [tr.positions.tolist() for tr in survivors(s1)]
    common = {"no_go_zones": zones, "warm_start": warm, "options": {**opts, "initial_paths": ["warm", "sweep"]}}
    with_doc = replan_doc(base, starts, steps, searched=flown, **common)
    spec_with = ProblemSpec.model_validate(with_doc)
    r_with, w_with = timed_plan(spec_with)
    r_without, w_without = timed_plan(ProblemSpec.model_validate({**with_doc, "searched": []}))
    posterior = build_problem(spec_with)
    up = posterior.searched
    assert up is not None
    e_with = evaluate_plan(posterior, r_with)
    e_without = evaluate_plan(posterior, r_without)
    headers = ["plan", "detected by 300 s (posterior)", "E[TTD] s", "samples in the disc", "start error m", "wall s"]
    rows = [
        [
            "sortie 1 (multi_optimized, prior)",
            f"{ev1.detected_100:.3f}",
            f"{ev1.time_to_detect_s:.1f}",
            "-",
            "-",
            f"{w1:.1f}",
        ],
        [
            "sortie 2 with searched",
            f"{e_with.detected_100:.3f}",
            f"{e_with.time_to_detect_s:.1f}",
            inside(zone, r_with),
            f"{start_error(r_with, starts):.2e}",
            f"{w_with:.1f}",
        ],
        [
            "sortie 2 without searched",
            f"{e_without.detected_100:.3f}",
            f"{e_without.time_to_detect_s:.1f}",
            inside(zone, r_without),
            f"{start_error(r_without, starts):.2e}",
            f"{w_without:.1f}",
        ],
    ]
    table(headers, rows)
    s = up.probability_searched
    emit(
        f"probability_searched {s:.4f}; the evaluator's detection of sortie 1 on the prior {ev1.detected_100:.4f} "
        f"(10,000 targets); whole search after sortie 2 {s + (1 - s) * e_with.detected_100:.3f} with searched, "
        f"{s + (1 - s) * e_without.detected_100:.3f} without; initial paths kept "
        f"{r_with.info.get('initial_paths')} / {r_without.info.get('initial_paths')}"
    )
    emit()
    gain = e_with.detected_100 / max(e_without.detected_100, 1e-12)
    GAINS["second sortie"] = gain
    target("sortie 2 gain with searched >= 1.3x without", gain >= 1.3, f"{gain:.2f}x")
    n_in = inside(zone, r_with) + inside(zone, r_without)
    target("zero samples in the new zone", n_in == 0, f"{n_in} samples")
    err = max(start_error(r_with, starts), start_error(r_without, starts))
    target("each robot starts within 1 m of its position", err <= 1.0, f"largest {err:.2e} m")
    ratio = w_with / w1
    target("re-plan wall time <= 0.5x sortie 1's", ratio <= 0.5, f"{ratio:.2f}x ({w_with:.1f} s / {w1:.1f} s)")
    rel = abs(s - ev1.detected_100) / max(ev1.detected_100, 1e-12)
    target(
        "probability_searched within 2% of the Monte-Carlo detection of the flown sortie",
        rel <= 0.02,
        f"{100 * rel:.2f}%",
    )
    emit()


def bench_mid_mission(quick: bool) -> None:
    steps = 81 if quick else 301
    half = (steps - 1) // 2
    opts = {"max_iterations": 60, "screen_budget": 8, "refine_top": 1} if quick else {}
    emit("### Mid-mission: fly 300 s of a 600 s plan, lose a UAV, re-plan the remaining 300 s")
    emit()
    base = lahaina_doc(objective="detection", horizon_steps=steps, options=opts)
    old, w_old = timed_plan(ProblemSpec.model_validate(base))
    alive = survivors(old)
    robots = []
    counts: dict[str, int] = {}
    for tr in alive:
        robots.append((tr.type_name, counts.get(tr.type_name, 0)))
        counts[tr.type_name] = counts.get(tr.type_name, 0) + 1
    starts = [tr.positions[half] for tr in alive]
    flown = tracks(old, half)
    warm = [tr.positions[half:].tolist() for tr in alive]
    common = {"warm_start": warm, "options": {**opts, "initial_paths": ["warm", "sweep"]}}
    with_doc = replan_doc(base, starts, steps - half, searched=flown, **common)
    spec_with = ProblemSpec.model_validate(with_doc)
    r_with, w_with = timed_plan(spec_with)
    r_without, w_without = timed_plan(ProblemSpec.model_validate({**with_doc, "searched": []}))
    posterior = build_problem(spec_with)
    cont = as_plan(alive, robots, half, steps - 1)
    e_with, e_without, e_cont = (evaluate_plan(posterior, r) for r in (r_with, r_without, cont))
    headers = ["second half", "detected by 300 s (posterior)", "E[TTD] s", "wall s"]
    rows = [
        ["survivors continue the old plan", f"{e_cont.detected_100:.3f}", f"{e_cont.time_to_detect_s:.1f}", "-"],
        ["re-plan with searched", f"{e_with.detected_100:.3f}", f"{e_with.time_to_detect_s:.1f}", f"{w_with:.1f}"],
        [
            "re-plan without searched",
            f"{e_without.detected_100:.3f}",
            f"{e_without.time_to_detect_s:.1f}",
            f"{w_without:.1f}",
        ],
    ]
    table(headers, rows)
    g_cont = e_with.detected_100 / max(e_cont.detected_100, 1e-12)
    g_post = e_with.detected_100 / max(e_without.detected_100, 1e-12)
    emit(
        f"re-plan with searched / continuing: {g_cont:.2f}x; with / without searched: {g_post:.2f}x; the 600 s "
        f"plan took {w_old:.1f} s, the re-plan {w_with:.1f} s ({w_with / w_old:.2f}x)"
    )
    emit()
    sortie = GAINS.get("second sortie")
    emit(
        "Which the defaults serve: a re-plan always uses the effort already spent (`replan_from` builds "
        "`searched` from the flown trajectories, and `searched` is used whenever it is given). That is what "
        "pays on a second sortie over the same ground"
        + (f" ({sortie:.2f}x)" if sortie is not None else "")
        + f"; mid-mission the posterior is neutral ({g_post:.2f}x: the robots already move away from what they "
        f"searched) and the gain of re-planning there ({g_cont:.2f}x over continuing) comes from the new starts, "
        "the surviving team and the warm start, so the same default costs nothing there."
    )
    emit()


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    command = "python benchmarks/bench_replan.py" + (" --quick" if args.quick else "")
    emit(
        f"`{command}` on {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}"
    )
    emit()
    t0 = time.perf_counter()
    bench_second_sortie(args.quick)
    bench_mid_mission(args.quick)
    emit(f"Total benchmark wall time: {time.perf_counter() - t0:.0f} s")
    SECTION.publish(
        "replan",
        "## Search loop: re-planning",
        heading="### Targets (issue 24)",
        command="make bench-replan",
        out=args.out,
        to_doc=not args.quick,
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
