"""The ``ergosar`` command line, one module per command (in the manner of rasterio's ``rio``).

Each module in :data:`COMMAND_MODULES` exposes ``register(subparsers)``, which adds its sub-command and
sets ``func`` (called with the parsed namespace, returning the exit code). Modules import the layers they
need inside ``func``, so ``ergosar --help`` stays fast.

Exit codes: 0 done, 1 the work ran but did not succeed (e.g. the planner's bounds check failed), 2 bad
input or arguments (the message on standard error says what to fix).
"""

from __future__ import annotations

import argparse
import importlib
from collections.abc import Sequence

COMMAND_MODULES: tuple[str, ...] = (
    "ergosar.cli.plan",
    "ergosar.cli.prepare",
    "ergosar.cli.plan_site",
    "ergosar.cli.export",
    "ergosar.cli.plot",
    "ergosar.cli.experiment",
    "ergosar.cli.serve",
    "ergosar.cli.worker",
    "ergosar.cli.openapi",
)


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser with every sub-command registered."""
    from ergosar import __version__

    parser = argparse.ArgumentParser(prog="ergosar", description="Search planning for disaster response")
    parser.add_argument("--version", action="version", version=f"ergosar {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the process exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    code: int = args.func(args)
    return code
