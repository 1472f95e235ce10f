"""Co-simulation: the fmpy master, systems and scenarios as data, export, FMU build."""
