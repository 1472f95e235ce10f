"""Plant models of the quarter-car test rig: nonlinear quarter car and linear motor.

Plain Python on the standard library only (no numpy, no FMI imports): the FMU slaves, the
reference simulator and the design tools all call these functions.
"""

#: Version of the bundle: the package's (pyproject reads it from here) and every FMU's ``version``.
__version__ = "0.1.0"

from .damper import DamperTable
from .errors import InputError, ParameterError
from .linear import linear_matrices, natural_frequencies
from .parameters import ActuatorParameters, QuarterCarParameters

__all__ = [
    "ActuatorParameters",
    "DamperTable",
    "InputError",
    "ParameterError",
    "QuarterCarParameters",
    "linear_matrices",
    "natural_frequencies",
]
