"""Seeded fuzzing of the bundle, run in its own process (a crash must not take pytest down).

``python tests/fuzz_driver.py SEED N_FMU N_CLI WORKDIR [N_MORE]`` runs ``N_FMU`` random sequences
of FMI calls on the committed FMUs (parameters, inputs, lifecycle order, FMU state blobs, value
references), ``N_CLI`` random ``suspension`` command lines (arguments, system and scenario
files, CSV roads, output folders) and ``N_MORE`` cases of the orchestrator's own inputs, one
class each (:data:`MORE_CLASSES`: locks of writing commands, output folders, system steps,
reference CSVs, sweep folders and specs, SSP archives and their cache, study steps, SIGTERM,
``--set`` on inputs, missing FMUs). Each case ends in one outcome:

* ``ok``: it ran, and every number it produced is finite;
* ``refused``: it was refused with a message (a Discard or a one-line CLI error);
* ``fatal``: doStep returned fmi2Error, or any call fmi2Fatal (an exception escaped a slave; a
  refused setter, lifecycle or FMU-state call answers fmi2Error and counts as refused);
* ``traceback``: the CLI printed a traceback or exited with another code than 0, 1, 2;
* ``silent_nonfinite``: a call or a run reported success with a non-finite result;
* ``lost_file``: a failed run changed a result or an input that existed before;
* ``unclear``: (``N_MORE``) not a clear error: a message that does not name what the user
  gave, more than one line, a second writer that succeeded, a temporary file or lock left;
* ``crash``: the process died; the driver prints every case to stderr before it runs, so the
  last line names the case.

The last line of stdout is a JSON summary: counts per outcome (and per class of ``N_MORE``) and
the bad cases. ``bench/fuzz_campaign.py`` runs a full campaign (many more cases).
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import math
import os
import random
import shutil
import sys
import zipfile
from pathlib import Path

# the project tree whose code and FMUs are fuzzed: this one, or another checkout (bench/fuzz_campaign.py --root)
ROOT = Path(os.environ.get("SUSPENSION_FUZZ_ROOT") or Path(__file__).resolve().parents[1])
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


def run_cli(args: list[str]) -> tuple[int, str, str]:
    """``suspension ARGS`` in this process: (exit status, stderr, stdout)."""
    from orchestrator.cli import main

    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        try:
            code = main(args)
        except SystemExit as exc:  # argparse
            code = exc.code if isinstance(exc.code, int) else 2
    return code, err.getvalue(), out.getvalue()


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
                    # the bundle's runtime answers a refused call with fmi2Error (a refused doStep too: on a
                    # Discard fmpy and fmusim would call it again for ever); fmi2Fatal is never an answer
                    if exc.status >= 4:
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
        code, err, _ = run_cli(args)
        return code, err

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
            (out / f"{name}.csv.json").write_text("{}\n")
            protect[out / f"{name}.csv"] = ""
            protect[out / f"{name}.csv.json"] = ""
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


MORE_CLASSES = ("lock", "out", "step", "golden", "parts", "spec", "ssp", "steps", "sigterm", "set_input",
                "missing_fmu")


class MoreFuzzer:
    """Cases of the orchestrator's own inputs, each of one class of :data:`MORE_CLASSES`, with what
    a clear answer is for it (a one-line error naming what the user gave, or a good result)."""

    def __init__(self, rng: random.Random, work: Path):
        self.rng = rng
        self.work = work
        self.cli = CliFuzzer(rng, work)
        self._ssp_path: Path | None = None
        from orchestrator import results

        # result formats of the fuzzed checkout ('suspension run --format'; one that predates it writes CSV only)
        self.formats = ["csv", "parquet"] if hasattr(results, "ResultWriter") else ["csv"]

    # --- helpers ---------------------------------------------------------------------
    def _main(self, args: list[str]) -> tuple[int, str, str]:
        return run_cli(args)

    @staticmethod
    def _clear(code: int, err: str, *words: str, codes=(2,)) -> tuple[str, str]:
        """``refused`` if the command ended with one of ``codes`` and one line naming ``words``."""
        lines = [x for x in err.strip().splitlines() if x.startswith("suspension: ") and "warning" not in x]
        if "Traceback" in err or "internal error" in err:
            return "traceback", f"exit {code}: {err[-400:]}"
        if code not in codes:
            return "unclear", f"exit {code} (expected {codes}): {err[-300:]}"
        if len(lines) != 1 or not all(w in lines[0] for w in words):
            return "unclear", f"message does not name {words}: {err[-300:]}"
        return "refused", ""

    @staticmethod
    def _leftovers(folder: Path) -> list[str]:
        if not folder.exists():
            return []
        return [str(p) for p in folder.rglob("*") if p.name.endswith((".tmp", ".lock"))]

    def _system(self, folder: Path, step: float = 1e-3, **plant) -> Path:
        system = json.loads(json.dumps(self.cli.system))
        system["step"] = step
        system["instances"]["road"]["parameters"] = {"dt": step}
        system["instances"]["plant"]["parameters"] = dict(plant)
        (folder / "rig.json").write_text(json.dumps(system))
        (folder / "sc.json").write_text(json.dumps({"system": "rig.json", "road": "bump", "stop_time": 0.5}))
        return folder / "sc.json"

    def _ssp_file(self) -> Path:
        if self._ssp_path is None:
            from orchestrator.cosim.exchange.ssp import write_ssp
            from orchestrator.cosim.scenarios import load_scenario

            system = load_scenario("passive-bump").system
            self._ssp_path = write_ssp(system, self.work / "ssp", name="rig", stop_time=0.1)
        return self._ssp_path

    # --- the cases ---------------------------------------------------------------------
    def case(self, i: int) -> tuple[str, str, str]:
        kind = self.rng.choice(MORE_CLASSES)
        folder = self.work / f"m{i}"
        folder.mkdir(parents=True)
        print(f"  {kind}", file=sys.stderr, flush=True)
        outcome, note = getattr(self, f"_{kind}")(folder)
        return kind, outcome, f"{kind}: {note}" if note else ""

    _WRITERS = (  # (arguments, the main file it writes into --out)
        (["run", "passive-bump", "--stop-time", "0.05"], "passive-bump.csv"),
        (["run", "passive-bump", "--stop-time", "0.05", "--format", "parquet"], "passive-bump.parquet"),
        (["compare", "--road", "bump", "--controllers", "passive", "--no-plots"], "comparison.csv"),
        (["report", "--controllers", "passive"], "report.md"),
        (["study", "passive-front"], "README.md"),
        (["export", "passive-bump"], "passive-bump.ssp"),
        (["export", "passive-bump", "--format", "osp"], "OspSystemStructure.xml"),
        (["stability"], "circle_paper.png"),
        (["design", "--from-search", "nowhere.json"], "design.json"),
        (["interpolation", "--levels", "2"], "interpolation_redesigned.csv"),
    )

    def _lock(self, folder: Path) -> tuple[str, str]:

        from orchestrator.results import claim

        rng = self.rng
        out = folder / "out"
        if rng.random() < 0.5:  # held by a live process (this one): refused before any work
            args, main_file = rng.choice([w for w in self._WRITERS if "parquet" not in w[0] or len(self.formats) > 1])
            with claim(out / main_file):
                code, err, _ = self._main([*args, "--out", str(out)])
                written = [p.name for p in out.iterdir() if not p.name.endswith(".lock")]
            if written:
                return "unclear", f"{args}: wrote {written} while another held the lock"
            return self._clear(code, err, "another run", "is writing", str(out / main_file))
        # a lock file left behind: not a live positive pid, so taken over
        out.mkdir()
        content = rng.choice(["-1", "0", "", "garbage", "-99999", "99999999", "1e3", " -1 ", "\x00"])
        (out / "passive-bump.csv.lock").write_text(content)
        code, err, _ = self._main(["run", "passive-bump", "--stop-time", "0.05", "--out", str(out)])
        if code != 0:
            return "unclear", f"lock file holding {content!r}: exit {code}: {err[-300:]}"
        left = self._leftovers(out)
        return ("unclear", f"left {left}") if left else ("ok", "")

    def _out(self, folder: Path) -> tuple[str, str]:
        rng = self.rng
        (folder / "file").write_text("x")
        bad = rng.choice(["/proc/nope", str(folder / "file" / "sub"), "/dev/null/x", "/proc/self/nope/deeper"])
        args, _ = rng.choice([w for w in self._WRITERS if "parquet" not in w[0] or len(self.formats) > 1])
        code, err, out = self._main([*args, "--out", bad])
        if "co-simulations" in out or "NSGA-II" in out or "wrote" in out:
            return "unclear", f"{args} --out {bad}: worked before refusing the output"
        return self._clear(code, err, "cannot write results to")

    def _step(self, folder: Path) -> tuple[str, str]:
        step = self.rng.choice([0.002, 0.005, 0.01, 0.02, 0.01])
        sc = self._system(folder, step, n_sub=int(max(4, step / 5e-4)))
        code, err, _ = self._main(["run", str(sc), "--out", str(folder / "o")])
        if code != 0:
            return self._clear(code, err, "co-simulation stopped", codes=(1,))
        side = json.loads((folder / "o" / "sc.csv.json").read_text())
        comfort = "xdd_c_comf_rms" in side.get("kpis", {})
        if comfort != (step <= 5e-3):
            return "unclear", f"step {step}: comfort KPI {'present' if comfort else 'missing'}"
        if step > 5e-3 and "comfort filter" not in err:
            return "unclear", f"step {step}: no warning that the comfort KPI is left out"
        return "ok", ""

    def _golden(self, folder: Path) -> tuple[str, str]:
        from orchestrator.checks.golden import read_reference
        from plant_fmu.errors import InputError

        rng = self.rng
        rows = [[f"{k * 1e-3!r}", f"{math.sin(k / 7)!r}", f"{math.cos(k / 5)!r}"] for k in range(rng.randint(0, 40))]
        header = ["time", "plant.x_cw", "plant.F_dyn"]
        bad_cell = None
        for _ in range(rng.choice([0, 1, 1, 2])):
            if rows:
                r, c = rng.randrange(len(rows)), rng.randrange(3)
                word = rng.choice(["abc", "1,5", "--", "x1", "0x10", "1e3e", "NaNa", "true"])
                rows[r][c] = word
                bad_cell = (r, c) if bad_cell is None or (r, c) < bad_cell else bad_cell
        text = "\n".join([",".join(header), *(",".join(r) for r in rows)]) + "\n"
        path = folder / rng.choice(["ref.csv", "r%s.csv", "ref ü.csv"])
        path.write_text(text, encoding="utf-8")
        try:
            data = read_reference(path)
        except InputError as exc:
            msg = str(exc)
            if bad_cell is None or "\n" in msg or not msg.startswith(f"{path}: ") or "line " not in msg:
                return "unclear", f"{msg!r} (bad cell {bad_cell})"
            return "refused", ""
        except Exception as exc:  # noqa: BLE001
            return "traceback", f"{path}: {type(exc).__name__}: {exc}"
        if bad_cell is not None:
            return "unclear", f"a text cell at {bad_cell} was accepted: {data.dtypes.to_dict()}"
        return "ok", ""

    def _parts(self, folder: Path) -> tuple[str, str]:
        import pyarrow as pa
        import pyarrow.parquet as pq

        from orchestrator.sweep import store
        from orchestrator.sweep.spec import spec_from_dict

        rng = self.rng
        spec_data = {"scenario": "passive-bump", "engine": "reference", "stop_time": 0.5,
                     "grid": {"plant.m_c": [90.0, 100.0]}}
        spec = spec_from_dict(spec_data, "<fuzz>")
        parts = folder / "out" / "parts"
        parts.mkdir(parents=True)
        junk = 0
        for k in range(rng.randint(1, 4)):
            name = parts / f"part-{k:020d}-1-{k:05d}.parquet"
            kind = rng.choice(["foreign", "garbage", "empty", "int_ids", "no_error"])
            junk += 1
            if kind == "foreign":
                pq.write_table(pa.table({"x": [1.0, 2.0], "y": ["a", "b"]}), name)
            elif kind == "garbage":
                name.write_bytes(bytes(rng.randrange(256) for _ in range(rng.randrange(0, 300))))
            elif kind == "empty":
                name.write_bytes(b"")
            elif kind == "int_ids":
                pq.write_table(pa.table({"point_id": [1, 2], "error": [None, None]}), name)
            else:
                pq.write_table(pa.table({"point_id": ["0" * 16]}), name)
        points = spec.points()
        complete = rng.random() < 0.6
        if complete:  # every point done already: the resume runs nothing (no Dask), only consolidates
            store.write_part(folder / "out", [{"point_id": p.point_id, "error": None, "F_dyn_rms": 1.0,
                                               **p.coords} for p in points])
        try:
            rows = store.read_parts(folder / "out")
            store.done_ids(rows, retry_failed=rng.random() < 0.5)
            store.consolidate(folder / "out", [p.point_id for p in points])
        except Exception as exc:  # noqa: BLE001
            return "traceback", f"{junk} junk part(s): {type(exc).__name__}: {exc}"
        if complete:
            spec_file = folder / "spec.json"
            spec_file.write_text(json.dumps(spec_data))
            code, err, _ = self._main(["sweep", str(spec_file), "--out", str(folder / "out"), "--quiet"])
            if code != 0:
                return "unclear", f"resume with {junk} junk part(s): exit {code}: {err[-300:]}"
        return "ok", ""

    def _spec(self, folder: Path) -> tuple[str, str]:
        from orchestrator.sweep import spec as spec_mod
        from plant_fmu.errors import InputError

        most = getattr(spec_mod, "MAX_POINTS", 10**6)

        rng = self.rng
        names = ["m_c", "m_w", "c_c", "c_w", "d_w", "n_sub", "noise_seed", "tire_lift_off"]
        grid = {}
        for name in rng.sample(names[:7], rng.randint(1, 7)):
            grid[f"plant.{name}"] = list(range(1, rng.choice([2, 3, 10, 30, 100]) + 1))
        data = {"scenario": "passive-bump", "engine": "reference", "stop_time": 0.5, "grid": grid}
        if rng.random() < 0.3:
            data["seeds"] = list(range(rng.choice([1, 10, 1000])))
            data["seed_parameter"] = "plant.noise_seed"
            grid.pop("plant.noise_seed", None)
        path = folder / "spec.json"
        path.write_text(json.dumps(data))
        n = math.prod(len(v) for v in grid.values()) * len(data.get("seeds", [0]))  # counted here, not by the code
        try:
            spec_mod.load_spec(path)
        except InputError as exc:
            msg = str(exc)
            if n > most and not (msg.startswith(f"{path}: the sweep has {n:,} points") and "\n" not in msg):
                return "unclear", f"{n} points: {msg[:300]}"
            return "refused", ""
        except MemoryError:
            return "unclear", f"{n} points: MemoryError"
        if n > most:
            return "unclear", f"{n} points accepted"
        return "ok", ""

    def _ssp(self, folder: Path) -> tuple[str, str]:
        import tempfile

        from orchestrator.cosim.exchange.ssp import archive as ssp_archive
        from orchestrator.cosim.exchange.ssp import load_ssp

        rng = self.rng
        good = self._ssp_file()
        data = bytearray(good.read_bytes())
        target = folder / rng.choice(["rig.ssp", "r%s.ssp", "rig ü.ssp"])
        kind = rng.choice(["deflate", "truncate", "bomb", "cache", "nossd", "unsafe", "good"])
        expect: tuple[str, ...] = ()
        if kind == "deflate":
            with zipfile.ZipFile(good) as zf:
                info = rng.choice([i for i in zf.infolist() if i.compress_size > 64])
            start = info.header_offset + 30 + len(info.filename.encode()) + len(info.extra)
            for k in range(start + 8, start + 8 + rng.randint(4, 40)):
                data[k] ^= rng.randrange(1, 256)
            target.write_bytes(bytes(data))
            expect = ("broken zip archive", str(target))
        elif kind == "truncate":
            target.write_bytes(bytes(data[: rng.randrange(30, len(data) - 30)]))
            expect = (str(target),)
        elif kind == "bomb":
            with zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as zf:
                with zipfile.ZipFile(good) as src:
                    for info in src.infolist():
                        zf.writestr(info.filename, src.read(info))
                zf.writestr("resources/zeros.bin", b"\0" * ((2 << 20) + 64))
            expect = ("unpack to", str(target))
        elif kind == "nossd":
            with zipfile.ZipFile(target, "w") as zf:
                zf.writestr("other.xml", "<x/>")
            expect = ("no SystemStructure.ssd", str(target))
        elif kind == "unsafe":
            with zipfile.ZipFile(target, "w") as zf:
                zf.writestr("SystemStructure.ssd", "<x/>")
                zf.writestr(rng.choice(["../evil.txt", "/abs.txt", "c:evil"]), "x")
            expect = ("unsafe paths", str(target))
        else:
            target.write_bytes(bytes(data))
        if kind == "cache":  # a cached member damaged (or removed) after an earlier extraction
            load_ssp(target)
            cached = Path(tempfile.gettempdir()) / "suspension-ssp" / hashlib.sha256(bytes(data)).hexdigest()
            member = rng.choice([p for p in cached.rglob("*") if p.is_file()])
            if rng.random() < 0.5:
                raw = member.read_bytes()
                member.write_bytes(bytes(b ^ 0x01 for b in raw[:16]) + raw[16:])
            else:
                member.unlink()
        bomb_limit = getattr(ssp_archive, "MAX_SSP_BYTES", None)
        if kind == "bomb":
            ssp_archive.MAX_SSP_BYTES = 1 << 20  # a small bound, so the bomb stays cheap to build
        try:
            code, err, _ = self._main(["run", str(target), "--stop-time", "0.05", "--out", str(folder / "o")])
        finally:
            if bomb_limit is not None:
                ssp_archive.MAX_SSP_BYTES = bomb_limit
        half = [p for p in (Path(tempfile.gettempdir()) / "suspension-ssp").glob(".*") if p.is_dir()]
        if kind in ("good", "cache"):
            if code != 0:
                return "unclear", f"{kind}: exit {code}: {err[-300:]}"
            return ("unclear", f"half extractions left: {half}") if half else ("ok", "")
        return self._clear(code, err, *expect)

    def _steps(self, folder: Path) -> tuple[str, str]:
        text = self.rng.choice(["0", "-1", "nan", "inf", "1,0", "0.5,-0.5", "-0", "1e-400", "0,0,0", "-inf"])
        code, err, _ = self._main(["coupling-study", f"--steps={text}"])  # "=": a value may start with "-"
        return self._clear(code, err, f"--steps {text}", "is not a positive step")

    def _sigterm(self, folder: Path) -> tuple[str, str]:
        """SIGTERM to a ``suspension run`` process (a process of its own: the signal's default action
        ends a process): every other case at a random moment (start-up, the run, the exit: whatever
        the machine's speed makes of it), the others while the run is held at a random tick
        (``SUSPENSION_TEST_HOLD``), so that a run stopped in the middle is among the cases on any machine."""
        import os
        import signal
        import subprocess
        import time

        from helpers import hold_env, wait_for_hold

        rng = self.rng
        out = folder / "o"
        fmt = rng.choice(self.formats)
        extra = ["--format", fmt] if len(self.formats) > 1 else []
        self._sigterms = getattr(self, "_sigterms", 0) + 1
        held = self._sigterms % 2 == 0
        hold = folder / "held"
        env = hold_env(hold, rng.randrange(1, 3999)) if held else dict(os.environ)
        proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", "run", "passive-P1", "--stop-time", "4",
                                 *extra, "--out", str(out)], cwd=ROOT, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, env=env)
        if held:
            wait_for_hold(hold, proc)
            delay = -1.0  # held: the moment is the tick
        else:
            delay = rng.uniform(0.5, 6.0)
            time.sleep(delay)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=120)
        code = proc.returncode
        left = self._leftovers(out)
        if left:
            return "unclear", f"SIGTERM after {delay:.2f} s: exit {code}, left {left}"
        if held:  # stopped in the middle of the run: exit 143, the partial result kept and said
            part = out / f"passive-P1.partial.{fmt}"
            if code != 143 or not part.is_file():
                kept = "kept" if part.is_file() else "lost"
                return "unclear", f"SIGTERM to a held run: exit {code}, {part.name} {kept}"
            return self._clear(code, err, "terminated", codes=(143,))
        if code == 0:
            return "ok", ""
        if code == -signal.SIGTERM and not (out.exists() and any(out.iterdir())):
            return "ok", ""  # before the command started (interpreter start-up): nothing begun, nothing left
        done = {f"passive-P1.{fmt}", f"passive-P1.{fmt}.json"}
        if code == -signal.SIGTERM and out.is_dir() and {p.name for p in out.iterdir()} == done:
            return "ok", ""  # after the result was written whole (interpreter shut-down restores the default action)
        if code != 143:
            return "unclear", f"SIGTERM after {delay:.2f} s: exit {code}: {err[-300:]}"
        part = out / f"passive-P1.partial.{fmt}"
        if "kept the" in err and not part.is_file():
            return "unclear", f"says it kept {part}, which is not there"
        return self._clear(code, err, "terminated", codes=(143,))

    def _set_input(self, folder: Path) -> tuple[str, str]:
        ref = self.rng.choice(["plant.x_g", "plant.xd_g", "plant.F", "actuator.u_v"])
        code, err, _ = self._main(["run", "passive-bump", "--set", f"{ref}=1", "--stop-time", "0.05", "--out",
                                   str(folder / "o")])
        if ref == "actuator.u_v":  # an input no connection feeds: a fixed value, it runs
            return ("ok", "") if code == 0 else ("unclear", f"--set {ref}: exit {code}: {err[-300:]}")
        if "passive_rig.json: instances" in err:
            return "unclear", f"--set {ref}: blames the bundled system: {err[-300:]}"
        return self._clear(code, err, f"--set {ref}", "is an input fed by the connection")

    def _missing_fmu(self, folder: Path) -> tuple[str, str]:
        sc = self._system(folder)
        system = json.loads((folder / "rig.json").read_text())
        gone = self.rng.choice(["plant", "road", "actuator"])
        system["instances"][gone]["fmu"] = str(folder / "gone" / "X.fmu")
        (folder / "rig.json").write_text(json.dumps(system))
        extra = self.rng.choice([[], ["--set", "plant.m_c=100"], ["--set", f"{gone}.nothing=1"]])
        code, err, _ = self._main(["run", str(sc), *extra, "--out", str(folder / "o")])
        return self._clear(code, err, "X.fmu not found", "SUSPENSION_FMU_DIR", "build-fmus --dest")


def main(argv: list[str]) -> int:
    seed, n_fmu, n_cli, work = int(argv[0]), int(argv[1]), int(argv[2]), Path(argv[3])
    n_more = int(argv[4]) if len(argv) > 4 else 0
    work.mkdir(parents=True, exist_ok=True)
    counts: dict[str, dict[str, int]] = {"fmu": {}, "cli": {}, "more": {}}
    classes: dict[str, dict[str, int]] = {}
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
    more = MoreFuzzer(random.Random(seed + 2), work / "more")
    (work / "more" / "ssp").mkdir(parents=True, exist_ok=True)
    for i in range(n_more):
        print(f"more case {i}", file=sys.stderr, flush=True)
        kind, outcome, note = more.case(i)
        counts["more"][outcome] = counts["more"].get(outcome, 0) + 1
        classes.setdefault(kind, {})
        classes[kind][outcome] = classes[kind].get(outcome, 0) + 1
        if outcome not in ("ok", "refused"):
            bad.append(note)
        shutil.rmtree(work / "more" / f"m{i}", ignore_errors=True)
    print(json.dumps({"seed": seed, "counts": counts, "classes": classes, "bad": bad}))
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    import tempfile

    # the SSP cache of the run's own temporary folder, not the machine's
    tempfile.tempdir = str(Path(sys.argv[4]) / "tmp") if len(sys.argv) > 4 else None
    if tempfile.tempdir:
        Path(tempfile.tempdir).mkdir(parents=True, exist_ok=True)
    sys.exit(main(sys.argv[1:]))  # the committed FMUs' runtime leaves the process clean
