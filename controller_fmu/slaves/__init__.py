"""pythonfmu slave scripts of the controller FMUs (thin adapters over controller_fmu)."""
