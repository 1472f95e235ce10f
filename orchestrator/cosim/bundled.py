"""Where the bundle's systems and scenarios are: package data of ``orchestrator``, read by name.

:mod:`orchestrator.cosim.scenarios` loads them (``suspension scenarios`` lists them);
:mod:`orchestrator.cosim.controller_map` reads the bundled rigs to learn which true state the
ideal rig feeds in the place of each estimate.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

SCENARIO_DIR = Path(str(resources.files("orchestrator") / "data" / "scenarios"))
SYSTEM_DIR = Path(str(resources.files("orchestrator") / "data" / "systems"))
