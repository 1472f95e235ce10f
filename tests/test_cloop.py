"""The master's compiled macro-step loop (orchestrator/cosim/_cloop.c) against its Python loop:
the same results bit for bit, the same progress, the same refusals and partial results."""

from __future__ import annotations

import math
from ctypes import CFUNCTYPE, POINTER, c_double, c_int, c_size_t, c_uint, c_void_p
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from orchestrator.cosim import cloop
from orchestrator.cosim.execution import CoSimulationError, Execution
from orchestrator.cosim.loop import StepRecord
from orchestrator.cosim.recording import Blocks
from orchestrator.cosim.scenarios import load_scenario
from orchestrator.cosim.slave import StepRefused

pytestmark = pytest.mark.skipif(not cloop.available(), reason="the compiled loop is not built (no C compiler at "
                                "install time): the master runs its Python loop")


def _run(scenario: str, stop: float, python: bool, monkeypatch, changes=None):
    if python:
        monkeypatch.setenv(cloop.PYTHON_LOOP_ENV, "1")
    else:
        monkeypatch.delenv(cloop.PYTHON_LOOP_ENV, raising=False)
    sc = load_scenario(scenario)
    for key, value in (changes or {}).items():
        sc.system.inputs[key] = value
    seen = []
    ex = Execution(sc.system, progress=lambda t, stop: seen.append(t))
    try:
        res = ex.run(stop)
        return res.data, res.meta["master_loop"], seen, None
    except CoSimulationError as exc:
        return exc.result, ex.loop_kind, seen, (str(exc), exc.time)


@pytest.mark.parametrize("scenario,stop", [("est-bump", 2.0), ("ideal-bump", 2.0), ("passive-P1", 3.0)])
def test_the_compiled_loop_gives_the_python_loops_results_bit_for_bit(scenario, stop, monkeypatch):
    a, kind_a, seen_a, _ = _run(scenario, stop, False, monkeypatch)
    b, kind_b, seen_b, _ = _run(scenario, stop, True, monkeypatch)
    assert (kind_a, kind_b) == ("compiled", "python")
    assert list(a.columns) == list(b.columns)
    assert np.array_equal(a.to_numpy(), b.to_numpy())
    assert seen_a == seen_b and len(seen_a) >= 99  # progress at the same ticks


def test_a_refusal_stops_both_loops_at_the_same_step_with_the_same_partial_result(monkeypatch):
    diverging = {("actuator", "u_v"): 1e4}  # a fixed input within its bound: the rig diverges after a while
    a, kind_a, _, err_a = _run("passive-bump", 2.0, False, monkeypatch, diverging)
    b, kind_b, _, err_b = _run("passive-bump", 2.0, True, monkeypatch, diverging)
    assert (kind_a, kind_b) == ("compiled", "python")
    assert err_a is not None and err_a == err_b and 0 < err_a[1] < 2.0
    assert "fmi2DoStep returned error" in err_a[0]
    assert len(a) == len(b) > 1 and np.array_equal(a.to_numpy(), b.to_numpy(), equal_nan=True)


def test_an_input_that_is_a_function_of_time_runs_the_python_loop(monkeypatch):
    step = {("actuator", "u_v"): {"kind": "step", "value": 1.0, "time": 0.5}}
    a, kind_a, _, _ = _run("passive-bump", 1.0, False, monkeypatch, step)
    assert kind_a == "python" and a["actuator.F"].iloc[-1] > 0


# --- the loop itself, over FMUs made of Python callbacks ---------------------------------

SET = CFUNCTYPE(c_int, c_void_p, POINTER(c_uint), c_size_t, POINTER(c_double))
STEP = CFUNCTYPE(c_int, c_void_p, c_double, c_double, c_int)


class _Fake:
    """An FMU as three C callbacks: y_k = (k + 1) * sum(u) + t, refusing its step at ``fail_at``."""

    def __init__(self, name: str, n_in: int, n_out: int, fail_at: float | None = None, status: int = 3):
        self.name, self.n_in, self.n_out, self.fail_at, self.status = name, n_in, n_out, fail_at, status
        self.u = [0.0] * n_in
        self.y = [0.0] * n_out
        self.in_vr, self.in_val = (c_uint * n_in)(*range(n_in)), (c_double * n_in)()
        self.out_vr, self.out_val = (c_uint * n_out)(*range(n_out)), (c_double * n_out)()
        self.calls: list[str] = []
        self.set_fn, self.step_fn, self.get_fn = SET(self._set), STEP(self._step), SET(self._get)

    def _set(self, comp, vr, n, values):
        self.calls.append("set")
        for i in range(n):
            self.u[vr[i]] = values[i]
        return 0

    def _step(self, comp, t, h, flag):
        self.calls.append(f"step {t!r}")
        if self.fail_at is not None and t >= self.fail_at:
            return self.status
        total = math.fsum(self.u)
        self.y = [(k + 1) * total + t for k in range(self.n_out)]
        return 0

    def _get(self, comp, vr, n, values):
        self.calls.append("get")
        for i in range(n):
            values[i] = self.y[vr[i]]
        return 0

    def entry(self, copies=(), conv=()):
        """The loop's record of this FMU; ``copies`` and ``conv`` name their source FMUs."""
        return StepRecord(self.name, None, self.set_fn, self.step_fn, self.get_fn, self.in_vr, self.n_in, self.in_val,
                          self.out_vr, self.n_out, self.out_val, tuple((k, f.out_val, j) for k, f, j in copies),
                          tuple((k, f.out_val, j, a, b) for k, f, j, a, b in conv))


