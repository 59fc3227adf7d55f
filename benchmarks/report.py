"""Write one benchmark's tables into its own section of ``docs/benchmarks.md``.

Each benchmark owns the text between ``<!-- BEGIN name -->`` and ``<!-- END name -->``; running it again
replaces that section only, so the file always holds the latest run of every benchmark, each headed by the
command that made it, the date and the machine.

    from report import Section, write_section
    out = Section()
    out.table(["case", "value"], [["a", 1.0]])
    out.target("value at most 2", 1.0 <= 2.0, "1.0")
    write_section("planner", out.body("Targets"), command="make bench-planner")
"""

from __future__ import annotations

import datetime as _dt
import os
import platform
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

DOC = Path(__file__).resolve().parents[1] / "docs" / "benchmarks.md"
HEADER = (
    "# Benchmarks\n\n"
    "Written by the benchmarks themselves (`make bench` runs them all; each section says which command made\n"
    "it). Numbers are from one shared 2-core machine: compare the ratios measured side by side within a\n"
    "section, not absolute times across sections.\n"
)


class Section:
    """The text of one benchmark's section as it runs: its lines (printed as they come) and target verdicts.

    Parameters
    ----------
    inline_targets
        Also print each verdict where it is reached, among the lines (True), or only list them in the
        summary at the top of :meth:`body` (False; still printed to the terminal).
    """

    def __init__(self, *, inline_targets: bool = True) -> None:
        self.lines: list[str] = []
        self.targets: list[str] = []
        self._inline = inline_targets

    def emit(self, line: str = "") -> None:
        """Print ``line`` and keep it for the section."""
        print(line, flush=True)
        self.lines.append(line)

    def target(self, name: str, ok: bool, detail: str) -> None:
        """Record a target's verdict: ``- name: **met** (detail)`` or ``**MISSED**``."""
        line = f"- {name}: **{'met' if ok else 'MISSED'}** ({detail})"
        self.targets.append(line)
        if self._inline:
            self.emit(line)
        else:
            print(line, flush=True)

    def table(self, headers: Sequence[str], rows: Sequence[Sequence[Any]]) -> None:
        """Emit a Markdown table (cells by ``str``) and a blank line after it."""
        self.emit("| " + " | ".join(headers) + " |")
        self.emit("|" + "|".join("---" for _ in headers) + "|")
        for r in rows:
            self.emit("| " + " | ".join(str(c) for c in r) + " |")
        self.emit()

    def publish(
        self,
        name: str,
        title: str,
        *,
        heading: str,
        command: str,
        out: Path | None,
        to_doc: bool,
        doc: Path | None = None,
    ) -> str:
        """Write the section: :meth:`body` under ``heading`` to ``out`` (when given) and, when ``to_doc``, as
        section ``name`` of ``doc`` (default docs/benchmarks.md) under ``title`` (:func:`write_section`);
        returns the body."""
        text = self.body(heading)
        if out is not None:
            out.parent.mkdir(parents=True, exist_ok=True)
            out.write_text(text + "\n")
        if to_doc:
            write_section(name, f"{title}\n\n{text}", command=command, doc=doc)
        return text

    def body(self, heading: str | None = None) -> str:
        """The section's Markdown: ``heading`` and the verdicts first (when there are any), then the lines."""
        summary = f"{heading}\n\n" + "\n".join(self.targets) + "\n\n" if heading and self.targets else ""
        return summary + "\n".join(self.lines)


def machine() -> str:
    """A one-line description of this machine (cores, CPU model, load average)."""
    model = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        load = ", ".join(f"{v:.1f}" for v in os.getloadavg())
    except OSError:
        load = "n/a"
    return f"{os.cpu_count()} cores ({model}), load average {load} at the end"


def write_section(name: str, markdown: str, *, command: str, doc: Path | None = None) -> Path:
    """Replace (or append) the section ``name`` of ``docs/benchmarks.md`` with ``markdown``.

    Parameters
    ----------
    name
        Section key (``planner``, ``geo``, ``service``, ...); letters, digits and dashes.
    markdown
        The section's body: tables and the sentences saying which targets were met and by how much.
    command
        The command that made it (printed above the body).
    doc
        The file to write (default ``docs/benchmarks.md`` of this checkout).
    """
    if not re.fullmatch(r"[a-z0-9-]+", name):
        raise ValueError(f"bad section name {name!r}")
    path = doc or DOC
    text = path.read_text(encoding="utf-8") if path.is_file() else HEADER
    today = _dt.date.today().isoformat()
    body = f"<!-- BEGIN {name} -->\n_`{command}`, {today}, {machine()}_\n\n{markdown.strip()}\n<!-- END {name} -->"
    pattern = re.compile(rf"<!-- BEGIN {re.escape(name)} -->.*?<!-- END {re.escape(name)} -->", re.S)
    if pattern.search(text):
        text = pattern.sub(lambda _m: body, text)
    else:
        text = text.rstrip("\n") + "\n\n" + body + "\n"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text if text.endswith("\n") else text + "\n", encoding="utf-8")
    return path
