"""The optional parts of the package (``pip install 'adaptive-suspension[EXTRA]'``) a command needs.

One rule for every command that needs an extra: it checks for it first, before it prints or writes
anything, and without it says which extra and how to install it, one line, exit status 2
(docs/bad-input.md).
"""

from __future__ import annotations

import importlib.util

from plant_fmu.errors import InputError

#: The modules each extra of pyproject.toml brings that the commands import (the import names).
EXTRAS: dict[str, tuple[str, ...]] = {
    "sweep": ("dask", "distributed"),
    "design": ("cvxpy", "clarabel", "pymoo"),
    "container": ("fmu_manipulation_toolbox",),
}


class MissingExtra(InputError):
    """A command's extra is not installed: which one, and the command that installs it."""


def importable(module: str) -> bool:
    """Whether ``module`` can be imported here (found on the path; nothing is imported but its parents)."""
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):  # a parent that is missing, or a refused import
        return False


def require_extra(extra: str, command: str, modules: tuple[str, ...] | None = None) -> None:
    """Refuse ``command`` unless the modules of ``extra`` (or just ``modules`` of it) are importable."""
    missing = [m for m in (modules or EXTRAS[extra]) if not importable(m)]
    if missing:
        raise MissingExtra(f"{command} needs the extra [{extra}] ({', '.join(missing)} not installed): "
                           f"pip install 'adaptive-suspension[{extra}]'")
