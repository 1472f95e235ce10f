"""pythonfmu slave scripts of the plant FMUs (thin adapters over plant_fmu.model)."""
