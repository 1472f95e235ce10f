"""One set of timings: every "about N s/min" of the README, the docs and the help is a row of the
measured table in docs/speed.md, and the help takes its numbers from orchestrator/cli/timings.py,
which says what the table says."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import pytest

from orchestrator.cli import build_parser
from orchestrator.cli.timings import TIMINGS, said

ROOT = Path(__file__).resolve().parents[1]
#: A stated duration: "about 15 s", "about 7 min", "about 1.5 minutes", "about a minute".
ABOUT = re.compile(r"\babout (\d[\d.,]*|an?|one|half an?) ?(s|seconds?|ms|min|minutes?|h|hours?)\b")


def _table() -> dict[str, tuple[str, str]]:
    """Row -> (measured, said as) of the timings table of docs/speed.md."""
    text = (ROOT / "docs" / "speed.md").read_text(encoding="utf-8")
    body = text.split("<!-- timings -->", 1)[1]
    rows = {}
    lines = [x for x in body.strip().splitlines()]
    for line in lines[2:]:  # after the header and its rule
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip("|").split("|")]
        rows[cells[0].strip("`")] = (cells[2], cells[3])
    return rows


def _help_texts() -> str:
    """Every help and description text of ``suspension`` and of each of its commands."""
    parser = build_parser()
    texts = [parser.format_help()]
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            texts += [p.format_help() for p in action.choices.values()]
            texts += [a.help or "" for a in action._choices_actions]
    return "\n".join(texts)


def _pages() -> list[Path]:
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def test_the_table_and_the_code_say_the_same_and_each_row_rounds_its_measurement():
    table = _table()
    assert set(table) == set(TIMINGS)
    for row, (measured, said_as) in table.items():
        assert said_as == TIMINGS[row], row
        number, unit = measured.split()
        seconds = float(number) * (60 if unit == "min" else 1)
        assert said(seconds) == said_as, (row, measured)


@pytest.mark.parametrize("source", ["help", *[str(p.relative_to(ROOT)) for p in _pages()]])
def test_every_stated_duration_is_an_entry_of_the_table(source):
    text = _help_texts() if source == "help" else (ROOT / source).read_text(encoding="utf-8")
    entries = set(TIMINGS.values())
    stated = [m.group(0) for m in ABOUT.finditer(re.sub(r"\s+", " ", text))]
    assert [s for s in stated if s not in entries] == []


def test_the_help_states_the_reports_timings_from_the_table_and_no_markup():
    text = re.sub(r"\s+", " ", _help_texts())
    assert f"bump: {TIMINGS['report']}; --roads all: {TIMINGS['report-all']}" in text
    assert "``" not in text  # no reStructuredText in what a user reads


@pytest.mark.parametrize(("seconds", "text"), [(2.4, "about 2 s"), (13.6, "about 15 s"), (36.9, "about 35 s"),
                                               (150, "about 3 min"), (436, "about 7 min"), (780, "about 13 min")])
def test_said_rounds_as_the_table_says(seconds, text):
    assert said(seconds) == text


def test_the_bench_measures_a_row_and_prints_it_as_the_table_has_it(tmp_path):
    import shutil
    import subprocess
    import sys

    if shutil.which("cc") is None:
        pytest.skip("no C compiler")
    proc = subprocess.run([sys.executable, str(ROOT / "bench" / "bench_timings.py"), "cloop-compile"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    row = next(line for line in proc.stdout.splitlines() if line.startswith("| `cloop-compile`"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    number, unit = cells[2].split()
    assert unit == "s" and 0 < float(number) < 600
    assert cells[3] == said(float(number))
    assert cells[1] == _table_whats()["cloop-compile"]  # the bench's row is the table's row


def _table_whats() -> dict[str, str]:
    text = (ROOT / "docs" / "speed.md").read_text(encoding="utf-8").split("<!-- timings -->", 1)[1]
    lines = [x for x in text.strip().splitlines()]
    out = {}
    for line in lines[2:]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip("|").split("|")]
        out[cells[0].strip("`")] = cells[1]
    return out
