"""How long the long commands take, as the help says it: one place, the ``said as`` column of the
timings table in docs/speed.md (measured by ``bench/bench_timings.py``; ``tests/test_timings.py``
holds the README, the docs and the help to it)."""

from __future__ import annotations

import math

#: Row of the timings table -> how the help and the documentation say it.
TIMINGS: dict[str, str] = {
    "report": "about 15 s",
    "report-all": "about 35 s",
    "convergence": "about 45 s",
    "design": "about 7 min",
    "tune-estimator": "about 4 min",
    "simulator-compile": "about 90 s",
    "cloop-compile": "about 1 s",
    "container-compile": "about 9 s",
    "suite": "about 16 min",
    "study-operating-map": "about 4 min",
    "study-passive-front": "about 12 min",
    "sweep-ordering": "about 3 min",
}


def said(seconds: float) -> str:
    """A measured wall time as the help says it: whole seconds below 10 s, 5 s steps below 2 min,
    whole minutes above."""
    if seconds < 10:
        return f"about {max(1, math.floor(seconds + 0.5))} s"
    if seconds < 120:
        return f"about {5 * math.floor(seconds / 5 + 0.5)} s"
    return f"about {math.floor(seconds / 60 + 0.5)} min"
