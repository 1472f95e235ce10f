"""The pytest plugin of the bundle: co-simulation checks for users, without a ``conftest.py``.

Registered by installing the project (``[project.entry-points.pytest11] suspension =
"orchestrator.checks.plugin"``); with ``PYTEST_DISABLE_PLUGIN_AUTOLOAD`` set, load it with
``-p orchestrator.checks.plugin``. It provides

* the fixture :func:`cosim` (a :class:`Cosim`): ``cosim.run(scenario, set=None,
  stop_time=None, algorithm=None)`` co-simulates and returns a
  :class:`~orchestrator.checks.runner.CosimResult` (``.kpis``, ``.data``, ``.meta``,
  ``.scenario``); a slave that refuses a step fails the test with the FMU's message and the
  time;
* test items collected from every ``*.scenario.json`` file pytest is given or finds below
  its test paths: one per bound of the file's ``"expect"`` block, one for its golden
  ``"reference"`` (the format: :mod:`orchestrator.checks.spec`). A malformed file is a
  collection error naming the file and the field. The scenario is run once per file, when
  its first item runs, and kept by the file's collector for the file's items only (dropped
  after its last one); the ``better_than`` scenarios likewise;
* the option ``--suspension-update-references``: the reference items write their CSV files
  (atomically) instead of comparing, and the run ends with a list of what was written;
* the option ``--suspension-fmi 3``: every system of the session loads the bundle's FMI 3.0 FMUs
  (``fmus/fmi3/``), as ``SUSPENSION_FMI=3`` does (``--suspension-fmi 2`` the FMI 2 ones whatever the
  variable says); the header names the version, and the variable is as before once pytest is done;
* the marker ``suspension`` on every item collected from a scenario file (``-m suspension``,
  ``-m "not suspension"``).

The plugin writes into a temporary folder of its own per pytest process, so per xdist worker
(:class:`~orchestrator.checks.workspace.Workspace`): built FMUs, stripped scenario copies. An
item writes only its own files (a reference, ``<name>.diff.png`` beside its scenario file),
and each item runs on one worker. Nothing uses pytest's cache: ``-p no:cacheprovider`` is fine.

Why this module is over 400 lines: it is the plugin pytest loads by its entry point, and holds
only what pytest calls (its hooks, the fixture, the collector and items of scenario files),
each a few dozen lines; what a file asks is read by :mod:`orchestrator.checks.parse` and what
runs is :mod:`orchestrator.checks.runner`'s.
"""

from __future__ import annotations

import copy
import os
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pytest

from orchestrator.checks.workspace import Workspace, worker_id

if TYPE_CHECKING:
    from orchestrator.checks.runner import CosimResult
    from orchestrator.checks.spec import Bound, ScenarioSpec
    from orchestrator.cosim.scenarios import Scenario

_WORKSPACE = pytest.StashKey[Workspace]()
#: ``SUSPENSION_FMI`` as it was before ``--suspension-fmi`` set it (None: unset), restored at unconfigure
_FMI_BEFORE = pytest.StashKey["str | None"]()
#: user property of a reference item that wrote its file (read back in the terminal summary)
_UPDATED = "suspension_reference_updated"
_SUFFIX = ".scenario.json"


def pytest_addoption(parser: pytest.Parser) -> None:
    """Add ``--suspension-update-references`` and ``--suspension-fmi``."""
    group = parser.getgroup("suspension", "co-simulation checks of the adaptive-suspension bundle")
    group.addoption("--suspension-update-references", action="store_true", default=False,
                    dest="suspension_update_references",
                    help="write the golden reference CSV of every collected *.scenario.json with a 'reference' "
                         "from this run instead of comparing with it")
    group.addoption("--suspension-fmi", choices=("2", "3"), default=None, dest="suspension_fmi",
                    help="FMI version of the bundle's FMUs the checks load: 2 (fmus/) or 3 (fmus/fmi3/); "
                         "default $SUSPENSION_FMI, else 2")


def pytest_configure(config: pytest.Config) -> None:
    """Register the ``suspension`` marker (``--strict-markers`` knows it) and this process's workspace;
    with ``--suspension-fmi``, set ``SUSPENSION_FMI`` for the session (xdist workers get the option too)."""
    from orchestrator.cosim.fmu_lookup import FMI_ENV

    config.addinivalue_line("markers", "suspension: a co-simulation check collected from a *.scenario.json file")
    config.stash[_WORKSPACE] = Workspace(worker_id(config))
    fmi = config.getoption("suspension_fmi", None)
    if fmi is not None:
        config.stash[_FMI_BEFORE] = os.environ.get(FMI_ENV)
        os.environ[FMI_ENV] = fmi
    _OPEN_CONFIGS[0] += 1


