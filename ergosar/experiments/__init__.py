"""``ergosar experiment``: the paper's start-location experiments, reproduced on the local machine.

Modules: :mod:`~ergosar.experiments.settings` (problem sizes, solver options, the paper's numbers),
:mod:`~ergosar.experiments.suites` (synthetic and real-world tasks), :mod:`~ergosar.experiments.runner`
(parallel execution), :mod:`~ergosar.experiments.tables` (CSV files, improvement tables),
:mod:`~ergosar.experiments.figures` (PNG figures) and :mod:`~ergosar.experiments.real` (real-world scenes
through :mod:`geo`).
"""

from ergosar.experiments.runner import run_experiment, run_tasks
from ergosar.experiments.settings import PAPER_IMPROVEMENTS, ExperimentSettings
from ergosar.experiments.suites import Task, synthetic_tasks
from ergosar.experiments.tables import improvement_table, read_runs, write_runs

__all__ = [
    "PAPER_IMPROVEMENTS",
    "ExperimentSettings",
    "Task",
    "improvement_table",
    "read_runs",
    "run_experiment",
    "run_tasks",
    "synthetic_tasks",
    "write_runs",
]
