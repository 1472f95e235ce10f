"""Where a sweep's rows live: Parquet parts written as points finish, one consolidated table.

Layout of a sweep folder::

    DIR/parts/part-<ns>-<pid>-<seq>.parquet   rows of the points that finished together
    DIR/results.parquet                        every point of the spec once, in the spec's order
    DIR/sweep.json                             the spec, versions, counts, wall time

Each file is written whole or not at all (:func:`orchestrator.results.atomic_write`), so a
sweep stopped at any moment leaves only complete parts. A point whose id has a row in a part
is done; :func:`consolidate` keeps the newest row per point id (a point re-run with
``--retry-failed`` replaces its failed row), so no row is ever duplicated.
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import pandas as pd

PARTS = "parts"
RESULTS = "results.parquet"
SIDECAR = "sweep.json"

_seq = [0]


def parts_dir(out: Path) -> Path:
    return Path(out) / PARTS


def write_part(out: Path, rows: Sequence[Mapping[str, Any]]) -> Path | None:
    """Write ``rows`` as one new Parquet part (atomically); None for no rows."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from orchestrator.results import atomic_write

    if not rows:
        return None
    _seq[0] += 1
    path = parts_dir(out) / f"part-{time.time_ns():020d}-{os.getpid()}-{_seq[0]:05d}.parquet"
    table = pa.Table.from_pandas(tidy(pd.DataFrame(list(rows))), preserve_index=False)
    return atomic_write(path, lambda p: pq.write_table(table, p))


def tidy(frame: pd.DataFrame) -> pd.DataFrame:
    """Types Parquet keeps unambiguous: ``error`` and ``worker`` as strings (null when ok)."""
    frame = frame.copy()
    for col in ("error", "worker", "settings", "point_id"):
        if col in frame:
            frame[col] = frame[col].astype("string")
    return frame


def read_parts(out: Path) -> pd.DataFrame:
    """Every row of every part, oldest part first (empty frame if none)."""
    files = sorted(parts_dir(out).glob("part-*.parquet"))
    frames = []
    for f in files:
        try:
            frame = pd.read_parquet(f)
        except Exception:  # noqa: BLE001 - a foreign or damaged file is skipped, its points run again
            continue
        if "point_id" not in frame.columns:  # readable, but not a part of ours: skipped like a damaged one
            continue
        frames.append(frame)
    if not frames:
        return pd.DataFrame()
    return pd.concat(frames, ignore_index=True, sort=False)


def done_ids(rows: pd.DataFrame, retry_failed: bool = False) -> set[str]:
    """Point ids already done: with a row (an ok row only, with ``retry_failed``)."""
    if rows.empty:
        return set()
    newest = rows.drop_duplicates("point_id", keep="last")
    if retry_failed and "error" in newest:
        newest = newest[newest["error"].isna()]
    return set(newest["point_id"].astype(str))


def consolidate(out: Path, point_order: Iterable[str], columns: Sequence[str] = ()) -> pd.DataFrame:
    """Write ``DIR/results.parquet`` atomically: the newest row of each point of the spec, in its order."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from orchestrator.results import atomic_write

    order = {pid: i for i, pid in enumerate(point_order)}
    rows = read_parts(out)
    if rows.empty:
        frame = pd.DataFrame(columns=list(columns) or ["point_id"])
    else:
        rows = rows[rows["point_id"].astype(str).isin(order)]
        frame = rows.drop_duplicates("point_id", keep="last").copy()
        frame["index"] = frame["point_id"].astype(str).map(order)
        frame = frame.sort_values("index", kind="stable").reset_index(drop=True)
        first = [c for c in columns if c in frame.columns]
        frame = frame[first + [c for c in frame.columns if c not in first]]
    frame = tidy(frame)
    table = pa.Table.from_pandas(frame, preserve_index=False)
    atomic_write(Path(out) / RESULTS, lambda p: pq.write_table(table, p))
    return frame