def pytest_report_header(config: pytest.Config) -> str | None:
    """``suspension: FMI 3.0 FMUs (fmus/fmi3/)`` when the session loads the FMI 3 ones."""
    from orchestrator.cosim.fmu_lookup import FMI_ENV

    if os.environ.get(FMI_ENV, "").strip() in ("3", "3.0"):
        return "suspension: FMI 3.0 FMUs (fmus/fmi3/)"
    return None


_SESSION_STATUS: list[int] = []
_OPEN_CONFIGS: list[int] = [0]  # sessions configured in this process (pytester nests them)


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    _SESSION_STATUS[:] = [int(exitstatus)]


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config: pytest.Config) -> None:
    """Remove this process's workspace; then, when this session loaded an FMU with pythonfmu's own
    binary (a user's FMU built with plain pythonfmu), leave with its status before interpreter
    shutdown: that library's teardown can abort the process (docs/hosts.md, "Which runtime") after every
    check passed. Only for the outermost session of the process, and not on xdist workers."""
    ws = config.stash.get(_WORKSPACE, None)
    if ws is not None:
        ws.cleanup()
    if _FMI_BEFORE in config.stash:
        from orchestrator.cosim.fmu_lookup import FMI_ENV

        before = config.stash[_FMI_BEFORE]
        if before is None:
            os.environ.pop(FMI_ENV, None)
        else:
            os.environ[FMI_ENV] = before
    _OPEN_CONFIGS[0] -= 1
    workarounds = sys.modules.get("orchestrator.cosim.workarounds")  # imported by every co-simulation
    if (_OPEN_CONFIGS[0] > 0 or workarounds is None or not _SESSION_STATUS
            or hasattr(config, "workerinput") or not workarounds.pythonfmu_binaries_loaded()):
        return
    workarounds.exit_process(_SESSION_STATUS[-1])


def _workspace(config: pytest.Config) -> Workspace:
    if _WORKSPACE not in config.stash:  # a config the plugin was not configured in
        config.stash[_WORKSPACE] = Workspace(worker_id(config))
    return config.stash[_WORKSPACE]


def pytest_collect_file(file_path: Path, parent: pytest.Collector) -> ScenarioFile | None:
    """Collect every ``*.scenario.json`` file (one without checks yields no items, but is checked)."""
    if file_path.name.endswith(_SUFFIX):
        return ScenarioFile.from_parent(parent, path=file_path)
    return None


# --- the fixture --------------------------------------------------------------------------------

