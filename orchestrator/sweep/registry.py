"""The engines a sweep point can run on, and the studies whose report a sweep can write, by name.

The sweep core (:mod:`~orchestrator.sweep.spec`, :mod:`~orchestrator.sweep.runner`,
:mod:`~orchestrator.sweep.point`) knows them only through this registry. Each engine joins
it when its module is imported (:func:`register_engine`), each study with its report
(:func:`register_study`); nothing here imports an engine or a study. The bundle's engines
(``cosim`` and ``reference`` in :mod:`orchestrator.sweep.engines`, ``front`` and
``ordering`` of the studies) and its studies are all registered by importing
:mod:`orchestrator.studies`, which the spec checker does once.

An engine with options of its own (``front.stride``) takes them as the settings of a
pseudo-instance named after it (:attr:`Engine.options`); the spec types them as the
:class:`Option` says, and the point hands them to :attr:`Engine.run`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

#: FMI type of an option, by its Python type.
OPTION_TYPES = {bool: "Boolean", float: "Real", int: "Integer", str: "String"}


@dataclass(frozen=True)
class Option:
    """An engine option (``<engine>.<name>`` in a spec).

    Attributes
    ----------
    kind : type
        ``bool`` (true or false), ``float`` (a positive number), ``int`` (a whole number >= 1)
        or ``str`` (one of ``choices``).
    default : Any
        Its value when a spec does not set it.
    description : str
        What it does, with its unit.
    choices : tuple of str
        The values a ``str`` option takes.
    """

    kind: type
    default: Any
    description: str
    choices: tuple[str, ...] = ()


@dataclass(frozen=True)
class Engine:
    """What a sweep point runs on.

    Attributes
    ----------
    name : str
        The spec's ``engine``.
    run : callable
        ``run(prepared, options) -> (measures, F_stat)``: the row's measures and the static wheel
        load its bound flags are computed for (None: no bound flags), for the point's run as
        :func:`orchestrator.cosim.prepare.prepare` made it (``prepared.system``,
        ``prepared.stop_time``; prepared without the FMU files for an engine with a
        ``variable_type`` of its own).
    options : mapping of str to Option
        Its options (pseudo-instance ``name``); empty for an engine without any.
    variable_type : callable, optional
        ``variable_type(system, instance, name, where) -> FMI type`` of a setting; None: the
        FMU's variable (:func:`orchestrator.cosim.master.variable_type`).
    problems : callable, optional
        ``problems(system, refs) -> list of str``: why the engine cannot run this system
        with the settings ``refs`` (empty: it can).
    extras : tuple of str, optional
        With it, every measure but these must be finite, else the point is a diverged run;
        None: no such check.
    """

    name: str
    run: Callable[..., tuple[dict[str, Any], float | None]]
    options: Mapping[str, Option] = field(default_factory=dict)
    variable_type: Callable[..., str] | None = None
    problems: Callable[..., list[str]] | None = None
    extras: tuple[str, ...] | None = None

    def option_values(self, given: Mapping[str, Any]) -> dict[str, Any]:
        """The engine's options: their defaults, updated by ``given``."""
        out = {name: o.default for name, o in self.options.items()}
        out.update(given)
        return out


@dataclass(frozen=True)
class Study:
    """A study whose report ``suspension sweep SPEC --report`` writes (the spec's ``study``).

    ``report(spec, rows, out, wall) -> files`` writes it from the rows that ran into ``out``
    and returns the files written (key ``report``: the Markdown).
    """

    name: str
    report: Callable[..., dict[str, Path]]


_ENGINES: dict[str, Engine] = {}
_STUDIES: dict[str, Study] = {}


def _origin(fn: Callable[..., Any]) -> str:
    return f"{getattr(fn, '__module__', '')}.{getattr(fn, '__qualname__', fn)}"


def register_engine(engine: Engine) -> Engine:
    """Add ``engine`` to the registry; returns it.

    A name is taken once: registering it again from another function raises (a module
    imported anew registers the same function again, which replaces the entry)."""
    old = _ENGINES.get(engine.name)
    if old is not None and _origin(old.run) != _origin(engine.run):
        raise ValueError(f"a sweep engine named {engine.name!r} is registered already ({_origin(old.run)})")
    _ENGINES[engine.name] = engine
    return engine


def register_study(study: Study) -> Study:
    """Add ``study`` to the registry; returns it (a name is taken once, as for :func:`register_engine`)."""
    old = _STUDIES.get(study.name)
    if old is not None and _origin(old.report) != _origin(study.report):
        raise ValueError(f"a sweep study named {study.name!r} is registered already ({_origin(old.report)})")
    _STUDIES[study.name] = study
    return study


def engine(name: str) -> Engine:
    """The engine ``name`` (KeyError if none is registered)."""
    return _ENGINES[name]


def engine_names() -> tuple[str, ...]:
    """The registered engines, in the order they joined."""
    return tuple(_ENGINES)


def option_instances() -> frozenset[str]:
    """The pseudo-instances of engine options: the names of the engines that have options."""
    return frozenset(name for name, e in _ENGINES.items() if e.options)


def study(name: str) -> Study:
    """The study ``name`` (KeyError if none is registered)."""
    return _STUDIES[name]


def study_names() -> tuple[str, ...]:
    """The registered studies, in the order they joined."""
    return tuple(_STUDIES)
