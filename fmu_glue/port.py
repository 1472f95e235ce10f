"""The three FMI calls of every communication step (fmi2SetReal, fmi2DoStep, fmi2GetReal).

A :class:`Port` serves them for one slave on the common path: inputs set by value
reference, a step of the constant size, Real values read back. It reads and writes the
slave's own attributes (its ``__dict__``), so the slave's variables are where the values
live (called from C, the compiled port may hold them a while longer in C arrays; see below).
Whatever is not the common path (any other value reference, a step before or after the
stepping phase, a changed step size, an input beyond its plausibility bound, an output
beyond its bound after the step, a failing step, a pending refusal) goes to the slave's
guarded Python methods, which answer exactly as before: the port only skips work
that those methods would find has nothing to report.

The step itself is the slave's ``step function``: ``fn(*inputs) -> outputs`` with the
input and output names the slave gives (:meth:`Port.attach`), a compiled model object
wherever the build compiled the model. One call is one model step; a communication step
of ``k`` model steps calls it ``k`` times (:attr:`Port.k`) with the inputs held, here in
the compiled loop too, and keeps the outputs of the last call.

A step also has to start where the previous one ended (:attr:`Port.t_next`, FMI's
``currentCommunicationPoint``): one that jumps or goes back goes the guarded way, which
refuses it.

This module is compiled with Cython (pure-Python mode, ``port.pxd``) where the build can;
the plain module gives the same answers. Compiled, the port also serves an FMI runtime written
in C (:meth:`Port.c_api`) without a Python object per call: the values of the common path
(the step function's inputs and outputs, the other Real inputs) live in C arrays, the step
function is called through its C entry where its model object has one
(``c_entry(name)``: a capsule ``suspension.step.v1``, ``int (object, const double *in,
double *out)``, see ``plant_fmu/model.pxd``), and the slave's attributes are brought up to
date only when Python code is about to look at them (``sync``: the runtime calls it before
any call into the slave, every method of the port here does it first). Bit for bit the same
numbers: a double kept in C is the double a Python float holds.

:class:`Samples` is the small stateful piece the road's step function draws on: a sampled
signal (the measurement noise is :class:`fmu_glue.noise.NoiseStream`).

Longer than 400 lines because it is one compiled module: the port's Python path and the C path
(its C arrays and C entries, declared in ``port.pxd``) must give the same answers and are kept
side by side, and the port calls :class:`Samples` as a C type of the same module (a module of
its own would make that a Python call per step).
"""

from __future__ import annotations

import weakref


def _probe():
    pass


#: Whether this is the compiled module (Cython's functions are not Python functions); the plain
#: module never imports Cython, which an FMU does not carry.
_COMPILED = type(_probe).__name__ != "function"


