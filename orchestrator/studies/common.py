"""What the study reports share: Markdown tables, signed percentages, the bounds a run keeps on a random road.

"Keeps every bound" on the random roads follows SPEC: ‖F_dyn‖_rms ≤ F_stat/3 (the plant's own
F_stat), max|x_cw| ≤ 5 cm, ‖F‖_rms ≤ 800 N, max|F| ≤ 4 kN, and, for min F_dyn > -F_stat, no more
lift-off than the passive rig on the same road (the Gaussian roads lift the tire even there).
:func:`write_study_report` writes the report of a spec's study (:mod:`orchestrator.sweep.registry`)
from the rows that ran.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from orchestrator.results import write_text
from orchestrator.sweep import registry


def md_table(frame: pd.DataFrame) -> str:
    """``frame`` as a Markdown table (floats to 4 significant digits, NaN empty)."""

    def cell(v: Any) -> str:
        if isinstance(v, float):
            return "" if math.isnan(v) else f"{v:.4g}"
        return str(v).replace("|", "\\|")

    lines = ["| " + " | ".join(map(cell, frame.columns)) + " |", "|" + "---|" * len(frame.columns)]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in frame.itertuples(index=False)]
    return "\n".join(lines)


def pct(x: float, digits: int = 1) -> str:
    """``x`` (a fraction) as a signed percentage, ``n/a`` when not finite."""
    return "n/a" if not np.isfinite(x) else f"{100 * x:+.{digits}f} %"


def keeps_bounds(rows: pd.DataFrame, keys: list[str], controller: str = "controller") -> pd.Series:
    """Per row: every bound kept (:func:`orchestrator.analysis.kpis.kept_bounds` with the row's own F_stat),
    min F_dyn read as no more lift-off than passive on the same road (``keys``), and no error."""
    from orchestrator.analysis.kpis import F_STAT_DEFAULT, kept_bounds

    passive = rows[rows[controller] == "passive"].set_index(keys)["lift_off_share"]
    ref = pd.Series(rows.set_index(keys).index.map(passive), index=rows.index)
    f_stat = rows["F_stat"] if "F_stat" in rows else F_STAT_DEFAULT
    kept = kept_bounds(rows, f_stat, ref)
    ok = np.logical_and.reduce([np.asarray(v, dtype=bool) for v in kept.values()])
    return pd.Series(ok, index=rows.index) & rows["error"].isna()


def write_study_report(spec, rows: pd.DataFrame, out: Path, sidecar: Mapping[str, Any] | None = None
                       ) -> dict[str, Path]:
    """The report of ``spec.study`` from the sweep's rows into ``out``; returns the files (key ``report``)."""
    import json

    from plant_fmu.errors import InputError

    if spec.study not in registry.study_names():
        raise InputError(f"{spec.source}: no report for study {spec.study!r}; known: "
                         f"{', '.join(registry.study_names())}")
    failed = rows[rows["error"].notna()] if "error" in rows else rows.iloc[:0]
    if len(failed) == len(rows):
        first = str(failed["error"].iloc[0]) if len(failed) else "the sweep has no rows"
        raise InputError(f"{spec.source}: no report: none of the {len(rows)} points ran without error (the first: "
                         f"{first}); the rows and their errors are in {Path(out) / 'results.parquet'}")
    if len(failed):  # the study reads the points that ran; the failed ones are named in the report
        rows = rows[rows["error"].isna()]
    if sidecar is None:
        try:
            sidecar = json.loads((Path(out) / "sweep.json").read_text(encoding="utf-8"))
        except (OSError, ValueError):
            sidecar = {}
    wall = sidecar.get("wall_time_total_s")
    files = registry.study(spec.study).report(spec, rows, Path(out), wall)
    if len(failed):
        lines = [f"- point {r.point_id} ({r.settings}): {r.error}" for r in failed.itertuples()]
        text = files["report"].read_text(encoding="utf-8")
        files["report"] = write_text(files["report"], text + f"\n## {len(failed)} point(s) failed and are left out\n\n"
                                     + "\n".join(lines) + "\n")
    return files
