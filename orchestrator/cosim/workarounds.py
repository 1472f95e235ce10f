"""Process-wide work-arounds for the host libraries (fmpy, pythonfmu), kept apart so each can go
when its cause does. Every one is still needed; why, and what the bundle's own FMI runtime
(``fmu_glue/fmi2_runtime.c``) changed:

* **fmpy's logger proxy** (:func:`process_logger`, :func:`heal_fmpy_logger`, :func:`route_log`).
  fmpy formats FMU messages in a native proxy that keeps ONE process-wide pointer to the Python
  logger of the last callbacks it was given (``fmpy/logging``: ``s_logger``). A logger that dies
  with its run leaves that pointer dangling, and the next message of any FMU instantiated with
  fmpy's default callbacks (or ``simulate_fmu``) crashes the process. So there is one logger for
  the process, never freed; it hands each run's messages to that run (by
  ``componentEnvironment``) and every other message to fmpy's own printer. This is fmpy's, not
  the FMUs': any FMU, with either runtime, logs through it.
* **Ctrl-C, SIGTERM and SIGHUP as a flag** (:func:`sigint_as_flag`, :func:`terminate_as_interrupt`,
  :class:`Terminated`). The slaves are Python code run in the host's interpreter, by either
  runtime: a KeyboardInterrupt raised inside one (wherever the signal lands) refuses that FMI
  call. While a run lasts a signal only sets a flag, and the loop stops between stretches.
* **Stale modules** (:func:`forget_stale_modules`). All pythonfmu FMUs of a process share its
  ``sys.modules``, and both runtimes import the slave module by name: a hand-edited copy of an
  FMU keeps its build's private names, so the modules of the other copy are dropped first.
* **pythonfmu's binary at exit** (:func:`release_pythonfmu_state`, :func:`exit_process`). Only
  FMUs that still carry pythonfmu 0.7's linux64 binary (a user's FMU built with plain
  ``pythonfmu build``, a bundle FMU built without a C compiler) corrupt the heap at interpreter
  exit; the bundle's runtime leaves the process clean. So the state is emptied at exit and the
  process leaves by ``os._exit`` only while such a binary is mapped (:func:`pythonfmu_binaries_loaded`).
  Before the runtime, "the master loaded FMUs" stood for "a pythonfmu binary is mapped"; that
  flag (and ``exit_process``'s ``fmus_loaded`` argument) is gone: the mapped libraries are
  looked at directly, whoever loaded them.
"""

from __future__ import annotations

import contextlib
import itertools
import os
import sys
from collections.abc import Callable, Iterator
from ctypes import byref
from pathlib import Path

# --- fmpy's logger proxy ---------------------------------------------------------------------

_LOG_SINKS: dict[int, Callable] = {}
_RUN_KEYS = itertools.count(1)
_PROCESS_LOGGER: list = []


def _dispatch(env, instance, status, category, message) -> None:
    sink = _LOG_SINKS.get(env or 0)
    if sink is not None:
        sink(instance, status, category, message)
        return
    from fmpy.fmi2 import printLogMessage

    printLogMessage(env, instance, status, category, message)


def process_logger():
    """The process-wide FMI logger callback of this module (created once, never freed)."""
    if not _PROCESS_LOGGER:
        from fmpy.fmi2 import fmi2CallbackLoggerTYPE

        _PROCESS_LOGGER.append(fmi2CallbackLoggerTYPE(_dispatch))
    return _PROCESS_LOGGER[0]


def route_log(sink: Callable) -> int:
    """A new ``componentEnvironment`` whose messages :func:`process_logger` hands to ``sink``
    ``(instance, status, category, message)``, until :func:`stop_routing` of it."""
    key = next(_RUN_KEYS)
    _LOG_SINKS[key] = sink
    return key


def stop_routing(key: int | None) -> None:
    """Messages of ``key`` go to fmpy's printer again."""
    _LOG_SINKS.pop(key, None)


def heal_fmpy_logger() -> None:
    """Point fmpy's native logger proxy at :func:`process_logger` (it outlives everything).

    Call after ``fmpy.simulate_fmu`` in a process that goes on instantiating FMUs with fmpy's
    default callbacks: simulate_fmu leaves the proxy pointing at its own logger, freed when it
    returns."""
    from fmpy.fmi2 import fmi2CallbackFunctions
    from fmpy.logging import addLoggerProxy

    holder = fmi2CallbackFunctions()
    holder.logger = process_logger()
    addLoggerProxy(byref(holder))


# --- pythonfmu's binary at exit --------------------------------------------------------------

#: Set once this process has loaded an FMU through the master (the exit-time release is registered).
_RELEASE_REGISTERED: list[bool] = []


