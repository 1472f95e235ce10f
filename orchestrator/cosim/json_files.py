"""Reading the project's JSON data files (systems, scenarios, maps, designs, sweep specs)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from plant_fmu.errors import InputError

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
