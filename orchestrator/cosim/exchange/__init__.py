"""Exchange with other tools: SSP export and import (:mod:`orchestrator.cosim.exchange.ssp`), the
OSP system structure (:mod:`orchestrator.cosim.exchange.osp`) and the closed loop as one container
FMU (:mod:`orchestrator.cosim.exchange.container`)."""
