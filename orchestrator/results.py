"""Result files: signals as CSV with a JSON sidecar (run metadata, package versions)."""

from __future__ import annotations

import json
import platform
from collections.abc import Mapping
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

_PACKAGES = ("numpy", "scipy", "pandas", "control", "numba", "fmpy", "pythonfmu", "adaptive-suspension")


def package_versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for name in _PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def write_result(data: pd.DataFrame, path: Path, meta: Mapping[str, Any]) -> tuple[Path, Path]:
    """Write signals as CSV and ``<path>.json`` beside it (meta, versions)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    data.to_csv(path, index=False, float_format="%.10g")
    side = path.with_suffix(".json")
    side.write_text(json.dumps({**meta, "versions": package_versions()}, indent=2, default=_json_default) + "\n")
    return path, side


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    return str(obj)
