"""Making FMUs: the build of the five FMUs from their slave scripts, the bundle's native runtime
compiled into them, the bytecode they carry, the documentation inside each, the check that a
committed FMU is fresh, and the list of the bundled FMUs. Nothing in the master imports it."""
