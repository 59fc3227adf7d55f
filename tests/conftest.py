"""Suite-wide rules.

In CI (``CI=true``) a skipped test is a failure: every test here needs only what CI provides (the shared
data, PostgreSQL and Redis on this machine), so a skip there would hide a missing install step or a
service that did not start. The container-image tests are not skipped but deselected (marker
``container``, run by ``make test-container``).
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Generator

import pytest
from hypothesis import settings
from hypothesis.configuration import set_hypothesis_home_dir

# deterministic examples and no example database: a run replays nothing from an earlier one
settings.register_profile("ergosar", database=None, derandomize=True, deadline=None)
settings.load_profile("ergosar")

_CACHES: list[str] = []


def pytest_configure(config: pytest.Config) -> None:
    """Caches of this run in a temporary directory removed at the end, never in the tree or the user's cache.

    Hypothesis (its ``.hypothesis/`` would land in the tree) and matplotlib (its font list would land in
    ``$XDG_CACHE_HOME``; child processes inherit ``MPLCONFIGDIR``).
    """
    _CACHES.append(tempfile.mkdtemp(prefix="ergosar-test-caches-"))
    set_hypothesis_home_dir(os.path.join(_CACHES[-1], "hypothesis"))
    os.environ["MPLCONFIGDIR"] = os.path.join(_CACHES[-1], "matplotlib")


def pytest_unconfigure(config: pytest.Config) -> None:
    """Remove that directory."""
    for path in _CACHES:
        shutil.rmtree(path, ignore_errors=True)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo[None]) -> Generator[None, None, None]:
    outcome = yield
    report = outcome.get_result()  # type: ignore[attr-defined]
    if os.environ.get("CI", "").lower() in ("1", "true", "yes") and report.skipped and "container" not in item.keywords:
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else str(report.longrepr)
        report.outcome = "failed"
        report.longrepr = f"skipped in CI, where nothing may be skipped: {reason}"
