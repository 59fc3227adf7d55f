"""The experiment's CSV files and tables: improvement over ``single_random`` with standard errors.

Tables use ``ergodic_metric_unit``, the metric times the domain's area (``width * height``): the metric
of the same plan on the domain rescaled to the unit square (the basis normalisation makes the metric scale
as ``1 / area``; sensor filters are scale-free when sigmas scale with the domain), so maps of different
sizes weigh alike. On the synthetic suite (unit square) the two are equal.

Improvement of method ``m`` over the baseline on a suite / team / planner mode is the ratio of means,
``100 * (1 - mean(E_m) / mean(E_base))`` over the same (map, run) pairs. Its standard error is the
delta-method one for a ratio of paired means: with ``R = mean(a) / mean(b)`` and ``d_i = a_i - R b_i``,
``se(R) = std(d) / (sqrt(n) * mean(b))``, so ``se(improvement) = 100 * se(R)``.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ergosar.experiments.settings import BASELINE, COMPARISONS, METHODS, PAPER_IMPROVEMENTS

OUTCOME_COLUMNS: tuple[str, ...] = (
    "coverage_25",
    "coverage_50",
    "coverage_100",
    "detected_25",
    "detected_50",
    "detected_100",
    "time_to_detect_s",
)
"""Coverage and detection of a run by 25/50/100% of the horizon and its expected time to detect."""
METRIC_COLUMNS: tuple[str, ...] = ("ergodic_metric", "ergodic_metric_unit", *OUTCOME_COLUMNS, "detection_prob")
"""What a run measures (NaN in the row of a run that failed)."""

RUN_COLUMNS: tuple[str, ...] = (
    "suite",
    "team",
    "map",
    "map_name",
    "run",
    "method",
    "planner",
    "planned_as",
    "objective",
    *METRIC_COLUMNS,
    "wall_s",
    "status",
    "screened",
)
"""Columns of ``runs.csv`` (one row a planning run). ``detected_25/50/100`` are POS(t), the expected share
of targets drawn from the map detected by 25/50/100% of the horizon, and ``time_to_detect_s`` the expected
time to the first detection (undetected targets counted at the horizon), see :func:`planner.evaluate_plan`;
``objective`` is what the plan minimised (``none`` for the lawnmower)."""

EXHAUSTIVE_COLUMNS: tuple[str, ...] = (*RUN_COLUMNS[:7], "assignment", *RUN_COLUMNS[7:])
"""Columns of ``exhaustive.csv``."""

SUMMARY_COLUMNS: tuple[str, ...] = (
    "suite",
    "team",
    "planner",
    "method",
    "n",
    "ergodic_mean",
    "ergodic_se",
    "improvement_pct",
    "improvement_se",
    "paper_pct",
    "median_paired_pct",
    "win_rate",
    *OUTCOME_COLUMNS,
    "wall_s",
)
"""Columns of ``summary.csv`` (one row a suite / team / planner / method). Besides the ratio-of-means
improvement and its standard error: ``median_paired_pct``, ``100 * (1 - median(E_m / E_base))`` over the
(map, run) pairs (robust to the heavy tail of the random baselines), and ``win_rate``, the share of pairs
where the method beats ``single_random``."""

_FLOATS = {*METRIC_COLUMNS, "wall_s"}
_MEANS = (*OUTCOME_COLUMNS, "wall_s")
"""Columns of a summary row that are plain means over the group's runs (missing in old CSVs: NaN)."""
_INTS = {"map", "run", "screened"}


def write_runs(path: Path, rows: Iterable[Mapping[str, Any]], columns: Sequence[str] = RUN_COLUMNS) -> Path:
    """Write rows (extra keys ignored) as CSV with the given columns; returns ``path``."""
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(columns), extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: _fmt(r.get(k, "")) for k in columns})
    return path


def _fmt(v: Any) -> Any:
    if isinstance(v, float):
        return f"{v:.6g}" if math.isfinite(v) else "nan"
    return v


def read_runs(path: Path) -> list[dict[str, Any]]:
    """Read a ``runs.csv`` (or ``exhaustive.csv``) back, with numbers parsed."""
    out = []
    with path.open(newline="") as fh:
        for r in csv.DictReader(fh):
            row: dict[str, Any] = dict(r)
            for k in _FLOATS & row.keys():
                row[k] = float(row[k]) if row[k] not in ("", None) else math.nan
            for k in _INTS & row.keys():
                row[k] = int(row[k]) if row[k] not in ("", None) else 0
            out.append(row)
    return out


