"""Golden references: a run's signals against a committed CSV, tick by tick, and the diff plot.

A reference file holds ``time`` and one column per signal, written with ``%.17g`` (every
double round-trips exactly) and atomically (:func:`orchestrator.results.write_csv`).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from orchestrator.checks.spec import Reference

#: Decimal format of reference files: enough digits for every double to read back exactly.
FLOAT_FORMAT = "%.17g"


@dataclass(frozen=True)
class SignalDiff:
    """How one signal of a run differs from its reference.

    Attributes
    ----------
    signal : str
        ``instance.variable``.
    n_bad : int
        Ticks outside the tolerance.
    first : float
        Time of the first of them (s): where the run starts to leave the reference.
    index : int
        The worst tick: the largest ``|run - ref|`` outside the tolerance.
    time : float
        Its time (s).
    run : float
        The run's value there.
    ref : float
        The reference's value there.
    tolerance : float
        ``atol + rtol * |ref|`` there.
    relative : float
        ``|run - ref|`` there over the signal's scale ``max |ref|`` (inf where one side is NaN):
        what ranks the signals, worst first.
    """

    signal: str
    n_bad: int
    first: float
    index: int
    time: float
    run: float
    ref: float
    tolerance: float
    relative: float


def write_reference(path: Path, data: pd.DataFrame, signals: tuple[str, ...] | list[str]) -> Path:
    """Write ``time`` and ``signals`` of ``data`` to the reference CSV ``path``, atomically."""
    from orchestrator.results import write_csv

    path = Path(path)
    mode = path.stat().st_mode & 0o777 if path.is_file() else 0o644  # a file to commit, not a private result
    write_csv(path, data[["time", *signals]], float_format=FLOAT_FORMAT)
    os.chmod(path, mode)
    return path


def read_reference(path: Path) -> pd.DataFrame:
    """The reference CSV ``path`` (doubles read back exactly).

    Raises
    ------
    InputError
        A cell that is not a number, naming the file, its line and column; a row of another
        length than the header, naming its line; a file that is not a CSV table (not UTF-8).
    """
    import warnings

    from plant_fmu.errors import InputError

    try:
        with warnings.catch_warnings():
            # a first row longer than the header would silently become the index (its cells shifted)
            warnings.simplefilter("error", pd.errors.ParserWarning)
            data = pd.read_csv(path, index_col=False)
    except (pd.errors.ParserError, pd.errors.ParserWarning, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        ragged = _ragged_line(Path(path))
        if ragged is not None:
            raise InputError(f"{path}: line {ragged[0]} has {ragged[1]} cells, the header {ragged[2]}") from None
        raise InputError(f"{path}: not a CSV table ({str(exc).strip().splitlines()[0]})") from None
    for col in data.columns:
        if pd.api.types.is_numeric_dtype(data[col]):
            continue
        values = data[col]
        bad = values.notna() & pd.to_numeric(values, errors="coerce").isna()
        if bad.any():
            row = int(np.argmax(bad.to_numpy()))
            raise InputError(f"{path}: line {_line_of_row(Path(path), row)}, column {col!r}: "
                             f"{values.iloc[row]!r} is not a number")
    return data


def _ragged_line(path: Path) -> tuple[int, int, int] | None:
    """(line, cells, cells of the header) of the first row whose length differs from the header's, or None."""
    import csv

    try:
        with open(path, encoding="utf-8", newline="") as f:
            rows = csv.reader(f)
            header = next(rows, None)
            if header is None:
                return None
            for row in rows:
                if row and len(row) != len(header):
                    return rows.line_num, len(row), len(header)
    except (OSError, UnicodeDecodeError, csv.Error):
        return None
    return None


def _line_of_row(path: Path, row: int) -> int:
    """The line number (from 1) of data row ``row`` of a CSV file (after the header; blank lines skipped)."""
    seen = -1
    with open(path, encoding="utf-8", errors="replace") as f:
        for number, line in enumerate(f, start=1):
            if not line.strip():
                continue
            if seen == row:
                return number
            seen += 1
    return row + 2


