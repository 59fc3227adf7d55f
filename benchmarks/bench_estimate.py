"""The planner's wall-time estimate against the actual wall time, on the problems of ``make bench-planner``.

    python benchmarks/bench_estimate.py [--quick] [--only SECTIONS] [--out FILE] [--no-doc]
    python benchmarks/bench_estimate.py --calibrate

Runs the sections of ``benchmarks/bench_planner.py`` with every ``planner.plan`` call recorded: the estimate
the run made of itself (``PlanResult.info["estimate_s"]``: :mod:`planner.estimate`, the work model at this
machine's measured speed) beside its wall time (``PlanResult.wall_s``, the problem's set-up included), and
their ratio, and the run's wall time over its CPU time (above 1: the plan waited for the CPU, the machine's
load; the estimate measures the speed at the run's start, at most a minute before). Target (issue 23):
every estimate within 2x of its wall time. ``--quick`` (``make
bench-estimate``) runs bench_planner's quick sizes of the sections named by ``--only`` (default: starts,
hetero, scaling, synthetic); without it every section of ``make bench-planner`` runs. The table goes to the
``estimate`` section of docs/benchmarks.md (with the command and the machine's load average before and
after), unless ``--no-doc``. ``--calibrate`` prints the evaluation-cost model (:func:`planner.estimate.
evaluation_cost`) against timed runs of 60 iterations at one level (no tolerance: a known number of
evaluations), the measurement its constants were fitted to.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_planner

from planner import PlanResult, ProblemSpec
from planner import plan as planner_plan
from planner.runtime import keep_freed_memory

ROWS: list[dict[str, Any]] = []
SECTION = ""
QUICK_SECTIONS = "starts,hetero,scaling,synthetic"


def recording_plan(problem: Any, **kwargs: Any) -> PlanResult:
    """``planner.plan`` that records its estimate, wall time and CPU time (this process's: the benchmark plans
    in one process)."""
    cpu0 = time.process_time()
    result = planner_plan(problem, **kwargs)
    cpu = time.process_time() - cpu0
    spec = problem if isinstance(problem, ProblemSpec) else problem.spec
    estimate = result.info.get("estimate_s")
    if estimate is not None:
        ROWS.append(
            {
                "section": SECTION,
                "objective": spec.objective,
                "method": kwargs.get("method") or spec.method,
                "robots": sum(t.count for t in spec.team),
                "T": spec.horizon_steps,
                "K": result.n_coefficients,
                "estimate": float(estimate),
                "wall": float(result.wall_s),
                "cpu": cpu,
                "status": result.status,
            }
        )
        r = ROWS[-1]
        print(f"  {SECTION} {r['method']} T={r['T']} est {r['estimate']:.2f} wall {r['wall']:.2f}", file=sys.stderr)
    return result


CALIBRATION = [
    (250, 4, 10, "ergodic"),
    (1000, 4, 10, "ergodic"),
    (4000, 4, 10, "ergodic"),
    (1000, 1, 10, "ergodic"),
    (1000, 16, 10, "ergodic"),
    (1000, 4, 5, "ergodic"),
    (1000, 4, 20, "ergodic"),
    (1800, 8, 10, "ergodic"),
    (1800, 8, 64, "ergodic"),
    (1800, 8, 128, "ergodic"),
    (4000, 16, 10, "ergodic"),
    (1000, 4, 10, "detection"),
    (4000, 4, 10, "detection"),
    (1000, 16, 10, "detection"),
]
"""(horizon steps, robots, K, objective) of the calibration runs (REF-GMM3, integrator, method fixed)."""


def calibrate() -> int:
    """Print the estimate against the wall time of one-level runs of 60 iterations (the speed measured anew
    before each)."""
    from planner.estimate import machine_speed

    print("| T | robots | K | objective | estimate s | wall s | estimate / wall |")
    print("|---|---|---|---|---|---|---|")
    for steps, n, k, objective in CALIBRATION:
        machine_speed(max_age_s=0.0)
        r = planner_plan(ProblemSpec.model_validate(bench_planner.scaling_doc(steps, n, k, objective=objective)))
        est = float(r.info["estimate_s"])
        print(f"| {steps} | {n} | {k} | {objective} | {est:.3f} | {r.wall_s:.3f} | {est / r.wall_s:.2f} |", flush=True)
    return 0


def main() -> int:
    global SECTION
    keep_freed_memory()  # plans as the CLI and the workers' processes do (planner/runtime.py)
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--only", default="", help="comma-separated bench_planner sections")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--no-doc", action="store_true", help="do not write the section of docs/benchmarks.md")
    ap.add_argument("--calibrate", action="store_true", help="the cost model against one-level timed runs")
    args = ap.parse_args()
    if args.calibrate:
        return calibrate()
    load_before = os.getloadavg()
    only = args.only or (QUICK_SECTIONS if args.quick else "")
    command = "python benchmarks/bench_estimate.py" + (" --quick" if args.quick else "")
    command += f" --only {args.only}" if args.only else ""
    bench_planner.plan = recording_plan  # type: ignore[assignment]
    sections: list[tuple[str, Any]] = [
        ("motion_a", lambda: bench_planner.bench_motion_a(2 if args.quick else 3)),
        ("motion_b", bench_planner.bench_motion_b),
        ("starts", lambda: bench_planner.bench_starts(exhaustive=not args.quick)),
        ("hetero", lambda: bench_planner.bench_hetero(2 if args.quick else 5)),
        ("scaling", lambda: bench_planner.bench_scaling(args.quick)),
        ("basis", lambda: bench_planner.bench_basis(args.quick)),
        ("synthetic", lambda: bench_planner.bench_synthetic(2 if args.quick else 5)),
    ]
    if not args.quick:
        sections += [("real", bench_planner.bench_real), ("seeds", bench_planner.bench_seeds)]
    wanted = {x for x in only.split(",") if x}
    t0 = time.perf_counter()
    for name, fn in sections:
        if wanted and name not in wanted:
            continue
        SECTION = name
        with contextlib.redirect_stdout(io.StringIO()):
            fn()
        done = [r for r in ROWS if r["section"] == name]
        print(f"{name}: {len(done)} plans, {time.perf_counter() - t0:.0f} s so far", file=sys.stderr, flush=True)
    lines = [
        f"`{command}` on {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; every `planner.plan` call of those "
        "bench_planner sections, estimate (`PlanResult.info['estimate_s']`) against wall time (`wall_s`)",
        "",
        "| section | objective | method | robots | T | K | status | estimate s | wall s | estimate / wall "
        "| wall / CPU |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    ratios = []
    for r in ROWS:
        ratio = r["estimate"] / max(r["wall"], 1e-9)
        ratios.append(ratio)
        lines.append(
            f"| {r['section']} | {r['objective']} | {r['method']} | {r['robots']} | {r['T']} | {r['K']} | "
            f"{r['status']} | {r['estimate']:.2f} | {r['wall']:.2f} | {ratio:.2f} | "
            f"{r['wall'] / max(r['cpu'], 1e-9):.2f} |"
        )
    lines.append("")
    if ratios:
        within = sum(1 for q in ratios if 0.5 <= q <= 2.0)
        verdict = "met" if within == len(ratios) else "MISSED"
        lines.append(
            f"- estimate within 2x of the wall time on every problem: **{verdict}** ({within} of {len(ratios)}; "
            f"ratios {min(ratios):.2f} to {max(ratios):.2f}, median {sorted(ratios)[len(ratios) // 2]:.2f})"
        )
    lines.append(f"- total wall time {time.perf_counter() - t0:.0f} s")
    load_after = os.getloadavg()
    lines.append(
        "- load average (1, 5, 15 min) before "
        + ", ".join(f"{x:.1f}" for x in load_before)
        + ", after "
        + ", ".join(f"{x:.1f}" for x in load_after)
    )
    body = "\n".join(lines)
    print(body)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(body + "\n")
    if not args.no_doc:
        from report import write_section

        make = "make bench-estimate" if args.quick and not args.only else "make bench-estimate-full"
        write_section(
            "estimate",
            "## Estimate against wall time (planner, issue 23)\n\n" + body,
            command=make if not args.only else command,
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
