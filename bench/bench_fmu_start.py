"""What a self-contained FMU costs against the ordinary one: size, and the time a C host started
with an empty environment takes to load and instantiate it, measured in one run.

    python bench/bench_fmu_start.py [--rounds 5] [--fmu-dir fmus] [--self-contained DIR]

Without ``--self-contained`` the self-contained FMUs are made into a temporary folder
(``suspension fmus --copy DIR --self-contained``; the FMUs must need the standard library only).
Each round runs, per FMU and kind, ``env -i PATH=/usr/bin:/bin host FMU ... 0.001 0.001`` (load,
instantiate, initialise, one step, free, return from main; tests/foreign/host.c) in a fresh
process; the best round is kept. The ordinary FMU starts the first python3 of the machine that
serves (its probe included), the self-contained one its own interpreter. Also prints the newest
glibc symbol version any binary of a self-contained FMU asks for. Asserts nothing (these machines
are noisy: compare numbers measured in the same run).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))


def _start_s(host: Path, fmu: Path, work: Path) -> float:
    from fmpy import extract, read_model_description
    from foreign import build

    md = read_model_description(str(fmu))
    folder = Path(extract(str(fmu), str(work / f"{fmu.stem}-{fmu.parent.name}")))
    cmd = build.host_command(host, folder, md, 1e-3, 1e-3, outputs=[])
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env={"PATH": "/usr/bin:/bin"}, timeout=300)
    took = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"{fmu}: host exited {proc.returncode}: {proc.stderr[-1000:]}")
    return took


def _glibc(fmu: Path) -> tuple[int, ...]:
    from orchestrator.fmubuild import elf

    newest: tuple[int, ...] = ()
    with zipfile.ZipFile(fmu) as z:
        for name in z.namelist():
            if "/linux64/" in name or name.startswith("resources/"):
                data = z.read(name)
                if data[:4] == b"\x7fELF":
                    newest = max([newest, *elf.glibc_versions(data)])
    return newest


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--fmu-dir", default=str(ROOT / "fmus"))
    ap.add_argument("--self-contained", help="folder of self-contained FMUs (default: made now)")
    args = ap.parse_args()
    from foreign import build

    with tempfile.TemporaryDirectory(prefix="bench-start-") as tmp:
        tmp = Path(tmp)
        ordinary = sorted(Path(args.fmu_dir).glob("*.fmu"))
        if args.self_contained:
            carried = Path(args.self_contained)
        else:
            from orchestrator.fmubuild.selfcontained import make_self_contained

            carried = tmp / "self-contained"
            carried.mkdir()
            for fmu in ordinary:
                make_self_contained(fmu, carried / fmu.name)
        host = build.compile_host(tmp / "host")
        best: dict[tuple[str, str], float] = {}
        for _ in range(args.rounds):
            for fmu in ordinary:
                for kind, path in (("ordinary", fmu), ("self-contained", carried / fmu.name)):
                    took = _start_s(host, path, tmp)
                    best[fmu.stem, kind] = min(best.get((fmu.stem, kind), took), took)
        print(f"{'FMU':<30} {'ordinary':>20} {'self-contained':>22}")
        for fmu in ordinary:
            a, b = fmu.stat().st_size / 2**20, (carried / fmu.name).stat().st_size / 2**20
            print(f"{fmu.stem:<30} {a:6.2f} MB {best[fmu.stem, 'ordinary'] * 1e3:7.0f} ms "
                  f"{b:6.2f} MB {best[fmu.stem, 'self-contained'] * 1e3:7.0f} ms")
        newest = max(_glibc(carried / fmu.name) for fmu in ordinary)
        print(f"newest glibc symbol version asked for by a self-contained FMU: GLIBC_{'.'.join(map(str, newest))}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
