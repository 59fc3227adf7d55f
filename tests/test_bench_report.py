"""The benchmarks' section writer (benchmarks/report.py): verdict lines, tables and the section's body."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from report import Section, write_section


def test_section_collects_lines_targets_and_tables(capsys: pytest.CaptureFixture[str]) -> None:
    out = Section()
    out.emit("intro")
    out.table(["case", "wall s"], [["a", 1.5], ["b", 2]])
    out.target("wall at most 2 s", False, "2.5 s")
    assert out.lines == [
        "intro",
        "| case | wall s |",
        "|---|---|",
        "| a | 1.5 |",
        "| b | 2 |",
        "",
        "- wall at most 2 s: **MISSED** (2.5 s)",
    ]
    assert out.targets == ["- wall at most 2 s: **MISSED** (2.5 s)"]
    assert out.body("## Targets").startswith("## Targets\n\n- wall at most 2 s: **MISSED** (2.5 s)\n\nintro\n")
    assert "- wall at most 2 s" in capsys.readouterr().out


def test_summary_only_targets_and_no_heading_without_targets() -> None:
    out = Section(inline_targets=False)
    assert out.body("## Targets") == ""
    out.emit("row")
    out.target("met one", True, "ok")
    assert out.lines == ["row"]
    assert out.body("## Targets") == "## Targets\n\n- met one: **met** (ok)\n\nrow"


def test_write_section_replaces_only_its_own_section(tmp_path: Path) -> None:
    doc = tmp_path / "benchmarks.md"
    write_section("alpha", "first", command="cmd a", doc=doc)
    write_section("beta", "other", command="cmd b", doc=doc)
    write_section("alpha", "second", command="cmd a", doc=doc)
    text = doc.read_text()
    assert "second" in text and "first" not in text and "other" in text
    assert text.index("BEGIN alpha") < text.index("BEGIN beta")


def test_publish_writes_the_out_file_and_the_doc_section_only_when_asked(tmp_path: Path) -> None:
    out, doc = tmp_path / "out" / "section.md", tmp_path / "benchmarks.md"
    section = Section()
    section.emit("row")
    section.target("fast", True, "1 s")
    text = section.publish(
        "demo", "## Demo", heading="### Targets", command="make demo", out=out, to_doc=False, doc=doc
    )
    assert out.read_text() == text + "\n" and text.startswith("### Targets\n\n- fast: **met** (1 s)")
    assert not doc.exists()
    section.publish("demo", "## Demo", heading="### Targets", command="make demo", out=None, to_doc=True, doc=doc)
    written = doc.read_text()
    assert "<!-- BEGIN demo -->" in written and "`make demo`" in written and "## Demo\n\n### Targets" in written
