"""My skyhook controller FMU in the co-simulation: checks with the ``cosim`` fixture.

Nothing here needs a ``conftest.py``: installing the bundle registers its pytest plugin,
which provides ``cosim`` and collects the ``*.scenario.json`` files beside this file as
tests (their bounds and golden reference). Run from anywhere::

    python -m pytest examples/user-checks

The scenario files build ``Skyhook.fmu`` from ``skyhook_slave.py`` (their ``"build"``
field), so the FMU is never stale; ``cosim.run`` of such a file builds it too.
"""

import numpy as np
import pytest

SCENARIO = "skyhook-bump.scenario.json"  # relative to this file's folder


def test_the_fmu_applies_the_skyhook_law_in_the_loop(cosim):
    res = cosim.run(SCENARIO, set={"controller.d_sky": 2500.0}, stop_time=1.5)
    d = res.data
    # stepped first (Gauss-Seidel), the controller turns xd_c at t_n into the voltage for [t_n, t_n+1)
    expected = -2500.0 * d["plant.xd_c"].to_numpy()[:-1] / 317.815
    np.testing.assert_allclose(d["controller.u_v"].to_numpy()[1:], expected, rtol=1e-12, atol=1e-15)
    assert len(d) == 1501 and res.meta["stop_time"] == 1.5


def test_more_skyhook_damping_buys_comfort(cosim):
    comfort = [cosim.run(SCENARIO, set={"controller.d_sky": d}).kpis["xdd_c_comf_rms"] for d in (1000, 2000, 4000)]
    assert comfort[0] > comfort[1] > comfort[2]


@pytest.mark.parametrize("d_sky", ["1000", "4000"])  # strings are typed as the FMU's Real, as --set does
def test_the_requirements_hold_over_the_damping_range(cosim, d_sky):
    k = cosim.run(SCENARIO, set={"controller.d_sky": d_sky}).kpis
    assert k["F_dyn_rms"] <= 386.8
    assert k["x_cw_max_abs"] <= 0.05
    assert k["F_max_abs"] <= 4000.0


def test_it_is_close_to_the_bundled_controllers_skyhook_law(cosim):
    mine = cosim.run(SCENARIO).kpis
    bundled = cosim.run("ideal-bump", set={"controller.law": "skyhook"}).kpis  # a scenario of the bundle
    # the bundled law adds d_cp = 500 N.s/m of relative damping; the plain skyhook has none
    assert mine["x_cw_max_abs"] == pytest.approx(bundled["x_cw_max_abs"], rel=0.05)
    assert mine["xdd_c_comf_rms"] < 1.2 * bundled["xdd_c_comf_rms"]
