"""Co-simulation: the fmpy master, systems and scenarios as data, one way to prepare a run; exchange
with other tools in :mod:`orchestrator.cosim.exchange`."""
