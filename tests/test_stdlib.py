"""What runs inside the FMUs needs the standard library only and gives the same numbers everywhere.

* numpy's ``default_rng`` rewritten (:mod:`fmu_glue.noise`) draws numpy's very numbers, plain and
  compiled, for many seeds, block sizes, the ziggurat's tail, and a state saved mid-block;
* the inverse real FFT of the roads (:mod:`plant_fmu.fft`) is numpy's to rounding, plain and
  compiled bit for bit the same; the small matrices (:mod:`plant_fmu.matrices`) are LAPACK's to
  rounding;
* every slave, from the sources and from the built FMUs, instantiates and steps in a process
  where ``import numpy`` fails;
* the FMU-side set-up and a second of the closed loop's model code give the same bits in CPython
  3.10 to 3.13 (pyenv's, without numpy), compiled (abi3) and plain, as in this venv; and the
  closed loop through the master gives the same bits whatever OpenBLAS kernel numpy here uses.

The compiled modules are the ones the FMUs in ``fmus/`` carry, imported from their private packages.
"""

from __future__ import annotations

import glob
import importlib
import json
import math
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from orchestrator.fmubuild.build import ROOT, SLAVES

FMUS = ROOT / "fmus"
SEEDS = (0, 1, 2, 5, 12345, 2**32 + 5, 2**64 - 1, 2**100, 2**128 + 7, 2**300 + 3)

#: A meta path finder that makes ``import numpy`` (and the packages built on it) fail, for a subprocess.
NO_NUMPY = """
import sys
class _NoNumpy:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ("numpy", "scipy", "pandas", "numba"):
            raise ImportError(f"{name} is blocked: the FMU side must not import it")
        return None
sys.meta_path.insert(0, _NoNumpy())
"""


@pytest.fixture(scope="module")
def extracted(tmp_path_factory) -> dict[str, tuple[Path, str]]:
    """Every committed FMU unzipped: model -> (its resources folder, its private package)."""
    out = {}
    base = tmp_path_factory.mktemp("fmus")
    for slave in SLAVES:
        with zipfile.ZipFile(FMUS / f"{slave.model}.fmu") as z:
            z.extractall(base / slave.model)
        resources = base / slave.model / "resources"
        private = next(p.name for p in resources.iterdir() if p.name.startswith(f"_{slave.model}_"))
        out[slave.model] = (resources, private)
    return out


def _compiled(extracted, model: str, module: str):
    """``module`` (``fmu_glue.noise``) from the private package of ``model``'s FMU: its compiled binary."""
    resources, private = extracted[model]
    if str(resources) not in sys.path:
        sys.path.insert(0, str(resources))
    mod = importlib.import_module(f"{private}.{module}")
    native = sys.modules[private].NATIVE
    assert native.get(module, "").startswith("compiled"), native
    return mod


@pytest.fixture(scope="module")
def noises(extracted):
    from fmu_glue import noise

    return {"plain": noise, "compiled": _compiled(extracted, "QuarterCarPlant", "fmu_glue.noise")}


# --- random numbers ----------------------------------------------------------------------------------

@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("kind", ["plain", "compiled"])
def test_the_generator_draws_numpys_numbers_bit_for_bit(noises, kind, seed):
    noise = noises[kind]
    ours, theirs = noise.Generator(seed), np.random.default_rng(seed)
    assert ours.state == theirs.bit_generator.state
    n = 4000 if kind == "plain" else 40000
    assert ours.normals(n) == theirs.standard_normal(n).tolist()
    assert ours.uniforms(0.0, 2.0 * math.pi, 1000) == theirs.uniform(0.0, 2.0 * math.pi, 1000).tolist()
    assert [ours.next_uint64() for _ in range(50)] == theirs.bit_generator.random_raw(50).tolist()
    assert [ours.normal() for _ in range(50)] == [theirs.standard_normal() for _ in range(50)]
    assert ours.state == theirs.bit_generator.state  # as many words used: every rejection taken alike