class _Keep:
    """A recorder that keeps copies of the blocks it is handed."""

    def __init__(self):
        self.blocks = []

    def block(self, first, rows):
        self.blocks.append((first, rows.copy()))


def _loop(kind: str, jacobi: bool, fail_at=None, status=3, steps=50, block=None):
    src = _Fake("src", 0, 3)
    mid = _Fake("mid", 2, 2, fail_at=fail_at, status=status)
    dst = _Fake("dst", 3, 1)
    # copies, and conversions a * v + b with values where a fused multiply-add would round differently
    records = {"src": src.entry(), "mid": mid.entry(copies=[(0, src, 2)], conv=[(1, src, 1, 1 / 3.6, 0.1)]),
               "dst": dst.entry(copies=[(0, mid, 1), (2, src, 0)], conv=[(1, mid, 0, 1e5 + 1 / 7, -273.15)])}
    col_src = [(src.out_val, 0), (src.out_val, 1), (src.out_val, 2), (mid.out_val, 0), (mid.out_val, 1),
               (dst.out_val, 0)]
    keep = _Keep()
    rec = Blocks(block or steps + 1, col_src, [keep] if block else [])
    rec.rows[0] = 0.0  # the master records row 0 before the loop
    rec.done = 0
    ex = Execution.__new__(Execution)  # the step phase alone, over the records
    ex.progress, ex.timing = None, kind == "python"  # the timing mode runs the Python loop
    ex.system = SimpleNamespace(order=["src", "mid", "dst"], step=1e-3, algorithm="jacobi" if jacobi else "gs")
    ex._rec, ex._records, ex._stop_time = rec, records, steps * 1e-3
    ex._watchers = []  # a streamed run: its blocks go to the recorders only
    error = None
    try:
        ex._step(steps, [])
    except StepRefused as exc:
        error = str(exc)
    assert ex.loop_kind == kind
    if block:
        rec.hand_over(rec.done)
        rows = np.concatenate([b for _, b in keep.blocks])
        assert [f for f, _ in keep.blocks] == list(range(0, len(rows), block))  # consecutive blocks
    else:
        rows = rec.rows
    return rows, rec.done, error, [f.calls for f in (src, mid, dst)]


@pytest.mark.parametrize("jacobi", [False, True], ids=["gauss-seidel", "jacobi"])
def test_copies_conversions_and_call_order_are_the_python_loops(jacobi):
    a = _loop("compiled", jacobi)
    b = _loop("python", jacobi)
    assert np.array_equal(a[0], b[0]) and a[1:] == b[1:]
    assert a[1] == 50 and np.isfinite(a[0]).all()


@pytest.mark.parametrize("jacobi", [False, True], ids=["gauss-seidel", "jacobi"])
def test_blocks_handed_over_as_the_run_goes_hold_the_same_ticks(jacobi):
    """Blocks of 7 ticks (stretches end at their borders, 51 ticks in 8 blocks) give the table of a run
    held whole, in both loops, and a refusal hands over the ticks up to the last completed one."""
    whole = _loop("compiled", jacobi)
    for kind in ("compiled", "python"):
        blocks = _loop(kind, jacobi, block=7)
        assert np.array_equal(blocks[0], whole[0]) and blocks[1:] == whole[1:]
    a = _loop("compiled", False, fail_at=0.0205, status=2, block=7)
    b = _loop("compiled", False, fail_at=0.0205, status=2)
    assert a[1] == 21 and len(a[0]) == 22 and np.array_equal(a[0], b[0][:22])


@pytest.mark.parametrize("status,said", [(2, "mid: fmi2DoStep returned discard"),
                                         (4, "mid: fmi2DoStep returned fatal")])
def test_a_refused_step_stops_both_loops_alike(status, said):
    a = _loop("compiled", False, fail_at=0.0205, status=status)
    b = _loop("python", False, fail_at=0.0205, status=status)
    assert a[2] == b[2] == said
    assert a[1] == b[1] == 21  # steps 0 .. 20 done
    assert np.array_equal(a[0], b[0], equal_nan=True) and a[3] == b[3]


def test_a_loop_binary_of_another_version_is_not_called_and_says_so(monkeypatch):
    monkeypatch.setattr(cloop, "VERSION", cloop.VERSION + 1)
    monkeypatch.setattr(cloop, "_FN", [])  # resolve anew
    monkeypatch.setattr(cloop, "_LIB", [])
    with pytest.warns(RuntimeWarning, match=rf"_cloop.*version {cloop.VERSION - 1} of _cloop.c, this code calls "
                                            rf"version {cloop.VERSION}\).*Python loop.*pip install"):
        assert not cloop.available()
    data, kind, _, _ = _run("passive-bump", 0.5, False, monkeypatch)
    assert kind == "python" and len(data) == 501


