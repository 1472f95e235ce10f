"""The SSP 1.0 vocabulary shared by the reader and the writer: namespaces and their prefixes, file
names and types, and how numbers are spelled (``xs:double``).
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable
from xml.etree import ElementTree as ET

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
SSM = "http://ssp-standard.org/SSP1/SystemStructureParameterMapping"
OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"
PREFIXES = {"ssd": SSD, "ssc": SSC, "ssv": SSV, "ssm": SSM, "osp": OSP}

SSD_FILE = "SystemStructure.ssd"
FMU_TYPE = "application/x-fmu-sharedlibrary"
PARAMETER_SET_TYPE = "application/x-ssp-parameter-set"
OSP_ANNOTATION = "com.opensimulationplatform"
DEFAULT_STEP = 1e-3
BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
KINDS = ("input", "output", "parameter", "calculatedParameter", "inout")
VALUE_TYPES = ("Real", "Integer", "Boolean", "String")
SAFE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")


def q(ns: str, tag: str) -> str:
    """The ElementTree (Clark) name of ``tag`` in namespace ``ns``."""
    return f"{{{ns}}}{tag}"


def local(tag: str) -> str:
    """``ssd:Component`` style name of an element for messages (prefix from the namespace)."""
    ns, _, name = tag[1:].rpartition("}") if tag.startswith("{") else ("", "", tag)
    prefix = next((p for p, uri in PREFIXES.items() if uri == ns), None)
    return f"{prefix}:{name}" if prefix else name


def xs_double(x: float) -> str:
    if math.isnan(x):
        return "NaN"
    if math.isinf(x):
        return "INF" if x > 0 else "-INF"
    return repr(x)


def float_or_none(text: str | None) -> float | None:
    try:
        return float(text) if text is not None else None
    except ValueError:
        return None


def children_named(el: ET.Element, local: str) -> Iterable[ET.Element]:
    return (c for c in el if c.tag.rpartition("}")[2] == local)
