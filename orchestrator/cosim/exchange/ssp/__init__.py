"""SSP 1.0 (System Structure and Parameterization, Modelica Association): export and import.

:func:`write_ssp` (:mod:`.writer`) packs a system into ``DIR/<name>.ssp``, a zip holding
``SystemStructure.ssd`` and ``resources/`` with copies of the FMUs and the parameter set
``resources/<name>.ssv``, in the form libcosim and the other SSP tools read. :func:`load_ssp`
(:mod:`.reader`) reads such a package, or a bare ``.ssd`` beside its FMUs, back into a
:class:`~orchestrator.cosim.system.System` for our master. The reader depends on the system's
data model, never the reverse; :mod:`.format` is the vocabulary both share.
"""

from .archive import CACHE_ENTRIES, CACHE_MAX_AGE_S, MAX_SSP_BYTES, ssp_cache
from .format import OSP, PREFIXES, SSC, SSD, SSD_FILE, SSM, SSV
from .reader import load_ssp, ssp_stop_time
from .writer import write_ssp

__all__ = ["CACHE_ENTRIES", "CACHE_MAX_AGE_S", "MAX_SSP_BYTES", "OSP", "PREFIXES", "SSC", "SSD", "SSD_FILE", "SSM",
           "SSV", "load_ssp", "ssp_cache", "ssp_stop_time", "write_ssp"]