class Port:
    """Fast path of one slave's per-step FMI calls; every other case goes to the slave."""

    def __init__(self, slave, set_names, get_names, in_names, in_scale, out_names, out_scale, rtol):
        # a proxy: the slave holds the port (its per-step calls are the port's methods), so a strong reference
        # back would make a cycle, and a freed instance would stay in memory until the garbage collector's
        # next full pass (fmu_glue.slave, "freed when the host frees it")
        self.slave = weakref.proxy(slave)
        self.d = slave.__dict__
        # and the slave's attributes (which hold the port) let go of the moment the slave goes
        weakref.finalize(slave, self.release).atexit = False
        self.set_names = list(set_names)  # by value reference: name of a Real input, or None
        self.get_names = list(get_names)  # by value reference: name of a Real variable, or None
        self.in_names = tuple(in_names)  # Real inputs and 1/limit of each
        self.in_scale = tuple(in_scale)
        self.out_names = tuple(out_names)  # Real outputs and 1/limit of each
        self.out_scale = tuple(out_scale)
        self.rtol = rtol
        self.h = 0.0
        self.k = 1  # calls of the step function per communication step (model steps)
        self.t_next = float("nan")  # where the next step must start (nan: anywhere)
        self.fast = False  # doStep may take the fast path (set by the slave after a guarded step)
        self.settable = True  # fmi2SetReal of inputs may take the fast path (until fmi2Terminate)
        self.fn = None
        self.attach(None, (), ())

    def release(self) -> None:
        """Let go of the slave's attributes (its ``__dict__``, which holds this port): called when the
        slave is freed, so that the two go by reference counting, without waiting for a collection."""
        self.d = None
        self.fn = None

    def c_api(self):
        """The C entry points of this port for an FMI runtime written in C, as a tuple of four
        capsules, or None (the plain module: call the methods). Their names, in ``port.pxd``, end in
        a version that a changed signature or contract changes (``suspension.Port.set_real.v2`` and
        so on).

        ``set_real(port, vr, n, value)`` and ``get_real(port, vr, n, value)`` take C arrays
        (``const unsigned int *``, ``size_t``, ``const double *`` / ``double *``) and return 0;
        ``do_step(port, t, h)`` returns 1 (the step is done) or 0 (refused: the runtime answers fmi2Error);
        ``sync(port)`` stores the values kept in C into the slave's attributes and returns 0; each
        returns -1 with a Python exception set. They answer exactly as :meth:`set_real`,
        :meth:`get_real` and :meth:`do_step` with lists, which they call for every case but the
        common one. The caller holds the GIL and a reference to the port, and calls ``sync`` before
        it calls any method of the slave (the three entries may keep the values in C until then).
        """
        if _COMPILED:
            return _capsules()  # noqa: F821 - defined in the .pxd, for the compiled module only
        return None

    def attach(self, fn, fn_in, fn_out):
        """Make ``fn(*values of fn_in) -> values of fn_out`` the step function."""
        if _COMPILED:
            self._sync()  # the values kept in C belong to the layout of the previous step function
        self.fn = fn
        self.fn_in = tuple(fn_in)
        self.fn_out = tuple(fn_out)
        # the bounds checked in the same pass that gathers the arguments and stores the results
        in_scale = dict(zip(self.in_names, self.in_scale))
        out_scale = dict(zip(self.out_names, self.out_scale))
        self.fn_in_scale = tuple(in_scale.get(name, 0.0) for name in self.fn_in)
        self.fn_out_scale = tuple(out_scale.get(name, 0.0) for name in self.fn_out)
        self.rest_in = tuple(name for name in self.in_names if name not in self.fn_in)
        self.rest_in_scale = tuple(in_scale[name] for name in self.rest_in)
        self.rest_out = tuple(name for name in self.out_names if name not in self.fn_out)
        self.rest_out_scale = tuple(out_scale[name] for name in self.rest_out)
        if _COMPILED:
            self._c_layout()

    def advance(self):
        """Call the step function ``k`` times on the current inputs (held) and store the
        outputs of the last call."""
        if _COMPILED:
            self._sync()
        d = self.d
        args = tuple([d[name] for name in self.fn_in])
        fn = self.fn
        out = fn(*args)
        for _i in range(self.k - 1):
            out = fn(*args)
        for name, item in zip(self.fn_out, out):
            d[name] = item

    def publish(self, values):
        """Store ``values`` of the step function's outputs (at initialisation)."""
        if _COMPILED:
            self._sync()
        d = self.d
        for name, item in zip(self.fn_out, values):
            d[name] = item

    def set_real(self, vrs, values):
        if _COMPILED:
            self._sync()
        if self.settable:
            names, d = self.set_names, self.d
            n = len(names)
            done = True
            try:
                for vr, item in zip(vrs, values):
                    if vr < 0 or vr >= n or names[vr] is None:
                        done = False
                        break
                    d[names[vr]] = item
            except Exception:  # noqa: BLE001 - not a value reference: the guarded path says so
                done = False
            if done:
                return None
        return self.slave._set_real(vrs, values)  # the guarded path sets (and reports) every one again

    def get_real(self, vrs):
        if _COMPILED:
            self._sync()
        names, d = self.get_names, self.d
        n = len(names)
        out = []
        try:
            for vr in vrs:
                if vr < 0 or vr >= n or names[vr] is None:
                    return self.slave._get_real(vrs)
                item = d[names[vr]]
                out.append(item if type(item) is float else float(item))
        except Exception:  # noqa: BLE001 - the guarded path reports it
            return self.slave._get_real(vrs)
        return out

    def do_step(self, current_time, step_size):
        if _COMPILED:
            self._sync()
        slave = self.slave
        if not self.fast:
            return slave._do_step(current_time, step_size)
        h = self.h
        if not abs(step_size - h) <= self.rtol * h:
            return slave._do_step(current_time, step_size)
        if not abs(current_time - self.t_next) <= self.rtol * h + 1e-14 * abs(current_time):  # nan too
            return slave._do_step(current_time, step_size)
        d = self.d
        fn_in, scale_in = self.fn_in, self.fn_in_scale
        args = []
        acc = 0.0
        try:
            for k in range(len(fn_in)):
                item = d[fn_in[k]]
                value = item
                scale = scale_in[k]
                acc += abs(value) * scale
                args.append(item)
            names, scales = self.rest_in, self.rest_in_scale
            for k in range(len(names)):
                value = d[names[k]]
                scale = scales[k]
                acc += abs(value) * scale
        except Exception:  # noqa: BLE001 - not a number: the guarded path says so
            return slave._do_step(current_time, step_size)
        if not acc <= 1.0:  # some input may be beyond its bound, or not finite
            return slave._do_step(current_time, step_size)
        try:
            targs = tuple(args)
            fn = self.fn
            out = fn(*targs)
            for _i in range(self.k - 1):  # the further model steps, inputs held
                out = fn(*targs)
            fn_out, scales = self.fn_out, self.fn_out_scale
            acc = 0.0
            for k in range(len(fn_out)):
                item = out[k]
                d[fn_out[k]] = item
                value = item
                scale = scales[k]
                acc += abs(value) * scale
            names, scales = self.rest_out, self.rest_out_scale
            for k in range(len(names)):
                value = d[names[k]]
                scale = scales[k]
                acc += abs(value) * scale
        except BaseException as exc:  # noqa: BLE001 - nothing may escape into pythonfmu
            return slave._step_failed(current_time, exc)
        if acc <= 1.0:
            self.t_next = current_time + step_size
            return True
        if slave._check_outputs(current_time, step_size):
            self.t_next = current_time + step_size
            return True
        return False

    # --- the values in C (compiled module only: these methods touch the C arrays of port.pxd) ---
    # cu, cr, cy: the step function's inputs, the other Real inputs, the step function's outputs (with
    # 1/limit in su, sr, sy); du, dr: which inputs were set in C only; set_at/get_at: by value reference,
    # where its value lives (IN_R + k: cr[k], OUT + k: cy[k], else cu[k]; -1: not kept in C).

    def _c_layout(self):
        """Lay the step function's values out in the C arrays (after :meth:`attach`); where they
        do not fit, ``c_ok`` stays False and the attributes are the only place of every value."""
        self.c_ok = self.valid = self.dirty = self.dirty_out = self.has_c_fn = False
        self.c_owner = None
        n_in, n_rest, n_out, n_vr = len(self.fn_in), len(self.rest_in), len(self.fn_out), len(self.get_names)
        names = [*self.fn_in, *self.rest_in, *self.fn_out]
        if (self.fn is None or n_in > MAX_IN or n_rest > MAX_IN or n_out > MAX_OUT  # noqa: F821 - C constants
                or n_vr > MAX_VRS or len(self.set_names) != n_vr or len(set(names)) != len(names)):  # noqa: F821
            return
        self.n_fn_in, self.n_rest, self.n_fn_out, self.n_vr = n_in, n_rest, n_out, n_vr
        where = {}
        for k in range(n_in):
            self.su[k] = self.fn_in_scale[k]
            self.du[k] = 0
            where[self.fn_in[k]] = k
        for k in range(n_rest):
            self.sr[k] = self.rest_in_scale[k]
            self.dr[k] = 0
            where[self.rest_in[k]] = IN_R + k  # noqa: F821
        for k in range(n_out):
            self.sy[k] = self.fn_out_scale[k]
            where[self.fn_out[k]] = OUT + k  # noqa: F821
        for vr in range(n_vr):
            name = self.set_names[vr]
            at = where.get(name, -1) if name is not None else -1
            if name is not None and not 0 <= at < OUT:  # noqa: F821
                return  # a Real input the arrays do not hold
            self.set_at[vr] = at
            name = self.get_names[vr]
            self.get_at[vr] = where.get(name, -1) if name is not None else -1
        _c_entry_of(self, self.fn)  # noqa: F821 - the step function's C entry (port.pxd), where it has one
        self.c_ok = True

    def _c_load(self):
        """Read the values kept in C from the slave's attributes; False when one is not a number."""
        d = self.d
        try:
            for k in range(self.n_fn_in):
                self.cu[k] = d[self.fn_in[k]]
            for k in range(self.n_rest):
                self.cr[k] = d[self.rest_in[k]]
            for k in range(self.n_fn_out):
                self.cy[k] = d[self.fn_out[k]]
        except Exception:  # noqa: BLE001 - not a number (or missing): the attributes stay the only place
            return False
        self.valid = True
        return True

    def _sync(self):
        """Store what was set or computed in C only into the slave's attributes; from now on the
        attributes are the values (Python code may change them)."""
        if self.dirty:
            d = self.d
            for k in range(self.n_fn_in):
                if self.du[k]:
                    d[self.fn_in[k]] = self.cu[k]
                    self.du[k] = 0
            for k in range(self.n_rest):
                if self.dr[k]:
                    d[self.rest_in[k]] = self.cr[k]
                    self.dr[k] = 0
            if self.dirty_out:
                for k in range(self.n_fn_out):
                    d[self.fn_out[k]] = self.cy[k]
                self.dirty_out = False
            self.dirty = False
        self.valid = False
        return 0

    def _c_step(self, current_time, step_size):
        """fmi2DoStep on the values in C: 1 done, 0 refused, -2 not the common case (nothing changed:
        the guarded way decides)."""
        h = self.h
        if not abs(step_size - h) <= self.rtol * h:
            return -2
        if not abs(current_time - self.t_next) <= self.rtol * h + 1e-14 * abs(current_time):  # nan too
            return -2
        if not self.valid and not self._c_load():
            return -2
        acc = 0.0
        for k in range(self.n_fn_in):
            acc += abs(self.cu[k]) * self.su[k]
        for k in range(self.n_rest):
            acc += abs(self.cr[k]) * self.sr[k]
        if not acc <= 1.0:  # some input may be beyond its bound, or not finite
            return -2
        slave = self.slave
        try:
            if self.has_c_fn:
                for _i in range(self.k):  # the model steps, inputs held; the outputs of the last
                    self.c_fn(self.c_owner, self.cu, self.ct)
                for k in range(self.n_fn_out):
                    self.cy[k] = self.ct[k]
                self.dirty_out = True
            else:  # a step function without a C entry (a plain Python model module)
                targs = tuple([self.cu[k] for k in range(self.n_fn_in)])
                fn = self.fn
                out = fn(*targs)
                for _i in range(self.k - 1):
                    out = fn(*targs)
                self.dirty_out = True
                for k in range(self.n_fn_out):
                    self.cy[k] = out[k]
            self.dirty = True
            acc = 0.0
            for k in range(self.n_fn_out):
                acc += abs(self.cy[k]) * self.sy[k]
            names, scales, d = self.rest_out, self.rest_out_scale, self.d
            for k in range(len(names)):
                value = d[names[k]]
                scale = scales[k]
                acc += abs(value) * scale
        except BaseException as exc:  # noqa: BLE001 - nothing may escape into the runtime
            self._sync()
            return 1 if slave._step_failed(current_time, exc) else 0
        if acc <= 1.0:
            self.t_next = current_time + step_size
            return 1
        self._sync()
        if slave._check_outputs(current_time, step_size):
            self.t_next = current_time + step_size
            return 1
        return 0


