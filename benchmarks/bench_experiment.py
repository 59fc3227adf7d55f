"""Reduced start-location experiment (``make bench-experiment``): all four suites, fewer maps and runs.

Same problem sizes and solver settings as the full protocol (``ergosar experiment``), with 6 maps x 3 runs
per suite (the real suite: its 4 sites) and the exhaustive gap on 5 maps: 460 runs, 178 s measured on
2 cores. Writes runs.csv, summary.csv, table.md and the figures to ``--out`` and prints the table.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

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
    print(
        f"bench-experiment: {n} planning runs on {args.jobs} workers in {time.perf_counter() - t0:.0f} s -> {args.out}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