def test_a_loop_binary_that_does_not_load_is_named_in_a_warning(monkeypatch, tmp_path, recwarn):
    import importlib.util

    broken = tmp_path / "_cloop.cpython-311-x86_64-linux-gnu.so"
    broken.write_bytes(b"not a shared object")
    monkeypatch.setattr(importlib.util, "find_spec", lambda name: SimpleNamespace(origin=str(broken)))
    monkeypatch.setattr(cloop, "_FN", [])
    monkeypatch.setattr(cloop, "_LIB", [])
    assert cloop.steps_function() is None
    assert cloop.steps_function() is None  # resolved once: one warning per process
    said = [str(w.message) for w in recwarn if issubclass(w.category, RuntimeWarning)]
    assert len(said) == 1 and said[0].startswith(f"{broken}: the master's compiled loop cannot be used (")
    assert "Python loop" in said[0]


def test_no_extension_at_all_is_the_python_loop_without_a_word(monkeypatch, recwarn):
    import importlib.util

    monkeypatch.setattr(importlib.util, "find_spec", lambda name: None)  # not built: a supported install
    monkeypatch.setattr(cloop, "_FN", [])
    monkeypatch.setattr(cloop, "_LIB", [])
    assert cloop.steps_function() is None
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]


# --- the GIL: held through the steps for the FMUs that say their calls take it in the calling thread ---

GIL_PROBE = r"""
#include <Python.h>
static int seen[3] = {-1, -1, -1};
/* a doStep that records whether the calling thread holds the GIL (the component is its slot) */
int probe_step(void *c, double t, double h, int flag) { seen[(long)c] = PyGILState_Check(); return 0; }
int probe_seen(long i) { return seen[i]; }
"""


@pytest.fixture(scope="module")
def gil_probe(tmp_path_factory):
    import ctypes
    import subprocess
    import sysconfig

    d = tmp_path_factory.mktemp("gil-probe")
    (d / "probe.c").write_text(GIL_PROBE)
    subprocess.run(["cc", "-O2", "-shared", "-fPIC", "-I", sysconfig.get_paths()["include"], str(d / "probe.c"),
                    "-o", str(d / "probe.so")], check=True)
    lib = ctypes.CDLL(str(d / "probe.so"))
    lib.probe_seen.argtypes, lib.probe_seen.restype = [ctypes.c_long], c_int
    return lib


def _probe_record(lib, slot: int, reentrant: bool) -> StepRecord:
    none = (c_uint * 1)(), (c_double * 1)()
    return StepRecord(f"fmu{slot}", c_void_p(slot), lib.probe_step, lib.probe_step, lib.probe_step, none[0], 0,
                      none[1], none[0], 0, none[1], gil_reentrant=reentrant)


@pytest.mark.parametrize("jacobi", [False, True], ids=["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("reentrant", [(True, False, True), (False, False, False), (True, True, True)],
                         ids=["mixed", "foreign", "own"])
def test_the_gil_is_held_for_the_fmus_that_say_so_and_let_go_for_the_others(gil_probe, reentrant, jacobi):
    """A record's ``gil_reentrant`` (the bundle's runtime: :func:`orchestrator.cosim.slave.gil_reentrant`)
    decides: its doStep is called with the calling thread holding the GIL; any other FMU's without
    (one that waits on a thread of its own which logs through Python cannot deadlock)."""
    records = [_probe_record(gil_probe, i, r) for i, r in enumerate(reentrant)]
    rows = np.zeros((4, 0))
    plan = cloop.compile_plan(records, rows, [], 1e-3, jacobi)
    assert plan is not None and plan.holds_gil == any(reentrant)
    assert plan.run(0, 3) == (3, None)
    assert [gil_probe.probe_seen(i) for i in range(3)] == [int(r) for r in reentrant]


def test_the_bundles_runtime_says_its_calls_take_the_gil_and_a_foreign_fmu_does_not(tmp_path, monkeypatch):
    import ctypes
    import zipfile

    from foreign import build

    from orchestrator.cosim.fmu_lookup import bundled_fmu_dir
    from orchestrator.cosim.slave import gil_reentrant

    def binary(fmu: Path, name: str) -> ctypes.CDLL:
        with zipfile.ZipFile(fmu) as z:
            member = next(m for m in z.namelist() if m.startswith(("binaries/linux64/", "binaries/x86_64-linux/"))
                          and m.endswith(".so"))
            out = tmp_path / name
            out.write_bytes(z.read(member))
        return ctypes.CDLL(str(out))

    monkeypatch.delenv("SUSPENSION_FMI", raising=False)  # the FMI 2 folder, its fmi3/ beside
    fmus = bundled_fmu_dir()
    for fmi, folder in ((2, fmus), (3, fmus / "fmi3")):
        assert gil_reentrant(binary(folder / "QuarterCarPlant.fmu", f"plant{fmi}.so"))
    assert not gil_reentrant(binary(build.compile_gain_fmu(tmp_path / "gain"), "gain.so"))
