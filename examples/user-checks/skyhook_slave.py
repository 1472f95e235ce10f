"""A user's own controller FMU: a plain skyhook, ``u_v = -d_sky * xd_c_hat / dc_gain``.

The skyhook damper pushes against the chassis velocity only; ``dc_gain`` (317.815 N/V, the
linear motor's static force per volt) turns the force into the actuator's voltage. It is a
pythonfmu slave: the scenario files of this folder name it in their ``"build"`` field, and
the pytest plugin builds ``Skyhook.fmu`` from it (named after the class) before their runs.

Keep the module name unique (not ``controller`` or ``model``): every pythonfmu FMU of a
co-simulation runs in the one Python interpreter of the master and imports its module by
that name.
"""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Status


class Skyhook(Fmi2Slave):
    """Skyhook damping of the chassis velocity as an actuator voltage."""

    author = "examples/user-checks"
    description = "Plain skyhook controller: u_v = -d_sky * xd_c_hat / dc_gain"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.d_sky = 2000.0
        self.dc_gain = 317.815
        self.xd_c_hat = 0.0
        self.u_v = 0.0
        self.register_variable(Real("d_sky", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable,
                                    description="skyhook damping in N.s/m"))
        self.register_variable(Real("dc_gain", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                                    description="actuator force per volt in N/V"))
        self.register_variable(Real("xd_c_hat", causality=Fmi2Causality.input,
                                    description="chassis velocity in m/s"))
        self.register_variable(Real("u_v", causality=Fmi2Causality.output,
                                    description="actuator voltage for the step in V"))

    def do_step(self, current_time, step_size):
        # a refused step (False) stops the co-simulation; the message reaches the test that ran it
        if not self.d_sky >= 0.0:
            self.log(f"d_sky = {self.d_sky} N.s/m: must be >= 0", Fmi2Status.error)
            return False
        if not self.dc_gain > 0.0:
            self.log(f"dc_gain = {self.dc_gain} N/V: must be > 0", Fmi2Status.error)
            return False
        self.u_v = -self.d_sky * self.xd_c_hat / self.dc_gain
        return True