def check_grids(run: pd.DataFrame, ref: pd.DataFrame, ref_name: str) -> str | None:
    """None if the run and the reference share one time grid, else what differs."""
    n, m = len(run), len(ref)
    t_run, t_ref = run["time"].to_numpy(float), ref["time"].to_numpy(float)

    def span(t: np.ndarray) -> str:
        return f"t = {t[0]:g} .. {t[-1]:g} s" if len(t) else "no rows"

    if n != m:
        return (f"the time grids differ: the reference {ref_name} has {m} ticks ({span(t_ref)}), the run {n} "
                f"({span(t_run)}); a changed stop time or step? If intended, record it again with "
                "--suspension-update-references")
    if n == 0:
        return f"the reference {ref_name} has no rows"
    h = float(t_run[1] - t_run[0]) if n > 1 else 1.0
    off = np.flatnonzero(np.abs(t_run - t_ref) > 1e-6 * h)
    if len(off):
        i = int(off[0])
        return (f"the time grids differ: tick {i} is at t = {t_run[i]:.12g} s in the run but t = {t_ref[i]:.12g} s "
                f"in the reference {ref_name} (a changed step?); if intended, record it again with "
                "--suspension-update-references")
    return None


def compare(run: pd.DataFrame, ref: pd.DataFrame, reference: Reference) -> list[SignalDiff]:
    """Every signal of ``reference`` that differs beyond its tolerance, the worst first.

    A tick differs where ``|run - ref| > atol + rtol * |ref|``, or where one side is NaN and
    the other not. The grids must match (:func:`check_grids`). A signal's worst tick is its
    largest difference outside the tolerance; signals rank by that difference relative to
    their scale ``max |ref|``, so that metres and newtons compare.
    """
    t = run["time"].to_numpy(float)
    diffs = []
    for s in reference.signals:
        a, b = run[s].to_numpy(float), ref[s].to_numpy(float)
        tol = reference.atol[s] + reference.rtol * np.abs(b)
        d = np.abs(a - b)
        bad = ~((d <= tol) | (np.isnan(a) & np.isnan(b)))
        if not bad.any():
            continue
        size = np.where(bad, np.where(np.isnan(d), np.inf, d), -1.0)
        i = int(np.argmax(size))
        finite = np.abs(b[np.isfinite(b)])
        scale = float(finite.max()) if finite.size and finite.max() > 0 else max(reference.atol[s], 1e-300)
        diffs.append(SignalDiff(s, int(bad.sum()), float(t[np.argmax(bad)]), i, float(t[i]), float(a[i]),
                                float(b[i]), float(tol[i]), float(size[i]) / scale))
    return sorted(diffs, key=lambda x: -x.relative)


def format_mismatch(scenario: str, reference: Reference, diffs: list[SignalDiff], n_ticks: int,
                    plot: Path | None) -> str:
    """The failure message: the worst signal with its time and both values, then every signal that differs."""
    worst = diffs[0]
    lines = [f"{scenario}: differs from the reference {reference.file.name} in {len(diffs)} of "
             f"{len(reference.signals)} signal(s) (rtol {reference.rtol:g}, atol {_atol_text(reference)})",
             f"worst: {worst.signal} at t = {worst.time:.6g} s: run {worst.run:.12g}, reference {worst.ref:.12g} "
             f"(difference {worst.run - worst.ref:.6g}, {worst.relative:.2%} of the signal's peak; tolerance "
             f"{worst.tolerance:.3g})"]
    for d in diffs:
        lines.append(f"  {d.signal}: {d.n_bad} of {n_ticks} ticks outside the tolerance from t = {d.first:.6g} s; "
                     f"largest at t = {d.time:.6g} s: run {d.run:.12g}, reference {d.ref:.12g}")
    if plot is not None:
        lines.append(f"diff plot: {plot}")
    lines.append("if the change is intended, record the reference again: pytest --suspension-update-references")
    return "\n".join(lines)


def _atol_text(reference: Reference) -> str:
    values = set(reference.atol.values())
    if len(values) == 1:
        return f"{values.pop():g}"
    return ", ".join(f"{k} {v:g}" for k, v in reference.atol.items())


