"""The FMI runtime of another revision against this one, on the same FMUs, measured in one run.

    python bench/bench_runtime_revisions.py [--against REV] [--rounds 5] [--steps 10000]

``fmu_glue/fmi2_runtime.c`` of git revision ``REV`` (default ``HEAD~1``) and of the working tree
are each compiled as ``suspension build-fmus`` compiles it and put into copies of ``fmus/``; then
``bench_cosim.runtime_calls`` times, from C, each FMU's fmi2SetReal, fmi2DoStep, fmi2GetReal and
an empty fmi2GetReal, and the five FMUs' step in turn, for both copies, interleaved round by round
(the order of the two swapped every round); the best of the rounds is kept. Only the runtime
differs: the model code is the FMUs' own in both. Prints µs per call; asserts nothing (these
machines are noisy: compare numbers measured in the same run).
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))


def main() -> int:
    from bench_cosim import runtime_calls

    from orchestrator.fmubuild.runtime import RUNTIME_CFLAGS, RUNTIME_SOURCE, install_runtime, runtime_binary

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against", default="HEAD~1", help="git revision of the other runtime (default HEAD~1)")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--steps", type=int, default=10000)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench-runtimes-") as tmp:
        work = Path(tmp)
        source = work / "other.c"
        rel = RUNTIME_SOURCE.relative_to(ROOT).as_posix()
        source.write_bytes(subprocess.run(["git", "-C", str(ROOT), "show", f"{args.against}:{rel}"],
                                          capture_output=True, check=True).stdout)
        other = work / "other.so"
        subprocess.run(["cc", *RUNTIME_CFLAGS, f'-DFMI2_RUNTIME_VERSION="{args.against}"', "-o", str(other),
                        str(source), "-ldl", "-lpthread"], check=True)
        kinds = {args.against: other.read_bytes(), "this": runtime_binary()}
        dirs = {}
        for kind, binary in kinds.items():
            folder = work / kind.replace("/", "_").replace("~", "_")
            folder.mkdir()
            for fmu in sorted((ROOT / "fmus").glob("*.fmu")):
                shutil.copy(fmu, folder / fmu.name)
                install_runtime(folder / fmu.name, fmu.stem, binary)
            dirs[kind] = folder
        best: dict[tuple[str, str], list[float]] = {}
        for r in range(args.rounds):
            for kind in (list(dirs) if r % 2 == 0 else list(dirs)[::-1]):
                found = runtime_calls(dirs[kind], args.steps, work / f"calls-{r}-{dirs[kind].name}")
                for model, values in found.items():
                    old = best.get((kind, model), values)
                    best[kind, model] = [min(a, b) for a, b in zip(old, values)]
        models = sorted({m for _, m in best}, key=lambda m: (m == "alternating", m))
        print(f"µs per call, best of {args.rounds}: fmi2SetReal / fmi2DoStep / fmi2GetReal / empty fmi2GetReal "
              "(alternating: the five FMUs' set, step, get in turn)")
        for model in models:
            cells = []
            for kind in dirs:
                v = best[kind, model]
                cells.append(f"{kind}: " + (f"{v[0]:.2f}" if model == "alternating" else
                                            " / ".join(f"{x:.3f}" for x in v)))
            print(f"{model:<30} " + "   ".join(cells))
    return 0


if __name__ == "__main__":
    sys.exit(main())
