"""Build the two controllers of this example, and (``--report``) put them through the Section V report.

* :func:`compile_c_skyhook` -- ``skyhook.c`` + ``CSkyhook_modelDescription.xml`` -> ``CSkyhook.fmu``,
  with ``cc`` against fmpy's FMI 2 headers (Linux: ``binaries/linux64``).
* :func:`build_guarded_skyhook` -- ``guarded_skyhook_slave.py`` -> ``GuardedSkyhook.fmu`` with pythonfmu.

Usage::

    python examples/own-controller/build.py [OUTDIR]            # the FMUs (default: build/ beside this file)
    python examples/own-controller/build.py --report [OUTDIR]   # then the report on the bump and P1

``--report`` runs ``suspension report --roads bump,P1`` with both controllers beside passive, the
paper's Act.-Skyhook and its adaptive controller (about a minute on two cores) into
``results/own-controller`` and copies its spider charts beside this file.
"""

from __future__ import annotations

import os
import shlex
import shutil
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
C_SOURCE = HERE / "skyhook.c"
C_DESCRIPTION = HERE / "CSkyhook_modelDescription.xml"
PY_SLAVE = HERE / "guarded_skyhook_slave.py"
MODEL_ID = "CSkyhook"


def compile_c_skyhook(dest: str | os.PathLike) -> Path:
    """Compile ``skyhook.c`` and zip it with its model description into ``dest/CSkyhook.fmu``."""
    import fmpy

    if not sys.platform.startswith("linux"):
        raise SystemExit("this example builds binaries/linux64 only")
    cc = os.environ.get("CC") or shutil.which("cc")
    if not cc:
        raise SystemExit("no C compiler: neither $CC nor cc on PATH")
    xml = C_DESCRIPTION.read_bytes()
    guid = ET.fromstring(xml).get("guid")
    if f'#define SKYHOOK_GUID "{guid}"' not in C_SOURCE.read_text(encoding="utf-8"):
        raise SystemExit(f"the guid {guid} of {C_DESCRIPTION.name} is not SKYHOOK_GUID of {C_SOURCE.name}")
    headers = Path(fmpy.__file__).resolve().parent / "c-code"
    out = Path(dest)
    out.mkdir(parents=True, exist_ok=True)
    fmu = out / f"{MODEL_ID}.fmu"
    with tempfile.TemporaryDirectory(prefix="cskyhook-") as tmp:
        so = Path(tmp) / f"{MODEL_ID}.so"
        cmd = [*shlex.split(cc), "-std=c99", "-Wall", "-Wextra", "-pedantic", "-O2", "-shared", "-fPIC",
               "-I", str(headers), str(C_SOURCE), "-o", str(so), "-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise SystemExit(f"{shlex.join(cmd)} failed:\n{proc.stderr}")
        part = Path(tmp) / fmu.name
        with zipfile.ZipFile(part, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("modelDescription.xml", xml)
            z.write(so, f"binaries/linux64/{MODEL_ID}.so")
        shutil.move(part, fmu)  # whole: a rename where it can
    return fmu


def build_guarded_skyhook(dest: str | os.PathLike) -> Path:
    """Build ``guarded_skyhook_slave.py`` with pythonfmu into ``dest/GuardedSkyhook.fmu``."""
    out = Path(dest)
    out.mkdir(parents=True, exist_ok=True)
    # a fresh interpreter, -B: no __pycache__ beside the script
    proc = subprocess.run([sys.executable, "-B", "-m", "pythonfmu", "build", "-f", str(PY_SLAVE), "-d", str(out)],
                          capture_output=True, text=True)
    fmu = out / "GuardedSkyhook.fmu"
    if proc.returncode != 0 or not fmu.is_file():
        raise SystemExit(f"pythonfmu could not build {PY_SLAVE.name}:\n{proc.stderr or proc.stdout}")
    return fmu


def report(c_fmu: Path, py_fmu: Path, out: Path) -> None:
    """``suspension report --roads bump,P1`` with both controllers and three of ours; the spider charts copied
    beside this file."""
    cmd = [str(Path(sys.executable).with_name("suspension")), "report", "--roads", "bump,P1",
           "--controllers", "passive,act-skyhook,adaptive/paper",
           "--controller", f"{c_fmu}=c-skyhook", "--map", str(HERE / "c_skyhook.map.json"),
           "--controller", f"{py_fmu}=guarded-skyhook", "--map", str(HERE / "guarded_skyhook.map.json"),
           "--out", str(out)]
    print("$", shlex.join(cmd), flush=True)
    subprocess.run(cmd, check=True)
    from PIL import Image  # matplotlib's own dependency

    for road in ("bump", "P1"):
        src, dst = out / "figures" / f"spider_{road}.png", HERE / f"spider_{road}.png"
        # 64 colours: a fifth of the size for the README, the same picture
        Image.open(src).convert("RGB").quantize(colors=64).save(dst, optimize=True)
        print(f"copied {src} to {dst}")


def main(argv: list[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    with_report = "--report" in args
    rest = [a for a in args if a != "--report"]
    if len(rest) > 1 or any(a.startswith("-") for a in rest):
        print("usage: python examples/own-controller/build.py [--report] [OUTDIR]", file=sys.stderr)
        return 2
    dest = Path(rest[0]) if rest else HERE / "build"
    c_fmu, py_fmu = compile_c_skyhook(dest), build_guarded_skyhook(dest)
    print(f"built {c_fmu}\nbuilt {py_fmu}")
    if with_report:
        report(c_fmu, py_fmu, Path("results/own-controller"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
