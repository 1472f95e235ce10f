"""Build every FMU of the bundle into ``fmus/`` with pythonfmu (``suspension build-fmus``).

Each FMU carries the same bundled packages (``BUNDLE``) in its ``resources/``: the model
packages and the road module, so an FMU runs wherever Python with numpy is, without this
project installed. :func:`stale_files` compares the bundled copies with the sources: a
test fails when a committed FMU is out of date.
"""

from __future__ import annotations

import shutil
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


@dataclass(frozen=True)
class SlaveScript:
    script: str  # path from the project root
    model: str  # class name = model identifier = FMU file stem


SLAVES = (
    SlaveScript("plant_fmu/slaves/quarter_car_plant.py", "QuarterCarPlant"),
    SlaveScript("plant_fmu/slaves/linear_motor_actuator.py", "LinearMotorActuator"),
    SlaveScript("plant_fmu/slaves/road_profile.py", "RoadProfile"),
    SlaveScript("controller_fmu/slaves/adaptive_suspension_controller.py", "AdaptiveSuspensionController"),
    SlaveScript("controller_fmu/slaves/suspension_estimator.py", "SuspensionEstimator"),
)

#: Files bundled into every FMU (identical across FMUs: they share one interpreter).
BUNDLE = (
    "plant_fmu/*.py",
    "plant_fmu/slaves/*.py",
    "controller_fmu/*.py",
    "controller_fmu/slaves/*.py",
    "controller_fmu/data/*.json",
    "orchestrator/__init__.py",
    "orchestrator/roads.py",
    "orchestrator/data/roads.json",
)

#: Capability flags: full state get/set and serialisation, constant step only.
OPTIONS = {
    "canGetAndSetFMUstate": True,
    "canSerializeFMUstate": True,
    "canHandleVariableCommunicationStepSize": False,
}


def bundled_sources(root: Path = ROOT) -> list[Path]:
    files = sorted({p for pattern in BUNDLE for p in root.glob(pattern)})
    return [p.relative_to(root) for p in files]


def fmu_path(model: str, dest: Path | None = None) -> Path:
    return (dest or ROOT / "fmus") / f"{model}.fmu"


def build_all(dest: Path | None = None, root: Path = ROOT) -> list[Path]:
    """Rebuild every FMU of :data:`SLAVES` into ``dest`` (default ``fmus/``)."""
    from pythonfmu.builder import FmuBuilder

    dest = dest or root / "fmus"
    dest.mkdir(parents=True, exist_ok=True)
    built = []
    with tempfile.TemporaryDirectory(prefix="suspension-bundle-") as tmp:
        stage = Path(tmp)
        for rel in bundled_sources(root):
            (stage / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(root / rel, stage / rel)
        packages = sorted({stage / rel.parts[0] for rel in bundled_sources(root)})
        for slave in SLAVES:
            out = FmuBuilder.build_FMU(root / slave.script, dest=dest, project_files=packages, **OPTIONS)
            built.append(Path(out))
    return built


def stale_files(fmu: Path, root: Path = ROOT) -> list[str]:
    """Bundled files of ``fmu`` that differ from (or are missing in) the sources, and back."""
    problems = []
    with zipfile.ZipFile(fmu) as z:
        names = {n[len("resources/"):] for n in z.namelist() if n.startswith("resources/")}
        for rel in bundled_sources(root):
            key = rel.as_posix()
            if key not in names:
                problems.append(f"{key}: missing in {fmu.name}")
            elif z.read(f"resources/{key}") != (root / rel).read_bytes():
                problems.append(f"{key}: differs from the source")
        expected = {r.as_posix() for r in bundled_sources(root)}
        for name in sorted(names):
            top = name.split("/")[0]
            if top in ("plant_fmu", "controller_fmu", "orchestrator") and name not in expected:
                problems.append(f"{name}: bundled but no longer a source")
    return problems
