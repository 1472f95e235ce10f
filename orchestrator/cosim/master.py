"""The co-simulation master on fmpy: its public names, from the modules that hold them.

Import from here (``from orchestrator.cosim.master import Execution, load_system``); the
parts, one job each:

* :mod:`.system` -- the system as data (:class:`System`, :class:`InstanceSpec`,
  :class:`Connection`); :mod:`.system_check` -- :func:`check_system`, every problem of a system
  against its FMUs;
* :mod:`.loaders` -- :func:`load_system`, one loader per file format: :mod:`.system_json`
  (:func:`system_from_dict`) and :mod:`.exchange.ssp.reader`; :mod:`orchestrator.datafiles` -- :func:`read_json`;
  :mod:`.fmu_lookup` -- where FMU files are found (:func:`fmu_dirs`, :class:`MissingFMUError`)
  and their model descriptions, read once (:func:`~.fmu_lookup.model_description`);
* :mod:`.values` -- values and units (:func:`fmi_value`, :func:`parse_setting`,
  :func:`variable_type`, :func:`time_function`, :func:`unit_conversion`, :func:`coupling`);
* :mod:`.execution` -- :class:`Execution` in phases (instantiate, initialise, step, finish),
  with :mod:`.slave` (one FMU), :mod:`.loop` (the record per slave and the Python loop),
  :mod:`.cloop` (the compiled loop) and :mod:`.recording` (:class:`Recorder`, the blocks);
* :mod:`.workarounds` -- the process-wide work-arounds for fmpy and pythonfmu
  (:func:`heal_fmpy_logger`, :func:`exit_process`, SIGINT/SIGTERM as a flag, ...).
"""

from __future__ import annotations

from orchestrator.datafiles import MAX_JSON_BYTES, read_json

from .execution import MAX_RESULT_BYTES, CoSimulationError, CoSimulationInterrupted, Execution, RunResult
from .fmu_lookup import FMU_DIR, MissingFMUError, bundled_fmu_dir, fmu_dirs, fmu_not_found, fmu_origin
from .loaders import load_system
from .recording import BLOCK_TICKS, Recorder
from .system import Connection, InstanceSpec, System
from .system_check import check_system
from .system_json import system_from_dict
from .values import BOOLEAN_WORDS, coupling, fmi_value, parse_setting, time_function, unit_conversion, variable_type
from .workarounds import (
    Terminated,
    exit_process,
    heal_fmpy_logger,
    process_logger,
    pythonfmu_binaries_loaded,
    release_pythonfmu_state,
    terminate_as_interrupt,
)

__all__ = [
    "BLOCK_TICKS", "BOOLEAN_WORDS", "FMU_DIR", "MAX_JSON_BYTES", "MAX_RESULT_BYTES", "CoSimulationError",
    "CoSimulationInterrupted", "Connection", "Execution", "InstanceSpec", "MissingFMUError", "Recorder", "RunResult",
    "System", "Terminated", "bundled_fmu_dir", "check_system", "coupling", "exit_process",
    "fmi_value", "fmu_dirs", "fmu_not_found", "fmu_origin", "heal_fmpy_logger", "load_system", "parse_setting",
    "process_logger", "pythonfmu_binaries_loaded", "read_json", "release_pythonfmu_state", "system_from_dict",
    "terminate_as_interrupt", "time_function", "unit_conversion", "variable_type",
]