@pytest.mark.parametrize("kind", ["plain", "compiled"])
def test_the_ziggurats_tail_and_wedges_are_numpys(noises, kind):
    """Draws beyond the base strip's edge r = 3.654 come only from the tail branch (idx 0); with the
    state equal afterwards, every wedge rejection (a second word) was taken as numpy takes it."""
    ours, theirs = noises[kind].Generator(7), np.random.default_rng(7)
    n = 100_000 if kind == "plain" else 1_000_000
    got = ours.normals(n)
    assert got == theirs.standard_normal(n).tolist()
    tail = [x for x in got if abs(x) > noises["plain"].ZIGGURAT_NOR_R]  # the compiled module's is a C constant
    assert len(tail) >= 3  # about 1 in 4000 normals lies out there
    assert ours.state == theirs.bit_generator.state


@pytest.mark.parametrize("width", [1, 3, 5])
@pytest.mark.parametrize("kind", ["plain", "compiled"])
def test_the_noise_stream_is_one_standard_normal_call_per_step(noises, kind, width):
    stream, rng = noises[kind].NoiseStream(3, width), np.random.default_rng(3)
    rows = 2 * stream.ROWS + 17  # across two block boundaries
    assert [stream.next() for _ in range(rows)] == [rng.standard_normal(width).tolist() for _ in range(rows)]


@pytest.mark.parametrize("kind", ["plain", "compiled"])
def test_a_noise_state_saved_mid_block_restores_the_same_draws(noises, kind):
    noise = noises[kind]
    stream = noise.NoiseStream(1, 3)
    for _ in range(700):  # into the second block
        stream.next()
    saved = json.loads(json.dumps(stream.get_state()))  # as the FMU state blob holds it
    assert saved["index"] == 700 - stream.ROWS and stream.state_problem(saved) is None
    after = [stream.next() for _ in range(600)]
    other = noise.NoiseStream(99, 3)
    other.set_state(saved)
    assert [other.next() for _ in range(600)] == after
    # a state of numpy's own generator (the form earlier builds saved) gives numpy's draws
    rng = np.random.default_rng(5)
    rng.standard_normal(3 * 10)
    start = rng.bit_generator.state
    other.set_state({"start": start, "index": 4, "width": 3})
    rng.standard_normal(3 * 4)
    assert other.next() == rng.standard_normal(3).tolist()
    assert "PCG64" in other.state_problem({"start": {"bit_generator": "MT19937"}, "index": 0, "width": 3})
    assert "does not fit" in other.state_problem({**saved, "width": 2})


def test_a_seed_that_is_not_a_non_negative_integer_is_refused(noises):
    for bad in (-1, 1.5, "1", True):
        with pytest.raises(ValueError, match="non-negative integer"):
            noises["plain"].Generator(bad)


# --- FFT and small matrices --------------------------------------------------------------------------

LENGTHS = (1, 2, 3, 5, 8, 12, 30, 97, 131, 262, 1000, 2 * 3 * 67, 4096, 60000, 60001, 2**5 * 3 * 5**3)


@pytest.fixture(scope="module")
def ffts(extracted):
    from plant_fmu import fft

    return {"plain": fft, "compiled": _compiled(extracted, "RoadProfile", "plant_fmu.fft")}


