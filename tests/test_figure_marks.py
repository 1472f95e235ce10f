"""Every figure marks what breaks a bound, read back from the figure's own artists.

Each test builds a small input whose bound-breaking entries are known by construction (a
number beside its bound, e.g. 400 N against F_stat/3 = 386.8 N), draws the figure and
checks, on the matplotlib artists (the broken-bound marks, their positions, the legends,
the axis labels), that every such entry carries the mark and no other entry does; and
that every axis says its unit.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from matplotlib.lines import Line2D

from orchestrator.analysis.kpis import F_STAT_DEFAULT, KPI_NAMES, kpi_table
from orchestrator.report.figures import BOUND_MARK_GID, BOUND_MARK_TEXT

LIMIT = F_STAT_DEFAULT / 3  # 386.8 N


# --- reading a figure back ---------------------------------------------------------------------

def _marks(ax) -> np.ndarray:
    """Data points of every broken-bound mark on ``ax`` (n × 2)."""
    pts = [a.get_xydata() for a in ax.get_children() if isinstance(a, Line2D) and a.get_gid() == BOUND_MARK_GID]
    return np.vstack(pts) if pts else np.empty((0, 2))


def _has_mark(ax, x: float, y: float, tol: tuple[float, float] = (1e-6, 1e-6)) -> bool:
    m = _marks(ax)
    return bool(np.any((np.abs(m[:, 0] - x) <= tol[0]) & (np.abs(m[:, 1] - y) <= tol[1])))


def _legend_texts(fig) -> str:
    legends = list(fig.legends) + [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    return "\n".join(t.get_text() for leg in legends for t in leg.get_texts())


def _assert_units(fig, categorical: tuple[str, ...] = ()) -> None:
    """Every labelled axis (colour bars included) names its unit in brackets; ``categorical``: labels of
    axes of categories (a road class), which have none."""
    for ax in fig.axes:
        if ax.name == "polar":
            continue
        for label in (ax.get_xlabel(), ax.get_ylabel()):
            if label and label not in categorical:
                assert "[" in label and "]" in label, f"axis label without a unit: {label!r}"


def _close(fig) -> None:
    import matplotlib.pyplot as plt

    plt.close(fig)


def _kpis(**over: float) -> dict[str, float]:
    """KPIs of a run that keeps every bound, with ``over`` changed."""
    ok = {"xdd_c_comf_rms": 1.0, "xdd_c_max_abs": 5.0, "F_dyn_rms": 300.0, "F_dyn_min": -800.0, "x_cw_std": 0.008,
          "x_cw_min": -0.03, "x_cw_max_abs": 0.03, "F_rms": 100.0, "F_max_abs": 500.0, "P_plus_rms": 10.0}
    assert set(ok) == set(KPI_NAMES)
    return {**ok, **over}


# --- Fig. 13: spider charts --------------------------------------------------------------------

def _spider_table() -> tuple[pd.DataFrame, dict[str, set[str]]]:
    runs = {"passive": _kpis(),
            "wheel-load breaker": _kpis(F_dyn_rms=400.0, xdd_c_comf_rms=0.7),  # looks best, breaks F_dyn_rms
            "deflection breaker": _kpis(x_cw_max_abs=0.06, x_cw_std=0.02, x_cw_min=-0.06),
            "user FMU 7": _kpis(xdd_c_comf_rms=0.9),  # a name no code knows in advance; keeps every bound
            "actuator breaker": _kpis(F_rms=900.0)}  # a bound without a spider axis
    broken = {"passive": set(), "wheel-load breaker": {"F_dyn_rms"}, "deflection breaker": {"x_cw_max_abs", "x_cw_std"},
              "user FMU 7": set(), "actuator breaker": {"F_rms"}}
    return kpi_table(runs), broken


def test_spider_marks_every_broken_bound_on_its_axis_and_in_the_legend():
    from orchestrator.report.paper_figures import SPIDER_RANGE, spider_figure
    from orchestrator.report.section5 import SPIDER_KPIS

    table, broken = _spider_table()
    fig = spider_figure(table, kpis=SPIDER_KPIS)
    ax = fig.axes[0]
    theta = dict(zip([t.get_text() for t in ax.get_xticklabels()], ax.get_xticks()))
    symbol = dict(zip(table["kpi"], table["symbol"]))
    floor, top = SPIDER_RANGE
    expected = 0
    for run, kpis in broken.items():
        for kpi in kpis & set(SPIDER_KPIS):
            g = float(table[(table.run == run) & (table.kpi == kpi)]["gain"].iloc[0])
            assert _has_mark(ax, theta[symbol[kpi]], float(np.clip(g, floor, top))), (run, kpi)
            expected += 1
    assert len(_marks(ax)) == expected  # nothing else is marked
    legend = _legend_texts(fig)
    assert BOUND_MARK_TEXT in legend
    for run, kpis in broken.items():
        line = next(t for t in legend.splitlines() if t.startswith(run) or (run == "passive" and "passive" in t))
        assert ("✗" in line) == bool(kpis), line
        for kpi in kpis:
            assert symbol[kpi] in line
    _close(fig)


def test_spider_charts_share_one_scale_and_their_ring_labels_sit_above_the_polygons():
    from orchestrator.report.paper_figures import SPIDER_RANGE, spider_figure

    table, _ = _spider_table()
    big = table.assign(gain=table["gain"] * 3)  # another road with larger gains
    limits = []
    for t in (table, big):
        fig = spider_figure(t)
        ax = fig.axes[0]
        limits.append(ax.get_ylim())
        ticks = [x for x in ax.texts if x.get_gid() == "spider-tick"]
        assert len(ticks) >= 5
        polygons = [a.get_zorder() for a in ax.patches + ax.lines if a.get_gid() != BOUND_MARK_GID]
        for x in ticks:
            assert x.get_zorder() > max(polygons)  # drawn over every polygon and line
            assert x.get_bbox_patch() is not None  # on its own background
        _close(fig)
    assert limits[0] == limits[1] == pytest.approx(SPIDER_RANGE)


# --- Fig. 12 and compare's time series -------------------------------------------------------

def _series(x_peak: float = 0.03, f_min: float = -900.0, n: int = 600) -> pd.DataFrame:
    t = np.linspace(0.0, 3.0, n)
    bump = np.exp(-(((t - 1.0) / 0.05) ** 2))
    return pd.DataFrame({"time": t, "x_g": 0.02 * bump, "xdd_c": 3.0 * np.gradient(bump),
                         "F_dyn": f_min * bump, "x_cw": x_peak * bump, "F": 100.0 * bump,
                         "q_fdyn": 0.5 * bump, "q_susp": 0.3 * bump})


def test_bump_figure_marks_the_worst_sample_of_each_broken_bound():
    from orchestrator.report.paper_figures import bump_figure

    runs = {"passive": _series(), "stroke": _series(x_peak=0.06), "lift": _series(f_min=-1.2 * F_STAT_DEFAULT)}
    fig = bump_figure(runs, F_STAT_DEFAULT, scheduled=["stroke", "lift"])
    by_label = {ax.get_ylabel(): ax for ax in fig.axes}
    x_ax, f_ax = by_label["x_cw [cm]"], by_label["F_dyn [N]"]
    i = int(np.argmax(runs["stroke"]["x_cw"]))
    assert runs["stroke"]["x_cw"][i] > 0.05
    assert _has_mark(x_ax, runs["stroke"]["time"][i], 100 * runs["stroke"]["x_cw"][i])  # max|x_cw| > 5 cm
    j = int(np.argmin(runs["lift"]["F_dyn"]))
    assert runs["lift"]["F_dyn"][j] < -F_STAT_DEFAULT
    assert _has_mark(f_ax, runs["lift"]["time"][j], runs["lift"]["F_dyn"][j])  # below −F_stat
    assert len(_marks(x_ax)) == 1 and len(_marks(f_ax)) == 1
    # ±5 cm lines labelled; the passive run is not drawn in the scheduling panels, and the panel says so
    assert {"+x̄_cw = +5 cm (deflection limit)", "−x̄_cw = −5 cm (deflection limit)"} <= {t.get_text()
                                                                                      for t in x_ax.texts}
    q_ax = by_label["q_fdyn [–]"]
    assert len(q_ax.get_lines()) == 2
    assert any("not drawn: passive" in t.get_text() for t in q_ax.texts)
    legend = _legend_texts(fig)
    assert "stroke ✗ max|x_cw|" in legend and "lift ✗ min F_dyn" in legend and BOUND_MARK_TEXT in legend
    _assert_units(fig)
    _close(fig)


def test_time_series_reads_lift_off_against_passive_on_a_gaussian_road():
    from orchestrator.report.figures import time_series_figure

    def lifted(k: int) -> pd.DataFrame:
        df = _series(n=1000)
        df.loc[df.index[100:100 + k], "F_dyn"] = -F_STAT_DEFAULT  # k samples with the tire lifted
        return df

    runs = {"passive": lifted(3), "less": lifted(2), "more": lifted(5)}
    fig = time_series_figure(runs, "Road P1", F_STAT_DEFAULT, lift_off=True)
    f_ax = next(ax for ax in fig.axes if ax.get_ylabel() == "F_dyn [N]")
    assert len(_marks(f_ax)) == 1 and _has_mark(f_ax, runs["more"]["time"][100], -F_STAT_DEFAULT)
    legend = _legend_texts(fig)
    assert "more ✗ min F_dyn" in legend and "less ✗" not in legend
    assert "no more lift-off than passive" in legend.replace("\n", " ")
    _assert_units(fig)
    _close(fig)


def test_gain_bars_carry_the_mark_where_their_bound_breaks():
    from orchestrator.report.figures import gains_figure

    table = kpi_table({"passive": _kpis(), "a": _kpis(F_dyn_rms=400.0), "b": _kpis(x_cw_std=0.02)})
    fig = gains_figure(table, "gains")
    ax = fig.axes[0]
    bars = {}
    for container in ax.containers:
        for rect in container:
            bars[round(rect.get_x() + rect.get_width() / 2, 6)] = rect.get_height()
    marks = _marks(ax)
    assert len(marks) == 2
    for x, y in marks:
        assert bars[round(x, 6)] == pytest.approx(y)  # at the end of a bar
    assert sorted(marks[:, 1]) == pytest.approx(sorted([100 * (1 - 400 / 300), 100 * (1 - 0.02 / 0.008)]))
    _assert_units(fig)
    _close(fig)


# --- study 1: the operating map --------------------------------------------------------------

def _gains_table() -> pd.DataFrame:
    rows = []
    for a in ("adaptive/paper", "adaptive/redesigned"):
        for m in (94.38, 120.0):
            for c in ("A", "B"):
                for v in (20.0, 80.0):
                    keeps = not (c == "B" and v == 80.0)
                    gain = np.nan if (c == "B" and v == 20.0 and m == 120.0) else (0.2 if not keeps else -0.03)
                    rows.append({"road.road_class": c, "road.speed_kmh": v, "plant.m_c": m, "adaptive": a,
                                 "best_fixed": "lqr", "best_fixed_comfort": 1.0, "adaptive_comfort": 0.8,
                                 "adaptive_keeps": keeps, "gain": gain})
    return pd.DataFrame(rows)


def _in_cell(ax, x: int, y: int) -> bool:
    m = _marks(ax)
    return bool(np.any((np.abs(m[:, 0] - x) < 0.5) & (np.abs(m[:, 1] - y) < 0.5)))


def test_adaptive_gain_map_marks_every_cell_where_adaptive_breaks_a_bound():
    from orchestrator.studies.operating_map import adaptive_gain_figure

    gains = _gains_table()
    fig = adaptive_gain_figure(gains)
    maps = [ax for ax in fig.axes if ax.get_title()]
    assert len(maps) == 4
    for ax in maps:
        a, m = ax.get_title().split(", m_c = ")
        sub = gains[(gains.adaptive == a) & (gains["plant.m_c"] == float(m.split()[0]))]
        for r in sub.itertuples():
            x, y = [20.0, 80.0].index(r[2]), ["A", "B"].index(r[1])
            assert _in_cell(ax, x, y) == (not r.adaptive_keeps), (a, m, r[1], r[2])
        assert len(_marks(ax)) == int((~sub.adaptive_keeps).sum())
    assert BOUND_MARK_TEXT in _legend_texts(fig).replace("the adaptive controller breaks", "breaks")
    assert any(ax.get_ylabel().endswith("[%]") for ax in fig.axes)  # the colour key, with its unit
    _assert_units(fig, categorical=("ISO 8608 class",))
    _close(fig)


def test_who_keeps_marks_every_breaking_cell_and_its_title_names_its_colours():
    from matplotlib.colors import to_rgb

    from orchestrator.studies.operating_map import who_keeps_figure

    rows = []
    for m in (94.38, 120.0):
        for ctrl in ("passive", "adaptive/paper", "my own FMU"):
            for c in ("A", "B"):
                for v in (20.0, 80.0):
                    share = 1.0 if c == "A" else (0.5 if ctrl == "passive" else 0.0)
                    rows.append({"road.road_class": c, "road.speed_kmh": v, "plant.m_c": m, "controller": ctrl,
                                 "keeps_share": share, "keeps": share == 1.0})
    agg = pd.DataFrame(rows)
    fig = who_keeps_figure(agg)
    panels = [ax for ax in fig.axes if ax.get_title().startswith("chassis mass")]
    assert len(panels) == 2
    cols = [(c, v) for c in ("A", "B") for v in (20.0, 80.0)]
    ctrls = ["passive", "adaptive/paper", "my own FMU"]
    for ax in panels:
        m = float(ax.get_title().split("= ")[1].split()[0])
        for r in agg[agg["plant.m_c"] == m].itertuples():
            assert _in_cell(ax, cols.index((r[1], r[2])), ctrls.index(r.controller)) == (not r.keeps)
        # the colours the title names are the colours drawn
        im = ax.get_images()[0]
        rgb = {share: np.array(to_rgb(im.cmap(im.norm(share)))) for share in (0.0, 0.5, 1.0)}
        assert rgb[1.0][1] > rgb[1.0][0] and rgb[1.0][1] > rgb[1.0][2] and rgb[1.0].sum() < 1.5  # dark green
        assert rgb[0.5][1] > rgb[0.5][0] and rgb[0.5].sum() > rgb[1.0].sum() + 0.5  # light green
        assert rgb[0.0].min() > 0.9 and not np.allclose(rgb[0.0], 1.0)  # off-white, not the page's white
    title = fig._suptitle.get_text()
    assert "dark green on every seed" in title and "light green on some" in title and "off-white on none" in title
    key = next(ax for ax in fig.axes if ax not in panels)
    assert [t.get_text() for t in key.get_yticklabels()] == ["on no seed", "on some seeds", "on every seed"]
    _assert_units(fig)
    _close(fig)


# --- study 2 ------------------------------------------------------------------------------------

def test_sag_bars_carry_the_mark_where_a_run_breaks_a_bound():
    from orchestrator.studies.sag import sag_figure

    rows = pd.DataFrame([
        {"road.scale": 1.0, "damper": "asym", "controller": c, **_kpis(F_dyn_rms=f, F_dyn_min=-F_STAT_DEFAULT),
         "lift_off_share": lift, "x_cw_mean": xm, "q_susp_mean": q, "F_stat": F_STAT_DEFAULT, "error": None}
        for c, f, lift, xm, q in (("passive", 300.0, 0.01, -0.001, np.nan), ("soft", 400.0, 0.01, -0.02, 0.5),
                                  ("lifting", 300.0, 0.02, -0.005, 0.2), ("fine", 300.0, 0.0, -0.003, 0.1))])
    fig = sag_figure(rows)
    top, bottom = fig.axes[0], fig.axes[1]
    x = {c: i for i, c in enumerate(rows["controller"])}
    for ax, col, f in ((top, "x_cw_mean", 1e3), (bottom, "q_susp_mean", 1.0)):
        for c in ("soft", "lifting"):  # F_dyn_rms 400 N; more lift-off than passive
            v = float(rows.loc[rows.controller == c, col].iloc[0]) * f
            assert _has_mark(ax, x[c], v), (col, c)
        assert len(_marks(ax)) == 2
    assert "no more lift-off than passive" in _legend_texts(fig)
    _assert_units(fig)
    _close(fig)


def test_ordering_marks_the_adaptive_points_beyond_the_wheel_load_bound():
    from orchestrator.studies.ordering import ordering_figure

    t = pd.DataFrame({"variant": ["a", "b", "c"], "agree": [3, 2, 1], "checked": [5, 5, 5]})
    for road in ("P1", "P2", "P1+25%"):
        t[f"agree_{road}"], t[f"checked_{road}"] = [1, 1, 0], [2, 2, 2]
    t["adaptive/paper_F_dyn_rms_P1+25%"] = [380.0, 390.0, 420.0]
    t["adaptive/redesigned_F_dyn_rms_P1+25%"] = [386.0, 387.0, 350.0]
    t["adaptive/paper_gain_P1+25%"] = [0.1, 0.2, 0.3]
    t["adaptive/redesigned_gain_P1+25%"] = [-0.1, 0.05, 0.0]
    fig = ordering_figure(t, LIMIT)
    bx = fig.axes[1]
    for f, g in ((390.0, 20.0), (420.0, 30.0), (387.0, 5.0)):
        assert _has_mark(bx, f, g)
    assert len(_marks(bx)) == 3 and BOUND_MARK_TEXT in _legend_texts(fig)
    _assert_units(fig)
    _close(fig)


def test_tornado_axes_name_their_unit():
    from orchestrator.studies.passive_front import tornado_figure

    t = pd.DataFrame({"variant": ["default", "x", "y"], "gap_pct": [3.0, 5.0, 1.0],
                      "gap_check_pct": [-6.0, -1.0, -7.0]})
    fig = tornado_figure(t)
    assert all("[percentage points]" in ax.get_xlabel() for ax in fig.axes)
    _close(fig)


# --- design figures ------------------------------------------------------------------------------

def test_pareto_marks_breaking_gains_and_shows_the_chosen_gains_on_the_check_road():
    from orchestrator.design.plots import pareto_figure

    def kp(f, c, x=0.03):
        return {"F_dyn_rms": f, "xdd_c_comf_rms": c, "x_cw_max_abs": x, "F_dyn_min": -F_STAT_DEFAULT}

    front = {"F_dyn_rms": [300.0, 350.0, 380.0, 390.0, 420.0], "xdd_c_comf_rms": [1.2, 1.0, 0.9, 0.85, 0.8],
             "x_cw_max_abs": [0.06, 0.04, 0.03, 0.03, 0.03], "F_dyn_min": [-F_STAT_DEFAULT] * 5}
    design = {"settings": {"road": "P1"}, "F_stat": F_STAT_DEFAULT, "front": front, "passive": kp(320.0, 1.0),
              "gains": {"k_comf": {"kpis": kp(380.0, 0.9)}, "k_safe": {"kpis": kp(330.0, 1.05)}},
              "check_road": {"road": "P1+25%", "passive": kp(406.0, 1.3), "best_within_bound": None,
                             "front": {k: [v * 1.1 for v in vals] for k, vals in front.items() if k != "F_dyn_min"},
                             "gains": {"k_comf": kp(470.0, 1.0), "k_safe": kp(380.0, 1.4)}}}
    fig = pareto_figure(design)
    ax, bx = fig.axes
    # P1: min F_dyn is not judged (a Gaussian road, no lift-off shares): 300 N breaks max|x_cw|, 390 and 420 N F_dyn_rms
    for f, c in ((300.0, 1.2), (390.0, 0.85), (420.0, 0.8)):
        assert _has_mark(ax, f, c)
    assert len(_marks(ax)) == 3
    # the check road: the front scaled by 1.1, passive at 406 N and the chosen k_comf at 470 N break F_dyn_rms
    want = [(f * 1.1, c * 1.1) for f, c in zip(front["F_dyn_rms"], front["xdd_c_comf_rms"])
            if f * 1.1 > LIMIT or f == 300.0] + [(406.0, 1.3), (470.0, 1.0)]
    for f, c in want:
        assert _has_mark(bx, f, c), (f, c)
    assert len(_marks(bx)) == len(want)
    chosen = {line.get_label(): tuple(line.get_xydata()[0]) for line in bx.get_lines()
              if line.get_label().endswith("(chosen)")}
    assert chosen == {"k_comf (chosen)": (470.0, 1.0), "k_safe (chosen)": (380.0, 1.4)}
    assert "min F_dyn not judged" in _legend_texts(fig)
    _assert_units(fig)
    _close(fig)


def test_interpolation_marks_every_gain_that_breaks_a_bound():
    from orchestrator.design.plots import interpolation_figure

    grid = ((300.0, 0.008, 0.0, 0.0, "comf-safe"), (400.0, 0.008, 1.0, 0.0, "comf-safe"),
            (320.0, 0.02, 0.0, 1.0, "comf-susp"), (310.0, 0.01, 0.5, 0.5, ""))
    study = pd.DataFrame([{**_kpis(F_dyn_rms=f, x_cw_std=s), "q_fdyn": qf, "q_susp": qs, "edge": e}
                          for f, s, qf, qs, e in grid])
    fig = interpolation_figure(study, None, F_STAT_DEFAULT)
    pairs = (("F_dyn_rms", "xdd_c_comf_rms"), ("x_cw_std", "xdd_c_comf_rms"), ("x_cw_std", "F_dyn_rms"))
    scale = {"F_dyn_rms": 1.0, "xdd_c_comf_rms": 1.0, "x_cw_std": 100.0}
    for ax, (xk, yk) in zip(fig.axes, pairs):
        for r in study.iloc[[1, 2]].itertuples():  # 400 N; 2 cm > 1.67 cm
            assert _has_mark(ax, getattr(r, xk) * scale[xk], getattr(r, yk) * scale[yk])
        assert len(_marks(ax)) == 2
    _assert_units(fig)
    _close(fig)


def test_circle_plot_axes_name_their_units(monkeypatch):
    from controller_fmu.gains import gain_set
    from orchestrator.design import plots

    figs = []
    monkeypatch.setattr(plots, "save_figure", lambda fig, path: figs.append(fig) or path)
    plots.plot_circle({"k_comf": gain_set("paper")["k_comf"]}, "unused.png")
    _assert_units(figs[0])
    assert all(ax.get_ylabel() for ax in figs[0].axes)
    _close(figs[0])


# --- Fig. 2 ----------------------------------------------------------------------------------------

def test_bode_legend_names_the_pre_warping_and_the_axes_their_units(monkeypatch):
    from orchestrator.report import paper_figures as pf

    figs = []
    monkeypatch.setattr(pf, "save_figure", lambda fig, path: figs.append(fig) or path)
    pf.plot_comfort_filter_bode("unused.png")
    pf.plot_damping_conflict("unused.png")
    bode, conflict = figs
    assert "pre-warped at 6 Hz" in _legend_texts(bode)
    assert "d_c = 365 N s/m" in _legend_texts(conflict)  # the colour key of the dampers
    for fig in figs:
        _assert_units(fig)
        _close(fig)


# --- the golden diff -------------------------------------------------------------------------------

def test_golden_diff_shows_the_tolerance_band_units_and_marks_the_worst_tick():
    from pathlib import Path

    from orchestrator.checks.golden import compare, diff_figure
    from orchestrator.checks.spec import Reference

    t = np.arange(0.0, 1.0005, 1e-3)
    ref = pd.DataFrame({"time": t, "plant.x_cw": 0.01 * np.sin(5 * t), "plant.F_dyn": 100.0 * np.cos(3 * t)})
    run = ref.copy()
    run.loc[run.time > 0.5, "plant.x_cw"] += 1e-6  # a thousand tolerances off, from 0.5 s on
    r = Reference(Path("ref.csv"), ("plant.x_cw", "plant.F_dyn"), 1e-6, {"plant.x_cw": 1e-9, "plant.F_dyn": 1e-9})
    diffs = compare(run, ref, r)
    assert [d.signal for d in diffs] == ["plant.x_cw"]
    fig = diff_figure(run, ref, r, diffs, "diff", units={"plant.x_cw": "m", "plant.F_dyn": "N"})
    top, bottom, f_top, f_bottom = fig.axes
    w = diffs[0]
    assert _has_mark(top, w.time, w.run) and _has_mark(bottom, w.time, (w.run - w.ref) / w.tolerance, (1e-6, 1e-3))
    assert len(_marks(f_top)) == len(_marks(f_bottom)) == 0  # F_dyn keeps its tolerance
    for ax in (bottom, f_bottom):  # the band is ±1 tolerance, drawn whatever the signal's scale
        band = [p for p in ax.patches if "tolerance" in p.get_label()]
        assert band[0].get_y() == pytest.approx(-1.0) and band[0].get_height() == pytest.approx(2.0)
    assert top.get_ylabel() == "plant.x_cw [m]" and f_top.get_ylabel() == "plant.F_dyn [N]"
    _assert_units(fig)
    _close(fig)
