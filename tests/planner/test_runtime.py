"""Process set-up of a planning process (planner/runtime.py): the heap keeps the memory it frees."""

from __future__ import annotations

import subprocess
import sys

import pytest

from planner.runtime import MALLOC_ENV, single_thread_env

# one round: four 8 MB arrays written and freed, as an objective evaluation does with its work arrays
_ROUNDS = 30
_PAGES_PER_ROUND = 4 * 8_000_000 // 4096
_SCRIPT = f"""
import resource, sys
import numpy as np
if sys.argv[1] == "keep":
    from planner.runtime import keep_freed_memory
    assert keep_freed_memory()
r0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range({_ROUNDS}):
    arrays = [np.ones(1_000_000) for _ in range(4)]
    del arrays
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - r0)
"""


def _faults(mode: str) -> int:
    env = {k: v for k, v in single_thread_env().items() if k not in MALLOC_ENV}
    out = subprocess.run([sys.executable, "-c", _SCRIPT, mode], env=env, capture_output=True, text=True, check=True)
    return int(out.stdout.split()[-1])


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_freed_memory_is_kept_for_the_next_arrays() -> None:
    plain, kept = _faults("plain"), _faults("keep")
    # by default every round faults its pages in again; kept, only the first round does
    assert plain > 5 * _PAGES_PER_ROUND, plain
    assert kept < 2 * _PAGES_PER_ROUND, kept


def test_children_inherit_the_thresholds() -> None:
    env = single_thread_env({})
    assert all(env[k] == v for k, v in MALLOC_ENV.items())
    assert env["OPENBLAS_NUM_THREADS"] == "1"
