"""sha256 of every recorded value of the six baseline scenarios, to compare FMU builds bit for bit.

    python bench/baseline_digests.py [--fmu-dir DIR] [--stop-time S] [--kpis FILE]

Runs passive/ideal/est on the bump and on P1 through the master (the whole road unless
``--stop-time``) with the FMUs of ``--fmu-dir`` (default: the usual lookup, ``fmus/``) and
prints one line per scenario: its name, the number of rows and the sha256 of the result's
``time`` and value columns as float64 bytes, column by column in name order. Two builds (or the
two runtimes of one build) give the same results exactly when every line is the same. ``--kpis``
writes every KPI of each scenario (full precision, JSON) to FILE, to compare two builds whose bits
differ by how much their KPIs do.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys

SCENARIOS = ("passive-bump", "ideal-bump", "est-bump", "passive-P1", "ideal-P1", "est-P1")


def digest(data) -> str:
    """sha256 over the columns of ``data`` in name order (name, then float64 bytes)."""
    import numpy as np

    h = hashlib.sha256()
    for name in sorted(data.columns):
        h.update(name.encode() + b"\0" + np.ascontiguousarray(data[name].to_numpy(dtype=np.float64)).tobytes())
    return h.hexdigest()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fmu-dir", help="folder of the FMUs to run (sets SUSPENSION_FMU_DIR)")
    ap.add_argument("--stop-time", type=float, default=None, help="seconds (default: each road's length)")
    ap.add_argument("--kpis", help="write every KPI of each scenario to this JSON file")
    args = ap.parse_args(argv)
    if args.fmu_dir:
        os.environ["SUSPENSION_FMU_DIR"] = os.path.abspath(args.fmu_dir)
    from orchestrator.cosim.master import Execution
    from orchestrator.cosim.scenarios import load_scenario, result_kpis

    kpis = {}
    for name in SCENARIOS:
        sc = load_scenario(name, stop_time=args.stop_time)
        res = Execution(sc.system).run(sc.stop_time if args.stop_time is None else args.stop_time)
        print(f"{name:13s} {len(res.data):7d} rows  {digest(res.data)}", flush=True)
        kpis[name] = result_kpis(res.data, sc.system.step)
    if args.kpis:
        with open(args.kpis, "w", encoding="utf-8") as f:
            json.dump(kpis, f, indent=1, sort_keys=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
