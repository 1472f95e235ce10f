"""Seeded fuzzing of the bundle, run in its own process (a crash must not take pytest down).

``python tests/fuzz_driver.py SEED N_FMU N_CLI WORKDIR`` runs ``N_FMU`` random sequences of
FMI calls on the committed FMUs (parameters, inputs, lifecycle order, FMU state blobs, value
references) and ``N_CLI`` random ``suspension`` command lines (arguments, system and scenario
files, CSV roads, output folders). Each case ends in one outcome:

* ``ok``: it ran, and every number it produced is finite;
* ``refused``: it was refused with a message (a Discard or a one-line CLI error);
* ``fatal``: doStep returned fmi2Error, or any call fmi2Fatal (an exception escaped a slave; a
  refused setter, lifecycle or FMU-state call answers fmi2Error and counts as refused);
* ``traceback``: the CLI printed a traceback or exited with another code than 0, 1, 2;
* ``silent_nonfinite``: a call or a run reported success with a non-finite result;
* ``lost_file``: a failed run changed a result or an input that existed before;
* ``crash``: the process died; the driver prints every case to stderr before it runs, so the
  last line names the case.

The last line of stdout is a JSON summary: counts per outcome and the bad cases.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import math
import random
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FMUS = ROOT / "fmus"
MODELS = ("QuarterCarPlant", "LinearMotorActuator", "RoadProfile", "SuspensionEstimator",
          "AdaptiveSuspensionController")
REALS = (math.nan, math.inf, -math.inf, 0.0, -0.0, 1.0, -1.0, 1e-300, 1e300, -1e300, 2.0**31, 1e-3, 500.0, 0.05)
INTS = (0, 1, -1, 2, 3, 2**31 - 1, -(2**31), 1000)
STRINGS = ("", "%s", "%n%n%n%n", "%d %x %p", "x" * 5000, "bump", "P1", "csv", "iso8608", "ü∆", "a b c", "1 2 3",
           "paper", "redesigned", "custom", "skyhook", "adaptive-lqr", "two-filter", "single", "-1 0 1", "nan")
TEXTS = ("abc", "1e-6", "0", "-5", "nan", "inf", "%s", "true", "off", "2.7", "1e300", "", "3", "0.5", "yes",
         "-0", "1,5", "skyhook", "%n%n", "100")


def _pick_real(rng: random.Random) -> float:
    return rng.choice(REALS) if rng.random() < 0.6 else rng.gauss(0, 1) * 10 ** rng.randint(-6, 6)


class FmuFuzzer:
    def __init__(self, rng: random.Random, work: Path):
        from fmpy import extract, read_model_description

        self.rng = rng
        self.units = {}
        for m in MODELS:
            md = read_model_description(str(FMUS / f"{m}.fmu"))
            self.units[m] = (md, extract(str(FMUS / f"{m}.fmu"), str(work / m)))

    def case(self, i: int) -> tuple[str, str]:
        from fmpy.fmi1 import FMICallException
        from fmpy.fmi2 import FMU2Slave

        rng = self.rng
        model = rng.choice(MODELS)
        md, unzipped = self.units[model]
        vars_ = md.modelVariables
        params = [v for v in vars_ if v.causality == "parameter"]
        inputs = [v for v in vars_ if v.causality == "input"]
        outputs = [v for v in vars_ if v.causality == "output" and v.type == "Real"]
        inst = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                         instanceName=f"fuzz{i}")
        inst.instantiate(loggingOn=False)
        ops = []
        legal = rng.random() < 0.5
        if legal:
            ops = ["setup", "enter", *(["param"] * rng.randint(0, 3)), "exit",
                   *rng.choices(["step", "input", "get", "state", "blob"], k=rng.randint(1, 15))]
        else:
            ops = rng.choices(["setup", "enter", "exit", "step", "param", "input", "get", "state", "blob",
                               "terminate", "reset", "badvr", "string"], k=rng.randint(1, 14))
        t, h = 0.0, rng.choice([1e-3] * 8 + [2e-3, 0.0, -1e-3, math.nan, 1e-9, 0.5])
        print(f"  {model} h={h} ops={ops}", file=sys.stderr, flush=True)
        outcome, note = "ok", ""
        refused = False
        try:
            for op in ops:
                try:
                    if op == "setup":
                        inst.setupExperiment(startTime=0.0)
                    elif op == "enter":
                        inst.enterInitializationMode()
                    elif op == "exit":
                        inst.exitInitializationMode()
                    elif op == "terminate":
                        inst.terminate()
                    elif op == "reset":
                        inst.reset()
                    elif op == "param" and params:
                        v = rng.choice(params)
                        self._set(inst, v, rng)
                    elif op == "input" and inputs:
                        v = rng.choice(inputs)
                        inst.setReal([v.valueReference], [_pick_real(rng) if rng.random() < 0.4 else 0.01])
                    elif op == "badvr":
                        inst.setReal([rng.choice([10**6, 2**32 - 1, len(vars_)])], [1.0])
                    elif op == "string":
                        inst.setString([rng.choice(vars_).valueReference], [rng.choice(STRINGS)])
                    elif op == "get" and outputs:
                        inst.getReal([v.valueReference for v in outputs])
                    elif op == "state":
                        s = inst.getFMUstate()
                        inst.setFMUstate(s)
                        inst.freeFMUstate(s)
                    elif op == "blob":
                        blob = inst.serializeFMUstate(inst.getFMUstate())
                        blob = self._mutate(blob, rng)
                        s = inst.deSerializeFMUstate(blob)
                        inst.setFMUstate(s)
                        inst.freeFMUstate(s)
                    elif op == "step":
                        inst.doStep(t, h)
                        t += h if math.isfinite(h) else 0.0
                        values = inst.getReal([v.valueReference for v in outputs])
                        bad = [v.name for v, x in zip(outputs, values) if not math.isfinite(x)]
                        if bad:
                            return "silent_nonfinite", f"{model} ops {ops}: {bad} after an OK step"
                except FMICallException as exc:
                    # the bundle's runtime answers a refused call other than doStep with fmi2Error
                    if exc.status >= 4 or (exc.status == 3 and op == "step"):
                        return "fatal", f"{model} {op} returned status {exc.status} (ops {ops})"
                    refused = True
        finally:
            with contextlib.suppress(Exception):
                inst.terminate()
            with contextlib.suppress(Exception):
                inst.freeInstance()
        return ("refused" if refused else outcome), note

    def _set(self, inst, v, rng: random.Random) -> None:
        if v.type == "Real":
            inst.setReal([v.valueReference], [_pick_real(rng)])
        elif v.type == "Integer":
            inst.setInteger([v.valueReference], [rng.choice(INTS)])
        elif v.type == "Boolean":
            inst.setBoolean([v.valueReference], [rng.random() < 0.5])
        else:
            inst.setString([v.valueReference], [rng.choice(STRINGS)])

    @staticmethod
    def _mutate(blob: bytes, rng: random.Random) -> bytes:
        kind = rng.randrange(6)
        if kind == 0:
            return blob
        if kind == 1:
            return blob[: rng.randrange(len(blob) + 1)]
        if kind == 2:
            return bytes(rng.randrange(256) for _ in range(rng.randrange(1, 200)))
        if kind == 3:
            return blob.replace(b"0.0", b"NaN", 1)
        if kind == 4:
            return blob.replace(b'"__version__": 2', b'"__version__": "2"')
        data = json.loads(blob)
        data.pop(rng.choice(sorted(data)), None)
        return json.dumps(data).encode()


class CliFuzzer:
    def __init__(self, rng: random.Random, work: Path):
        self.rng = rng
        self.work = work
        system = json.loads((ROOT / "orchestrator/data/systems/passive_rig.json").read_text())
        system["instances"] = {k: {**v, "fmu": str(FMUS / v["fmu"])} for k, v in system["instances"].items()}
        self.system = system
        self.controlled = json.loads((ROOT / "orchestrator/data/systems/controlled_rig_ideal.json").read_text())
        self.controlled["instances"] = {k: {**v, "fmu": str(FMUS / v["fmu"])}
                                        for k, v in self.controlled["instances"].items()}

    def _main(self, args: list[str]) -> tuple[int, str]:
        from orchestrator.cli import main

        err, out = io.StringIO(), io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
            try:
                code = main(args)
            except SystemExit as exc:  # argparse
                code = exc.code if isinstance(exc.code, int) else 2
        return code, err.getvalue()

    def case(self, i: int) -> tuple[str, str]:
        rng = self.rng
        folder = self.work / f"c{i}"
        folder.mkdir(parents=True)
        kind = rng.choice(["run", "run", "files", "files", "csv", "csv", "simulate"])
        out = folder / "out"
        protect: dict[Path, str] = {}
        if kind == "run":
            args = ["run", rng.choice(["passive-bump", "ideal-bump", "est-bump", "nope", "passive-P1"])]
            sane = rng.random() < 0.5  # half the runs are plausible, to reach the checks of results
            for _ in range(rng.randint(0, 3)):
                if sane:
                    args += ["--set", rng.choice(["plant.m_c=120", "plant.tire_lift_off=off", "plant.n_sub=4",
                                                  "road.scale=1.3", "plant.sensor_noise=on"])]
                    continue
                inst = rng.choice(["plant", "road", "controller", "actuator", "estimator", "ghost"])
                var = rng.choice(["m_c", "n_sub", "tire_lift_off", "law", "gain_set", "profile", "scale", "dt",
                                  "sigma_xdd_c", "noise_seed", "x_cw", "nothing", "kind", "force_limit"])
                args += ["--set", f"{inst}.{var}={rng.choice(TEXTS)}"]
            stops = ["0.05", "0.02"] if sane else ["0.05", "0.02", "0", "-1", "nan", "inf", "1e9", "0.0005", "abc"]
            args += ["--stop-time", rng.choice(stops)]
            if rng.random() < 0.2:
                args += ["--algorithm", rng.choice(["jacobi", "gauss-seidel"])]
        elif kind == "files":
            path = folder / rng.choice(["sc.json", "sc%s.json", "sc ü.json"])
            args = ["run", str(path), "--stop-time", rng.choice(["0.03", "0.05"])]
            self._scenario_file(path, rng)
            protect[path] = ""
        elif kind == "csv":
            road = folder / rng.choice(["road.csv", "r%d%s.csv", "r ö.csv"])
            self._csv(road, rng)
            protect[road] = ""
            system = json.loads(json.dumps(self.system))
            system["instances"]["road"]["parameters"] = {"profile": "csv", "csv_path": str(road),
                                                         "speed_kmh": rng.choice([0.0, 0.0, 30.0, -5.0])}
            (folder / "rig.json").write_text(json.dumps(system))
            (folder / "sc.json").write_text(json.dumps({"system": "rig.json", "stop_time": 0.05}))
            args = ["run", str(folder / "sc.json")]
        else:
            road = folder / "road.csv"
            self._csv(road, rng)
            protect[road] = ""
            args = ["simulate", "--csv", str(road), "--out", str(rng.choice([folder / "x.csv", road]))]
            if rng.random() < 0.5:
                args += ["--speed", rng.choice(["30", "0", "-3", "nan"])]
        if kind != "simulate":
            choice = rng.random()
            if choice < 0.1:
                (folder / "blocker").write_text("x")
                out = folder / "blocker" / "sub"
            args += ["--out", str(out)]
        # a good result from an earlier run that a failed run must not touch
        if kind != "simulate" and rng.random() < 0.4 and out.parent.is_dir() and not out.is_file():
            out.mkdir(parents=True, exist_ok=True)
            name = Path(args[1]).stem if args[1].endswith(".json") else args[1]
            (out / f"{name}.csv").write_text("time,plant.x_cw\n0,0\n")
            (out / f"{name}.json").write_text("{}\n")
            protect[out / f"{name}.csv"] = ""
            protect[out / f"{name}.json"] = ""
        for p in protect:
            protect[p] = hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else ""
        code, err = self._main(args)
        label = " ".join(args)
        if "Traceback" in err or code not in (0, 1, 2):
            return "traceback", f"{label}: exit {code}: {err[-500:]}"
        if code != 0:
            changed = [str(p) for p, h in protect.items() if h and hashlib.sha256(p.read_bytes()).hexdigest() != h]
            if changed:
                return "lost_file", f"{label}: changed {changed}"
            if not err.strip():
                return "silent_nonfinite", f"{label}: exit {code} without a message"
            return "refused", ""
        written = [p for p in folder.rglob("*.csv") if p not in protect and not p.name.endswith(".partial.csv")]
        for p in written:
            import pandas as pd

            try:
                frame = pd.read_csv(p)
            except Exception as exc:  # noqa: BLE001
                return "lost_file", f"{label}: {p} unreadable ({exc})"
            numbers = frame.select_dtypes("number").to_numpy()
            if numbers.size and not math.isfinite(float(abs(numbers).max())):
                return "silent_nonfinite", f"{label}: {p} holds non-finite values"
        inputs_changed = [str(p) for p, h in protect.items() if h and p.suffix == ".csv" and "out" not in p.parts
                          and hashlib.sha256(p.read_bytes()).hexdigest() != h]
        if inputs_changed:
            return "lost_file", f"{label}: input changed {inputs_changed}"
        return "ok", ""

    def _scenario_file(self, path: Path, rng: random.Random) -> None:
        system = json.loads(json.dumps(rng.choice([self.system, self.controlled])))
        road = rng.choice(["bump", "P1", "P2", "bump", "nowhere"])
        scenario = {"system": "rig.json", "road": road, "description": "d"}
        (path.parent / "rig.json").write_text(json.dumps(system))
        junk = [None, True, 3, -1.5, "x", [], {}, [1, 2], {"a": 1}, "%s", float("nan")]
        for _ in range(rng.choice([0, 0, 1, 2, 3])):
            target = rng.choice(["scenario", "system", "instance", "connection"])
            if target == "scenario":
                scenario[rng.choice(["system", "road", "stop_time", "parameters", "inputs", "algorithm", "extra"])] = \
                    rng.choice(junk)
            elif target == "system":
                system[rng.choice(["instances", "connections", "order", "step", "algorithm", "inputs"])] = \
                    rng.choice(junk)
            elif target == "instance" and isinstance(system.get("instances"), dict) and system["instances"]:
                name = rng.choice(sorted(system["instances"]))
                system["instances"][name] = rng.choice([{"fmu": rng.choice(junk)}, {"fmu": "Missing.fmu"},
                                                        {**system["instances"][name], "parameters": rng.choice(junk)},
                                                        {"fmu": system["instances"][name]["fmu"],
                                                         "parameters": {"m_c": rng.choice(junk)}}])
            elif isinstance(system.get("connections"), list) and system["connections"]:
                k = rng.randrange(len(system["connections"]))
                system["connections"][k] = rng.choice([["a.b", "c.d"], ["road.x_g"], "x", ["road.x_g", "plant.F"],
                                                       ["plant.x_cw", "plant.F"], [1, 2]])
            (path.parent / "rig.json").write_text(json.dumps(system, allow_nan=True))
        text = json.dumps(scenario, allow_nan=True, ensure_ascii=False) + rng.choice(["", "", "", " ü"])
        enc = rng.choice(["utf-8", "utf-8", "utf-8", "utf-8-sig", "utf-16", "latin-1"])
        data = text.encode(enc, errors="replace")
        if rng.random() < 0.1:
            data = data[: rng.randrange(len(data) + 1)]
        path.write_bytes(data)

    @staticmethod
    def _csv(path: Path, rng: random.Random) -> None:
        sane = rng.random() < 0.4
        header = "time,x_g" if sane else rng.choice(["time,x_g", "distance,elevation", "t,x", "", "time;x_g",
                                                      "\ufefftime,x_g"])
        rows = []
        n = rng.choice([50, 400]) if sane else rng.choice([0, 1, 2, 50, 400])
        for k in range(n):
            x = k * (1e-3 if sane else rng.choice([1e-3, 0.01, -1e-3]))
            y = 0.01 * math.sin(k / 10) if sane else rng.choice([0.01 * math.sin(k / 10), math.nan, math.inf, 1e300,
                                                                   "abc", "", 0.0, 50.0])
            rows.append(f"{x},{y}" if sane or rng.random() > 0.05 else f"{x}")
        if rng.random() < 0.1:
            rows.insert(rng.randrange(len(rows) + 1), "# a comment")
        path.write_text("\n".join([header, *rows]) + "\n", encoding="utf-8")


def main(argv: list[str]) -> int:
    seed, n_fmu, n_cli, work = int(argv[0]), int(argv[1]), int(argv[2]), Path(argv[3])
    work.mkdir(parents=True, exist_ok=True)
    counts: dict[str, dict[str, int]] = {"fmu": {}, "cli": {}}
    bad: list[str] = []
    fmu = FmuFuzzer(random.Random(seed), work / "fmus")
    for i in range(n_fmu):
        print(f"fmu case {i}", file=sys.stderr, flush=True)
        outcome, note = fmu.case(i)
        counts["fmu"][outcome] = counts["fmu"].get(outcome, 0) + 1
        if outcome not in ("ok", "refused"):
            bad.append(note)
    cli = CliFuzzer(random.Random(seed + 1), work / "cli")
    for i in range(n_cli):
        print(f"cli case {i}", file=sys.stderr, flush=True)
        outcome, note = cli.case(i)
        counts["cli"][outcome] = counts["cli"].get(outcome, 0) + 1
        if outcome not in ("ok", "refused"):
            bad.append(note)
        shutil.rmtree(work / "cli" / f"c{i}", ignore_errors=True)
    print(json.dumps({"seed": seed, "counts": counts, "bad": bad}))
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    sys.exit(main(sys.argv[1:]))  # the committed FMUs' runtime leaves the process clean
