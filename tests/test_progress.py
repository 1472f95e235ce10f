"""The sweep progress: one redraw per finished point with its counts; lines where a bar cannot show."""

from __future__ import annotations

import io
import re

import pytest

pytest.importorskip("tqdm")


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def _draws(text: str) -> list[str]:
    """The bar's renderings: tqdm starts each with a carriage return."""
    return [d for d in text.split("\r") if d.strip()]


def test_the_bar_draws_each_point_once_with_its_counts(monkeypatch):
    from orchestrator.sweep import runner

    monkeypatch.setattr(runner, "terminal_columns", lambda stream: 100)
    term = _Terminal()
    bar = runner.Progress(total=5, done_before=1, stream=term)
    outcomes = [True, False, True, True]
    for ok in outcomes:
        bar.update(ok)
    bar.close()
    draws = _draws(term.getvalue())
    assert len(draws) == 1 + len(outcomes) + 1  # the start, one per point, and tqdm's close repeats the last
    assert draws[-1].split("|")[2].split()[0] == "5/5" and draws[-1].rstrip().endswith("failed 1, left 0]")
    draws = draws[:-1]
    failed = 0
    for k, draw in enumerate(draws):
        done = 1 + k
        failed += 0 if k == 0 else (not outcomes[k - 1])
        assert re.search(rf"\b{done}/5\b", draw), draw
        assert f"failed {failed}, left {5 - done}" in draw, draw


@pytest.mark.parametrize("columns", [0])
def test_a_terminal_without_width_gets_lines(monkeypatch, columns):
    from orchestrator.sweep import runner

    monkeypatch.setattr(runner, "terminal_columns", lambda stream: columns)
    term = _Terminal()
    bar = runner.Progress(total=3, done_before=0, stream=term)
    for _ in range(3):
        bar.update(True)
    bar.close()
    lines = term.getvalue().splitlines()
    assert lines[0] == "  sweep: 0/3 runs done, 0 failed, 3 left"
    assert lines[-1] == "  sweep: 3/3 runs done, 0 failed, 0 left"  # the last one always, whatever the interval
    assert "\r" not in term.getvalue()


def test_terminal_columns_reads_the_terminal_or_COLUMNS(monkeypatch):
    from orchestrator.sweep.runner import terminal_columns

    monkeypatch.setenv("COLUMNS", "0")
    assert terminal_columns(io.StringIO()) == 0  # no terminal behind it: $COLUMNS says
    monkeypatch.delenv("COLUMNS")
    assert terminal_columns(io.StringIO()) == 80