@pytest.mark.parametrize("n", LENGTHS)
def test_the_inverse_real_fft_is_numpys_to_rounding_and_compiled_the_same_bits(ffts, n):
    rng = np.random.default_rng(n)
    re, im = rng.standard_normal(n // 2 + 1), rng.standard_normal(n // 2 + 1)
    compiled = ffts["compiled"].irfft(re.tolist(), im.tolist(), n)
    want = np.fft.irfft(re + 1j * im, n)
    assert np.max(np.abs(np.asarray(compiled) - want)) <= 1e-14 * max(np.max(np.abs(want)), 1e-300)
    if n <= 5000 or n == 60000:  # the plain module is slow on Bluestein's lengths
        assert ffts["plain"].irfft(re.tolist(), im.tolist(), n) == compiled
    x = rng.standard_normal(n) + 1j * rng.standard_normal(n)
    fr, fi = ffts["compiled"].dft(x.real.tolist(), x.imag.tolist(), -1)
    ref = np.fft.fft(x)
    assert np.max(np.abs(np.asarray(fr) + 1j * np.asarray(fi) - ref)) <= 1e-14 * np.max(np.abs(ref))


def test_the_fft_refuses_a_spectrum_of_the_wrong_length():
    from plant_fmu.fft import irfft

    with pytest.raises(ValueError, match="do not make a signal of length 10"):
        irfft([0.0] * 5, [0.0] * 5, 10)


def test_the_iso_road_is_the_numpy_formula_to_rounding():
    """P1 against its former numpy formula (numpy's default_rng phases, pocketfft's irfft)."""
    from plant_fmu.roads import ISO_N0, load_road, road_spec

    spec, road = road_spec("P1"), load_road("P1")
    n_steps, dt, v = road.n_steps, road.dt, spec["speed_kmh"] / 3.6
    k = np.arange(n_steps // 2 + 1)
    n_spatial = k / (n_steps * dt * v)
    inband = (n_spatial >= 0.011) & (n_spatial <= 2.83) & (k > 0) & (2 * k < n_steps)
    amp = np.zeros(k.size)
    amp[inband] = np.sqrt(2.0 * spec["gd_n0"] * (n_spatial[inband] / ISO_N0) ** -2.0 / (n_steps * dt * v))
    phase = np.random.default_rng(spec["seed"]).uniform(0.0, 2.0 * np.pi, k.size)
    x = np.fft.irfft(0.5 * n_steps * amp * np.exp(1j * phase), n=n_steps)
    x = np.append(x, x[0])
    t = np.arange(n_steps + 1) * dt
    x[t < 0.5] *= 0.5 * (1.0 - np.cos(np.pi * t[t < 0.5] / 0.5))
    assert np.max(np.abs(np.asarray(road.x_g) - x)) <= 1e-14 * np.max(np.abs(x))


def test_small_matrices_solve_and_invert_as_lapack_does_to_rounding():
    from plant_fmu import matrices as mx
    from plant_fmu.parameters import eigenvalues_2x2

    rng = np.random.default_rng(4)
    for n in (1, 2, 4, 7):
        a, b = rng.standard_normal((n, n)), rng.standard_normal((n, 3))
        np.testing.assert_allclose(mx.solve(a.tolist(), b.tolist()), np.linalg.solve(a, b), rtol=1e-11, atol=1e-12)
        np.testing.assert_allclose(mx.inverse(a.tolist()), np.linalg.inv(a), rtol=1e-11, atol=1e-12)
        np.testing.assert_allclose(mx.matmul(a.tolist(), b.tolist()), a @ b, rtol=1e-14, atol=1e-14)
        assert mx.norm1(a.tolist()) == pytest.approx(np.linalg.norm(a, 1), rel=1e-15)
    with pytest.raises(mx.SingularMatrixError, match="singular"):
        mx.solve([[1.0, 2.0], [2.0, 4.0]], [[1.0], [1.0]])
    for a in ([[-320.4019, 0.0], [250.0, -250.0]], [[0.0, 1.0], [-4.0, -0.4]], [[1.0, 2.0], [3.0, -1.0]]):
        assert sorted(eigenvalues_2x2(a), key=lambda z: (z.real, z.imag)) == pytest.approx(
            sorted(np.linalg.eigvals(np.array(a)), key=lambda z: (z.real, z.imag)), rel=1e-14)


# --- without numpy: every slave, every Python ----------------------------------------------------------

#: Instantiates and steps every slave (600 steps: across a noise block) with noise, random and CSV roads, both
#: estimators, FMU state out and back in; prints one JSON line of the outputs and the modules loaded.
SLAVES_RUN = NO_NUMPY + """
import json, math
from pathlib import Path
where, csv = sys.argv[1], sys.argv[2]
if where == "sources":
    modules = {"QuarterCarPlant": "plant_fmu.slaves.quarter_car_plant",
               "LinearMotorActuator": "plant_fmu.slaves.linear_motor_actuator",
               "RoadProfile": "plant_fmu.slaves.road_profile",
               "AdaptiveSuspensionController": "controller_fmu.slaves.adaptive_suspension_controller",
               "SuspensionEstimator": "controller_fmu.slaves.suspension_estimator"}
else:  # the extracted FMUs: their resources folders (pythonfmu's bundled copy too)
    modules = {}
    for model, resources in json.loads(where).items():
        sys.path.insert(0, resources)
        modules[model] = (Path(resources) / "slavemodule.txt").read_text().strip()
import importlib
CASES = [("QuarterCarPlant", {"sensor_noise": True}, {"xd_g": 0.05, "F": 30.0}),
         ("LinearMotorActuator", {"sensor_noise": True}, {"u_v": 0.5}),
         ("RoadProfile", {}, {}),
         ("RoadProfile", {"profile": "iso8608", "duration": 10.003, "seed": 3}, {}),
         ("RoadProfile", {"profile": "csv", "csv_path": csv, "speed_kmh": 0.0}, {}),
         ("SuspensionEstimator", {}, {"xdd_c_meas": 0.3, "xdd_w_meas": -1.0, "x_cw_meas": 0.001}),
         ("SuspensionEstimator", {"kind": "single"}, {"xdd_c_meas": 0.3}),
         ("AdaptiveSuspensionController", {"gain_set": "redesigned"}, {"x_cw_hat": 0.01, "F_dyn_hat": 900.0})]
out = {}
for i, (model, params, inputs) in enumerate(CASES):
    cls = getattr(importlib.import_module(modules[model]), model)
    s = cls(instance_name=f"{model}{i}")
    for k, v in params.items():
        setattr(s, k, v)
    s.setup_experiment(0.0)
    s.enter_initialization_mode()
    s.exit_initialization_mode()
    assert s._problem is None, s._problem
    reals = [v.name for v in s.variables if v.kind == "real" and v.causality == "output"]
    for n in range(600):
        for k, v in inputs.items():
            setattr(s, k, v * math.sin(0.01 * n))
        assert s.do_step(n * 1e-3, 1e-3) is not False, (model, n, s._problem)
        if n == 300:
            saved = s._fmu_state_to_bytes(s._get_fmu_state())
            before = [getattr(s, r) for r in reals]
    after = [getattr(s, r) for r in reals]
    s._set_fmu_state(s._fmu_state_from_bytes(saved))
    assert s._problem is None, s._problem
    assert [getattr(s, r) for r in reals] == before
    for n in range(301, 600):
        for k, v in inputs.items():
            setattr(s, k, v * math.sin(0.01 * n))
        s.do_step(n * 1e-3, 1e-3)
    assert [getattr(s, r) for r in reals] == after, model
    assert all(math.isfinite(v) for v in after), (model, after)
    out[f"{model}{i}"] = after
native = {name: m.NATIVE for name, m in list(sys.modules.items())
          if "." not in name and isinstance(getattr(m, "NATIVE", None), dict)}  # the FMUs' private packages
print(json.dumps({"outputs": out, "numpy": "numpy" in sys.modules, "native": native}))
"""


def _csv_road(tmp_path: Path) -> Path:
    path = tmp_path / "road.csv"
    path.write_text("time,x_g\n" + "".join(f"{k * 0.01},{0.01 * math.sin(0.3 * k)}\n" for k in range(200)))
    return path


def _run(python: str, script: str, *args: str, env: dict | None = None) -> dict:
    proc = subprocess.run([python, "-c", script, *args], capture_output=True, text=True, timeout=900,
                          env={**os.environ, **(env or {})}, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_every_slave_steps_where_numpy_cannot_be_imported(extracted, tmp_path):
    """The slaves from the sources and from the built FMUs (compiled and plain), numpy blocked:
    nothing imports it, not even lazily, and every path gives the same outputs."""
    csv = str(_csv_road(tmp_path))
    fmus = json.dumps({m: str(r) for m, (r, _) in extracted.items()})
    sources = _run(sys.executable, SLAVES_RUN, "sources", csv)
    compiled = _run(sys.executable, SLAVES_RUN, fmus, csv)
    plain = _run(sys.executable, SLAVES_RUN, fmus, csv, env={"SUSPENSION_FMU_PURE_PYTHON": "1"})
    assert not sources["numpy"] and not compiled["numpy"] and not plain["numpy"]
    assert len(sources["outputs"]) == 8
    how = [h for native in compiled["native"].values() for h in native.values()]
    assert how and all(h.startswith("compiled") for h in how), compiled["native"]
    assert all("SUSPENSION_FMU_PURE_PYTHON is set" in h for n in plain["native"].values() for h in n.values())
    assert compiled["outputs"] == plain["outputs"] == sources["outputs"]


#: The FMU-side set-up (roads, parameters, actuator discretisation, both Kalman filters) and 1 s of the
#: closed loop (road -> plant with noise -> estimator -> controller -> actuator with noise) on the model
#: code of the built FMUs' private packages; prints the sha256 of every number and what was compiled.
LOOP_RUN = NO_NUMPY + """
import hashlib, importlib, json, struct
from pathlib import Path
extracted = json.loads(sys.argv[1])
def mod(model, name):
    resources, private = extracted[model]
    if resources not in sys.path:
        sys.path.insert(0, resources)
    return importlib.import_module(f"{private}.{name}")
roads = mod("RoadProfile", "plant_fmu.roads")
road = roads.load_road("P1")
custom = roads.iso8608_road(road_class="D", speed_kmh=30.0, duration=7.001, seed=2**40 + 3)
pm, pp, pn = (mod("QuarterCarPlant", n) for n in ("plant_fmu.model", "plant_fmu.parameters", "fmu_glue.noise"))
am, ap, al, an = (mod("LinearMotorActuator", n) for n in ("plant_fmu.model", "plant_fmu.parameters",
                                                          "plant_fmu.linear", "fmu_glue.noise"))
est_mod, est_par = mod("SuspensionEstimator", "controller_fmu.estimator"), mod("SuspensionEstimator",
                                                                               "plant_fmu.parameters")
ctrl_mod = mod("AdaptiveSuspensionController", "controller_fmu.controller")
plant = pp.QuarterCarParameters()
plant_step = pm.PlantStep((0.0,) * 6, plant.to_vector(), plant.damper.velocity, plant.damper.force, 3,
                          pn.NoiseStream(1, 3), (0.02, 0.2, 5e-5))
plant_step.h = 1e-3
act = ap.ActuatorParameters()
act_step = am.ActuatorStep((0.0, 0.0), act.to_vector(), an.NoiseStream(2, 1), 0.01)
act_step.phi = al.actuator_zoh(act, 1e-3)
estimator = est_mod.SuspensionEstimator(est_mod.EstimatorParameters(plant=est_par.QuarterCarParameters()), 1e-3)
single = est_mod.SuspensionEstimator(est_mod.EstimatorParameters(kind="single"), 1e-3)
ctrl = ctrl_mod.SuspensionController(ctrl_mod.ControllerParameters.from_gain_set("redesigned"), 1e-3)
numbers = list(road.x_g) + list(road.xd_g) + list(custom.x_g) + list(act_step.phi) + list(act.to_vector())
for f in estimator._filters + single._filters:
    numbers += list(f.phi) + list(f.K) + list(f.gamma) + list(f.gamma_c)
force = i_meas = 0.0
for n in range(1000):
    if n == 500:  # the filters' and the branches' states handed to new instances: the run goes on bit for bit
        fresh = est_mod.SuspensionEstimator(est_mod.EstimatorParameters(plant=est_par.QuarterCarParameters()), 1e-3)
        fresh.state = estimator.state
        estimator = fresh
        fresh = ctrl_mod.SuspensionController(ctrl_mod.ControllerParameters.from_gain_set("redesigned"), 1e-3)
        fresh.state = ctrl.state
        ctrl = fresh
        numbers += [v for pair in estimator.state for part in pair for v in part] + [v for b in ctrl.state for v in b]
    y = plant_step.step(road.x_g[n], road.xd_g[n], force)
    e = estimator.step_values(y[0], y[1], y[2], i_meas)
    c = ctrl.step_values(*e[:6], y[2])
    a = act_step.step(c[1])
    force, i_meas = a[0], a[2]
    numbers += list(y) + list(e) + list(c) + list(a)
native = {}
for model, (resources, private) in extracted.items():
    native.update({f"{model}:{k}": v for k, v in sys.modules[private].NATIVE.items()})
print(json.dumps({"sha256": hashlib.sha256(struct.pack(f"<{len(numbers)}d", *numbers)).hexdigest(),
                  "count": len(numbers), "native": native, "numpy": "numpy" in sys.modules,
                  "python": sys.version.split()[0]}))
"""


def _pythons() -> dict[str, str]:
    """pyenv's CPython 3.10 to 3.13 on this machine (the newest patch release of each)."""
    found = {}
    for minor in (10, 11, 12, 13):
        paths = sorted(glob.glob(f"/root/.pyenv/versions/3.{minor}.*/bin/python3"))
        if paths:
            found[f"3.{minor}"] = paths[-1]
    return found


@pytest.mark.slow
def test_the_fmu_side_gives_the_same_bits_in_every_python_compiled_and_plain(extracted):
    pythons = _pythons()
    if len(pythons) < 4:
        pytest.skip(f"pyenv's CPython 3.10-3.13 are not all here (found {sorted(pythons)})")
    arg = json.dumps({m: [str(r), p] for m, (r, p) in extracted.items()})
    reference = _run(sys.executable, LOOP_RUN, arg)
    assert not reference["numpy"] and reference["count"] > 100_000
    assert all(h.startswith("compiled") for h in reference["native"].values()), reference["native"]
    for version, python in pythons.items():
        for pure in (False, True):
            got = _run(python, LOOP_RUN, arg, env={"SUSPENSION_FMU_PURE_PYTHON": "1"} if pure else {})
            assert got["python"].startswith(version + ".")
            if pure:
                assert all("SUSPENSION_FMU_PURE_PYTHON is set" in h for h in got["native"].values())
            else:  # the abi3 binary where the building CPython's own ABI does not load
                assert all(h.startswith("compiled") for h in got["native"].values()), got["native"]
                if version != f"{sys.version_info[0]}.{sys.version_info[1]}":
                    assert all(".abi3." in h for h in got["native"].values()), got["native"]
            assert (got["sha256"], got["count"]) == (reference["sha256"], reference["count"]), (version, pure)


CLOSED_LOOP = """
import hashlib, sys
import numpy as np
from orchestrator.cosim.master import Execution
from orchestrator.cosim.scenarios import load_scenario
sc = load_scenario(sys.argv[1], stop_time=1.0)
data = Execution(sc.system).run(1.0).data
h = hashlib.sha256()
for name in sorted(data.columns):
    h.update(name.encode() + np.ascontiguousarray(data[name].to_numpy(dtype=np.float64)).tobytes())
print('{"sha256": "%s"}' % h.hexdigest())
"""


@pytest.mark.slow
@pytest.mark.fmu
def test_the_closed_loop_gives_the_same_bits_whatever_openblas_kernel_numpy_uses():
    """numpy's BLAS kernel (``OPENBLAS_CORETYPE``) changed the estimator's numbers while the FMUs used
    numpy; now it touches nothing of theirs: est-P1 and est-bump the same bits under each."""
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_CORETYPE"}
    for scenario in ("est-bump", "est-P1"):
        digests = set()
        for core in (None, "Haswell", "Prescott"):
            run_env = {**env, "SUSPENSION_FMU_DIR": str(FMUS), **({"OPENBLAS_CORETYPE": core} if core else {})}
            proc = subprocess.run([sys.executable, "-c", CLOSED_LOOP, scenario], capture_output=True, text=True,
                                  timeout=600, env=run_env, cwd=ROOT)
            assert proc.returncode == 0, proc.stderr[-2000:]
            digests.add(json.loads(proc.stdout.strip().splitlines()[-1])["sha256"])
        assert len(digests) == 1, (scenario, digests)
