"""Process set-up for running the planner: one BLAS / OpenMP thread per process, and a heap that keeps the
memory it frees.

The planner's matrix products are small; several planning processes on a few cores go fastest with one
thread each. The runtimes read these
variables when they load, so set them before numpy is imported in a new process (pass
:func:`single_thread_env` to a child), or call :func:`limit_blas_threads` first thing in one.

An optimisation allocates and frees arrays of a few megabytes at every objective evaluation. With glibc's
default thresholds each one is a fresh ``mmap`` (or heap memory handed back to the system when it is freed),
so a new process pays a page fault for every page of every such array, in kernel time, until its malloc's
dynamic thresholds happen to rise; a process that has planned once before does not. :func:`keep_freed_memory`
makes every planning process run as the warm one from its first evaluation.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import os
import sys
from collections.abc import Mapping

BLAS_ENV: tuple[str, ...] = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS")
"""The environment variables the BLAS and OpenMP runtimes read for their thread count."""

MMAP_THRESHOLD_B = 32 * 1024 * 1024
"""Allocations up to this many bytes come from the heap, not a fresh ``mmap`` (glibc's largest allowed)."""
TRIM_THRESHOLD_B = 256 * 1024 * 1024
"""Free memory at the top of the heap up to this many bytes is kept for the next allocations."""
MALLOC_ENV: dict[str, str] = {
    "MALLOC_MMAP_THRESHOLD_": str(MMAP_THRESHOLD_B),
    "MALLOC_TRIM_THRESHOLD_": str(TRIM_THRESHOLD_B),
}
"""The same thresholds as glibc reads them from the environment when a new program starts."""
_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3


def single_thread_env(base: Mapping[str, str] | None = None) -> dict[str, str]:
    """Return ``base`` (default: this process's environment) with every BLAS thread count set to 1."""
    env = dict(os.environ if base is None else base)
    env.update(dict.fromkeys(BLAS_ENV, "1"))
    env.update(MALLOC_ENV)
    return env


def limit_blas_threads() -> None:
    """Ask every BLAS / OpenMP runtime loaded later in this process for one thread."""
    os.environ.update(dict.fromkeys(BLAS_ENV, "1"))


def keep_freed_memory() -> bool:
    """Make this process's malloc keep the memory it frees (see the module docstring), and its children's.

    Sets glibc's mmap threshold to :data:`MMAP_THRESHOLD_B` and its trim threshold to :data:`TRIM_THRESHOLD_B`
    (``mallopt``) here, and in the environment for programs started from here. Returns False where there is
    no glibc (the thresholds then stay the platform's).
    """
    os.environ.update(MALLOC_ENV)
    if not sys.platform.startswith("linux"):
        return False
    with contextlib.suppress(OSError, AttributeError):
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        ok = libc.mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD_B) == 1
        return bool(libc.mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD_B) == 1 and ok)
    return False
