"""Reduced start-location experiment (``make bench-experiment``): all four suites, fewer maps and runs.

Same problem sizes and solver settings as the full protocol (``ergosar experiment``), with 6 maps x 3 runs
per suite (the real suite: its 4 sites) and the exhaustive gap on 5 maps, plus the comparisons beside the
protocol (``multi_optimized`` with objective ``detection`` and the lawnmower sweep from its starts). Writes
runs.csv, summary.csv, table.md, pos_curves.json and the figures to ``--out``, prints the table and writes
the ``experiment`` section of docs/benchmarks.md (``--no-report``: not).
"""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

from rich.console import Console


def main(argv: list[str] | None = None) -> int:
    from ergosar.cli.experiment import show_table
    from ergosar.experiments import ExperimentSettings, run_experiment
    from ergosar.experiments.real import available
    from ergosar.experiments.tables import targets

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", type=Path, default=Path("bench-results/experiment"))
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--maps", type=int, default=6)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--exhaustive-maps", type=int, default=5)
    ap.add_argument("--no-report", action="store_true", help="do not write the section of docs/benchmarks.md")
    args = ap.parse_args(argv)
    settings = replace(ExperimentSettings(), exhaustive_maps=args.exhaustive_maps)
    suites = ["synthetic", "real"] if available() else ["synthetic"]
    t0 = time.perf_counter()
    res = run_experiment(
        args.out,
        suites=suites,
        teams=["homogeneous", "heterogeneous"],
        settings=settings,
        maps=args.maps,
        runs=args.runs,
        jobs=args.jobs,
        progress=sys.stderr.isatty(),
    )
    console = Console()
    show_table(res["table"], res["gap"], console)
    for t in targets(res["table"]):
        print(
            f"{t['suite']} {t['team']}: multi_optimized {t['improvement_pct']:.1f}% (paper {t['paper_pct']:.2f}%), "
            f"ordering {'holds' if t['ordering'] else 'does not hold'}"
        )
    n = len(res["rows"]) + len(res["exhaustive"])
    wall = time.perf_counter() - t0
    print(f"bench-experiment: {n} planning runs on {args.jobs} workers in {wall:.0f} s -> {args.out}")
    if not args.no_report:
        write_report(res, n, wall, args)
    return 0


def write_report(res: dict[str, Any], n: int, wall: float, args: argparse.Namespace) -> None:
    """The ``experiment`` section of docs/benchmarks.md: the paper's targets and the detection comparison."""
    from report import DOC, write_section

    from ergosar.experiments.tables import detection_comparison, detection_markdown, targets

    md = [
        "## Experiments (the paper's protocol, and detection beside it)",
        "",
        f"Reduced protocol: {args.maps} maps x {args.runs} runs per suite (real: its sites), exhaustive gap on "
        f"{args.exhaustive_maps} maps; {n} planning runs on {args.jobs} workers in {wall:.0f} s (shared CPU). "
        "Full protocol and figures: [docs/experiments.md](experiments.md).",
        "",
        "| suite | team | multi_optimized improvement over single_random | paper | met | ordering |",
        "|---|---|---:|---:|---|---|",
    ]
    for t in targets(res["table"]):
        md.append(
            f"| {t['suite']} | {t['team']} | {t['improvement_pct']:.1f}% | {t['paper_pct']:.2f}% | "
            f"{'yes' if t['met_improvement'] else 'no'} | {'holds' if t['ordering'] else 'fails'} |"
        )
    md += ["", *detection_markdown(res["table"]), ""]
    for r in detection_comparison(res["table"]):
        if r["method"] != "multi_optimized_detection":
            continue
        ttd, lm = r["ttd_vs_single_random"], r["ttd_vs_lawnmower"]
        md.append(
            f"- {r['suite']} {r['team']}: the detection objective's time to detect is {ttd:.2f}x single_random's "
            f"(issue-11 target on synthetic maps <= 0.55x: {'met' if ttd <= 0.55 else f'missed by {ttd - 0.55:.2f}'}"
            f") and {lm:.2f}x the lawnmower's (target <= 0.85x: "
            f"{'met' if lm <= 0.85 else f'missed by {lm - 0.85:.2f}'}); detected by the horizon "
            f"{r['detected_100']:.3f} (target >= 0.93 on the issue's maps), by half {r['detected_50']:.3f} (>= 0.88)."
        )
    figures = []
    for png in sorted(args.out.glob("pos_*.png")):
        target = DOC.parent / f"experiment_{png.name}"
        shutil.copy(png, target)
        figures.append(f"![{png.stem.replace('_', ' ')}]({target.name})")
    md += [
        "",
        "The issue's detection targets are stated for its own five maps (4 robots, T = 800, point sensors); this "
        "suite's maps, teams (Gaussian sensors) and T = 300 differ, so the comparison is indicative.",
        "",
        *figures,
    ]
    write_section("experiment", "\n".join(md), command="make bench-experiment")


if __name__ == "__main__":
    sys.exit(main())
