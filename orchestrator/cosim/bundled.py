"""Where the bundle's systems, scenarios and shipped design are: package data of ``orchestrator``.

:mod:`orchestrator.cosim.scenarios` loads the systems and scenarios (``suspension scenarios``
lists them); :mod:`orchestrator.cosim.controller_map` reads the bundled rigs to learn which true
state the ideal rig feeds in the place of each estimate; the Section V report and the studies
read the shipped design (:data:`DESIGN_FILE`).
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

SCENARIO_DIR = Path(str(resources.files("orchestrator") / "data" / "scenarios"))
SYSTEM_DIR = Path(str(resources.files("orchestrator") / "data" / "systems"))
#: The shipped redesign: the Pareto front of LQR gains and the gains chosen on it (``suspension design``).
DESIGN_FILE = Path(__file__).resolve().parents[1] / "data" / "redesign.json"
