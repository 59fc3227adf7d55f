"""The lock files pin every direct dependency of pyproject.toml, within its range (``make lock`` refreshes them).

``requirements/runtime.txt`` (the container image's) must hold the runtime dependencies and the build backend,
``requirements/dev.txt`` (make install's and CI's) those plus every extra; both with hashes, and the runtime
lock a subset of the dev lock at the same versions, so the image runs what CI tested.
"""

from __future__ import annotations

import importlib.metadata
import re
import tomllib
from pathlib import Path

import pytest
from packaging.markers import default_environment
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

REPO = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))
PROJECT = canonicalize_name(PYPROJECT["project"]["name"])
LOCKS = {"runtime": REPO / "requirements" / "runtime.txt", "dev": REPO / "requirements" / "dev.txt"}
# the environment the locks are made for (make lock: --python-version 3.11 --python-platform x86_64-manylinux_2_28)
TARGET: dict[str, str] = {
    **{key: str(value) for key, value in default_environment().items()},
    "python_version": "3.11",
    "python_full_version": "3.11.0",
    "sys_platform": "linux",
    "platform_system": "Linux",
    "platform_machine": "x86_64",
    "os_name": "posix",
    "implementation_name": "cpython",
    "platform_python_implementation": "CPython",
}
PIN = re.compile(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==(\S+?)(?:\s*;\s*[^\\]+)?\s*(?:\\)?$")


def parse_lock(path: Path) -> dict[str, tuple[Version, int]]:
    """Return {canonical name: (pinned version, number of hashes)} of a ``uv pip compile`` output."""
    pins: dict[str, tuple[Version, int]] = {}
    current: str | None = None
    for raw in path.read_text(encoding="utf-8").splitlines():
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        if line.startswith("--hash=sha256:"):
            assert current is not None, f"{path.name}: a hash before any pin: {raw!r}"
            version, hashes = pins[current]
            pins[current] = (version, hashes + 1)
            continue
        match = PIN.match(line)
        assert match, f"{path.name}: not a name==version pin: {raw!r}"
        current = canonicalize_name(match.group(1))
        assert current not in pins, f"{path.name}: {current} pinned twice"
        pins[current] = (Version(match.group(2)), 0)
    return pins


def direct(group: str) -> list[Requirement]:
    """The direct requirements of ``runtime`` (dependencies + build backend) or ``dev`` (plus every extra)."""
    reqs = [Requirement(r) for r in PYPROJECT["project"]["dependencies"]]
    reqs += [Requirement(r) for r in PYPROJECT["build-system"]["requires"]]
    if group == "dev":
        for extra in PYPROJECT["project"].get("optional-dependencies", {}).values():
            reqs += [Requirement(r) for r in extra]
    # the project's own extras (dev = ["ergosar[plot]", ...]) are listed above already
    return [r for r in reqs if canonicalize_name(r.name) != PROJECT and (r.marker is None or r.marker.evaluate(TARGET))]


@pytest.fixture(scope="module", params=sorted(LOCKS))
def lock(request: pytest.FixtureRequest) -> tuple[str, dict[str, tuple[Version, int]]]:
    path = LOCKS[request.param]
    assert path.is_file(), f"{path} missing: run make lock"
    return request.param, parse_lock(path)


def test_every_direct_dependency_is_pinned_within_its_range(lock: tuple[str, dict[str, tuple[Version, int]]]) -> None:
    group, pins = lock
    problems = []
    for req in direct(group):
        name = canonicalize_name(req.name)
        if name not in pins:
            problems.append(f"{req} is not in requirements/{group}.txt")
        elif not req.specifier.contains(pins[name][0], prereleases=True):
            problems.append(f"{req}: requirements/{group}.txt pins {pins[name][0]}")
    assert not problems, "pyproject.toml and the lock disagree; run make lock:\n" + "\n".join(problems)


def test_every_pin_has_a_hash(lock: tuple[str, dict[str, tuple[Version, int]]]) -> None:
    group, pins = lock
    unhashed = sorted(name for name, (_, hashes) in pins.items() if hashes == 0)
    assert not unhashed, f"requirements/{group}.txt: pins without --hash (pip --require-hashes refuses): {unhashed}"
    assert PROJECT not in pins, f"requirements/{group}.txt pins the project itself"


def test_the_extras_of_direct_dependencies_are_locked(lock: tuple[str, dict[str, tuple[Version, int]]]) -> None:
    """``psycopg[binary]`` needs ``psycopg-binary`` in the lock too (read from the installed metadata)."""
    group, pins = lock
    missing = []
    for req in direct(group):
        for extra in req.extras:
            for spec in importlib.metadata.requires(req.name) or []:
                sub = Requirement(spec)
                if sub.marker is not None and sub.marker.evaluate({**TARGET, "extra": extra}):
                    if not sub.marker.evaluate({**TARGET, "extra": ""}) and canonicalize_name(sub.name) not in pins:
                        missing.append(f"{req.name}[{extra}] needs {sub.name}")
    assert not missing, f"requirements/{group}.txt lacks: {missing}; run make lock"


def test_the_runtime_lock_is_the_dev_lock_without_the_extras() -> None:
    runtime, dev = parse_lock(LOCKS["runtime"]), parse_lock(LOCKS["dev"])
    differ = {n: (v, dev[n][0] if n in dev else None) for n, (v, _) in runtime.items() if dev.get(n, (None,))[0] != v}
    assert not differ, f"runtime.txt and dev.txt pin different versions (runtime, dev): {differ}; run make lock"
    # the HTTP service and the workers neither plot nor test
    for name in ("matplotlib", "pytest", "schemathesis", "playwright"):
        assert name not in runtime, f"{name} belongs to an extra, not to the image's runtime.txt"


def test_the_venv_matches_the_dev_lock() -> None:
    """What make install put in this venv is what dev.txt pins (a stale venv would test other versions)."""
    dev = parse_lock(LOCKS["dev"])
    stale = {}
    for name, (version, _) in dev.items():
        try:
            installed = Version(importlib.metadata.version(name))
        except importlib.metadata.PackageNotFoundError:
            stale[name] = "not installed"
            continue
        if installed != version:
            stale[name] = f"{installed} installed, {version} locked"
    assert not stale, f"the venv differs from requirements/dev.txt (run make install): {stale}"
