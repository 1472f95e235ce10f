"""A controller of your own written with pythonfmu: skyhook damping that backs off as the wheel load swings.

``F_act = sat(-d_sky * (1 - min(1, |F_dyn_hat| / F_ref)) * xd_c_hat, F_max)``: full skyhook
damping of the chassis velocity while the tire is loaded near its static load, none when the
dynamic wheel load reaches ``F_ref`` (by default the rig's static wheel load, 1160.5 N): a
crude wheel-load guard in the spirit of the paper's SA-Ad. controller. The output is a force
in N (pythonfmu writes no units, so the map states them, ``"units"``, and says ``"as": "force"``);
the master turns it into the actuator's voltage.

Build it with ``pythonfmu build -f guarded_skyhook_slave.py -d build`` (``build/GuardedSkyhook.fmu``). The module
name is unique on purpose: every pythonfmu FMU of a co-simulation shares one interpreter and
imports its slave module by that name.
"""

import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Status


class GuardedSkyhook(Fmi2Slave):
    """Skyhook with a wheel-load guard, as an actuator force demand."""

    author = "examples/own-controller"
    description = "Skyhook damping scaled down with the dynamic wheel load: F_act in N"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.d_sky = 2000.0
        self.F_ref = 1160.5
        self.F_max = 4000.0
        self.xd_c_hat = 0.0
        self.F_dyn_hat = 0.0
        self.F_act = 0.0
        for name, text in (("d_sky", "skyhook damping in N.s/m"),
                           ("F_ref", "dynamic wheel load at which the damping is gone, in N"),
                           ("F_max", "force limit in N")):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                                        description=text))
        self.register_variable(Real("xd_c_hat", causality=Fmi2Causality.input, description="chassis velocity in m/s"))
        self.register_variable(Real("F_dyn_hat", causality=Fmi2Causality.input,
                                    description="dynamic wheel load in N"))
        self.register_variable(Real("F_act", causality=Fmi2Causality.output,
                                    description="actuator force demand in N, held over the step"))

    def do_step(self, current_time, step_size):
        if not (self.d_sky >= 0.0 and self.F_ref > 0.0 and self.F_max > 0.0):
            self.log("d_sky must be >= 0, F_ref and F_max > 0", Fmi2Status.error)
            return False  # a refused step stops the run with this message
        if not (math.isfinite(self.xd_c_hat) and math.isfinite(self.F_dyn_hat)):
            self.log("an input is not a finite number", Fmi2Status.error)
            return False
        d = self.d_sky * (1.0 - min(1.0, abs(self.F_dyn_hat) / self.F_ref))
        self.F_act = max(-self.F_max, min(self.F_max, -d * self.xd_c_hat))
        return True
