"""One colour per controller in every figure, read back from the artists; ``compare``'s legends off the
data; its console table within 100 columns."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from matplotlib.colors import to_hex

from orchestrator.analysis.kpis import F_STAT_DEFAULT, KPI_NAMES, kpi_table
from orchestrator.report.figures import (
    CONTROLLER_COLORS,
    OWN_COLORS,
    controller_colors,
    format_comparison,
    gains_figure,
    pyplot,
    time_series_figure,
)

RUNS = ("passive", "skyhook", "sa-skyhook", "k_comf", "k_safe", "k_susp", "adaptive-lqr")


def _signals(seed: int, n: int = 400) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 1e-3
    return pd.DataFrame({"time": t, "x_g": 0.02 * np.sin(8 * t), "xdd_c": rng.normal(0, 1, n),
                         "F_dyn": rng.normal(0, 150, n), "x_cw": rng.normal(0, 0.01, n), "F": rng.normal(0, 50, n)})


def _kpis(i: int) -> dict[str, float]:
    base = {k: 1.0 for k in KPI_NAMES} | {"F_dyn_min": -100.0, "x_cw_min": -0.01, "x_cw_max_abs": 0.02,
                                          "x_cw_std": 0.005}
    return base | {"xdd_c_comf_rms": 1.0 - 0.05 * i, "F_dyn_rms": 150.0 + 40 * i}


def _colour_of(artist) -> str:
    face = artist.get_facecolor() if hasattr(artist, "get_facecolor") and not hasattr(artist, "get_xdata") \
        else artist.get_color()
    return to_hex(face)


def _by_label(artists) -> dict[str, str]:
    return {a.get_label(): _colour_of(a) for a in artists if not a.get_label().startswith("_")}


@pytest.fixture(scope="module")
def figures():
    from orchestrator.report.paper_figures import bump_figure, spider_figure

    runs = {name: _signals(i) for i, name in enumerate(RUNS)}
    table = kpi_table({name: _kpis(i) for i, name in enumerate(RUNS)}, "passive", F_STAT_DEFAULT)
    report_names = ("passive", "act-skyhook", "sa-skyhook", "adaptive/paper", "adaptive/redesigned", "mine")
    report_table = kpi_table({n: _kpis(i) for i, n in enumerate(report_names)}, "passive", F_STAT_DEFAULT)
    figs = {"timeseries": time_series_figure(runs, "t", F_STAT_DEFAULT),
            "gains": gains_figure(table, "g", F_STAT_DEFAULT),
            "bump": bump_figure({n: _signals(i) for i, n in enumerate(report_names)}, F_STAT_DEFAULT),
            "spider": spider_figure(report_table, "s", F_stat=F_STAT_DEFAULT)}
    yield figs
    for f in figs.values():
        pyplot().close(f)


def test_one_colour_per_controller_in_every_figure(figures):
    ts = _by_label(figures["timeseries"].axes[1].get_lines())
    gains = {c.get_label(): to_hex(c.patches[0].get_facecolor()) for c in figures["gains"].axes[0].containers}
    bump = _by_label(figures["bump"].axes[0].get_lines())
    spider = _by_label(figures["spider"].axes[0].get_lines())
    # compare's two figures agree with each other and with the palette
    for name in RUNS:
        assert ts[name] == to_hex(CONTROLLER_COLORS[name]), name
        if name != "passive":
            assert gains[name] == ts[name], name
    # the report's figures: the same law by either name has the same colour as in compare
    for fig in (bump, spider):
        assert fig["act-skyhook"] == ts["skyhook"] and fig["adaptive/paper"] == ts["adaptive-lqr"]
        assert fig["sa-skyhook"] == ts["sa-skyhook"]
    assert bump["adaptive/redesigned"] == spider["adaptive/redesigned"]
    # a controller of your own: one of its own colours, the same in both figures
    assert bump["mine"] == spider["mine"] and bump["mine"] in OWN_COLORS
    assert bump["passive"] == "#000000"
    # no two controllers of one figure share a colour
    for fig in (ts, bump, spider):
        assert len(set(fig.values())) == len(fig)


def test_the_palette_is_stable_for_a_users_own_names():
    a = controller_colors(["passive", "mine", "yours", "adaptive/paper"])
    b = controller_colors(["yours", "adaptive/paper", "mine"])
    assert a["mine"] == b["mine"] and a["yours"] == b["yours"] and a["mine"] != a["yours"]
    assert not {a["mine"], a["yours"]} & set(CONTROLLER_COLORS.values())
    est = controller_colors(["skyhook", "skyhook/est"])  # compare --estimator both: the law's hue, darker
    assert est["skyhook/est"] != est["skyhook"]


@pytest.mark.parametrize("which", ["timeseries", "gains"])
def test_compares_legends_sit_off_the_data(figures, which):
    fig = figures[which]
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    legends = [*fig.legends, *(ax.get_legend() for ax in fig.axes if ax.get_legend() is not None)]
    assert legends
    for legend in legends:
        box = legend.get_window_extent(renderer)
        margin = 0.01 * fig.bbox.width  # whole, in the figure, with room to spare for another dpi's text
        assert box.x0 > margin and box.x1 < fig.bbox.width - margin and box.y0 > 0 and box.y1 < fig.bbox.height
        for ax in fig.axes:
            assert not box.overlaps(ax.get_window_extent(renderer)), (which, ax.get_ylabel())


def test_the_console_table_fits_100_columns_and_holds_every_run():
    names = ("passive", "skyhook", "sa-skyhook", "sa-adaptive", "k_comf", "k_safe", "k_susp", "adaptive-lqr",
             "skyhook/est")
    table = kpi_table({n: _kpis(i) for i, n in enumerate(names)}, "passive", F_STAT_DEFAULT)
    text = format_comparison(table, F_STAT_DEFAULT)
    assert max(len(line) for line in text.splitlines()) <= 100
    heads = [line.split() for line in text.splitlines() if line.startswith("KPI ")]
    assert [r for h in heads for r in h[3:]] == list(names)  # every run once, in order, in blocks
    assert len(heads) == 3
    comfort = [line for line in text.splitlines() if line.startswith("‖ẍ_c,comf‖_rms")]
    assert "0.95 (+5.0%)" in comfort[0] and "m/s²" in comfort[0]