def release_pythonfmu_state() -> int:
    """Empty the static interpreter state of every loaded pythonfmu FMU library, now (Linux).

    Only FMUs that carry pythonfmu's own binary have one (a user's FMU built with plain
    ``pythonfmu build``, a bundle FMU built without a C compiler); the bundle's own runtime
    has no such state and is not touched. pythonfmu 0.7 libraries stay mapped after dlclose.
    At ``exit()`` a library's static ``std::shared_ptr<PyState>`` is destroyed by its C++ static
    destructor, and *then* its ``__attribute__((destructor))`` ``finalizePythonInterpreter()`` assigns to that destroyed
    pointer: a write into freed memory (valgrind shows it in every such process), which now and
    then aborts the process ("corrupted double-linked list"). Calling
    ``finalizePythonInterpreter()`` before exit empties the pointer properly, so both exit-time
    destructors find nothing to do. In a Python host the state holds no interpreter of its own,
    so this is safe with instances still alive. Returns how many libraries it reached.
    """
    done = 0
    for fin in _pythonfmu_finalizers():
        fin()
        done += 1
    return done


def pythonfmu_binaries_loaded() -> int:
    """How many libraries mapped in this process are pythonfmu 0.7 FMU binaries (Linux)."""
    return len(_pythonfmu_finalizers())


def _pythonfmu_finalizers() -> list:
    """``finalizePythonInterpreter`` of every pythonfmu FMU library mapped in this process."""
    if not sys.platform.startswith("linux"):
        return []
    import ctypes

    class _Info(ctypes.Structure):
        _fields_ = [("addr", ctypes.c_void_p), ("name", ctypes.c_char_p), ("phdr", ctypes.c_void_p),
                    ("phnum", ctypes.c_uint16)]

    names: list[bytes] = []

    @ctypes.CFUNCTYPE(ctypes.c_int, ctypes.POINTER(_Info), ctypes.c_size_t, ctypes.c_void_p)
    def collect(info, size, data):
        if info.contents.name:
            names.append(info.contents.name)
        return 0

    try:
        ctypes.CDLL(None).dl_iterate_phdr(collect, None)
    except (OSError, AttributeError):
        return []
    found = []
    for name in names:
        if not name.endswith(b".so"):
            continue
        try:  # RTLD_NOLOAD: a handle on an already loaded library; never loads anything
            lib = ctypes.CDLL(name.decode(errors="surrogateescape"), mode=os.RTLD_NOLOAD | os.RTLD_LAZY)
            fin = lib.finalizePythonInterpreter
            lib.fmi2Instantiate  # noqa: B018 - only pythonfmu FMU libraries have both symbols
        except (OSError, AttributeError):
            continue
        fin.restype, fin.argtypes = None, []
        found.append(fin)
    return found


def release_at_exit() -> None:
    """Have :func:`release_pythonfmu_state` run at interpreter exit (registered once; the master
    calls it when it loads FMUs, which may carry pythonfmu's binary)."""
    if not _RELEASE_REGISTERED:
        import atexit

        atexit.register(release_pythonfmu_state)
        _RELEASE_REGISTERED.append(True)


def exit_process(code: int) -> None:
    """End the process with ``code``: ``sys.exit``, unless a pythonfmu 0.7 binary is mapped.

    The bundle's FMUs carry their own runtime, which leaves the process clean. An FMU with
    pythonfmu's own binary (a user's FMU built with plain ``pythonfmu build``, given to
    ``--controller`` or the plugin) is different: in a few per cent of processes its library's
    teardown at interpreter exit corrupts the heap and the process aborts ("corrupted
    double-linked list") after the results were written, with exit status 134 instead of ours.
    Only while such a library is mapped (:func:`pythonfmu_binaries_loaded`) flush and leave with
    ``os._exit``; our files are closed by then.
    """
    import logging

    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:  # noqa: BLE001 - a closed pipe must not change the exit status
            pass
    if not pythonfmu_binaries_loaded():
        sys.exit(code)
    logging.shutdown()
    os._exit(code if isinstance(code, int) else 1)


# --- Ctrl-C, SIGTERM and SIGHUP --------------------------------------------------------------

#: The signals that stop a command, by number: Ctrl-C, ``kill``, a closed terminal or ssh connection.
STOP_SIGNALS = {2: "SIGINT", 15: "SIGTERM", 1: "SIGHUP"}


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP (``signum``), taken like Ctrl-C (partial result kept, temporary files
    removed); the command's exit status is 128 + ``signum`` (143, 129)."""

    def __init__(self, signum: int = 15):
        super().__init__(int(signum))
        self.signum = int(signum)