def _mean_se(x: np.ndarray) -> tuple[float, float]:
    x = x[np.isfinite(x)]
    if x.size == 0:
        return math.nan, math.nan
    se = float(x.std(ddof=1) / math.sqrt(x.size)) if x.size > 1 else math.nan
    return float(x.mean()), se


def ratio_improvement(a: Sequence[float], b: Sequence[float]) -> tuple[float, float]:
    """Improvement (%) of paired values ``a`` over baseline ``b`` and its delta-method standard error.

    Pairs with a non-finite member are dropped.
    """
    aa, bb = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    ok = np.isfinite(aa) & np.isfinite(bb)
    aa, bb = aa[ok], bb[ok]
    if aa.size == 0 or bb.mean() <= 0:
        return math.nan, math.nan
    r = aa.mean() / bb.mean()
    if aa.size > 1:
        d = aa - r * bb
        se = float(d.std(ddof=1) / (math.sqrt(aa.size) * bb.mean()))
    else:
        se = math.nan
    return float(100.0 * (1.0 - r)), 100.0 * se


def improvement_table(rows: Iterable[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Summarise runs per suite / team / planner / method, with the improvement over ``single_random``.

    The comparison rows (``multi_optimized_detection``, ``lawnmower``) get the same columns; their
    "improvement" is that of their ergodic metric, which they do not minimise.

    Returns
    -------
    list of dict
        One dict per group with the keys of :data:`SUMMARY_COLUMNS`; groups ordered by suite, team,
        planner, then method in :data:`~ergosar.experiments.settings.METHODS` order, then the comparisons.
    """
    groups: dict[tuple[str, str, str], dict[str, dict[tuple[int, int], Mapping[str, Any]]]] = {}
    copies: list[dict[str, Any]] = [dict(r) for r in rows]
    for c in copies:
        if not math.isfinite(float(c.get("ergodic_metric_unit", math.nan))):
            c["ergodic_metric_unit"] = float(c["ergodic_metric"])
    for r in copies:
        key = (str(r["suite"]), str(r["team"]), str(r["planner"]))
        groups.setdefault(key, {}).setdefault(str(r["method"]), {})[(int(r["map"]), int(r["run"]))] = r
    suite_order = {"synthetic": 0, "real": 1}
    team_order = {"homogeneous": 0, "heterogeneous": 1}
    out = []
    for key in sorted(
        groups, key=lambda k: (suite_order.get(k[0], 9), k[0], team_order.get(k[1], 9), k[1], k[2] != "spectral", k[2])
    ):
        suite, team, planner = key
        by_method = groups[key]
        base = by_method.get(BASELINE, {})
        known = (*METHODS, *COMPARISONS)
        methods = [m for m in known if m in by_method] + sorted(m for m in by_method if m not in known)
        for m in methods:
            runs = by_method[m]
            keys = sorted(runs)
            e = np.array([float(runs[k]["ergodic_metric_unit"]) for k in keys])
            mean, se = _mean_se(e)
            common = [k for k in keys if k in base]
            if m == BASELINE:
                imp, imp_se = 0.0, 0.0
            elif common:
                imp, imp_se = ratio_improvement(
                    [float(runs[k]["ergodic_metric_unit"]) for k in common],
                    [float(base[k]["ergodic_metric_unit"]) for k in common],
                )
            else:
                imp, imp_se = math.nan, math.nan
            med, win = math.nan, math.nan
            if common:
                a = np.array([float(runs[k]["ergodic_metric_unit"]) for k in common])
                b = np.array([float(base[k]["ergodic_metric_unit"]) for k in common])
                ok = np.isfinite(a) & np.isfinite(b) & (b > 0)
                if ok.any():
                    med = float(100.0 * (1.0 - np.median(a[ok] / b[ok])))
                    win = float(np.mean(a[ok] < b[ok]))
            row: dict[str, Any] = {
                "suite": suite,
                "team": team,
                "planner": planner,
                "method": m,
                "n": int(np.isfinite(e).sum()),
                "ergodic_mean": mean,
                "ergodic_se": se,
                "improvement_pct": imp,
                "improvement_se": imp_se,
                "paper_pct": PAPER_IMPROVEMENTS.get((team, suite, m), 0.0 if m == BASELINE else math.nan),
                "median_paired_pct": med,
                "win_rate": win,
            }
            for col in _MEANS:
                row[col] = _mean_se(np.array([float(runs[k].get(col, math.nan)) for k in keys]))[0]
            out.append(row)
    return out


def pos_curves(rows: Iterable[Mapping[str, Any]], fractions: Sequence[float]) -> list[dict[str, Any]]:
    """Mean POS(t) per suite / team / planner / method, at ``fractions`` of the horizon.

    Rows carry ``pos_curve`` (POS at each fraction, :func:`ergosar.experiments.runner.run_task`); rows
    without one (errors) are left out. Returns dicts ``suite, team, planner, method, n, fractions, pos``.
    """
    groups: dict[tuple[str, str, str, str], list[list[float]]] = {}
    for r in rows:
        curve = r.get("pos_curve")
        if isinstance(curve, list) and len(curve) == len(fractions):
            key = (str(r["suite"]), str(r["team"]), str(r["planner"]), str(r["method"]))
            groups.setdefault(key, []).append([float(v) for v in curve])
    out = []
    for (suite, team, planner, method), curves in sorted(groups.items()):
        mean = np.mean(np.array(curves), axis=0)
        out.append(
            {
                "suite": suite,
                "team": team,
                "planner": planner,
                "method": method,
                "n": len(curves),
                "fractions": [float(f) for f in fractions],
                "pos": [round(float(v), 6) for v in mean],
            }
        )
    return out


def write_summary(path: Path, table: Iterable[Mapping[str, Any]]) -> Path:
    """Write the improvement table as ``summary.csv``."""
    return write_runs(path, table, SUMMARY_COLUMNS)


def exhaustive_gap(rows: Iterable[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per map: ``multi_optimized`` against the best of an exhaustive enumeration of start multisets.

    Returns
    -------
    list of dict
        ``map``, ``map_name``, ``n_assignments``, ``multi_optimized``, ``best`` (lowest metric of method
        ``fixed``), ``best_assignment``, ``median``, ``gap_pct`` (``100 * (E_mo / E_best - 1)``; negative:
        the optimiser beat every fixed multiset, e.g. by moving starts or better trajectories) and ``rank``
        (1 + the number of multisets strictly better than ``multi_optimized``).
    """
    per_map: dict[int, list[Mapping[str, Any]]] = {}
    for r in rows:
        per_map.setdefault(int(r["map"]), []).append(r)
    out = []
    for mi in sorted(per_map):
        rs = per_map[mi]
        fixed = [r for r in rs if r["method"] == "fixed" and math.isfinite(float(r["ergodic_metric"]))]
        mo = [r for r in rs if r["method"] == "multi_optimized"]
        if not fixed or not mo:
            continue
        e = np.array([float(r["ergodic_metric"]) for r in fixed])
        best = int(np.argmin(e))
        emo = float(mo[0]["ergodic_metric"])
        out.append(
            {
                "map": mi,
                "map_name": rs[0]["map_name"],
                "n_assignments": len(fixed),
                "multi_optimized": emo,
                "best": float(e[best]),
                "best_assignment": fixed[best]["assignment"],
                "median": float(np.median(e)),
                "gap_pct": 100.0 * (emo / float(e[best]) - 1.0),
                "rank": 1 + int((e < emo).sum()),
            }
        )
    return out


def _pct(v: float, se: float | None = None) -> str:
    if not math.isfinite(v):
        return "–"
    if se is None or not math.isfinite(se):
        return f"{v:.1f}%"
    return f"{v:.1f} ± {se:.1f}%"


def _num(v: Any, fmt: str) -> str:
    return format(float(v), fmt) if v is not None and math.isfinite(float(v)) else "–"


def table_lines(table: Sequence[Mapping[str, Any]]) -> list[list[str]]:
    """The improvement table as rows of strings (header first): spectral planner, ``auto`` as extra columns.

    ``det@X%`` is the share of targets detected by X% of the horizon (POS), beside the ergodic metric.
    """
    header = [
        "suite",
        "team",
        "method",
        "n",
        "ergodic metric (mean ± se)",
        "improvement",
        "paper",
        "median paired",
        "wins",
        "det@25%",
        "det@50%",
        "det@100%",
        "time to detect (s)",
        "auto (joint) planner: metric",
        "auto: improvement",
    ]
    lines = [header]
    auto = {(r["suite"], r["team"], r["method"]): r for r in table if r["planner"] == "auto"}
    for r in table:
        if r["planner"] == "auto":
            continue
        a = auto.get((r["suite"], r["team"], r["method"]))
        lines.append(
            [
                str(r["suite"]),
                str(r["team"]),
                str(r["method"]),
                str(r["n"]),
                f"{r['ergodic_mean']:.3e} ± {r['ergodic_se']:.1e}",
                _pct(float(r["improvement_pct"]), float(r["improvement_se"])),
                _pct(float(r["paper_pct"])),
                _pct(float(r["median_paired_pct"])),
                f"{r['win_rate']:.0%}" if math.isfinite(float(r["win_rate"])) else "–",
                _num(r.get("detected_25"), ".3f"),
                _num(r.get("detected_50"), ".3f"),
                _num(r.get("detected_100"), ".3f"),
                _num(r.get("time_to_detect_s"), ".1f"),
                f"{a['ergodic_mean']:.3e}" if a else "",
                _pct(float(a["improvement_pct"]), float(a["improvement_se"])) if a else "",
            ]
        )
    return lines


def targets(table: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Whether each suite / team (spectral planner) met the paper's targets.

    ``met_improvement``: ``multi_optimized`` improves at least as much as the paper; ``ordering``: mean
    metric single_random > multi_random > single_optimized >= multi_optimized.
    """
    out = []
    keys = sorted({(r["suite"], r["team"]) for r in table if r["planner"] != "auto"})
    for suite, team in keys:
        by = {r["method"]: r for r in table if r["suite"] == suite and r["team"] == team and r["planner"] != "auto"}
        if not all(m in by for m in METHODS):
            continue
        e = [float(by[m]["ergodic_mean"]) for m in METHODS]
        imp = float(by["multi_optimized"]["improvement_pct"])
        paper = float(by["multi_optimized"]["paper_pct"])
        out.append(
            {
                "suite": suite,
                "team": team,
                "improvement_pct": imp,
                "paper_pct": paper,
                "met_improvement": bool(imp >= paper),
                "ordering": bool(e[0] > e[1] > e[2] >= e[3]),
            }
        )
    return out


DETECTION_ROWS: tuple[str, ...] = ("single_random", "multi_optimized", "multi_optimized_detection", "lawnmower")
"""Methods of the detection comparison, the ergodic baseline first."""


def detection_comparison(table: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per suite / team (spectral planner): detection of the baseline, the ergodic plan, the detection plan
    and the lawnmower, with ratios to ``single_random`` and of the detection plan to the lawnmower.

    Returns dicts ``suite, team, method, detected_25, detected_50, detected_100, time_to_detect_s,
    ttd_vs_single_random`` (time to detect / that of ``single_random``), ``d50_vs_single_random``,
    ``d100_vs_single_random`` (shares detected / those of ``single_random``) and, on the detection row,
    ``ttd_vs_lawnmower``.
    """
    out = []
    order = {"synthetic": 0, "real": 1, "homogeneous": 0, "heterogeneous": 1}
    keys = sorted(
        {(r["suite"], r["team"]) for r in table if r["planner"] != "auto"},
        key=lambda k: (order.get(k[0], 9), k[0], order.get(k[1], 9), k[1]),
    )
    for suite, team in keys:
        by = {r["method"]: r for r in table if r["suite"] == suite and r["team"] == team and r["planner"] != "auto"}
        base = by.get(BASELINE)
        if base is None or not any(m in by for m in COMPARISONS):
            continue

        def ratio(a: Any, b: Any) -> float:
            fa, fb = float(a), float(b)
            return fa / fb if math.isfinite(fa) and math.isfinite(fb) and fb > 0 else math.nan

        for m in DETECTION_ROWS:
            r = by.get(m)
            if r is None:
                continue
            row = {
                "suite": suite,
                "team": team,
                "method": m,
                **{k: float(r.get(k, math.nan)) for k in ("detected_25", "detected_50", "detected_100")},
                "time_to_detect_s": float(r["time_to_detect_s"]),
                "ttd_vs_single_random": ratio(r["time_to_detect_s"], base["time_to_detect_s"]),
                "d50_vs_single_random": ratio(r.get("detected_50", math.nan), base.get("detected_50", math.nan)),
                "d100_vs_single_random": ratio(r.get("detected_100", math.nan), base.get("detected_100", math.nan)),
                "ttd_vs_lawnmower": math.nan,
            }
            if m == "multi_optimized_detection" and "lawnmower" in by:
                row["ttd_vs_lawnmower"] = ratio(r["time_to_detect_s"], by["lawnmower"]["time_to_detect_s"])
            out.append(row)
    return out


def detection_markdown(table: Sequence[Mapping[str, Any]]) -> list[str]:
    """The detection comparison (:func:`detection_comparison`) as Markdown lines (empty without comparisons)."""
    rows = detection_comparison(table)
    if not rows:
        return []
    md = [
        "Detection (spectral planner; POS = expected share of targets drawn from the map detected by 25/50/100% "
        "of the horizon; ratios to single_random, and of the detection objective's time to detect to the "
        "lawnmower's from the same starts):",
        "",
        "| suite | team | method | det@25% | det@50% | det@100% | time to detect (s) | x single_random: time "
        "to detect | det@50% | det@100% | time to detect x lawnmower |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        md.append(
            f"| {r['suite']} | {r['team']} | {r['method']} | {_num(r['detected_25'], '.3f')} | "
            f"{_num(r['detected_50'], '.3f')} | {_num(r['detected_100'], '.3f')} | "
            f"{_num(r['time_to_detect_s'], '.1f')} | {_num(r['ttd_vs_single_random'], '.2f')} | "
            f"{_num(r['d50_vs_single_random'], '.2f')} | {_num(r['d100_vs_single_random'], '.2f')} | "
            f"{_num(r['ttd_vs_lawnmower'], '.2f') if math.isfinite(r['ttd_vs_lawnmower']) else ''} |"
        )
    return md


def format_markdown(
    table: Sequence[Mapping[str, Any]],
    gap: Sequence[Mapping[str, Any]] = (),
    *,
    wall_s: float | None = None,
    n_tasks: int | None = None,
    jobs: int | None = None,
) -> str:
    """The tables as Markdown (improvement table, targets, exhaustive gap)."""
    lines = table_lines(table)
    md = ["| " + " | ".join(lines[0]) + " |", "|" + "---|" * len(lines[0])]
    md += ["| " + " | ".join(r) + " |" for r in lines[1:]]
    det = detection_markdown(table)
    if det:
        md += ["", *det]
    tg = targets(table)
    if tg:
        md += ["", "| suite | team | multi_optimized improvement | paper | met | ordering sr > mr > so >= mo |"]
        md.append("|---|---|---|---|---|---|")
        for t in tg:
            md.append(
                f"| {t['suite']} | {t['team']} | {t['improvement_pct']:.1f}% | {t['paper_pct']:.2f}% | "
                f"{'yes' if t['met_improvement'] else 'no'} | {'yes' if t['ordering'] else 'no'} |"
            )
    if gap:
        md += [
            "",
            "Gap of multi_optimized to exhaustive enumeration (homogeneous synthetic, candidate points only):",
            "",
        ]
        md.append("| map | multisets | multi_optimized | best fixed | best multiset | median fixed | gap | rank |")
        md.append("|---|---|---|---|---|---|---|---|")
        for g in gap:
            md.append(
                f"| {g['map_name']} | {g['n_assignments']} | {g['multi_optimized']:.3e} | {g['best']:.3e} | "
                f"{g['best_assignment']} | {g['median']:.3e} | {g['gap_pct']:+.1f}% | {g['rank']} |"
            )
        gaps = np.array([float(g["gap_pct"]) for g in gap])
        md.append("")
        md.append(
            f"mean gap {gaps.mean():+.1f}%, median {np.median(gaps):+.1f}%, "
            f"multi_optimized within 5% of the best on {int((gaps <= 5).sum())}/{gaps.size} maps"
        )
    if wall_s is not None:
        md += ["", f"{n_tasks} planning runs on {jobs} worker(s) in {wall_s:.0f} s."]
    return "\n".join(md) + "\n"