class Cosim:
    """Co-simulations for one test: :meth:`run`. Nothing is cached between tests or calls.

    Parameters
    ----------
    base_dir : Path
        Where relative scenario paths resolve first: the folder of the requesting test file.
    workspace : Workspace
        The plugin's folder of this process (built FMUs, stripped scenario copies).
    """

    def __init__(self, base_dir: Path, workspace: Workspace) -> None:
        self.base_dir = Path(base_dir)
        self.workspace = workspace

    def run(self, scenario: str | Path | Scenario, set: dict[str, Any] | None = None,
            stop_time: float | None = None, algorithm: str | None = None) -> CosimResult:
        """Co-simulate ``scenario`` afresh and return its result.

        Parameters
        ----------
        scenario : str, Path or Scenario
            A scenario file or name. A relative path resolves against the folder of the test
            file first (a bare name also as ``<name>.scenario.json`` there), then among the
            bundle's scenarios (``suspension scenarios``); a ``*.scenario.json`` file's
            ``expect`` and ``reference`` are ignored here and its ``build`` scripts are built.
            A :class:`~orchestrator.cosim.scenarios.Scenario` is run from a copy.
        set : dict, optional
            ``{"instance.variable": value}``: parameters (start values) and inputs (a fixed
            value, or a time function ``{"kind": "step", ...}``). Values are typed with the
            FMU variable's type: a string is read as ``suspension run --set`` reads it
            (``"100"`` for a Real, ``"true"`` for a Boolean), any other value must be of the
            type already.
        stop_time : float, optional
            Overrides the scenario's stop time (s).
        algorithm : {"gauss-seidel", "jacobi"}, optional
            Overrides the system's master algorithm.

        Returns
        -------
        CosimResult
            ``.kpis`` (dict, as :func:`~orchestrator.analysis.kpis.result_kpis`; empty if
            the system lacks the plant and actuator signals), ``.data`` (DataFrame: ``time``
            and ``instance.variable`` columns), ``.meta`` (dict: the master's metadata and,
            as ``suspension run`` records them, ``scenario``, ``scenario_file``, ``set`` (the
            typed overrides), ``algorithm`` and ``stop_time``), ``.scenario`` (as run).

        Notes
        -----
        Every call runs the co-simulation: no result is cached, between tests or within one.
        (An FMU built from a ``build`` script is reused within the session while the script
        is unchanged; building it again would give the same file.)

        A slave that refuses a call (:class:`~orchestrator.cosim.master.CoSimulationError`)
        fails the test with the FMU's message and the time; so does a setting or scenario
        that cannot be used (an unknown variable, a value of the wrong type). To assert that
        a run *is* refused, call :func:`orchestrator.cosim.scenarios.run_scenario` inside
        ``pytest.raises(CoSimulationError)``.
        """
        __tracebackhide__ = True
        from orchestrator.checks.parse import resolve_scenario
        from orchestrator.checks.runner import apply_builds, load_check_scenario, prepare_check
        from orchestrator.checks.runner import run as run_checked
        from orchestrator.cosim.master import CoSimulationError, CoSimulationInterrupted
        from orchestrator.cosim.scenarios import Scenario
        from plant_fmu.errors import InputError

        label = f"cosim.run({str(scenario) if isinstance(scenario, (str, Path)) else scenario.name!r}" \
                + (f", set={set!r}" if set else "") + ")"
        failure = None
        try:
            if isinstance(scenario, Scenario):
                sc, spec = copy.deepcopy(scenario), None
            else:
                sc, spec = load_check_scenario(resolve_scenario(scenario, self.base_dir), self.workspace,
                                               stop_time=stop_time)
            if spec is not None and spec.builds:
                apply_builds(sc, spec, self.workspace)
            prepared = prepare_check(sc, set, stop_time, algorithm)
            res = run_checked(prepared)
            # what reproduces the run, under the keys 'suspension run' writes into its sidecar
            res.meta.update({"scenario": sc.name, "scenario_file": sc.source, "set": prepared.applied,
                             "algorithm": sc.system.algorithm, "stop_time": sc.stop_time})
            return res
        except CoSimulationInterrupted:
            raise KeyboardInterrupt from None
        except CoSimulationError as exc:
            failure = f"{label}: {exc}"
        except InputError as exc:
            failure = f"{label}: {exc}"
        pytest.fail(failure)  # outside the except clause: no chained CoSimulationError traceback


@pytest.fixture
def cosim(request: pytest.FixtureRequest) -> Cosim:
    """Run co-simulations in a test: ``cosim.run(scenario, set=None, stop_time=None, algorithm=None)``.

    Relative scenario paths resolve against the test file's folder, then the bundle's
    scenarios. Nothing is cached between tests: every ``run`` co-simulates afresh. A slave
    refusing a step fails the test with the FMU's message and the time. See :meth:`Cosim.run`.
    """
    return Cosim(Path(request.path).parent, _workspace(request.config))


# --- scenario files as tests ----------------------------------------------------------------------

