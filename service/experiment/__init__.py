"""``ergosar experiment``: the paper's start-location experiments, reproduced on the local machine.

Modules: :mod:`~service.experiment.settings` (problem sizes, solver options, the paper's numbers),
:mod:`~service.experiment.suites` (synthetic and real-world tasks), :mod:`~service.experiment.runner`
(parallel execution), :mod:`~service.experiment.tables` (CSV files, improvement tables),
:mod:`~service.experiment.figures` (PNG figures) and :mod:`~service.experiment.real` (real-world scenes
through :mod:`geo`).
"""

from service.experiment.runner import run_experiment, run_tasks
from service.experiment.settings import PAPER_IMPROVEMENTS, ExperimentSettings
from service.experiment.suites import Task, synthetic_tasks
from service.experiment.tables import improvement_table, read_runs, write_runs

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