def stop_signal(exc: BaseException) -> int:
    """The signal a KeyboardInterrupt stands for: :class:`Terminated`'s, else SIGINT (2)."""
    return exc.signum if isinstance(exc, Terminated) else 2


def sigint_as_flag(flag: list) -> Callable[[], None]:
    """While a run lasts, Ctrl-C (SIGINT), SIGTERM or SIGHUP appends its number to ``flag`` and the
    loop stops after the current stretch of ticks.

    A KeyboardInterrupt raised inside an FMU's Python code (wherever the signal happens to
    land) would otherwise refuse an FMI call. A second signal interrupts at once.
    Returns the function that restores the previous handlers (a no-op off the main thread).
    """
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return lambda: None
    # SIGTERM and SIGHUP only where the process takes them as an interrupt (the command line:
    # terminate_as_interrupt); elsewhere they keep their own meaning (by default, the end of the process)
    signals = [signal.SIGINT] + [s for s in (signal.SIGTERM, signal.SIGHUP) if signal.getsignal(s) is _raise_terminated]
    previous = {sig: signal.getsignal(sig) for sig in signals}

    def handler(signum, frame):
        if flag:
            raise KeyboardInterrupt if signum == signal.SIGINT else Terminated(signum)
        flag.append(int(signum))

    try:
        for sig in previous:
            signal.signal(sig, handler)
    except ValueError:  # not the main interpreter
        return lambda: None

    def restore() -> None:
        for sig, h in previous.items():
            signal.signal(sig, h if h is not None else signal.SIG_DFL)

    return restore


@contextlib.contextmanager
def signals_deferred() -> Iterator[None]:
    """Ctrl-C, SIGTERM and SIGHUP wait while a finished run's result is published, then are taken as
    they would have been (the command's: exit 130, 143 or 129), so that a signal in those moments
    leaves the result whole, not lost. Only the first signal is kept; off the main thread the
    signals are not touched. If the section raises, the signal is dropped (the error goes on)."""
    import signal
    import threading

    got: list[int] = []
    previous = {}
    if threading.current_thread() is threading.main_thread():
        try:
            for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
                previous[sig] = signal.getsignal(sig)
                signal.signal(sig, lambda signum, frame: got.append(int(signum)))
        except ValueError:  # not the main interpreter
            pass
    try:
        yield
    finally:
        for sig, h in previous.items():
            signal.signal(sig, h if h is not None else signal.SIG_DFL)
    if got:
        signal.raise_signal(got[0])


def _raise_terminated(signum, frame):
    raise Terminated(signum)


def terminate_as_interrupt() -> None:
    """Make SIGTERM and SIGHUP raise :class:`Terminated` (a KeyboardInterrupt) in the main thread,
    so that a command stopped by one (``kill``, a closed terminal, a dropped ssh connection) cleans
    up as after Ctrl-C: partial result kept, temporary files and lock removed; a run in progress
    stops after its current stretch of ticks, as on Ctrl-C. A process started with SIGHUP ignored
    (``nohup``) keeps it ignored."""
    import signal
    import threading

    if threading.current_thread() is threading.main_thread():
        try:
            signal.signal(signal.SIGTERM, _raise_terminated)
            if signal.getsignal(signal.SIGHUP) is not signal.SIG_IGN:
                signal.signal(signal.SIGHUP, _raise_terminated)
        except ValueError:  # not the main interpreter
            pass


# --- stale modules -----------------------------------------------------------------------------

#: Fingerprints of the bundled code this process loaded last, per private module name.
_LOADED: dict[str, str] = {}


def forget_stale_modules(unzip_dir: Path) -> None:
    """Make an FMU of the bundle import the code it carries.

    Its slave module and private packages (README "Architecture") have names unique to a
    build, but a hand-edited copy keeps the name: if this process holds modules of that name
    loaded from other code, drop them from ``sys.modules`` so that the FMU imports its own.
    """
    import hashlib

    res = unzip_dir / "resources"
    note = res / "slavemodule.txt"
    if not note.is_file():
        return  # not a pythonfmu FMU
    module = note.read_text(encoding="utf-8").strip()
    names = [module, *(d.name for d in res.iterdir() if d.is_dir() and d.name.startswith("_")
                       and (d / "__init__.py").is_file())]
    digest = hashlib.sha256()
    for f in sorted(p for n in names for p in ([res / f"{n}.py"] if n == module else (res / n).rglob("*"))
                    if p.is_file() and p.suffix in (".py", ".json")):
        digest.update(f.relative_to(res).as_posix().encode() + b"\0" + f.read_bytes())
    fingerprint = digest.hexdigest()
    if _LOADED.get(module) == fingerprint:
        return
    for key in list(sys.modules):
        if key.split(".")[0] in names:
            del sys.modules[key]
    _LOADED[module] = fingerprint