def signal_units(fmus: Mapping[str, Any], signals: Sequence[str]) -> dict[str, str]:
    """``instance.variable`` → unit, read from the model descriptions of the run's FMUs.

    ``fmus`` is instance → FMU file (or the sidecar's ``{"file": ...}``); a signal whose FMU
    cannot be read or whose variable has no unit is left out.
    """
    from orchestrator.cosim.fmu_lookup import model_description

    out: dict[str, str] = {}
    cache: dict[str, dict[str, str]] = {}
    for s in signals:
        inst, _, var = s.partition(".")
        entry = fmus.get(inst)
        file = entry.get("file") if isinstance(entry, Mapping) else entry
        if not file:
            continue
        if str(file) not in cache:
            try:
                md = model_description(file)
                cache[str(file)] = {v.name: v.unit or "" for v in md.modelVariables}
            except Exception:  # noqa: BLE001 - no units is only a less helpful label
                cache[str(file)] = {}
        if cache[str(file)].get(var):
            out[s] = cache[str(file)][var]
    return out


def diff_figure(run: pd.DataFrame, ref: pd.DataFrame, reference: Reference, diffs: list[SignalDiff], title: str,
                units: Mapping[str, str] | None = None):
    """The diff plot as a matplotlib figure (see :func:`plot_diff`)."""
    from orchestrator.report.figures import bound_mark_handle, mark_broken, pyplot

    plt = pyplot()
    units = dict(units or {})
    signals = reference.signals
    t = run["time"].to_numpy(float)
    worst = {d.signal: d for d in diffs}
    fig, axes = plt.subplots(2 * len(signals), 1, figsize=(10, 2.4 * 2 * len(signals) + 1.0), sharex=True,
                             squeeze=False)
    for k, s in enumerate(signals):
        a, b = run[s].to_numpy(float), ref[s].to_numpy(float)
        tol = reference.atol[s] + reference.rtol * np.abs(b)
        u = f" [{units[s]}]" if units.get(s) else " [unit unknown]"
        top, bottom = axes[2 * k, 0], axes[2 * k + 1, 0]
        top.plot(t, b, color="0.55", lw=2.2, label="reference")
        top.plot(t, a, color="C0", lw=1.0, label="run")
        top.set_ylabel(f"{s}{u}", fontsize=8)
        # the difference in units of the tolerance: the band is ±1 whatever the signal's scale
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(tol > 0, (a - b) / tol, np.sign(a - b) * np.inf)
        both_nan = np.isnan(a) & np.isnan(b)
        ratio = np.where(both_nan, 0.0, ratio)
        shown = np.clip(np.nan_to_num(ratio, nan=0.0, posinf=1e6, neginf=-1e6), -1e6, 1e6)
        bottom.axhspan(-1.0, 1.0, color="C2", alpha=0.3, lw=0, label="tolerance: |run − ref| ≤ atol + rtol·|ref|")
        bottom.axhline(1.0, color="C2", lw=0.8)
        bottom.axhline(-1.0, color="C2", lw=0.8)
        bottom.plot(t, shown, color="C3", lw=1.0, label="(run − reference) / tolerance")
        bottom.set_yscale("symlog", linthresh=1.0)
        bottom.set_ylabel(f"difference of {s}\n[tolerances]", fontsize=8)
        atol_u = f" {units[s]}" if units.get(s) else ""
        bottom.set_title(f"tolerance: atol {reference.atol[s]:g}{atol_u} + rtol {reference.rtol:g} × |reference|",
                         fontsize=7.5, loc="left", color="0.3")
        if s in worst:
            w = worst[s]
            i = int(np.argmin(np.abs(t - w.time)))
            mark_broken(top, t[i], a[i] if np.isfinite(a[i]) else 0.0)
            mark_broken(bottom, t[i], shown[i])
            for ax in (top, bottom):
                ax.axvline(w.time, color="k", ls=":", lw=0.8)
        for ax in (top, bottom):
            handles, labels = ax.get_legend_handles_labels()
            if s in worst:
                handles.append(bound_mark_handle("", size=8))
                labels.append(f"✗ worst tick outside the tolerance ({worst[s].n_bad} of {len(t)} outside)")
            ax.legend(handles, labels, loc="best", fontsize=7)
            ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def plot_diff(run: pd.DataFrame, ref: pd.DataFrame, reference: Reference, diffs: list[SignalDiff], path: Path,
              title: str, units: Mapping[str, str] | None = None) -> Path:
    """PNG of each signal: the run over the reference (in the signal's unit, from ``units``), and
    below it the difference in units of the tolerance (so the tolerance band is ±1, visible at any
    scale; symmetric-log axis). Every signal outside its tolerance has the broken-bound mark at
    its worst tick, in both panels."""
    from orchestrator.report.figures import save_figure

    return save_figure(diff_figure(run, ref, reference, diffs, title, units), path)
