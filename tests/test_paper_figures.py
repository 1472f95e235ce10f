"""Figures of Section V: the Bode data behind Fig. 2, the spider radii of Fig. 13, and every plot draws."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pandas as pd
import pytest
from matplotlib import image

from orchestrator.analysis.kpis import F_STAT_DEFAULT
from orchestrator.report import paper_figures as pf
from plant_fmu.linear import linear_matrices, natural_frequencies
from plant_fmu.parameters import QuarterCarParameters

INK = 0.02  # a drawn figure covers far more than this; a blank one covers nothing


def _run(phase: float, adaptive: bool, n: int = 400) -> pd.DataFrame:
    t = np.linspace(0.0, 3.0, n)
    s = np.sin(2 * np.pi * 1.5 * t + phase)
    df = pd.DataFrame({"time": t, "xdd_c": 3.0 * s, "F_dyn": -900.0 * s, "x_cw": 0.03 * np.cos(2 * np.pi * t),
                       "F": 400.0 * s * adaptive})
    if adaptive:
        df["q_fdyn"] = 0.5 + 0.5 * np.sin(t + phase)
        df["q_susp"] = 0.5 + 0.5 * np.cos(t + phase)
    return df


def _gains() -> pd.DataFrame:
    symbols = ["‖ẍ_c,comf‖_rms", "max|ẍ_c|", "‖F_dyn‖_rms", "min F_dyn", "min x_cw"]
    values = {"passive": [0.0] * 5, "adaptive": [0.35, 0.2, -0.1, np.nan, -0.9], "lqr": [0.2, 0.1, 0.05, -0.3, 0.1]}
    return pd.DataFrame([{"run": run, "kpi": f"k{i}", "symbol": sym, "gain": g}
                         for run, gs in values.items() for i, (sym, g) in enumerate(zip(symbols, gs))])


# --- count_ink ---------------------------------------------------------------------------------

def test_count_ink_is_zero_for_a_blank_image_and_counts_pixels(tmp_path):
    white = np.ones((100, 100, 3))
    image.imsave(tmp_path / "blank.png", white)
    assert pf.count_ink(tmp_path / "blank.png") == 0.0
    white[10:20, 30:40] = 0.0
    image.imsave(tmp_path / "square.png", white)
    assert pf.count_ink(tmp_path / "square.png") == pytest.approx(0.01)


# --- Fig. 2(b): comfort filter -----------------------------------------------------------------

def test_comfort_filter_peaks_in_the_comfort_band():
    f = np.logspace(-1, 2, 2000)
    mag = np.abs(pf.comfort_filter_response(f))
    assert 4.0 < f[np.argmax(mag)] < 8.0
    assert mag.max() == pytest.approx(1.0, abs=0.1)  # unity-ish gain at the peak
    assert mag[0] < 0.3 * mag.max() and mag[-1] < 0.3 * mag.max()  # band-pass: -10 dB at 0.1 and 100 Hz


def test_discrete_comfort_filter_within_one_percent_from_half_to_fifty_hertz():
    f = np.logspace(np.log10(0.5), np.log10(50.0), 500)
    ratio = np.abs(pf.comfort_filter_response(f, dt=1e-3)) / np.abs(pf.comfort_filter_response(f))
    assert np.max(np.abs(ratio - 1.0)) < 0.01


# --- Fig. 2(a): damping-isolation conflict -----------------------------------------------------

DAMPINGS = (365.0, 600.0, 900.0, 1500.0, 3000.0)


def _magnitudes(f_hz: float, plant: QuarterCarParameters | None = None) -> np.ndarray:
    return np.array([abs(pf.chassis_acceleration_response(f_hz, d, plant)[0]) for d in DAMPINGS])


def test_more_damping_lowers_the_chassis_resonance_but_worsens_isolation():
    f_c, _ = natural_frequencies(QuarterCarParameters())
    assert f_c == pytest.approx(1.50, abs=0.01)
    assert np.all(np.diff(_magnitudes(f_c)) < 0)  # resonance: damping helps
    assert np.all(np.diff(_magnitudes(6.0)) > 0)  # 4-8 Hz: damping hurts


def test_invariant_point_at_the_wheel_frequency_without_tire_damping():
    # SPEC: at f_w = √(c_w/m_w)/2π with d_w = 0, |ẍ_c / x_g| = c_w/m_c whatever the damper.
    plant = replace(QuarterCarParameters(), d_w=0.0)
    _, f_w = natural_frequencies(plant)
    per_displacement = _magnitudes(f_w, plant) * 2 * np.pi * f_w  # |ẍ_c/ẋ_g| · ω = |ẍ_c/x_g|
    np.testing.assert_allclose(per_displacement, plant.c_w / plant.m_c, rtol=1e-9)
    assert np.ptp(_magnitudes(1.1 * f_w, plant)) > 1.0  # elsewhere the damper matters


def test_chassis_acceleration_response_matches_a_direct_solve():
    A, B, C, D = (np.asarray(m) for m in linear_matrices(QuarterCarParameters(), 900.0))
    w = 2 * np.pi * 3.0
    direct = C[0] @ np.linalg.solve(1j * w * np.eye(4) - A, B[:, 1]) + D[0, 1]
    assert pf.chassis_acceleration_response([1.0, 3.0], 900.0)[1] == pytest.approx(direct, rel=1e-12)


# --- Fig. 13: spider radii ---------------------------------------------------------------------

def test_spider_radii_clip_at_the_floor_and_keep_the_order():
    radii = pf.spider_radii(_gains(), floor=-0.40)
    assert list(radii.index) == ["passive", "adaptive", "lqr"]
    assert list(radii.columns) == list(dict.fromkeys(_gains()["symbol"]))
    np.testing.assert_allclose(radii.loc["adaptive"], [0.35, 0.2, -0.1, -0.40, -0.40])  # NaN and -90 % -> floor
    np.testing.assert_allclose(radii.loc["lqr"], [0.2, 0.1, 0.05, -0.3, 0.1])  # above the floor: unchanged
    assert radii.to_numpy().min() >= -0.40


# --- every figure draws ------------------------------------------------------------------------

def test_every_figure_writes_a_non_blank_png(tmp_path):
    runs = {"passive": _run(0.0, adaptive=False), "adaptive": _run(0.7, adaptive=True)}
    written = [
        pf.plot_bump_signals(runs, tmp_path / "a" / "bump.png", F_stat=F_STAT_DEFAULT),
        pf.plot_spider(_gains(), tmp_path / "b" / "spider.png"),
        pf.plot_comfort_filter_bode(tmp_path / "c" / "bode.png"),
        pf.plot_damping_conflict(tmp_path / "d" / "conflict.png"),
    ]
    for path in written:
        assert path.is_file() and path.suffix == ".png"
        assert pf.count_ink(path) > INK, path.name


def test_bump_plot_without_any_adaptive_run_drops_the_q_panels(tmp_path):
    path = pf.plot_bump_signals({"passive": _run(0.0, adaptive=False)}, tmp_path / "bump.png", F_stat=1160.5)
    with_q = pf.plot_bump_signals({"adaptive": _run(0.0, adaptive=True)}, tmp_path / "bump_q.png", F_stat=1160.5)
    assert image.imread(path).shape[0] < image.imread(with_q).shape[0]  # four panels instead of six
