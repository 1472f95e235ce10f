"""What a result records of a run: the signals its ``--record`` patterns select and every how many ticks
(``--every``), checked before the run (used by :class:`orchestrator.results.ResultWriter`, the CLI and
the reference simulator's writer)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from plant_fmu.errors import InputError


def select_columns(columns: Sequence[str], patterns: Sequence[str] | str | None, where: str = "--record"
                   ) -> list[str]:
    """The ``columns`` (``instance.variable``) that the glob ``patterns`` match, in the columns' order.

    ``patterns``: shell-style globs (``plant.*``, ``controller.u_v``, ``*.F_dyn*``; case-sensitive),
    a list or one comma-separated text; None or empty: every column. ``time`` is not among the
    columns: a result always has it. A pattern that matches no column is refused, naming it and
    the columns it could have meant.
    """
    import difflib
    import fnmatch

    if patterns is None:
        return list(columns)
    if isinstance(patterns, str):
        patterns = patterns.split(",")
    pats = [p.strip() for p in patterns if p.strip()]
    if not pats:
        raise InputError(f"{where}: give glob patterns over instance.variable, e.g. 'plant.*,controller.u_v'")
    pats = [p for p in pats if p != "time"]  # always written
    hit = set()
    for pat in pats:
        found = [c for c in columns if fnmatch.fnmatchcase(c, pat)]
        if not found:
            close = difflib.get_close_matches(pat, list(columns), n=3, cutoff=0.5)
            hint = f"; did you mean {', '.join(close)}?" if close else ""
            raise InputError(f"{where} {pat!r}: matches no recorded signal{hint} (the signals: "
                             f"{', '.join(list(columns)[:6])}{', ...' if len(columns) > 6 else ''})")
        hit.update(found)
    return [c for c in columns if c in hit]


def check_every(every: int, where: str = "--every") -> int:
    """``every`` (record every N-th tick) as a whole number of at least 1."""
    if isinstance(every, bool) or not isinstance(every, (int, np.integer)) or every < 1:
        raise InputError(f"{where} {every!r}: needs a whole number of ticks, at least 1 (1: every tick)")
    return int(every)


__all__ = ["check_every", "select_columns"]