def _c_set_real(port, vr, n, value):
    """fmi2SetReal from C arrays (compiled: ``vr``, ``value`` are pointers); see :meth:`Port.c_api`."""
    if port.c_ok and port.settable:
        m = port.n_vr
        k = 0
        while k < n:
            i = vr[k]
            if i >= m or port.set_at[i] < 0:
                break
            k += 1
        if k == n and (port.valid or port._c_load()):
            for k in range(n):
                j = port.set_at[vr[k]]
                if j >= IN_R:  # noqa: F821
                    port.cr[j - IN_R] = value[k]  # noqa: F821
                    port.dr[j - IN_R] = 1  # noqa: F821
                else:
                    port.cu[j] = value[k]
                    port.du[j] = 1
            port.dirty = True
            return 0
        port._sync()
    if port.settable:
        names, d = port.set_names, port.d
        m = len(names)
        k = 0
        while k < n:
            i = vr[k]
            if i >= m or names[i] is None:
                break
            k += 1
        if k == n:
            for k in range(n):
                d[names[vr[k]]] = value[k]
            return 0
    port.set_real([vr[k] for k in range(n)], [value[k] for k in range(n)])
    return 0


def _c_get_real(port, vr, n, value):
    """fmi2GetReal into a C array; see :meth:`Port.c_api`."""
    names, d = port.get_names, port.d
    if port.c_ok and port.valid:
        m = port.n_vr
        try:
            for k in range(n):
                i = vr[k]
                if i >= m:
                    break
                j = port.get_at[i]
                if j >= OUT:  # noqa: F821
                    value[k] = port.cy[j - OUT]  # noqa: F821
                elif j >= IN_R:  # noqa: F821
                    value[k] = port.cr[j - IN_R]  # noqa: F821
                elif j >= 0:
                    value[k] = port.cu[j]
                else:
                    if names[i] is None:
                        break
                    item = d[names[i]]
                    value[k] = item if type(item) is float else float(item)
            else:
                return 0
        except Exception:  # noqa: BLE001 - not a number: the guarded path says so
            pass
    port._sync()
    m = len(names)
    try:
        for k in range(n):
            i = vr[k]
            if i >= m or names[i] is None:
                break
            item = d[names[i]]
            value[k] = item if type(item) is float else float(item)
        else:
            return 0
    except Exception:  # noqa: BLE001 - not a number: the guarded path says so
        pass
    out = port.get_real([vr[k] for k in range(n)])
    for k in range(n):
        value[k] = out[k]
    return 0