class ScenarioFile(pytest.File):
    """A ``*.scenario.json`` file: its bounds and its reference as test items.

    The file is checked at collection (the scenario, its system, every plugin field, the
    ``better_than`` scenarios). Its run happens when the first item needs it and is kept
    here, for the items of this file only, until the last of them has run; the same holds
    for the ``better_than`` scenarios' runs.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.spec: ScenarioSpec | None = None
        self._scenario: Scenario | None = None
        self._outcome: CosimResult | str | None = None
        self._others: dict[str, CosimResult | str] = {}

    def collect(self) -> Iterator[pytest.Item]:
        """Check the file and yield a :class:`BoundItem` per bound and a :class:`ReferenceItem`.

        Raises
        ------
        CollectError
            Naming the file and the field of the first problem (shown without a traceback).
        """
        from orchestrator.checks.runner import load_check_scenario
        from plant_fmu.errors import InputError

        ws = _workspace(self.config)
        try:
            self._scenario, self.spec = load_check_scenario(self.path, ws)
            for b in self.spec.bounds:
                if b.kind == "better_than":
                    other, _ = load_check_scenario(b.other_ref, ws)
                    if abs(other.stop_time - self._scenario.stop_time) > 1e-9:
                        raise InputError(f"{self.path}: expect.{b.kpi}.better_than: {b.other} runs "
                                         f"{other.stop_time:g} s, this scenario {self._scenario.stop_time:g} s; KPIs "
                                         "over different spans do not compare (give both the same stop_time)")
        except InputError as exc:
            raise self.CollectError(str(exc)) from None
        for b in self.spec.bounds:
            yield BoundItem.from_parent(self, name=b.name, bound=b)
        if self.spec.reference is not None:
            yield ReferenceItem.from_parent(self, name="reference")

    def result(self) -> CosimResult:
        """The run of this file's scenario (run on first use); fails the calling test if it failed."""
        __tracebackhide__ = True
        if self._outcome is None:
            self._outcome = self._run(self._scenario, self.spec)
        return _unwrap(self._outcome)

    def other(self, ref: str | Path) -> CosimResult:
        """The run of a ``better_than`` scenario (run on first use); fails the calling test if it failed."""
        __tracebackhide__ = True
        from orchestrator.checks.runner import load_check_scenario
        from plant_fmu.errors import InputError

        key = str(ref)
        if key not in self._others:
            try:
                sc, spec = load_check_scenario(ref, _workspace(self.config))
            except InputError as exc:
                self._others[key] = f"{key}: {exc}"
            else:
                self._others[key] = self._run(sc, spec)
        return _unwrap(self._others[key])

    def _run(self, sc: Scenario, spec: ScenarioSpec | None) -> CosimResult | str:
        from orchestrator.checks.runner import apply_builds, run
        from orchestrator.cosim.master import CoSimulationError, CoSimulationInterrupted
        from plant_fmu.errors import InputError

        try:
            if spec is not None and spec.builds:
                apply_builds(sc, spec, _workspace(self.config))
            return run(sc)
        except CoSimulationInterrupted:
            raise KeyboardInterrupt from None
        except (CoSimulationError, InputError) as exc:
            return f"{sc.name}: {exc}"

    def release(self) -> None:
        """Drop the runs kept for this file's items."""
        self._outcome = None
        self._others = {}


def _unwrap(outcome: CosimResult | str) -> CosimResult:
    __tracebackhide__ = True
    if isinstance(outcome, str):
        pytest.fail(outcome, pytrace=False)
    return outcome


class _ScenarioItem(pytest.Item):
    """An item of a scenario file, marked ``suspension``."""

    parent: ScenarioFile

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.add_marker("suspension")

    @property
    def spec(self) -> ScenarioSpec:
        """The plugin fields of the item's file."""
        return self.parent.spec


