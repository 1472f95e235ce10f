"""Speed of the co-simulation against the floor of any pythonfmu loop, measured in one run.

    python bench/bench_cosim.py [--stop-time 20] [--rounds 3] [--no-libcosim] [--fmi-only]

* **floor**: trivial pythonfmu FMUs (3 inputs, 3 outputs, an empty ``do_step``), built on the
  fly, stepped through raw ctypes (``fmi2SetReal`` + ``fmi2DoStep`` + ``fmi2GetReal``): the
  cost of one FMU per macro step that no model code can go below;
* **est-P1**, the five-FMU closed loop (road, plant and actuator with sensor noise, estimator,
  controller), and **passive-P1** (road, plant, actuator), run as users run them: through
  ``suspension run`` with every output recorded, the wall time as its sidecar reports it;
  then once more with the time inside each FMU's calls measured, for the split, and once
  with no-op FMI functions (a C stub compiled on the fly) for the master's own share;
* **libcosim** on the same system exported as SSP (Jacobi), as a ratio;
* **the two runtimes** of the same FMUs: the bundle's own (``fmi2_runtime.c``, in ``fmus/``)
  and pythonfmu 0.7's binary put in its place (:func:`orchestrator.fmubuild.build.with_pythonfmu_binary`):
  the cost of each FMI call made from C (a timing loop compiled on the fly; an empty
  ``fmi2GetReal`` is the runtime's own cost per call), each FMU's step, the five-FMU step
  against the model arithmetic inside it, and est-P1/passive-P1 through ``suspension run``;
* **FMI 2 and FMI 3**: est-P1 and passive-P1 through ``suspension run`` with the FMUs of ``fmus/``
  and with those of ``fmus/fmi3/`` (``--fmi 3``), interleaved; their results are equal bit for bit
  (checked here too). ``--fmi-only`` measures only this.

Every measurement is repeated ``--rounds`` times, interleaved, and the best kept. Prints µs
per macro step and the ratios; asserts nothing (these machines are noisy: compare numbers
measured in the same run).
"""

from __future__ import annotations

import argparse
import ctypes
import os
import tempfile
import time
from pathlib import Path

from orchestrator.cosim.cloop import PYTHON_LOOP_ENV

