"""Planner benchmark: REF-GMM3 (ergodic-reference.md) side by side with the plain numpy sketch, the basis's
cost against K, and detection (detection-objective.md) on five synthetic maps and a Lahaina-like real site.

    python benchmarks/bench_planner.py --out bench-results/planner.md [--quick]

Prints markdown tables, writes them to --out and (full runs only) to the ``planner`` section of
docs/benchmarks.md, with POS(t) plotted in docs/planner_pos.png. Every ergodic metric is re-scored with the
reference metric (``planner.basis.ergodic_metric``); every detection figure comes from
``planner.evaluate_plan`` (10,000 targets, the same for every plan of a map). ``--quick`` (run by
``make bench``) skips the exhaustive enumeration, the real site and the five-seed study and uses fewer
seeds and maps.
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
from baseline_sketch import sketch_plan
from detection_problems import lahaina_doc, synthetic_doc
from report import Section

from planner import (
    Basis,
    ProblemSpec,
    build_problem,
    ergodic_metric,
    evaluate_plan,
    plan,
    plan_lawnmower,
)
from planner.basis import DirectPoints, NufftPoints
from planner.runtime import keep_freed_memory

ROOT = Path(__file__).resolve().parents[1]
REF = json.loads((ROOT / "examples" / "ref-gmm3.json").read_text())
CANDS = REF["team"][0]["start_candidates"]
SECTION = Section()
emit, target, table = SECTION.emit, SECTION.target, SECTION.table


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
    ratios, e_ours, e_sketch = [], [], []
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
                "-",
            ]
        )
        for label, opts in (
            ("ergosar default", {}),
            (
                "ergosar fast (1 level, 250 it, random initial path)",
                {"levels": 1, "max_iterations": 250, "initial_paths": ["random"]},
            ),
            ("ergosar quality (tolerance 2e-6)", {"tolerance": 2e-6}),
        ):
            spec = ProblemSpec.model_validate(ref_doc(method="fixed", starts=[[0.05, 0.05]] * 4, options=opts))
            t0 = time.perf_counter()
            r = plan(spec)
            wall = time.perf_counter() - t0
            rows.append(
                [f"{label} (run {rep + 1})", f"{r.ergodic_metric:.4e}", r.iterations, f"{wall:.2f}", "-", r.status]
            )
            if label == "ergosar default":
                ratios.append(wall / b["wall_s"])
                e_ours.append(r.ergodic_metric)
                e_sketch.append(eb)
    table(["implementation", "E", "iterations", "wall s", "sketch s to E<=1.40e-3", "status"], rows)
    ok = max(e_ours) <= min(e_sketch) * 1.005 and max(ratios) <= 0.5
    target(
        "default schedule reaches the sketch's E in at most half the sketch's time",
        ok,
        f"default E {np.mean(e_ours):.4e} vs sketch {np.mean(e_sketch):.4e}; wall / sketch's full run "
        f"{np.mean(ratios):.2f} (worst {max(ratios):.2f}) over {reps} side-by-side runs",
    )
    emit()


def bench_motion_b() -> None:
    emit("## Motion B: differential drive, v <= 0.005, curvature <= 10, fixed at (0.05, 0.05)")
    emit()
    doc = ref_doc(method="fixed", starts=[[0.05, 0.05]] * 4)
    doc["team"][0]["motion"] = {"model": "diff_drive", "max_speed": 0.005, "max_curvature": 10.0}
    rows = []
    results = {}
    for label, opts in (("default", {}), ("quality (tolerance 2e-6)", {"tolerance": 2e-6})):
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
    r = results["default"]
    target(
        "motion B: E <= 1.45e-3 with exact bounds",
        r.ergodic_metric <= 1.45e-3 and r.success,
        f"E = {r.ergodic_metric:.4e}; reference: JAX sketch 1.40e-3 in 15 s, PlanetaryRobotics 2.45e-3 in 45 s",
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
    rq = plan(ProblemSpec.model_validate(ref_doc(method="multi_optimized", options={"tolerance": 2e-6})))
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
            "ergosar multi_optimized, tolerance 2e-6",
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
        f"{100 * (rq.ergodic_metric / 9.15e-5 - 1):+.1f}% (tolerance 2e-6)"
    )
    if best_ex is not None:
        msg += f"; to our own exhaustive enumeration: {100 * (r.ergodic_metric / best_ex[0] - 1):+.1f}%"
    emit(msg)
    target(
        "starts: multi_optimized E <= 1.2e-4 within 20 s",
        r.ergodic_metric <= 1.2e-4 and wall <= 20,
        f"E = {r.ergodic_metric:.3e}, {wall:.1f} s",
    )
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
    imp = 100 * (1 - np.mean(res["multi_optimized"]) / base.mean())
    target(
        "heterogeneous: multi_optimized improves on single_random at least as much as the paper (34.33%)",
        imp >= 34.33,
        f"{imp:.1f}%",
    )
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


def scaling_doc(T: int, n: int, K: int, **over: Any) -> dict[str, Any]:
    """REF-GMM3 with ``n`` robots in a row along the south edge (method fixed), ``T`` steps and ``K``
    coefficients, planned at one time level for exactly 60 L-BFGS iterations from the random path."""
    d = ref_doc(
        method="fixed",
        horizon_steps=T,
        n_coefficients=K,
        starts=[[0.05 + 0.9 * i / max(1, n - 1), 0.05] for i in range(n)],
        **over,
    )
    d["team"][0]["count"] = n
    d["team"][0]["start_candidates"] = []
    d["options"] = {"levels": 1, "max_iterations": 60, "tolerance": 0, "initial_paths": ["random"]}
    return d


def bench_scaling(quick: bool = False) -> None:
    emit("## Scaling: wall time of 60 L-BFGS iterations at one time level (method fixed, motion A)")
    emit()
    rows = []

    def run(T: int, n: int, K: int) -> float:
        spec = ProblemSpec.model_validate(scaling_doc(T, n, K))
        t0 = time.perf_counter()
        r = plan(spec)
        return (time.perf_counter() - t0) / max(1, r.iterations)

    for T in (250, 1000, 4000) if quick else (250, 500, 1000, 2000, 4000):
        s = run(T, 4, 10)
        rows.append(["horizon_steps", T, 4, 10, f"{1e3 * s:.2f}", f"{1e9 * s / (4 * T):.0f}"])
    for n in (1, 4, 16) if quick else (1, 2, 4, 8, 16):
        s = run(1000, n, 10)
        rows.append(["robots", 1000, n, 10, f"{1e3 * s:.2f}", f"{1e9 * s / (n * 1000):.0f}"])
    for K in (5, 10, 15, 20):
        s = run(1000, 4, K)
        rows.append(["n_coefficients", 1000, 4, K, f"{1e3 * s:.2f}", f"{1e9 * s / 4000:.0f}"])
    table(["varied", "T", "robots", "K", "ms / iteration", "ns / (robot step iteration)"], rows)


POS_CURVES: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]] = {}


def per_iteration_s(K: int, method: str, n: int = 8, T: int = 1800, reps: int = 2) -> float:
    """Best wall per L-BFGS iteration of 60 iterations at one level (ergodic, method fixed)."""
    d = ref_doc(
        method="fixed",
        horizon_steps=T,
        n_coefficients=K,
        starts=[[0.05 + 0.9 * i / max(1, n - 1), 0.05] for i in range(n)],
    )
    d["team"][0]["count"] = n
    d["team"][0]["start_candidates"] = []
    d["options"] = {
        "levels": 1,
        "max_iterations": 60,
        "tolerance": 0,
        "initial_paths": ["random"],
        "coefficients": method,
    }
    spec = ProblemSpec.model_validate(d)
    best = np.inf
    for _ in range(reps):
        t0 = time.perf_counter()
        r = plan(spec)
        best = min(best, (time.perf_counter() - t0) / max(1, r.iterations))
    return float(best)


def bench_basis(quick: bool) -> None:
    emit("## The basis against K: direct sums and the non-uniform FFT")
    emit()
    emit("Coefficients plus gradient of P points (median of 7 calls, ms):")
    emit()
    rng = np.random.default_rng(0)
    rows = []
    for P in (2000, 14400):
        for K in (10, 16, 24, 32, 64, 128):
            basis = Basis.make(1.0, 1.0, K)
            xy = rng.uniform(0, 1, (P, 2))
            adj = rng.normal(size=(K, K))
            cells = []
            for cls in (DirectPoints, NufftPoints):
                if cls is DirectPoints and K > 64:
                    cells.append("-")
                    continue
                ts = []
                for _ in range(7):
                    t0 = time.perf_counter()
                    ps = cls(basis, xy)
                    ps.coefficients()
                    ps.gradient(adj)
                    ts.append(time.perf_counter() - t0)
                cells.append(f"{1e3 * float(np.median(ts)):.2f}")
            from planner.basis import choose_method

            rows.append([P, K, *cells, choose_method(K, P)])
    table(["points", "K", "direct ms", "nufft ms", "auto picks"], rows)
    emit(
        "Time per L-BFGS iteration, 8 robots x 1800 samples (method fixed, one level, best of 2 runs of 60 iterations):"
    )
    emit()
    rows = []
    per = {}
    for K in (10, 64, 128):
        per[K] = per_iteration_s(K, "auto", reps=1 if quick else 2)
        direct = per_iteration_s(K, "direct", reps=1) if (K <= 64 and not quick) else float("nan")
        rows.append(
            [K, f"{1e3 * per[K]:.1f}", "-" if np.isnan(direct) else f"{1e3 * direct:.1f}", f"{per[K] / per[10]:.2f}"]
        )
    table(["K", "auto ms / iteration", "direct sums ms / iteration", "ratio to K = 10"], rows)
    target("K = 64 per iteration <= 1.5 x K = 10", per[64] <= 1.5 * per[10], f"{per[64] / per[10]:.2f} x")
    target("K = 128 per iteration <= 2.5 x K = 10", per[128] <= 2.5 * per[10], f"{per[128] / per[10]:.2f} x")
    emit()


def e_k10(problem: Any, positions: list[np.ndarray]) -> float:
    """The reference metric at K = 10 of a plan, times W x H (unit-square scale)."""
    b = Basis.make(problem.basis.width, problem.basis.height, 10)
    return ergodic_metric(b, b.map_coefficients(problem.grid), positions) * problem.basis.width * problem.basis.height


def _row(label: str, spec: ProblemSpec, r: Any, wall: float, problem: Any) -> tuple[list[Any], Any]:
    ev = evaluate_plan(spec, r)
    return (
        [
            label,
            f"{ev.time_to_detect_s:.1f}",
            f"{ev.detected_25:.3f}",
            f"{ev.detected_50:.3f}",
            f"{ev.detected_100:.3f}",
            f"{e_k10(problem, r.positions()):.2e}",
            f"{wall:.1f}",
            r.status,
        ],
        ev,
    )


def bench_synthetic(n_maps: int) -> None:
    emit(
        "## Detection on synthetic maps: 4 integrator robots (step 0.005), T = 800, point sensors, start areas on "
        "the edges"
    )
    emit()
    emit(
        "Per map: the detection objective (multi_optimized), the ergodic objective from one random start "
        "(single_random) and the lawnmower sweep of the 90%-mass box from the detection plan's starts. "
        "Expected time to first detection in steps, shares detected by 25/50/100% of the horizon, E (K = 10)."
    )
    emit()
    headers = ["map / plan", "E[TTD] (steps)", "by T/4", "by T/2", "by T", "E (K=10)", "wall s", "status"]
    rows = []
    agg: dict[str, list[Any]] = {"detection": [], "ergodic": [], "lawnmower": []}
    walls = []
    curves: dict[str, list[np.ndarray]] = {k: [] for k in agg}
    times = None
    for i in range(n_maps):
        det_spec = ProblemSpec.model_validate(synthetic_doc(i, objective="detection"))
        erg_spec = ProblemSpec.model_validate(synthetic_doc(i, method="single_random"))
        problem = build_problem(det_spec)
        t0 = time.perf_counter()
        det = plan(det_spec)
        w_det = time.perf_counter() - t0
        walls.append(w_det)
        t0 = time.perf_counter()
        erg = plan(erg_spec)
        w_erg = time.perf_counter() - t0
        lm = plan_lawnmower(det_spec, starts=det.starts)
        for key, label, spec, r, w in (
            ("detection", "detection, multi_optimized", det_spec, det, w_det),
            ("ergodic", "ergodic, single_random", det_spec, erg, w_erg),
            ("lawnmower", "lawnmower, same starts", det_spec, lm, lm.wall_s),
        ):
            row, ev = _row(f"map {i}: {label}", spec, r, w, problem)
            rows.append(row)
            agg[key].append((ev, e_k10(problem, r.positions())))
            curves[key].append(ev.pos)
            times = ev.times_s
    table(headers, rows)
    ttd = {k: np.mean([ev.time_to_detect_s for ev, _ in v]) for k, v in agg.items()}
    d50 = [ev.detected_50 for ev, _ in agg["detection"]]
    d100 = [ev.detected_100 for ev, _ in agg["detection"]]
    e10 = [e for _, e in agg["detection"]]
    emit(
        f"Means over {n_maps} maps: E[TTD] detection {ttd['detection']:.1f}, ergodic single_random "
        f"{ttd['ergodic']:.1f}, lawnmower {ttd['lawnmower']:.1f} steps"
    )
    emit()
    target(
        "synthetic: detection E[TTD] <= 0.55 x ergodic single_random's",
        ttd["detection"] <= 0.55 * ttd["ergodic"],
        f"{ttd['detection'] / ttd['ergodic']:.2f} x (mean over maps; per map "
        + ", ".join(
            f"{a[0].time_to_detect_s / b[0].time_to_detect_s:.2f}"
            for a, b in zip(agg["detection"], agg["ergodic"], strict=True)
        )
        + ")",
    )
    target(
        "synthetic: detected share by T/2 >= 0.88 on every map",
        min(d50) >= 0.88,
        f"min {min(d50):.3f}, mean {np.mean(d50):.3f}",
    )
    target(
        "synthetic: detected share by T >= 0.93 on every map",
        min(d100) >= 0.93,
        f"min {min(d100):.3f}, mean {np.mean(d100):.3f}",
    )
    target(
        "synthetic: detection E[TTD] <= 0.85 x the lawnmower's from the same starts",
        ttd["detection"] <= 0.85 * ttd["lawnmower"],
        f"{ttd['detection'] / ttd['lawnmower']:.2f} x",
    )
    target("synthetic: E (K=10) <= 4e-3 on every map", max(e10) <= 4e-3, f"max {max(e10):.2e}")
    target(
        "synthetic: each detection plan <= 90 s",
        max(walls) <= 90,
        f"max {max(walls):.1f} s, mean {np.mean(walls):.1f} s",
    )
    emit()
    assert times is not None
    POS_CURVES["synthetic maps (mean POS, steps)"] = {k: (times, np.mean(v, axis=0)) for k, v in curves.items()}


def bench_real() -> None:
    emit(
        "## Detection on a real site: Lahaina labels over 2.2 x 1.8 km, 2 UAVs + 2 UGVs with Gaussian sensors, "
        "600 s at dt 2 s, K auto"
    )
    emit()
    emit(
        "Map: uniform background 75% of the mass, buildings 25% (damaged 4x undamaged per m^2), 5 m cells; "
        "start zones on the edges (benchmarks/detection_problems.py). Ergodic single_random: mean of five seeds."
    )
    emit()
    base = ProblemSpec.model_validate(lahaina_doc(objective="detection"))
    problem = build_problem(base)
    rows = []
    evs: dict[str, Any] = {}
    sr = []
    for seed in range(5):
        spec = ProblemSpec.model_validate(lahaina_doc(method="single_random", objective="ergodic", seed=seed))
        t0 = time.perf_counter()
        r = plan(spec)
        w = time.perf_counter() - t0
        row, ev = _row(f"ergodic, single_random, seed {seed}", base, r, w, problem)
        rows.append(row)
        sr.append(ev)
    results = {}
    for label, over in (
        ("ergodic, multi_optimized", {"objective": "ergodic"}),
        ("detection, single_random", {"objective": "detection", "method": "single_random"}),
        ("detection, multi_optimized", {"objective": "detection"}),
    ):
        spec = ProblemSpec.model_validate(lahaina_doc(**over))
        t0 = time.perf_counter()
        r = plan(spec)
        w = time.perf_counter() - t0
        results[label] = r
        row, ev = _row(label, base, r, w, problem)
        rows.append(row)
        evs[label] = ev
    lm = plan_lawnmower(base, starts=results["detection, multi_optimized"].starts)
    row, ev = _row("lawnmower, same starts as detection", base, lm, lm.wall_s, problem)
    rows.append(row)
    evs["lawnmower"] = ev
    headers = ["plan", "E[TTD] s", "by 150 s", "by 300 s", "by 600 s", "E (K=10)", "wall s", "status"]
    table(headers, rows)
    d50 = float(np.mean([e.detected_50 for e in sr]))
    d100 = float(np.mean([e.detected_100 for e in sr]))
    ttd = float(np.mean([e.time_to_detect_s for e in sr]))
    det = evs["detection, multi_optimized"]
    emit(
        f"ergodic single_random, mean of 5 seeds: by 300 s {d50:.3f}, by 600 s {d100:.3f}, E[TTD] {ttd:.1f} s; "
        f"sketch (detection-objective.md): 0.252 / 0.400 / 459 s, capacity bound <= 0.313 / <= 0.409 / >= 416 s"
    )
    emit()
    target(
        "real site: detected by the horizon >= 1.8 x ergodic single_random",
        det.detected_100 >= 1.8 * d100,
        f"{det.detected_100 / d100:.2f} x",
    )
    target(
        "real site: detected by half the horizon >= 2.0 x ergodic single_random",
        det.detected_50 >= 2.0 * d50,
        f"{det.detected_50 / d50:.2f} x",
    )
    target(
        "real site: E[TTD] <= 0.87 x ergodic single_random's",
        det.time_to_detect_s <= 0.87 * ttd,
        f"{det.time_to_detect_s / ttd:.3f} x",
    )
    emit()
    POS_CURVES["real site (s)"] = {
        "ergodic, single_random (mean of 5)": (sr[0].times_s, np.mean([e.pos for e in sr], axis=0)),
        "ergodic, multi_optimized": (evs["ergodic, multi_optimized"].times_s, evs["ergodic, multi_optimized"].pos),
        "detection, multi_optimized": (det.times_s, det.pos),
        "lawnmower": (evs["lawnmower"].times_s, evs["lawnmower"].pos),
    }


def bench_seeds() -> None:
    for objective in ("detection", "ergodic"):
        emit(f"## Five seeds on the real site: multi_optimized against single_random, {objective} objective")
        emit()
        base = ProblemSpec.model_validate(lahaina_doc(objective="detection"))
        problem = build_problem(base)
        rows = []
        vals: dict[str, list[float]] = {"multi_optimized": [], "single_random": []}
        shares: dict[str, list[float]] = {"multi_optimized": [], "single_random": []}
        for method in ("single_random", "multi_optimized"):
            for seed in range(5):
                spec = ProblemSpec.model_validate(lahaina_doc(objective=objective, method=method, seed=seed))
                t0 = time.perf_counter()
                r = plan(spec)
                w = time.perf_counter() - t0
                row, ev = _row(f"{method}, seed {seed}", base, r, w, problem)
                rows.append([*row[:-1], f"{r.objective_value:.4g}", ",".join(r.info["initial_paths"]), row[-1]])
                vals[method].append(r.objective_value)
                shares[method].append(ev.detected_100)
        headers = ["plan", "E[TTD] s", "by 150 s", "by 300 s", "by 600 s", "E (K=10)", "wall s"]
        table([*headers, "objective", "initial path kept", "status"], rows)
        emit(
            "The seed draws the single_random start and the random initial path; a plan that starts from the sweep "
            "or the tour does not depend on it."
        )
        emit()
        mo, sr = np.array(vals["multi_optimized"]), np.array(vals["single_random"])
        target(
            f"five seeds ({objective}): every multi_optimized beats the mean of five single_random (objective)",
            bool(np.all(mo < sr.mean())),
            f"multi_optimized {mo.min():.4g}..{mo.max():.4g} against the single_random mean {sr.mean():.4g}",
        )
        share = np.array(shares["multi_optimized"])
        if objective == "ergodic":
            spread, detail = mo.max() / mo.min(), f"objective (E x W x H) worst / best = {mo.max() / mo.min():.2f}"
        else:
            # J + E is bounded away from zero: the spread is read on the gain over the single_random mean
            gain = sr.mean() - mo
            spread = gain.max() / max(gain.min(), 1e-300)
            detail = f"gain over the single_random mean {gain.min():.4f}..{gain.max():.4f}"
        target(
            f"five seeds ({objective}): the worst multi_optimized within 2x of the best",
            bool(spread <= 2.0),
            f"{detail}; detected by 600 s {share.min():.3f}..{share.max():.3f}",
        )
        emit()


def plot_pos(path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(POS_CURVES), figsize=(6 * len(POS_CURVES), 4.2), squeeze=False)
    for ax, (title, curves) in zip(axes[0], POS_CURVES.items(), strict=True):
        for label, (t, pos) in curves.items():
            ax.plot(t, pos, label=label)
        ax.set_title(f"POS(t): {title}")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("share of targets detected")
        ax.set_ylim(0, 1)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main() -> int:
    keep_freed_memory()  # plans as the CLI and the workers' processes do (planner/runtime.py)
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--only", default="", help="comma-separated sections to run (default: all)")
    args = ap.parse_args()
    command = "python benchmarks/bench_planner.py" + (" --quick" if args.quick else "")
    emit(
        f"`{command}` on {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}"
    )
    emit()
    only = {x for x in args.only.split(",") if x}
    t0 = time.perf_counter()
    sections: list[tuple[str, Any]] = [
        ("motion_a", lambda: bench_motion_a(2 if args.quick else 3)),
        ("motion_b", bench_motion_b),
        ("starts", lambda: bench_starts(exhaustive=not args.quick)),
        ("hetero", lambda: bench_hetero(2 if args.quick else 5)),
        ("scaling", lambda: bench_scaling(args.quick)),
        ("basis", lambda: bench_basis(args.quick)),
        ("synthetic", lambda: bench_synthetic(2 if args.quick else 5)),
    ]
    if not args.quick:
        sections += [("real", bench_real), ("seeds", bench_seeds)]
    for name, fn in sections:
        if not only or name in only:
            fn()
    emit(f"Total benchmark wall time: {time.perf_counter() - t0:.0f} s")
    if POS_CURVES and not args.quick:
        plot_pos(ROOT / "docs" / "planner_pos.png")
        emit()
        emit("![POS(t) per method](planner_pos.png)")
    SECTION.publish(
        "planner",
        "## Planner",
        heading="## Targets (issue 11 and earlier)",
        command="make bench-planner",
        out=args.out,
        to_doc=not args.quick and not only,
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
