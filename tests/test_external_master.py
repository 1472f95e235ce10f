"""Other masters run the bundle: libcosim (OSP) from the system structure we write."""

from __future__ import annotations

import numpy as np
import pytest

from orchestrator.cosim.exchange.osp import write_osp_structure
from orchestrator.cosim.scenarios import load_scenario, run_scenario
from plant_fmu.errors import InputError

pytestmark = pytest.mark.fmu


def test_libcosim_runs_the_bump_from_our_osp_structure(tmp_path):
    libcosim = pytest.importorskip("libcosimpy.CosimExecution")
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    sc = load_scenario("passive-bump")
    path = write_osp_structure(sc.system, tmp_path)
    assert (tmp_path / "QuarterCarPlant.fmu").is_file()
    log_output_level(CosimLogLevel.WARNING)
    ex = libcosim.CosimExecution.from_osp_config_file(str(path.parent))
    obs = CosimObserver.create_time_series()
    ex.add_observer(obs)
    plant = ex.slave_index_from_instance_name("plant")
    vrs = {v.name.decode(): v.reference for v in ex.slave_variables(plant)}
    names = ("x_cw", "F_dyn", "xdd_c")
    for name in names:
        obs.start_time_series(plant, vrs[name], CosimVariableType.REAL)
    assert ex.simulate_until(int(3e9))  # nanoseconds
    ours = run_scenario(sc).data
    for name in names:
        times, steps, values = obs.time_series_real_samples(plant, vrs[name], 1, 3000)
        assert len(values) == 3000
        np.testing.assert_allclose(np.array(times) * 1e-9, ours["time"].to_numpy()[steps], atol=1e-12)
        ref = ours[f"plant.{name}"].to_numpy()[steps]
        assert np.max(np.abs(np.array(values) - ref)) <= 1e-6 * np.max(np.abs(ref)), name


def test_time_functions_cannot_be_exported(tmp_path):
    with pytest.raises(InputError, match="time function cannot be exported"):
        write_osp_structure(load_scenario("actuator-open-loop").system, tmp_path)


@pytest.mark.slow
def test_coupling_error_shrinks_with_the_step():
    from orchestrator.analysis.coupling import coupling_study

    s = coupling_study(steps=(1e-3, 5e-4, 1e-4))
    for kpi in ("xdd_c_comf_rms", "F_dyn_rms", "x_cw_std", "P_plus_rms"):
        err = s[s.kpi == kpi].sort_values("step", ascending=False)["rel_error"].to_numpy()
        assert err[0] > err[1] > err[2] > 0, kpi
    comfort = s[(s.kpi == "xdd_c_comf_rms")].set_index("step")["rel_error"]
    assert comfort[1e-3] < 0.02  # the 1 ms hold costs under 2 % of the comfort measure here
