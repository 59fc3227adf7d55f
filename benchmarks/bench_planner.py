"""Planner benchmark on REF-GMM3 (ergodic-reference.md), measured side by side with the plain numpy sketch.

    python benchmarks/bench_planner.py --out bench-results/planner.md [--quick]

Prints markdown tables and writes them to --out. Every metric is re-scored with the reference metric
(``planner.basis.ergodic_metric``). ``--quick`` skips our own exhaustive enumeration and uses fewer seeds.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from baseline_sketch import sketch_plan  # noqa: E402

from planner import ProblemSpec, build_problem, ergodic_metric, plan  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
REF = json.loads((ROOT / "examples" / "ref-gmm3.json").read_text())
CANDS = REF["team"][0]["start_candidates"]
LINES: list[str] = []


def emit(line: str = "") -> None:
    print(line, flush=True)
    LINES.append(line)


def table(headers: list[str], rows: list[list[Any]]) -> None:
    emit("| " + " | ".join(headers) + " |")
    emit("|" + "|".join("---" for _ in headers) + "|")
    for r in rows:
        emit("| " + " | ".join(str(c) for c in r) + " |")
    emit()


def ref_doc(**over: Any) -> dict[str, Any]:
    d = json.loads(json.dumps(REF))
    d.update(over)
    return d


def max_curvature_violation(xy: np.ndarray, kappa: float, d: float) -> float:
    seg = np.diff(xy, axis=0)
    length = np.linalg.norm(seg, axis=1)
    heading = np.arctan2(seg[:, 1], seg[:, 0])
    turn = np.abs(np.angle(np.exp(1j * np.diff(heading))))
    moving = length[1:] > 1e-9 * d
    if not moving.any():
        return 0.0
    return float(np.max(turn[moving] - kappa * length[1:][moving]))


def bench_motion_a(reps: int) -> None:
    emit("## Motion A: integrator, all four robots fixed at (0.05, 0.05), T = 1000, K = 10")
    emit()
    problem = build_problem(ProblemSpec.model_validate(ref_doc(method="fixed", starts=[[0.05, 0.05]] * 4)))
    rows = []
    ratios_full, ratios_thr = [], []
    for rep in range(reps):
        b = sketch_plan(problem.phi, np.full((4, 2), 0.05), 1000, 0.005, maxiter=910, seed=rep, threshold=1.40e-3)
        eb = ergodic_metric(problem.basis, problem.phi, list(b["positions"]))
        thr = b["time_to_threshold_s"]
        rows.append(
            [
                f"baseline sketch, 910 it (run {rep + 1})",
                f"{eb:.4e}",
                b["nit"],
                f"{b['wall_s']:.2f}",
                "-" if thr is None else f"{thr:.2f}",
            ]
        )
        for label, opts in (
            ("ergosar default (3 levels, 400 it)", {}),
            ("ergosar fast (1 level, 250 it)", {"levels": 1, "max_iterations": 250}),
            ("ergosar quality (3 levels, 1000 it)", {"max_iterations": 1000}),
        ):
            spec = ProblemSpec.model_validate(ref_doc(method="fixed", starts=[[0.05, 0.05]] * 4, options=opts))
            t0 = time.perf_counter()
            r = plan(spec)
            wall = time.perf_counter() - t0
            rows.append([f"{label} (run {rep + 1})", f"{r.ergodic_metric:.4e}", r.iterations, f"{wall:.2f}", "-"])
            if "fast" in label:
                ratios_full.append(wall / b["wall_s"])
                if thr is not None:
                    ratios_thr.append(wall / thr)
                fast_e = r.ergodic_metric
    table(["implementation", "E", "iterations", "wall s", "baseline s to E<=1.40e-3"], rows)
    emit(
        f"Target E <= 1.40e-3 in at most half the baseline's time: ergosar fast E = {fast_e:.4e}; "
        f"wall / baseline full run = {np.mean(ratios_full):.2f}, wall / baseline time to 1.40e-3 = "
        f"{np.mean(ratios_thr) if ratios_thr else float('nan'):.2f} (mean of {reps} side-by-side runs)"
    )
    emit()


def bench_motion_b() -> None:
    emit("## Motion B: differential drive, v <= 0.005, curvature <= 10, fixed at (0.05, 0.05)")
    emit()
    doc = ref_doc(method="fixed", starts=[[0.05, 0.05]] * 4)
    doc["team"][0]["motion"] = {"model": "diff_drive", "max_speed": 0.005, "max_curvature": 10.0}
    rows = []
    results = {}
    for label, opts in (("default (3 levels, 400 it)", {}), ("quality (3 levels, 1000 it)", {"max_iterations": 1000})):
        doc["options"] = opts
        spec = ProblemSpec.model_validate(doc)
        t0 = time.perf_counter()
        r = plan(spec)
        wall = time.perf_counter() - t0
        results[label] = r
        steps = np.concatenate([np.linalg.norm(np.diff(t.positions, axis=0), axis=1) for t in r.trajectories])
        curv = max(max_curvature_violation(t.positions, 10.0, 0.005) for t in r.trajectories)
        pos = np.concatenate(r.positions())
        rows.append(
            [
                f"ergosar {label}",
                f"{r.ergodic_metric:.4e}",
                r.iterations,
                f"{wall:.2f}",
                f"{steps.max() / 0.005:.6f}",
                f"{curv:.2e}",
                bool(pos.min() >= 0 and pos.max() <= 1),
            ]
        )
    table(["config", "E", "iterations", "wall s", "max step / 0.005", "max (turn - kappa*step)", "inside domain"], rows)
    r = results["default (3 levels, 400 it)"]
    emit(
        f"Target E <= 1.45e-3 with exact bounds: {'met' if r.ergodic_metric <= 1.45e-3 else 'MISSED'}; "
        "reference: JAX sketch 1.40e-3 in 15 s, PlanetaryRobotics 2.45e-3 in 45 s"
    )
    emit()


def bench_starts(exhaustive: bool) -> None:
    emit("## Start locations: multi_optimized over the five candidates (4 robots, motion A)")
    emit()
    spec = ProblemSpec.model_validate(ref_doc(method="multi_optimized"))
    t0 = time.perf_counter()
    r = plan(spec)
    wall = time.perf_counter() - t0
    chosen = sorted(t.start_ref["index"] for t in r.trajectories)
    t0 = time.perf_counter()
    rq = plan(ProblemSpec.model_validate(ref_doc(method="multi_optimized", options={"max_iterations": 1000})))
    wall_q = time.perf_counter() - t0
    chosen_q = sorted(t.start_ref["index"] for t in rq.trajectories)
    rows = [
        [
            "ergosar multi_optimized",
            f"{r.ergodic_metric:.4e}",
            f"{wall:.1f}",
            r.screened,
            "c" + ",c".join(map(str, chosen)),
        ]
    ]
    rows.append(
        [
            "ergosar multi_optimized, max_iterations 1000",
            f"{rq.ergodic_metric:.4e}",
            f"{wall_q:.1f}",
            rq.screened,
            "c" + ",c".join(map(str, chosen_q)),
        ]
    )
    rows.append(["reference: exhaustive over 70 multisets (doc)", "9.1500e-05", "253", 70, "c0,c1,c4,c4"])
    rows.append(["reference: relaxed penalty then snap (doc)", "1.8700e-04", "21.6", "-", "-"])
    best_ex = None
    if exhaustive:
        t0 = time.perf_counter()
        results = []
        for combo in itertools.combinations_with_replacement(range(5), 4):
            s = ProblemSpec.model_validate(ref_doc(method="fixed", starts=[CANDS[i] for i in combo]))
            results.append((plan(s).ergodic_metric, combo))
        results.sort()
        ex_wall = time.perf_counter() - t0
        best_ex = results[0]
        med = float(np.median([e for e, _ in results]))
        rows.append(
            [
                f"ergosar exhaustive (fixed, 70 multisets), median {med:.3e}",
                f"{best_ex[0]:.4e}",
                f"{ex_wall:.1f}",
                70,
                "c" + ",c".join(map(str, best_ex[1])),
            ]
        )
    table(["method", "E", "wall s", "assignments screened", "starts"], rows)
    gap_doc = r.ergodic_metric / 9.15e-5 - 1
    msg = (
        f"Gap to the doc's exhaustive optimum 9.15e-5: {100 * gap_doc:+.1f}% (default), "
        f"{100 * (rq.ergodic_metric / 9.15e-5 - 1):+.1f}% (max_iterations 1000)"
    )
    if best_ex is not None:
        msg += f"; to our own exhaustive enumeration: {100 * (r.ergodic_metric / best_ex[0] - 1):+.1f}%"
    target = "met" if (r.ergodic_metric <= 1.2e-4 and wall <= 20) else "MISSED"
    emit(msg + f". Target E <= 1.2e-4 within 20 s: {target} (E = {r.ergodic_metric:.3e}, {wall:.1f} s)")
    emit()


def hetero_doc(method: str, seed: int, mode: str = "auto") -> dict[str, Any]:
    starts = [[0.05, 0.05]] * 4 if method == "fixed" else None
    d = ref_doc(method=method, seed=seed, horizon_steps=500, starts=starts)
    d["team"] = [
        {
            "name": "uav",
            "count": 2,
            "motion": {"model": "integrator", "max_speed": 0.008},
            "sensor": {"model": "gaussian", "sigma": 0.06, "detection_prob": 0.7},
            "start_candidates": CANDS,
        },
        {
            "name": "ugv",
            "count": 2,
            "motion": {"model": "diff_drive", "max_speed": 0.006, "max_curvature": 10.0},
            "sensor": {"model": "gaussian", "sigma": 0.01, "detection_prob": 0.95},
            "start_candidates": [[0.05, 0.05], [0.95, 0.05]],
            "start_regions": [[[0.4, 0.0], [0.6, 0.0], [0.6, 0.08], [0.4, 0.08]]],
        },
    ]
    d["options"] = {"heterogeneous": mode}
    return d


def bench_hetero(seeds: int) -> None:
    emit(
        f"## Heterogeneous team: 2 UAVs (integrator, sigma 0.06, p 0.7) + 2 UGVs (diff drive, sigma 0.01, "
        f"p 0.95), separate start sets, T = 500, {seeds} seeds"
    )
    emit()
    methods = ["fixed", "single_random", "multi_random", "single_optimized", "multi_optimized"]
    res: dict[str, list[float]] = {m: [] for m in methods}
    walls: dict[str, list[float]] = {m: [] for m in methods}
    for seed in range(seeds):
        for m in methods:
            t0 = time.perf_counter()
            r = plan(ProblemSpec.model_validate(hetero_doc(m, seed)))
            walls[m].append(time.perf_counter() - t0)
            res[m].append(r.ergodic_metric)
    base = np.array(res["single_random"])
    paper = {"multi_random": "5.52%", "single_optimized": "13.81%", "multi_optimized": "34.33%"}
    rows = []
    for m in methods:
        e = np.array(res[m])
        imp = 100 * (1 - e.mean() / base.mean())
        rows.append(
            [
                m,
                f"{e.mean():.4e}",
                f"{e.std(ddof=1) / np.sqrt(len(e)):.1e}",
                "-" if m == "single_random" else f"{imp:.1f}%",
                paper.get(m, "-"),
                f"{np.mean(walls[m]):.1f}",
            ]
        )
    table(["method", "mean E (team, footprint)", "std err", "improvement over single_random", "paper", "wall s"], rows)
    emit("(fixed: every robot at (0.05, 0.05); seeds change only the initial controls)")
    emit()
    emit("### Spectral allocation vs joint planning (same team, multi_random and multi_optimized starts)")
    emit()
    rows = []
    for m in ("multi_random", "multi_optimized"):
        for mode in ("spectral", "joint", "auto"):
            es, ws = [], []
            for seed in range(min(seeds, 3)):
                t0 = time.perf_counter()
                r = plan(ProblemSpec.model_validate(hetero_doc(m, seed, mode)))
                ws.append(time.perf_counter() - t0)
                es.append(r.ergodic_metric)
            rows.append([m, mode, f"{np.mean(es):.4e}", f"{np.mean(ws):.1f}"])
    table(["starts", "planner", "mean E", "wall s"], rows)


def bench_scaling() -> None:
    emit("## Scaling: wall time of 60 L-BFGS iterations at one time level (method fixed, motion A)")
    emit()
    rows = []

    def run(T: int, n: int, K: int) -> float:
        d = ref_doc(
            method="fixed",
            horizon_steps=T,
            n_coefficients=K,
            starts=[[0.05 + 0.9 * i / max(1, n - 1), 0.05] for i in range(n)],
        )
        d["team"][0]["count"] = n
        d["team"][0]["start_candidates"] = []
        d["options"] = {"levels": 1, "max_iterations": 60}
        spec = ProblemSpec.model_validate(d)
        t0 = time.perf_counter()
        r = plan(spec)
        return (time.perf_counter() - t0) / max(1, r.iterations)

    for T in (250, 500, 1000, 2000, 4000):
        s = run(T, 4, 10)
        rows.append(["horizon_steps", T, 4, 10, f"{1e3 * s:.2f}", f"{1e9 * s / (4 * T):.0f}"])
    for n in (1, 2, 4, 8, 16):
        s = run(1000, n, 10)
        rows.append(["robots", 1000, n, 10, f"{1e3 * s:.2f}", f"{1e9 * s / (n * 1000):.0f}"])
    for K in (5, 10, 15, 20):
        s = run(1000, 4, K)
        rows.append(["n_coefficients", 1000, 4, K, f"{1e3 * s:.2f}", f"{1e9 * s / 4000:.0f}"])
    table(["varied", "T", "robots", "K", "ms / iteration", "ns / (robot step iteration)"], rows)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    emit("# ergosar planner benchmark")
    emit()
    emit(
        f"`python benchmarks/bench_planner.py{' --quick' if args.quick else ''}` on {platform.machine()}, "
        f"{os.cpu_count()} cores, Python {platform.python_version()}, "
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}"
    )
    emit()
    t0 = time.perf_counter()
    bench_motion_a(2 if args.quick else 3)
    bench_motion_b()
    bench_starts(exhaustive=not args.quick)
    bench_hetero(2 if args.quick else 5)
    bench_scaling()
    emit(f"Total benchmark wall time: {time.perf_counter() - t0:.0f} s")
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text("\n".join(LINES) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