class BoundItem(_ScenarioItem):
    """One bound of an ``expect`` block (:class:`~orchestrator.checks.spec.Bound`)."""

    def __init__(self, *args: Any, bound: Bound, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.bound = bound

    def runtest(self) -> None:
        """Fail unless the KPI of the file's run holds the bound."""
        from orchestrator.checks.spec import kpi_units

        b, name = self.bound, self.spec.name
        res = self.parent.result()
        value = _kpi(res, b.kpi, name)
        other = None
        if b.kind == "better_than":
            other = _kpi(self.parent.other(b.other_ref), b.kpi, str(b.other))
            self.user_properties.append((f"{b.kpi} of {b.other}", other))
        self.user_properties.append((b.kpi, value))
        message = b.check(name, value, kpi_units().get(b.kpi, ""), other)
        if message:
            pytest.fail(message, pytrace=False)

    def reportinfo(self) -> tuple[Path, int | None, str]:
        """The file and the bound in words (the title of a failure)."""
        return self.path, None, f"{self.spec.name}: {self.bound.describe()}"


def _kpi(res: CosimResult, kpi: str, scenario: str) -> float:
    __tracebackhide__ = True
    if not res.kpis:
        from orchestrator.analysis.kpis import KPI_COLUMNS

        pytest.fail(f"{scenario}: the run has no KPIs: its system records none of, or not all of, "
                    f"{', '.join(KPI_COLUMNS.values())}", pytrace=False)
    return res.kpis[kpi]


class ReferenceItem(_ScenarioItem):
    """The golden reference of a scenario file: compare the run with the CSV, or write it."""

    def runtest(self) -> None:
        """Compare the run with the reference (or write it); on a mismatch, plot and fail naming the worst."""
        import difflib

        from orchestrator.checks.golden import (
            check_grids,
            compare,
            format_mismatch,
            plot_diff,
            read_reference,
            signal_units,
            write_reference,
        )

        spec = self.spec
        ref = spec.reference
        res = self.parent.result()
        name = spec.name
        missing = [s for s in ref.signals if s not in res.data.columns]
        if missing:
            cols = [c for c in res.data.columns if c != "time"]
            hints = {s: difflib.get_close_matches(s, cols, n=1) for s in missing}
            hint = "; ".join(f"{s}: did you mean {h[0]}?" for s, h in hints.items() if h)
            pytest.fail(f"{name}: reference.signals: {missing} are not outputs recorded in the run"
                        f"{' (' + hint + ')' if hint else ''}", pytrace=False)
        png = self.path.parent / f"{name}.diff.png"
        if self.config.getoption("suspension_update_references"):
            write_reference(ref.file, res.data, ref.signals)
            png.unlink(missing_ok=True)
            self.user_properties.append((_UPDATED, f"{ref.file} ({len(res.data)} ticks, {len(ref.signals)} signals)"))
            return
        if not ref.file.is_file():
            pytest.fail(f"{name}: the reference file {ref.file} does not exist; record it from this run with "
                        f"pytest --suspension-update-references {self.path}", pytrace=False)
        from plant_fmu.errors import InputError

        unreadable = None
        try:
            data = read_reference(ref.file)
        except InputError as exc:  # a cell that is not a number: file, line and column
            unreadable = f"{name}: {exc}"
        except Exception as exc:  # noqa: BLE001 - pandas raises several kinds on a broken CSV
            unreadable = (f"{name}: cannot read the reference {ref.file} ({exc}); record it again with "
                          "--suspension-update-references")
        if unreadable is not None:  # outside the except clause: one line, no chained exception
            pytest.fail(unreadable, pytrace=False)
        lacking = [c for c in ("time", *ref.signals) if c not in data.columns]
        if lacking:
            pytest.fail(f"{name}: the reference {ref.file} has no column(s) {lacking} (it has {list(data.columns)}); "
                        "record it again with --suspension-update-references", pytrace=False)
        grids = check_grids(res.data, data, ref.file.name)
        if grids:
            pytest.fail(f"{name}: {grids}", pytrace=False)
        diffs = compare(res.data, data, ref)
        if not diffs:
            png.unlink(missing_ok=True)  # a diff plot of an earlier failure is stale now
            return
        try:
            plot = plot_diff(res.data, data, ref, diffs, png, f"{name}: run vs {ref.file.name}",
                             units=signal_units(res.meta.get("fmus", {}), ref.signals))
        except Exception as exc:  # noqa: BLE001 - a failed plot must not hide the comparison
            plot = None
            self.user_properties.append(("diff plot failed", str(exc)))
        pytest.fail(format_mismatch(name, ref, diffs, len(res.data), plot), pytrace=False)

    def reportinfo(self) -> tuple[Path, int | None, str]:
        """The file and its reference (the title of a failure)."""
        return self.path, None, f"{self.spec.name}: golden reference {self.spec.reference.file.name}"


def pytest_runtest_teardown(item: pytest.Item, nextitem: pytest.Item | None) -> None:
    """After the last item of a scenario file, drop the runs kept for it."""
    if isinstance(item, _ScenarioItem) and (nextitem is None or nextitem.parent is not item.parent):
        item.parent.release()


def pytest_terminal_summary(terminalreporter: Any, exitstatus: int, config: pytest.Config) -> None:
    """With ``--suspension-update-references``: list the reference files written."""
    if not config.getoption("suspension_update_references", False):
        return
    written = [v for rep in terminalreporter.stats.get("passed", [])
               for k, v in getattr(rep, "user_properties", []) if k == _UPDATED]
    terminalreporter.section("suspension: golden references")
    if not written:
        terminalreporter.write_line("--suspension-update-references: no reference was written (no collected "
                                    "*.scenario.json with a \"reference\" ran)")
    for line in written:
        terminalreporter.write_line(f"wrote {line}")
