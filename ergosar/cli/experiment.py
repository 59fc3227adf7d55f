"""``ergosar experiment``: reproduce the paper's start-location experiments on this machine."""

from __future__ import annotations

import argparse
import importlib.util
import os
from pathlib import Path
from typing import Any

from ergosar.cli.options import Subparsers, fail, show_progress


def register(sub: Subparsers) -> None:
    """Add the ``experiment`` sub-command."""
    p = sub.add_parser(
        "experiment",
        help="run the start-location experiments (synthetic / real-world suites) and print the tables",
        description="Plan every map x run x method of a suite in parallel and compare the improvement of each "
        "start-location method over single_random with the paper's figures.",
    )
    p.add_argument(
        "--suite",
        choices=["synthetic", "real", "all"],
        action="append",
        help="suite(s) to run (repeatable; default all)",
    )
    p.add_argument(
        "--team",
        choices=["homogeneous", "heterogeneous", "all"],
        action="append",
        help="team(s) to run (repeatable; default all)",
    )
    p.add_argument("--maps", type=int, default=None, help="maps per suite (default: the paper's 10 / 5)")
    p.add_argument("--runs", type=int, default=5, help="runs (seeds) per map (default 5)")
    p.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1), help="worker processes (default 2)")
    p.add_argument("--out", type=Path, default=Path("experiment-results"), help="output directory")
    p.add_argument("--horizon", type=int, default=None, help="samples per robot (default 300)")
    p.add_argument("--iterations", type=int, default=None, help="L-BFGS iterations at the finest level (150)")
    p.add_argument(
        "--data-dir", type=Path, default=None, help="the real data sets (default ../shared/data/real of the checkout)"
    )
    p.add_argument("--zones-dir", type=Path, default=None, help="<site>_zones.geojson files (default experiments/real)")
    p.add_argument("--no-exhaustive", action="store_true", help="skip the exhaustive-enumeration gap")
    p.add_argument(
        "--no-comparisons",
        action="store_true",
        help="skip the rows beside the protocol: multi_optimized with objective detection and the lawnmower sweep",
    )
    p.add_argument("--no-figures", action="store_true", help="do not write PNG figures")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--retabulate",
        action="store_true",
        help="do not plan: recompute summary.csv, table.md and figures from the runs.csv in --out",
    )
    p.set_defaults(func=run)


def _pick(values: list[str] | None, all_values: tuple[str, ...]) -> list[str]:
    if not values or "all" in values:
        return list(all_values)
    return [v for v in all_values if v in values]


def run(args: argparse.Namespace) -> int:
    """Run ``ergosar experiment``; returns 0, or 2 on bad arguments / missing data."""
    from dataclasses import replace

    from rich.console import Console

    from ergosar.experiments import ExperimentSettings, run_experiment
    from ergosar.experiments.real import available, data_dir, zones_dir
    from ergosar.experiments.suites import SUITES, TEAMS
    from ergosar.experiments.tables import targets
    from planner.runtime import keep_freed_memory

    keep_freed_memory()  # planning runs as the workers' processes do (planner/runtime.py)

    suites = _pick(args.suite, SUITES)
    teams = _pick(args.team, TEAMS)
    if args.maps is not None and args.maps < 1 or args.runs < 1 or args.jobs < 1:
        return fail("experiment", "--maps, --runs and --jobs must be at least 1")
    if not args.no_figures and importlib.util.find_spec("matplotlib") is None:
        return fail("experiment", "figures need matplotlib: pip install 'ergosar[plot]', or pass --no-figures")
    if args.retabulate:
        from ergosar.experiments.runner import retabulate

        if not (args.out / "runs.csv").is_file():
            return fail("experiment", f"{args.out / 'runs.csv'}: no such file")
        res = retabulate(args.out, figures=not args.no_figures)
    else:
        settings = ExperimentSettings(
            real_data_dir=str(args.data_dir) if args.data_dir else None,
            real_zones_dir=str(args.zones_dir) if args.zones_dir else None,
            comparisons=not args.no_comparisons,
        )
        if "real" in suites and not available(settings):
            return fail(
                "experiment",
                f"the real-world suite needs the data sets in {data_dir(settings)} and <site>_zones.geojson in "
                f"{zones_dir(settings)} (--data-dir, --zones-dir)",
            )
        if args.horizon is not None:
            settings = replace(settings, horizon_steps=args.horizon)
        if args.iterations is not None:
            settings = replace(settings, solver={**settings.solver, "max_iterations": args.iterations})
        res = run_experiment(
            args.out,
            suites=suites,
            teams=teams,
            settings=settings,
            maps=args.maps,
            runs=args.runs,
            jobs=args.jobs,
            exhaustive=not args.no_exhaustive,
            figures=not args.no_figures,
            progress=show_progress(args.no_progress),
        )
    show_table(res["table"], res["gap"], Console())
    for t in targets(res["table"]):
        ok = "met" if t["met_improvement"] else f"missed by {t['paper_pct'] - t['improvement_pct']:.1f} points"
        print(
            f"{t['suite']} {t['team']}: multi_optimized {t['improvement_pct']:.1f}% vs paper {t['paper_pct']:.2f}% "
            f"({ok}); ordering {'holds' if t['ordering'] else 'does not hold'}"
        )
    print(f"{len(res['rows']) + len(res['exhaustive'])} runs in {res['wall_s']:.0f} s; results in {args.out}")
    return 0


def show_table(table: Any, gap: Any, console: Any) -> None:
    """Print the improvement table (and the exhaustive gap): rich tables on a terminal, else Markdown."""
    from rich.table import Table

    from ergosar.experiments.tables import format_markdown, table_lines

    if not console.is_terminal:
        print(format_markdown(table, gap), end="")
        return
    lines = table_lines(table)
    t = Table(
        title="ergodic metric (domain-normalised), improvement over single_random, share of targets detected by "
        "25/50/100% of the horizon and expected time to detect"
    )
    for h in lines[0]:
        t.add_column(h, overflow="fold")
    for r in lines[1:]:
        t.add_row(*r)
    console.print(t)
    if gap:
        g = Table(title="multi_optimized vs exhaustive enumeration of start multisets (candidate points)")
        for h in ("map", "multisets", "multi_optimized", "best fixed", "best multiset", "gap", "rank"):
            g.add_column(h)
        for x in gap:
            g.add_row(
                str(x["map_name"]),
                str(x["n_assignments"]),
                f"{x['multi_optimized']:.3e}",
                f"{x['best']:.3e}",
                str(x["best_assignment"]),
                f"{x['gap_pct']:+.1f}%",
                str(x["rank"]),
            )
        console.print(g)
