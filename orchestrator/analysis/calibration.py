"""Calibration of the P1 and P2 surrogate roads on the passive rig (SPEC "Road inputs").

A road entry with a ``calibration`` block (KPI and target) gets the G_d(n0) for which the
passive rig reaches the target: the road amplitude scales with √G_d(n0), so the search runs
over an amplitude factor with the batch simulator and the result is stored back in the
road data. Runs are not recalibrated on the fly: scenarios read the stored value.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

from orchestrator.reference.simulator import simulate_batch
from orchestrator.results import write_text
from plant_fmu.errors import InputError
from plant_fmu.roads import ROAD_FILE, load_road, reload_road_data, road_names, road_spec


@dataclass(frozen=True)
class Calibration:
    road: str
    kpi: str
    target: float
    gd_n0_stored: float
    gd_n0: float
    achieved: float

    @property
    def stored_error(self) -> float:
        """Relative miss of the target with the value stored now."""
        return abs(self.gd_n0 / self.gd_n0_stored - 1.0)


def _kpi_at_scale(road, kpi: str, scales: np.ndarray) -> np.ndarray:
    return simulate_batch(road, road_scale=scales)[kpi].to_numpy()


def calibrate(name: str, rtol: float = 1e-7) -> Calibration:
    """G_d(n0) of road ``name`` for which the passive rig meets the calibration target."""
    spec = road_spec(name)
    cal = spec.get("calibration")
    if not cal or spec.get("kind") != "iso8608":
        raise InputError(f"road {name!r} has no calibration block (only ISO 8608 roads are calibrated)")
    kpi, target = cal["kpi"], float(cal["target"])
    road = load_road(name)
    # Bracket the amplitude factor with a coarse batch, then refine by Brent's method.
    grid = np.geomspace(0.1, 10.0, 16)
    values = _kpi_at_scale(road, kpi, grid)
    above = np.flatnonzero(values >= target)
    if above.size == 0 or above[0] == 0:
        raise InputError(f"road {name!r}: target {kpi} = {target} is outside the reach of a factor 0.1–10 on G_d(n0)")
    lo, hi = grid[above[0] - 1], grid[above[0]]
    s = brentq(lambda x: _kpi_at_scale(road, kpi, np.array([x]))[0] - target, lo, hi, rtol=rtol, xtol=1e-12)
    gd = float(spec["gd_n0"]) * s * s
    achieved = float(_kpi_at_scale(road, kpi, np.array([s]))[0])
    return Calibration(name, kpi, target, float(spec["gd_n0"]), gd, achieved)


def calibrate_all() -> list[Calibration]:
    return [calibrate(n) for n in road_names() if road_spec(n).get("calibration")]


def roads_file() -> Path:
    return ROAD_FILE


def write_calibrations(results: list[Calibration], path: Path | None = None) -> Path:
    """Store the calibrated G_d(n0) values (rounded to 6 significant digits) in the road data."""
    path = path or roads_file()
    data = json.loads(path.read_text(encoding="utf-8"))
    for c in results:
        data[c.road]["gd_n0"] = float(f"{c.gd_n0:.6e}")
    try:
        write_text(path, json.dumps(data, indent=2, ensure_ascii=False) + "\n")
    except OSError as exc:
        raise InputError(f"{path}: cannot write the calibrated values ({exc})") from None
    if path == ROAD_FILE:
        reload_road_data()
    return path
