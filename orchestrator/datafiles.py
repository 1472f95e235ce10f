"""The project's data files: where the bundled ones are, and how a JSON data file is read.

The bundle's systems, scenarios and shipped design are package data of ``orchestrator``
(:data:`SCENARIO_DIR`, :data:`SYSTEM_DIR`, :data:`DESIGN_FILE`): :mod:`orchestrator.cosim.scenarios`
loads the systems and scenarios (``suspension scenarios`` lists them);
:mod:`orchestrator.cosim.controller_map` reads the bundled rigs to learn which true state the ideal
rig feeds in the place of each estimate; the Section V report and the studies read the shipped design.
Every JSON data file (systems, scenarios, maps, designs, sweep specs) is read by :func:`read_json`.
"""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path
from typing import Any

from plant_fmu.errors import InputError

SCENARIO_DIR = Path(str(resources.files("orchestrator") / "data" / "scenarios"))
SYSTEM_DIR = Path(str(resources.files("orchestrator") / "data" / "systems"))
#: The shipped redesign: the Pareto front of LQR gains and the gains chosen on it (``suspension design``).
DESIGN_FILE = Path(__file__).resolve().parent / "data" / "redesign.json"

#: Largest JSON data file read (bytes): systems, scenarios and designs are small.
MAX_JSON_BYTES = 256 * 2**20


def read_json(path: Path) -> Any:
    """A JSON data file (UTF-8, or UTF-16/32 with a byte-order mark); errors name the file
    (and the line of a syntax error, or the offending byte of a wrong encoding)."""
    path = Path(path)
    try:
        if path.stat().st_size > MAX_JSON_BYTES:
            raise InputError(f"{path}: {path.stat().st_size} bytes is too large for a data file")
        data = path.read_bytes()
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from None
    try:
        return json.loads(data)
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start}); "
                         "save it as UTF-8") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})") from None
    except RecursionError:
        raise InputError(f"{path}: nested too deeply") from None
