"""The FMI glue that every FMU of the bundle runs, written once for the plant side and the controller side.

* :mod:`.declarations` -- what a slave declares, as plain data: its variables (:class:`~.declarations.Var`),
  the model step, the units and their plausibility bounds, the FMUs' capability flags;
* :mod:`.slave` -- :class:`~.slave.RigSlave`, the pythonfmu base class of every slave: guarded FMI
  entry points, lifecycle, whole-state get/set;
* :mod:`.port` (with ``port.pxd``, compiled by the build where it can) -- the three per-step FMI
  calls on their common path;
* :mod:`.noise` (with ``noise.pxd``, compiled likewise) -- random numbers: numpy's ``default_rng``
  rewritten on the standard library (the same draws), and the measurement noise of the slaves;
* ``fmi2_runtime.c`` -- the bundle's own FMI 2.0 runtime, the linux64 binary of every FMU, and
  ``python_probe.py``, which it runs (and the build runs) to learn what a Python offers;
* ``package_init.py`` -- the ``__init__`` of every FMU's private package: the loader of its
  compiled modules.

Nothing here imports the orchestrator; the glue uses of ``plant_fmu`` only the bundle's version and
its :class:`~plant_fmu.errors.InputError`. An FMU bundles only the modules its slave imports.
"""