def _c_do_step(port, current_time, step_size):
    """fmi2DoStep; 1 when the step is done, 0 when refused; see :meth:`Port.c_api`."""
    if port.c_ok and port.fast:
        done = port._c_step(current_time, step_size)
        if done >= 0:
            return done
    return 1 if port.do_step(current_time, step_size) else 0  # which syncs first


def _c_sync(port):
    """Bring the slave's attributes up to date; see :meth:`Port.c_api`."""
    return port._sync()


class Samples:
    """A sampled signal played tick by tick: :meth:`step` moves ``stride`` ticks on and
    returns (displacement, velocity) there.

    The samples of ticks ``base`` … ``base + len(x) - 1`` are at hand; for a tick outside
    them, ``more(tick)`` returns ``(base, x, v)`` of a window holding it, or raises (the
    signal ends before it), and the position stays where it was.
    """

    def __init__(self, x: list, v: list, n: int = 0, more=None):
        self.x = x
        self.v = v
        self.base = 0
        self.n = 0
        self.stride = 1
        self.more = more
        self.seek(n)

    def current(self):
        k = self.n - self.base
        x = self.x[k]
        v = self.v[k]
        return (x, v)

    def c_entry(self, name):
        """The step function ``name`` as a C entry for the port, ``(capsule, inputs, outputs)``
        (see :meth:`Port.c_api`), or None (the plain module, or not a step function)."""
        return _samples_entry() if _COMPILED and name == "step" else None  # noqa: F821 - in the .pxd

    def seek(self, n):
        """Move to tick ``n``."""
        if not (self.base <= n < self.base + len(self.x)):
            base, x, v = self.more(n)
            self.base = base
            self.x = x
            self.v = v
        self.n = n

    def step(self):
        self.seek(self.n + self.stride)
        return self.current()
