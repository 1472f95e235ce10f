"""The example notebook (examples/notebook/co-simulation.ipynb) runs end to end in a Jupyter kernel of
this venv, copied out as ``suspension example notebook DIR`` copies it, and shows what it says: the
scenario with its heavier chassis, six runs, their KPIs with units (the numbers a run of the same
scenario gives here, bit for bit), two figures, the columns' units."""

from __future__ import annotations

import re
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pandas as pd
import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")

pytestmark = pytest.mark.fmu

NOTEBOOK = "co-simulation.ipynb"


def outputs(nb, tag: str) -> list[dict]:
    """The outputs of the code cell tagged ``tag``."""
    cells = [c for c in nb.cells if tag in c.get("metadata", {}).get("tags", [])]
    assert len(cells) == 1, f"one cell tagged {tag!r}"
    return cells[0].outputs


def shown(nb, tag: str, kind: str = "text/plain") -> str:
    """What the cell tagged ``tag`` shows as ``kind`` (its result or displays), joined."""
    return "\n".join(o["data"][kind] for o in outputs(nb, tag) if kind in o.get("data", {}))


@pytest.fixture(scope="module")
def executed(tmp_path_factory):
    from jupyter_client.kernelspec import KernelSpecManager

    from orchestrator.cli.example import copy_example

    spec = KernelSpecManager().get_kernel_spec("python3")
    assert Path(spec.argv[0]).resolve() == Path(sys.executable).resolve() or spec.argv[0] in ("python", "python3")
    folder = tmp_path_factory.mktemp("notebook")
    copied = copy_example("notebook", folder)
    assert [p.name for p in copied] == [NOTEBOOK]
    nb = nbformat.read(folder / NOTEBOOK, as_version=4)
    env_backend = pytest.MonkeyPatch()
    env_backend.delenv("MPLBACKEND", raising=False)  # the notebook's own backend: figures inline
    try:
        nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                                resources={"metadata": {"path": str(folder)}}).execute()
    finally:
        env_backend.undo()
    return nb, folder


def test_the_notebook_runs_end_to_end_without_an_error(executed):
    nb, _ = executed
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code and all(c.execution_count for c in code)
    assert not [o for c in code for o in c.outputs if o.output_type == "error"]


def test_it_shows_the_scenario_with_its_setting_and_no_path(executed):
    nb, _ = executed
    text = shown(nb, "scenario")
    assert text.startswith("Scenario 'est-P1': road P1, stop time 5 s, law adaptive-lqr")
    assert "settings: plant.m_c=120" in text and "QuarterCarPlant (plant)" in text
    html = shown(nb, "scenario", "text/html")
    ET.fromstring(html)
    assert not re.search(r"(^|[\s'\"(=>])/[\w.-]+/", text + html)


def test_it_runs_six_times_and_shows_a_result_with_its_kpis(executed):
    nb, _ = executed
    text = shown(nb, "runs")
    assert text.startswith("RunResult 'est-P1': road P1, stop time 5 s, law adaptive-lqr, 5001 ticks x 41 signals")
    assert "plant.m_c=120" in text and "controller.law='adaptive-lqr'" in text and "F_dyn_rms" in text
    bars = "".join(o.get("text", "") for o in outputs(nb, "runs") if o.output_type == "stream")
    assert bars.count("est-P1: 100%") == 6  # progress=True: a bar per run


def test_its_kpi_table_has_units_and_the_numbers_of_a_run_here(executed):
    from orchestrator import load_scenario, run_scenario
    from orchestrator.analysis.kpis import KPIS, kpi_units

    nb, folder = executed
    table = pd.read_csv(folder / "kpis.csv", index_col=0)
    runs = [f"{road} {law}" for road in ("P1", "P2") for law in ("passive", "skyhook", "adaptive-lqr")]
    assert list(table.columns) == ["unit", *runs]
    assert list(table.index) == [k.name for k in KPIS]
    assert table["unit"].to_dict() == {k: u for k, u in kpi_units().items() if k in table.index}
    sc = load_scenario("est-P1", stop_time=5)
    for ref, value in {"plant.m_c": 120, "controller.law": "skyhook", "road.profile": "P2"}.items():
        sc.set(ref, value)
    here = run_scenario(sc).kpis
    assert table["P2 skyhook"].to_dict() == dict(here)  # bit for bit
    assert table["P1 passive"]["F_dyn_rms"] != table["P1 adaptive-lqr"]["F_dyn_rms"]  # six runs, not one
    assert "F_dyn_rms" in shown(nb, "kpis", "text/html") and "m/s2" in shown(nb, "kpis", "text/html")
    printed = "".join(o.get("text", "") for o in outputs(nb, "kpis") if o.output_type == "stream")
    assert f"F_dyn_rms = {table['P1 passive']['F_dyn_rms']:.1f} N" in printed


def test_it_plots_the_kpis_and_the_signals(executed):
    nb, _ = executed
    for tag in ("kpi-plot", "time-series"):
        images = [o for o in outputs(nb, tag) if "image/png" in o.get("data", {})]
        assert len(images) == 1, tag
        assert len(images[0]["data"]["image/png"]) > 20_000  # a drawn figure, base64
    assert "3 Axes" in shown(nb, "kpi-plot") and "5 Axes" in shown(nb, "time-series")


def test_it_shows_the_units_of_the_columns(executed):
    nb, _ = executed
    text = shown(nb, "units")
    for pair in ("'plant.x_cw': 'm'", "'plant.xdd_c': 'm/s2'", "'actuator.F': 'N'", "'controller.u_v': 'V'"):
        assert pair in text