TRIVIAL = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class BenchTrivial{k}(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name in ("u1", "u2", "u3"):
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.input))
        for name in ("y1", "y2", "y3"):
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        return True
'''


def floor_us(n_fmus: int, steps: int, work: Path) -> tuple[float, float | None]:
    """µs per macro step of ``n_fmus`` trivial pythonfmu FMUs (setReal + doStep + getReal each):
    through raw ctypes calls from Python, and through the master's compiled loop (None when it
    is not built)."""
    import subprocess
    import sys

    import numpy as np
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    from orchestrator.cosim import cloop

    slaves = []
    work.mkdir(parents=True, exist_ok=True)
    for k in range(n_fmus):
        script = work / f"bench_trivial_{k}.py"
        script.write_text(TRIVIAL.format(k=k))
        subprocess.run([sys.executable, "-I", "-c", "from pythonfmu.builder import FmuBuilder; import sys; "
                        "FmuBuilder.build_FMU(sys.argv[1], dest=sys.argv[2])", str(script), str(work)], check=True,
                       capture_output=True)
        fmu = work / f"BenchTrivial{k}.fmu"
        md = read_model_description(str(fmu))
        s = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu), str(work / f"x{k}")),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=f"t{k}")
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        slaves.append(s)
    vr_in = (ctypes.c_uint * 3)(0, 1, 2)
    vr_out = (ctypes.c_uint * 3)(3, 4, 5)
    val_in, val_out = (ctypes.c_double * 3)(), (ctypes.c_double * 3)()
    calls = [(s.dll.fmi2SetReal, s.dll.fmi2DoStep, s.dll.fmi2GetReal, s.component) for s in slaves]
    h = 1e-3
    t0 = time.perf_counter()
    for n in range(steps):
        t = n * h
        for set_real, do_step, get_real, c in calls:
            set_real(c, vr_in, 3, val_in)
            do_step(c, t, h, 1)
            get_real(c, vr_out, 3, val_out)
    wall = time.perf_counter() - t0
    compiled = None
    if cloop.available():
        from orchestrator.cosim.loop import StepRecord

        records = [StepRecord(f"t{k}", c, st, do, get, vr_in, 3, val_in, vr_out, 3, val_out)
                   for k, (st, do, get, c) in enumerate(calls)]
        rows = np.zeros((steps + 1, 0))
        loop = cloop.compile_plan(records, rows, [], h, False)
        t0 = time.perf_counter()
        loop.run(steps, 2 * steps)
        compiled = 1e6 * (time.perf_counter() - t0) / steps
    for s in slaves:
        s.terminate()
        s.freeInstance()
    return 1e6 * wall / steps, compiled


def through_cli(scenario: str, stop: float, out: Path) -> dict:
    """``suspension run`` as a user runs it; returns its sidecar."""
    from orchestrator.cli import main
    from orchestrator.results import read_result_meta

    assert main(["run", scenario, "--stop-time", repr(stop), "--out", str(out)]) == 0
    return read_result_meta(out / f"{scenario}.csv")


def clock_overhead(n: int = 200_000) -> float:
    """Seconds per call that the timing wrapper adds inside its clocked region, from a no-op
    ctypes call wrapped the same way (``Execution(timing=True)``)."""
    from orchestrator.cosim.slave import timed

    libc = ctypes.CDLL(None)
    noop = libc.memccpy  # four arguments like fmi2SetReal, fmi2DoStep, fmi2GetReal; copies 0 bytes
    noop.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int, ctypes.c_size_t]
    buf = ctypes.create_string_buffer(8)
    probe = type("Probe", (), {})()
    wrapped = timed(probe, noop)
    best = float("inf")
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(n):
            noop(buf, buf, 0, 0)
        bare = (time.perf_counter() - t0) / n
        probe.time_in_fmu = 0.0
        t0 = time.perf_counter()
        for _ in range(n):
            wrapped(buf, buf, 0, 0)
        best = min(best, probe.time_in_fmu / n - bare)
    return best


def split(scenario: str, stop: float, inner: float) -> tuple[float, dict[str, float]]:
    """The timed run's µs per step and the µs per step inside each FMU's calls (every FMI call
    clocked, the clock's own cost ``inner`` per call taken out)."""
    from orchestrator.cosim.master import Execution
    from orchestrator.cosim.scenarios import load_scenario

    sc = load_scenario(scenario)
    steps = round(stop / sc.system.step)
    t0 = time.perf_counter()
    res = Execution(sc.system, timing=True).run(stop)
    wall = time.perf_counter() - t0
    inside = res.meta["time_in_fmus_s"]
    calls = res.meta["fmi_calls"]
    per_fmu = {n: 1e6 * (v - calls[n] * inner) / steps for n, v in inside.items()}
    return 1e6 * wall / steps, per_fmu


NOOP_C = """
int set_real(void* c, const unsigned int* vr, unsigned long n, const double* v) { return 0; }
int do_step(void* c, double t, double h, int flag) { return 0; }
int get_real(void* c, const unsigned int* vr, unsigned long n, double* v) { return 0; }
"""


TIMING_C = r"""
#include <stddef.h>
#include <time.h>
typedef int (*set_fn)(void *, const unsigned *, size_t, const double *);
typedef int (*step_fn)(void *, double, double, int);
typedef int (*get_fn)(void *, const unsigned *, size_t, double *);
static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec + 1e-9 * t.tv_nsec; }
/* On one instance, n calls in a row of each: fmi2SetReal, fmi2DoStep (from t = t0), fmi2GetReal and an
   empty fmi2GetReal; the seconds of each block into out[0..3]. Returns the worst status. */
int time_calls(void *set, void *step, void *get, void *c, const unsigned *in_vr, size_t n_in, const double *in_val,
               const unsigned *out_vr, size_t n_out, double *out_val, double t0, double h, long n, double *out)
{
    long k;
    int worst = 0, s;
    double start;
#define BLOCK(slot, call) start = now(); \
    for (k = 0; k < n; k++) { s = (call); if (s > worst) worst = s; } out[slot] = now() - start
    BLOCK(0, ((set_fn)set)(c, in_vr, n_in, in_val));
    BLOCK(1, ((step_fn)step)(c, t0 + k * h, h, 1));
    BLOCK(2, ((get_fn)get)(c, out_vr, n_out, out_val));
    BLOCK(3, ((get_fn)get)(c, out_vr, 0, out_val));
    return worst;
}
/* n macro steps of m instances called in turn (setReal, doStep, getReal each): seconds into *out. */
int time_alternating(int m, void **set, void **step, void **get, void **c, const unsigned **in_vr, const size_t *n_in,
                     const double **in_val, const unsigned **out_vr, const size_t *n_out, double **out_val, double t0,
                     double h, long n, double *out)
{
    long k;
    int j, worst = 0, s;
    double start = now();
    for (k = 0; k < n; k++)
        for (j = 0; j < m; j++) {
            s = ((set_fn)set[j])(c[j], in_vr[j], n_in[j], in_val[j]); if (s > worst) worst = s;
            s = ((step_fn)step[j])(c[j], t0 + k * h, h, 1); if (s > worst) worst = s;
            s = ((get_fn)get[j])(c[j], out_vr[j], n_out[j], out_val[j]); if (s > worst) worst = s;
        }
    *out = now() - start;
    return worst;
}
"""


def runtime_calls(fmu_dir: Path, steps: int, work: Path) -> dict[str, list[float]]:
    """Per FMU of ``fmu_dir``: µs per fmi2SetReal (every Real input), fmi2DoStep, fmi2GetReal
    (every Real output) and empty fmi2GetReal, called from C on one instance with its start
    values and every input 1e-3 (a moving road: the plant's common path), after 100 steps."""
    import shutil
    import subprocess

    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    from orchestrator.fmubuild.build import SLAVES

    work.mkdir(parents=True, exist_ok=True)
    lib_path = work / "libtiming.so"
    if not lib_path.exists():
        (work / "timing.c").write_text(TIMING_C)
        subprocess.run([shutil.which("cc") or "cc", "-O2", "-shared", "-fPIC", "-o", str(lib_path),
                        str(work / "timing.c")], check=True)
    lib = ctypes.CDLL(str(lib_path))
    lib.time_calls.restype = lib.time_alternating.restype = ctypes.c_int
    found = {}
    live = []
    for slave in SLAVES:
        fmu = fmu_dir / f"{slave.model}.fmu"
        md = read_model_description(str(fmu))
        ins = [v.valueReference for v in md.modelVariables if v.causality == "input" and v.type == "Real"]
        outs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
        s = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu), str(work / f"{fmu_dir.name}-{slave.model}")),
                      modelIdentifier=slave.model, instanceName=slave.model)
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        vi, vo = (ctypes.c_uint * max(1, len(ins)))(*ins), (ctypes.c_uint * len(outs))(*outs)
        xi = (ctypes.c_double * max(1, len(ins)))(*([1e-3] * len(ins)))
        xo, res = (ctypes.c_double * len(outs))(), (ctypes.c_double * 4)()
        fn = [ctypes.cast(f, ctypes.c_void_p) for f in (s.dll.fmi2SetReal, s.dll.fmi2DoStep, s.dll.fmi2GetReal)]
        args = (ctypes.c_void_p(s.component), vi, ctypes.c_size_t(len(ins)), xi, vo, ctypes.c_size_t(len(outs)), xo)
        for t0, n in ((0.0, 100), (0.1, steps)):  # warm up (the first steps take the guarded path), then time
            worst = lib.time_calls(*fn, *args, ctypes.c_double(t0), ctypes.c_double(1e-3), ctypes.c_long(n), res)
            if worst > 1:
                raise RuntimeError(f"{fmu}: an FMI call returned status {worst} in the timing loop")
        found[slave.model] = [1e6 * res[k] / steps for k in range(4)]
        live.append((s, fn, vi, len(ins), xi, vo, len(outs), xo))
    # the five in turn, as a master calls them (each its own code: caches and predictors see five FMUs)
    m = len(live)

    def arr(kind, items):
        return (kind * m)(*items)

    vp = ctypes.c_void_p
    worst = lib.time_alternating(
        m, arr(vp, [x[1][0] for x in live]), arr(vp, [x[1][1] for x in live]), arr(vp, [x[1][2] for x in live]),
        arr(vp, [x[0].component for x in live]), arr(ctypes.POINTER(ctypes.c_uint), [x[2] for x in live]),
        arr(ctypes.c_size_t, [x[3] for x in live]), arr(ctypes.POINTER(ctypes.c_double), [x[4] for x in live]),
        arr(ctypes.POINTER(ctypes.c_uint), [x[5] for x in live]), arr(ctypes.c_size_t, [x[6] for x in live]),
        arr(ctypes.POINTER(ctypes.c_double), [x[7] for x in live]), ctypes.c_double(0.1 + steps * 1e-3),
        ctypes.c_double(1e-3), ctypes.c_long(steps), res)  # on from where the loops above ended
    if worst > 1:
        raise RuntimeError(f"{fmu_dir}: an FMI call returned status {worst} in the alternating loop")
    found["alternating"] = [1e6 * res[0] / steps, 0.0, 0.0, 0.0]
    for s, *_ in live:
        s.terminate()
        s.freeInstance()
    return found


def master_own_us(scenario: str, stop: float, work: Path) -> tuple[float, str] | None:
    """µs per step of the master's own work and which loop ran: its macro-step loop (copies,
    unit conversions, recording, progress) run once more with every FMI call replaced by a C
    function that does nothing, minus those same no-op calls made alone from Python (the
    Python loop's ctypes calls; the compiled loop's calls cost nanoseconds and count as its
    own). None without a C compiler."""
    import shutil
    import subprocess
    from dataclasses import replace

    from orchestrator.cosim import execution
    from orchestrator.cosim.scenarios import load_scenario

    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        return None
    work.mkdir(parents=True, exist_ok=True)
    (work / "noop.c").write_text(NOOP_C)
    subprocess.run([cc, "-O2", "-shared", "-fPIC", "-o", str(work / "libnoop.so"), str(work / "noop.c")], check=True)
    lib = ctypes.CDLL(str(work / "libnoop.so"))
    ptr = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint), ctypes.c_size_t, ctypes.POINTER(ctypes.c_double)]
    for fn, args in ((lib.set_real, ptr), (lib.get_real, ptr),
                     (lib.do_step, [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int])):
        fn.argtypes, fn.restype = args, ctypes.c_int
    step = execution.Execution._step
    found: dict[str, float] = {}

    def measuring(self, n_steps, stop_requested):
        real = self._records
        self._records = {n: replace(r, set_real=lib.set_real, do_step=lib.do_step, get_real=lib.get_real)
                         for n, r in real.items()}
        t0 = time.perf_counter()
        step(self, n_steps, stop_requested)
        found["loop"] = time.perf_counter() - t0
        found["steps"] = n_steps
        found["kind"] = self.loop_kind
        self._records = real
        if self.loop_kind == "compiled":  # C calling C: the calls themselves cost nanoseconds, all the master's
            found["calls"] = 0.0
            return step(self, min(n_steps, 1), stop_requested)
        calls = [(r.component, r.in_vr, r.n_in, r.in_val, r.out_vr, r.n_out, r.out_val) for r in real.values()]
        set_real, do_step, get_real = lib.set_real, lib.do_step, lib.get_real
        t0 = time.perf_counter()
        for n in range(n_steps):
            t = n * h
            for comp, in_vr, n_in, in_val, out_vr, n_out, out_val in calls:
                if n_in:
                    set_real(comp, in_vr, n_in, in_val)
                do_step(comp, t, h, 1)
                if n_out:
                    get_real(comp, out_vr, n_out, out_val)
        found["calls"] = time.perf_counter() - t0
        return step(self, min(n_steps, 1), stop_requested)

    sc = load_scenario(scenario)
    h = sc.system.step
    execution.Execution._step = measuring
    try:
        execution.Execution(sc.system).run(stop)
    finally:
        execution.Execution._step = step
    return 1e6 * (found["loop"] - found["calls"]) / found["steps"], found["kind"]


def libcosim_us(scenario: str, stop: float, work: Path) -> float | None:
    try:
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    except ImportError:
        return None
    from orchestrator.cosim.exchange.ssp import write_ssp
    from orchestrator.cosim.scenarios import load_scenario

    sc = load_scenario(scenario)
    path = write_ssp(sc.system, work / "ssp", stop_time=stop)
    log_output_level(CosimLogLevel.ERROR)
    ex = CosimExecution.from_ssp_file(str(path))
    t0 = time.perf_counter()
    ex.simulate_until(int(round(stop * 1e9)))
    return 1e6 * (time.perf_counter() - t0) / round(stop / sc.system.step)


def fmi_versions(stop: float, rounds: int, work: Path) -> None:
    """est-P1 and passive-P1 through ``suspension run`` on the FMI 2 and the FMI 3 FMUs, interleaved: µs per step
    of each and the ratio (best of ``rounds``); the two CSVs of a scenario must be equal byte for byte."""
    from orchestrator.cosim.fmu_lookup import FMI_ENV

    best: dict[tuple[str, str], float] = {}
    for r in range(rounds):
        for scenario in ("est-P1", "passive-P1"):
            csv = {}
            for fmi in ("2", "3"):
                os.environ[FMI_ENV] = fmi
                try:
                    side = through_cli(scenario, stop, work / f"fmi{fmi}-{scenario}-{r}")
                finally:
                    del os.environ[FMI_ENV]
                us = 1e6 * side["wall_time_s"] / round(stop / 1e-3)
                best[scenario, fmi] = min(us, best.get((scenario, fmi), us))
                csv[fmi] = (work / f"fmi{fmi}-{scenario}-{r}" / f"{scenario}.csv").read_bytes()
            assert csv["2"] == csv["3"], f"{scenario}: the FMI 3 result differs from the FMI 2 one"
    for scenario in ("est-P1", "passive-P1"):
        a, b = best[scenario, "2"], best[scenario, "3"]
        print(f"{scenario} through suspension run: FMI 2 {a:.1f} us per step ({1e3 / a:.1f}x real time), FMI 3 "
              f"{b:.1f} us ({1e3 / b:.1f}x real time): FMI 3 takes {b / a:.3f}x the time; results equal byte for "
              f"byte (best of {rounds}, {stop:g} s each)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop-time", type=float, default=20.0)
    ap.add_argument("--rounds", type=int, default=3, help="repeat every measurement, keep the best (default 3)")
    ap.add_argument("--no-libcosim", action="store_true")
    ap.add_argument("--fmi-only", action="store_true", help="only the FMI 2 against FMI 3 runs")
    args = ap.parse_args()
    stop, rounds = args.stop_time, max(1, args.rounds)
    if args.fmi_only:
        with tempfile.TemporaryDirectory(prefix="bench-cosim-") as tmp:
            fmi_versions(stop, rounds, Path(tmp))
        return
    with tempfile.TemporaryDirectory(prefix="bench-cosim-") as tmp:
        work = Path(tmp)
        t0 = time.perf_counter()
        from orchestrator.cosim.master import Execution
        from orchestrator.cosim.scenarios import load_scenario

        sc = load_scenario("est-P1")
        Execution(sc.system).run(0.001)  # imports, first instantiation
        t_first = time.perf_counter() - t0
        inst = []
        for _ in range(rounds):
            t1 = time.perf_counter()
            Execution(sc.system).run(0.001)
            inst.append(time.perf_counter() - t1)
        print(f"five FMUs: instantiate, initialise, one step, free: {min(inst):.3f} s (first time in the process "
              f"{t_first:.2f} s)")
        overhead = clock_overhead()
        floors: dict[int, list[tuple]] = {3: [], 5: []}
        runs: dict[str, list] = {"est-P1": [], "passive-P1": []}
        python_loop: dict[str, list[float]] = {"est-P1": [], "passive-P1": []}
        for r in range(rounds):  # interleaved, so that a slow spell of the machine hits every number alike
            for n in floors:
                floors[n].append(floor_us(n, max(2000, int(stop * 1000) // 2), work / f"floor{n}-{r}"))
            for scenario in runs:
                side = through_cli(scenario, stop, work / f"{scenario}-{r}")
                us = 1e6 * side["wall_time_s"] / round(stop / 1e-3)
                runs[scenario].append((us, side["realtime_factor"], *split(scenario, stop, overhead),
                                       master_own_us(scenario, stop, work / "noop"), side.get("master_loop")))
                os.environ[PYTHON_LOOP_ENV] = "1"
                try:
                    side = through_cli(scenario, stop, work / f"{scenario}-{r}-py")
                finally:
                    del os.environ[PYTHON_LOOP_ENV]
                python_loop[scenario].append(1e6 * side["wall_time_s"] / round(stop / 1e-3))
        # the two runtimes of the same FMUs: per call from C, and through suspension run
        from orchestrator.fmubuild.build import ROOT, carries_runtime, with_pythonfmu_binary

        ours = ROOT / "fmus"
        theirs = work / "pythonfmu-binary"
        for f in sorted(ours.glob("*.fmu")):
            with_pythonfmu_binary(f, theirs)
        native = all(carries_runtime(f) for f in ours.glob("*.fmu"))
        per_call: dict[str, list[dict]] = {"native": [], "pythonfmu": []}
        via_cli: dict[str, dict[str, list[float]]] = {"native": {"est-P1": [], "passive-P1": []},
                                                      "pythonfmu": {"est-P1": [], "passive-P1": []}}
        for r in range(rounds):
            for kind, folder in (("native", ours), ("pythonfmu", theirs)):
                # a folder per call: a process must not overwrite the compiled modules it has loaded
                per_call[kind].append(runtime_calls(folder, max(2000, int(stop * 1000) // 2),
                                                    work / f"calls-{kind}-{r}"))
                os.environ["SUSPENSION_FMU_DIR"] = str(folder)
                try:
                    for scenario in via_cli[kind]:
                        side = through_cli(scenario, stop, work / f"{kind}-{scenario}-{r}")
                        via_cli[kind][scenario].append(1e6 * side["wall_time_s"] / round(stop / 1e-3))
                finally:
                    del os.environ["SUSPENSION_FMU_DIR"]
        floor = {n: min(f for f, _ in v) for n, v in floors.items()}
        same_caller = {n: min((c for _, c in v if c is not None), default=None) for n, v in floors.items()}
        for n, f in floor.items():
            line = (f"floor, {n} trivial pythonfmu FMUs through raw ctypes: {f:.1f} us per macro step "
                    f"({f / n:.1f} us per FMU; best of {rounds})")
            if same_caller[n] is not None:
                line += (f"; through the master's compiled loop: {same_caller[n]:.1f} us "
                         f"({same_caller[n] / n:.1f} per FMU)")
            print(line)
        for scenario, n in (("est-P1", 5), ("passive-P1", 3)):
            best = min(runs[scenario], key=lambda x: x[0])
            us, rtf, kind = best[0], best[1], best[5]
            timed = min(runs[scenario], key=lambda x: x[2])
            _, _, total, per_fmu, _, _ = timed
            own = [x[4] for x in runs[scenario] if x[4] is not None]
            py = min(python_loop[scenario])
            print(f"{scenario}, {n} FMUs, suspension run (every output recorded, {kind} loop): {us:.1f} us per step, "
                  f"{rtf:.1f}x real time, {us / floor[n]:.2f}x the floor (best of {rounds})")
            if same_caller[n] is not None:
                print(f"    against the floor through the same compiled loop: {us / same_caller[n]:.2f}x")
            print(f"    the same with the master's Python loop ({PYTHON_LOOP_ENV}=1): {py:.1f} us per step, "
                  f"{py / floor[n]:.2f}x the floor; the compiled loop is {py / us:.2f}x faster")
            print(f"    inside each FMU's calls (Python loop, every FMI call clocked, {total:.1f} us/step): "
                  + ", ".join(f"{k} {v:.1f}" for k, v in per_fmu.items()))
            if own:
                own_us, own_kind = min(own)
                print(f"    master's own work ({own_kind} loop with no-op FMI calls, less the calls made from Python): "
                      f"{own_us:.1f} us per step, {100 * own_us / us:.0f} % of the step")
            if not args.no_libcosim:
                lc = libcosim_us(scenario, stop, work / f"lc-{scenario}")
                if lc is not None:
                    print(f"    libcosim, same system from SSP: {lc:.1f} us per step, {lc / us:.1f}x ours")
        print(f"runtimes (fmus/ {'carry the bundle' + chr(39) + 's runtime' if native else 'carry another binary'}; "
              f"the same FMUs with pythonfmu's binary; best of {rounds}):")
        best = {k: {m: [min(r[m][i] for r in v) for i in range(4)] for m in v[0]} for k, v in per_call.items()}
        turns = {k: v.pop("alternating")[0] for k, v in best.items()}
        for kind in ("native", "pythonfmu"):
            empty = min(v[3] for v in best[kind].values())
            print(f"    {kind}: an empty fmi2GetReal (the runtime's own cost per call) {empty:.2f} us; per FMU "
                  "setReal/doStep/getReal: " + ", ".join(f"{m} {a:.2f}/{b:.2f}/{c:.2f}"
                                                          for m, (a, b, c, _) in best[kind].items()))
        for kind in ("native", "pythonfmu"):
            step = sum(a + b + c for a, b, c, _ in best[kind].values())
            model = sum(max(0.0, b - e) for _, b, _, e in best[kind].values())
            print(f"    {kind}: five-FMU step called from C {step:.1f} us (each FMU in a loop of its own; "
                  f"{turns[kind]:.1f} us with the five in turn), of which the model arithmetic (doStep less an empty "
                  f"call) {model:.1f} us and the runtime {step - model:.1f} us")
        for scenario in ("est-P1", "passive-P1"):
            a, b = min(via_cli["native"][scenario]), min(via_cli["pythonfmu"][scenario])
            print(f"    {scenario} through suspension run: native {a:.1f} us per step ({1e3 / a:.1f}x real time), "
                  f"pythonfmu's binary {b:.1f} us ({1e3 / b:.1f}x real time): {b / a:.2f}x faster")
        fmi_versions(stop, rounds, work)

if __name__ == "__main__":
    main()
