/*
 * fmi2_runtime.c -- the bundle's FMI 2.0 Co-Simulation runtime: the binary
 * (binaries/linux64/<modelIdentifier>.so) of every FMU that `suspension build-fmus`
 * builds where a C compiler is at hand.  It drives the FMU's pythonfmu slave class
 * (resources/slavemodule.txt names its module) through pythonfmu's Python API.
 *
 * Python.  The library links no libpython.  It resolves the functions of CPython's
 * stable ABI that it uses with dlsym at run time, so any CPython from 3.10 on serves:
 *   1. an interpreter already running in the process (fmpy, libcosimpy, ecospy):
 *      the runtime joins it and takes the GIL for every call; when the process has a
 *      Python that cannot serve (older than 3.10, or lacking a module the FMU needs),
 *      no other can be loaded beside it: fmi2Instantiate says so;
 *   2. else the one named by $SUSPENSION_FMU_PYTHON (a python3 executable or a
 *      libpython3.x.so), not second-guessed;
 *   3. else, in a self-contained FMU, the interpreter it carries (build.txt's carried=:
 *      resources/python/lib/libpython3.x.so.1.0, its standard library beside it),
 *      started isolated: its own home, no site, no environment variable, no user folder;
 *   4. else python3, python3.14 ... python3.10 in each folder of PATH, then in the usual
 *      places (/usr/local/bin, /usr/bin, /opt/<x>/bin, ~/.pyenv/versions/<x>/bin, ...).
 * A candidate executable is asked by resources/native-runtime/python-probe.py for its
 * version, home, shared libpython and whether it can import each module that
 * resources/native-runtime/requires.txt names (what the FMU's Python code imports beyond
 * the standard library; empty: nothing more); the FMU holds no path of the build machine.
 * A libpython found in 2-4 is loaded with RTLD_GLOBAL (extension modules resolve their
 * Python symbols there), initialised once without signal handlers, given the candidate's
 * site-packages, and never finalised (an interpreter cannot be shut down safely while other
 * libraries of the process may hold its objects).  When none works, fmi2Instantiate
 * returns NULL and logs one message naming each candidate and why, whatever loggingOn says.
 *
 * Exit.  In a Python host, the instances still alive when its interpreter exits (a script
 * that keeps its libcosim execution to the end) are terminated and their Python objects
 * released by an atexit hook, registered while instances live; the host's late
 * fmi2Terminate then answers fmi2OK and fmi2FreeInstance frees the rest, quietly.
 *
 * Answers.  Every FMI 2 form of resource URI is accepted (file:///p, file:/p,
 * file://localhost/p, percent-escapes); anything else is a logged error.  Messages
 * reach the host's logger as data ("%s").  A call during which the slave logged
 * a message of status error answers fmi2Error (warning: fmi2Warning); doStep
 * answers fmi2Error when the slave refuses the step (not fmi2Discard: fmpy and
 * fmusim retry a discarded step for ever); a Python exception that
 * escapes a slave method answers fmi2Error with its text; FMU-state calls with a
 * NULL or foreign state answer fmi2Error.  fmi2Fatal only for an instance that
 * cannot go on (its slave object is lost).  Errors and warnings are logged even
 * with loggingOn false; other messages only with it (and the categories set).
 *
 * Speed.  Where the slave's Port is compiled (fmu_glue/port.py) and the
 * slave's set_real/get_real/do_step are the port's, fmi2SetReal/DoStep/GetReal call
 * the port's C entry points with the host's arrays (capsules from Port.c_api());
 * otherwise the slave's Python methods, with lists, as pythonfmu does.  The port may
 * keep the values of those calls in C: before any other call into the slave the
 * runtime has it store them into the slave's attributes (its fourth entry, sync).
 *
 * Build: cc -std=c99 -O2 -fPIC -shared -fvisibility=hidden -o X.so fmi2_runtime.c -ldl -lpthread
 * (orchestrator/fmubuild/runtime.py, which defines FMI2_RUNTIME_VERSION).
 *
 * One file of about 2200 lines on purpose: the binary is one translation unit with every symbol
 * but the FMI functions hidden, compiled by a user's `suspension build-fmus` with one cc call
 * and no build system; its sections (types, Python discovery, the helpers in Python, the FMI
 * functions) follow each other in that order.
 */
#define _GNU_SOURCE /* RTLD_DEFAULT, dladdr */
/* every snprintf here may cut a message or a path on purpose (a cut path then fails its check) */
#pragma GCC diagnostic ignored "-Wformat-truncation"

#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <glob.h>
#include <limits.h>
#include <poll.h>
#include <pthread.h>
#include <pwd.h>
#include <signal.h>
#include <spawn.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>
#include <wchar.h>

extern char **environ;

#ifndef FMI2_RUNTIME_VERSION
#define FMI2_RUNTIME_VERSION "dev"
#endif
/* what build.py looks for in a built binary to tell which source it came from */
__attribute__((used)) static const char RUNTIME_MARK[] = "suspension-fmi2-runtime " FMI2_RUNTIME_VERSION;

#ifdef SUSPENSION_FMI3 /* compiled into the FMI 3 face (fmi3_runtime.c): the fmi2 functions stay inside */
#define EXPORT static __attribute__((unused))
#else
#define EXPORT __attribute__((visibility("default")))
#endif

/* Exported by both faces beside the FMI functions, for a host whose own Python is the one the
 * runtime joins (case 1 above) and that holds its GIL while it calls: the calls of a step (set,
 * doStep, get, in FMI 2 and FMI 3) take that GIL in the calling thread with PyGILState_Ensure (which
 * only counts when the thread holds it already) and wait on no other thread, so they may be made
 * with the GIL held. The
 * master's compiled loop (orchestrator/cosim/cloop.py) looks for this symbol and keeps the GIL
 * through its steps for the FMUs that have it. Returns 1. */
__attribute__((visibility("default"))) int suspension_runtime_gil_reentrant(void) { return 1; }

/* ---- FMI 2.0 types (fmi2TypesPlatform.h, fmi2FunctionTypes.h) ------------------------ */
typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char *fmi2String;
typedef char fmi2Byte;
#define fmi2True 1
#define fmi2False 0

typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef enum { fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime, fmi2Terminated } fmi2StatusKind;
typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
typedef void *(*fmi2CallbackAllocateMemory)(size_t, size_t);
typedef void (*fmi2CallbackFreeMemory)(void *);
typedef void (*fmi2StepFinished)(fmi2ComponentEnvironment, fmi2Status);
typedef struct {
    const fmi2CallbackLogger logger;
    const fmi2CallbackAllocateMemory allocateMemory;
    const fmi2CallbackFreeMemory freeMemory;
    const fmi2StepFinished stepFinished;
    const fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

/* ---- the CPython functions used (stable ABI), resolved at run time -------------------- */
typedef struct _object PyObject;
typedef ssize_t Py_ssize_t;

static struct {
    int (*IsInitialized)(void);
    int (*IsFinalizing)(void);
    int (*IsFinalizingPrivate)(void);
    void (*InitializeEx)(int);
    void (*SetPythonHome)(const wchar_t *);
    void (*SetProgramName)(const wchar_t *);
    wchar_t *(*DecodeLocale)(const char *, size_t *);
    void *(*SaveThread)(void);
    int (*GILEnsure)(void);
    void (*GILRelease)(int);
    const char *(*GetVersion)(void);
    PyObject *(*ImportModule)(const char *);
    PyObject *(*GetAttrString)(PyObject *, const char *);
    int (*SetItem)(PyObject *, PyObject *, PyObject *);
    PyObject *(*GetItem)(PyObject *, PyObject *);
    PyObject *(*Call)(PyObject *, PyObject *, PyObject *);
    PyObject *(*CallObject)(PyObject *, PyObject *);
    PyObject *(*TupleNew)(Py_ssize_t);
    int (*TupleSetItem)(PyObject *, Py_ssize_t, PyObject *);
    PyObject *(*ListNew)(Py_ssize_t);
    int (*ListSetItem)(PyObject *, Py_ssize_t, PyObject *);
    Py_ssize_t (*ListSize)(PyObject *);
    Py_ssize_t (*SequenceSize)(PyObject *);
    PyObject *(*SequenceGetItem)(PyObject *, Py_ssize_t);
    PyObject *(*LongFromLong)(long);
    PyObject *(*LongFromUnsignedLong)(unsigned long);
    long (*LongAsLong)(PyObject *);
    PyObject *(*FloatFromDouble)(double);
    double (*FloatAsDouble)(PyObject *);
    PyObject *(*BoolFromLong)(long);
    PyObject *(*UnicodeFromString)(const char *);
    const char *(*UnicodeAsUTF8AndSize)(PyObject *, Py_ssize_t *);
    PyObject *(*BytesFromStringAndSize)(const char *, Py_ssize_t);
    int (*BytesAsStringAndSize)(PyObject *, char **, Py_ssize_t *);
    int (*IsTrue)(PyObject *);
    PyObject *(*ErrOccurred)(void);
    void (*ErrFetch)(PyObject **, PyObject **, PyObject **);
    void (*ErrClear)(void);
    void *(*CapsuleGetPointer)(PyObject *, const char *);
    int (*CapsuleIsValid)(PyObject *, const char *);
    PyObject *(*DictNew)(void);
    int (*DictSetItemString)(PyObject *, const char *, PyObject *);
    void (*DecRef)(PyObject *);
    void (*IncRef)(PyObject *);
    PyObject *(*CFunctionNewEx)(void *, PyObject *, PyObject *);
    PyObject *None;
} py;

#define XDECREF(o) do { if (o) py.DecRef((PyObject *)(o)); } while (0)

/* Every symbol above; the optional ones may be absent (removed in later versions). */
static const struct { const char *name; size_t offset; int optional; } PY_SYMBOLS[] = {
#define SYM(field, name) {name, offsetof(__typeof__(py), field), 0}
#define OPT(field, name) {name, offsetof(__typeof__(py), field), 1}
    SYM(IsInitialized, "Py_IsInitialized"), OPT(IsFinalizing, "Py_IsFinalizing"),
    OPT(IsFinalizingPrivate, "_Py_IsFinalizing"), SYM(InitializeEx, "Py_InitializeEx"),
    OPT(SetPythonHome, "Py_SetPythonHome"), OPT(SetProgramName, "Py_SetProgramName"),
    SYM(DecodeLocale, "Py_DecodeLocale"), SYM(SaveThread, "PyEval_SaveThread"),
    SYM(GILEnsure, "PyGILState_Ensure"), SYM(GILRelease, "PyGILState_Release"),
    SYM(GetVersion, "Py_GetVersion"), SYM(ImportModule, "PyImport_ImportModule"),
    SYM(GetAttrString, "PyObject_GetAttrString"), SYM(SetItem, "PyObject_SetItem"),
    SYM(GetItem, "PyObject_GetItem"), SYM(Call, "PyObject_Call"), SYM(CallObject, "PyObject_CallObject"),
    SYM(TupleNew, "PyTuple_New"), SYM(TupleSetItem, "PyTuple_SetItem"), SYM(ListNew, "PyList_New"),
    SYM(ListSetItem, "PyList_SetItem"), SYM(ListSize, "PyList_Size"), SYM(SequenceSize, "PySequence_Size"),
    SYM(SequenceGetItem, "PySequence_GetItem"), SYM(LongFromLong, "PyLong_FromLong"),
    SYM(LongFromUnsignedLong, "PyLong_FromUnsignedLong"), SYM(LongAsLong, "PyLong_AsLong"),
    SYM(FloatFromDouble, "PyFloat_FromDouble"), SYM(FloatAsDouble, "PyFloat_AsDouble"),
    SYM(BoolFromLong, "PyBool_FromLong"), SYM(UnicodeFromString, "PyUnicode_FromString"),
    SYM(UnicodeAsUTF8AndSize, "PyUnicode_AsUTF8AndSize"), SYM(BytesFromStringAndSize, "PyBytes_FromStringAndSize"),
    SYM(BytesAsStringAndSize, "PyBytes_AsStringAndSize"), SYM(IsTrue, "PyObject_IsTrue"),
    SYM(ErrOccurred, "PyErr_Occurred"), SYM(ErrFetch, "PyErr_Fetch"), SYM(ErrClear, "PyErr_Clear"),
    SYM(CapsuleGetPointer, "PyCapsule_GetPointer"), SYM(CapsuleIsValid, "PyCapsule_IsValid"),
    SYM(DictNew, "PyDict_New"), SYM(DictSetItemString, "PyDict_SetItemString"), SYM(DecRef, "Py_DecRef"),
    SYM(IncRef, "Py_IncRef"), OPT(CFunctionNewEx, "PyCFunction_NewEx"), SYM(None, "_Py_NoneStruct"),
#undef SYM
#undef OPT
};

/* The capsule names of Port.c_api() (fmu_glue/port.pxd, _capsules). */
static const char *const PORT_CAPSULES[4] = {"suspension.Port.set_real.v2", "suspension.Port.get_real.v2",
                                             "suspension.Port.do_step.v2", "suspension.Port.sync.v2"};
typedef int (*port_set_real_fn)(PyObject *, const fmi2ValueReference *, size_t, const fmi2Real *);
typedef int (*port_get_real_fn)(PyObject *, const fmi2ValueReference *, size_t, fmi2Real *);
typedef int (*port_do_step_fn)(PyObject *, double, double);
typedef int (*port_sync_fn)(PyObject *);

/* The environment variable naming the Python to use, and what the build put in resources/. */
#define PYTHON_ENV "SUSPENSION_FMU_PYTHON"
#define RECORD_DIR "native-runtime"
#define RECORD_FILE RECORD_DIR "/build.txt"       /* guid=, python= (the build's X.Y), carried= */
#define REQUIRES_FILE RECORD_DIR "/requires.txt"  /* the modules beyond the standard library, one a line */
#define PROBE_FILE RECORD_DIR "/python-probe.py"
#define MIN_MINOR 10
#define MAX_MINOR 14 /* the newest python3.X looked for by name */

/* Python helpers shared by every instance (a module in sys.modules, made once per process). */
static const char HELPER_NAME[] = "_suspension_fmi2_runtime_2";
static const char HELPER_SOURCE[] =
    "import importlib, sys\n"
    "def describe(kind, value):\n"
    "    name = getattr(kind, '__name__', None) or type(value).__name__\n"
    "    try:\n"
    "        text = str(value) if value is not None else ''\n"
    "    except Exception:\n"
    "        text = ''\n"
    "    return f'{name}: {text}' if text else name\n"
    "def add_sites(dirs):\n"
    "    import site\n"
    "    for d in dirs:\n"
    "        if d and d not in sys.path:\n"
    "            site.addsitedir(d)\n"
    "def add_paths(dirs):\n"
    "    # an FMU's own standard library, after the one the interpreter has: it only fills gaps\n"
    "    for d in dirs:\n"
    "        if d and d not in sys.path:\n"
    "            sys.path.append(d)\n"
    "def missing(names):\n"
    "    import importlib.util\n"
    "    out = []\n"
    "    for name in names:\n"
    "        try:\n"
    "            found = importlib.util.find_spec(name) is not None\n"
    "        except Exception:\n"
    "            found = False\n"
    "        if not found:\n"
    "            out.append(name)\n"
    "    return ', '.join(out)\n"
    "def at_exit(fn, on):\n"
    "    import atexit\n"
    "    (atexit.register if on else atexit.unregister)(fn)\n"
    "def find_class(resources, module_name):\n"
    "    # pythonfmu's rule: the class in the slave module deepest below Fmi2Slave. The resources\n"
    "    # folder is on sys.path for the import only: the host's sys.path is left as it was (the\n"
    "    # slave's packages, once imported, find their modules by their own __path__)\n"
    "    added = resources not in sys.path\n"
    "    if added:\n"
    "        sys.path.insert(0, resources)\n"
    "    try:\n"
    "        module = importlib.import_module(module_name)\n"
    "    finally:\n"
    "        if added and resources in sys.path:\n"
    "            sys.path.remove(resources)\n"
    "    found = {}\n"
    "    for obj in list(vars(module).values()):\n"
    "        if isinstance(obj, type):\n"
    "            names = [c.__name__ for c in obj.__mro__]\n"
    "            if 'Fmi2Slave' in names[1:]:\n"
    "                found[obj] = names.index('Fmi2Slave')\n"
    "    if not found:\n"
    "        raise LookupError(f'no subclass of pythonfmu Fmi2Slave in {module_name}')\n"
    "    depth = max(found.values())\n"
    "    best = [c for c, n in found.items() if n == depth]\n"
    "    if len(best) > 1:\n"
    "        own = [c for c in best if c.__module__ == module.__name__]\n"
    "        best = own if len(own) == 1 else best\n"
    "    if len(best) > 1:\n"
    "        raise LookupError(f'{module_name}: more than one slave class: {sorted(c.__name__ for c in best)}')\n"
    "    return best[0]\n"
    "def make(cls, instance_name, resources, visible):\n"
    "    # pythonfmu's arguments, and native_runtime: the protocol version of this runtime\n"
    "    slave = cls(instance_name=instance_name, resources=resources, visible=bool(visible), native_runtime=1)\n"
    "    queue = slave._get_log_queue()\n"
    "    port = getattr(slave, '_port', None)\n"
    "    api = getattr(port, 'c_api', None)\n"
    "    caps = api() if callable(api) else None\n"
    "    if caps is not None:\n"
    "        caps = tuple(c if getattr(slave, m, None) == getattr(port, m, 0) else None\n"
    "                     for c, m in zip(caps, ('set_real', 'get_real', 'do_step'))) + tuple(caps[3:4])\n"
    "    return slave, queue, port, caps\n"
    "def drain(queue):\n"
    "    out = []\n"
    "    for m in list(queue):\n"
    "        status = int(getattr(m, 'status', 0))\n"
    "        category = getattr(m, 'category', None)\n"
    "        out.append((status, str(category) if category is not None else None, str(getattr(m, 'msg', m))))\n"
    "    del queue[:len(out)]\n"
    "    return out\n";

static PyObject *tuple_of(int n, ...);

/* ---- small helpers ---------------------------------------------------------------- */
typedef struct {
    char *s;
    size_t n, cap;
} Text;

static void text_add(Text *t, const char *fmt, ...)
{
    va_list ap;
    char small[1];
    int need;
    va_start(ap, fmt);
    need = vsnprintf(small, sizeof small, fmt, ap);
    va_end(ap);
    if (need < 0) return;
    if (t->n + (size_t)need + 1 > t->cap) {
        size_t cap = (t->cap ? 2 * t->cap : 256) + (size_t)need + 1;
        char *s = realloc(t->s, cap);
        if (!s) return;
        t->s = s;
        t->cap = cap;
    }
    va_start(ap, fmt);
    vsnprintf(t->s + t->n, t->cap - t->n, fmt, ap);
    va_end(ap);
    t->n += (size_t)need;
}

static char *dup_str(const char *s)
{
    size_t n = strlen(s) + 1;
    char *d = malloc(n);
    if (d) memcpy(d, s, n);
    return d;
}

static int is_file(const char *path)
{
    struct stat st;
    return path && *path && stat(path, &st) == 0 && S_ISREG(st.st_mode);
}

static int is_dir(const char *path)
{
    struct stat st;
    return path && *path && stat(path, &st) == 0 && S_ISDIR(st.st_mode);
}

static char *read_file(const char *path, size_t limit)
{
    FILE *f = fopen(path, "rb");
    char *buf;
    size_t n;
    if (!f) return NULL;
    buf = malloc(limit + 1);
    if (!buf) {
        fclose(f);
        return NULL;
    }
    n = fread(buf, 1, limit, f);
    fclose(f);
    buf[n] = '\0';
    return buf;
}

static void copy_field(char *dst, size_t cap, const char *src, size_t n)
{
    if (n >= cap) n = cap - 1;
    memcpy(dst, src, n);
    dst[n] = '\0';
}

/* ---- KEY=VALUE lines (python-probe.py's answer, build.txt) --------------------------- */
/* Calls fn(key, klen, value, vlen, ctx) for every line with a '='. */
static void each_line(const char *text, void (*fn)(const char *, size_t, const char *, size_t, void *), void *ctx)
{
    const char *line = text;
    while (line && *line) {
        const char *end = strchr(line, '\n');
        size_t len = end ? (size_t)(end - line) : strlen(line);
        const char *eq = memchr(line, '=', len);
        if (eq) {
            size_t k = (size_t)(eq - line), vlen = len - k - 1;
            if (vlen && eq[vlen] == '\r') vlen--;
            fn(line, k, eq + 1, vlen, ctx);
        }
        line = end ? end + 1 : NULL;
    }
}

typedef struct {
    const char *key;
    char *dst;
    size_t cap;
} Lookup;

static void lookup_line(const char *k, size_t klen, const char *v, size_t vlen, void *ctx)
{
    Lookup *l = ctx;
    if (!l->dst[0] && klen == strlen(l->key) && memcmp(k, l->key, klen) == 0) copy_field(l->dst, l->cap, v, vlen);
}

/* The first value of `key` in `text` into dst ("" when absent). */
static void record_value(const char *text, const char *key, char *dst, size_t cap)
{
    Lookup l = {key, dst, cap};
    dst[0] = '\0';
    if (text) each_line(text, lookup_line, &l);
}

/* ---- what a Python candidate offers ------------------------------------------------- */
typedef struct {
    char version[16]; /* "3.11" */
    char executable[PATH_MAX];
    char home[PATH_MAX];    /* sys.base_prefix */
    char library[PATH_MAX]; /* the shared libpython ("" without one) */
    char missing[512];      /* the FMU's required modules it lacks, ", "-separated */
    int carried;            /* the FMU's own interpreter: started isolated, with its own home */
    Text sites;             /* site-packages folders, '\n'-separated */
} Candidate;

static void probe_line(const char *k, size_t klen, const char *v, size_t vlen, void *ctx)
{
    Candidate *c = ctx;
#define FIELD(key, dst) else if (klen == sizeof key - 1 && memcmp(k, key, klen) == 0) copy_field(dst, sizeof dst, v, vlen)
    if (0) {}
    FIELD("version", c->version);
    FIELD("executable", c->executable);
    FIELD("home", c->home);
    FIELD("library", c->library);
    FIELD("missing", c->missing);
    else if (klen == 4 && memcmp(k, "site", 4) == 0) text_add(&c->sites, "%.*s\n", (int)vlen, v);
#undef FIELD
}

static int version_minor(const char *version)
{
    int major = 0, minor = 0;
    if (sscanf(version, "%d.%d", &major, &minor) != 2 || major != 3) return -1;
    return minor;
}

/* Where a missing shared libpython comes from. */
static const char *library_hint(const Candidate *c, char *out, size_t cap)
{
    if (strncmp(c->executable, "/usr/bin/", 9) == 0 && is_file("/etc/debian_version"))
        snprintf(out, cap, "Debian's package libpython%s has it", c->version);
    else
        snprintf(out, cap, "a CPython built with --enable-shared has one");
    return out;
}

/* The required modules (requires.txt, one a line) found in none of the folders `dirs`
 * ('\n'-separated site folders): a static check, for a libpython named without its python3. */
static void missing_in(const char *requires, const Text *dirs, char *out, size_t cap)
{
    const char *s = requires;
    Text miss = {0};
    while (s && *s) {
        const char *e = strchr(s, '\n');
        size_t n = e ? (size_t)(e - s) : strlen(s);
        const char *d = dirs->s;
        int found = 0;
        while (n && !found && d && *d) {
            const char *de = strchr(d, '\n');
            size_t dn = de ? (size_t)(de - d) : strlen(d);
            char path[PATH_MAX + 300];
            snprintf(path, sizeof path, "%.*s/%.*s", (int)dn, d, (int)n, s);
            found = is_dir(path);
            if (!found) {
                snprintf(path, sizeof path, "%.*s/%.*s.py", (int)dn, d, (int)n, s);
                found = is_file(path);
            }
            d = de ? de + 1 : NULL;
        }
        if (n && !found) text_add(&miss, "%s%.*s", miss.n ? ", " : "", (int)n, s);
        s = e ? e + 1 : NULL;
    }
    copy_field(out, cap, miss.s ? miss.s : "", miss.n);
    free(miss.s);
}

/* Why a candidate cannot be embedded, or NULL when it can. */
static const char *candidate_problem(const Candidate *c, char *why, size_t cap)
{
    char path[PATH_MAX + 64], hint[128];
    int minor = version_minor(c->version);
    if (minor < 0) return snprintf(why, cap, "not a Python 3 (version '%s')", c->version), why;
    if (minor < MIN_MINOR) return snprintf(why, cap, "Python %s, older than 3.%d", c->version, MIN_MINOR), why;
    if (!is_file(c->library))
        return snprintf(why, cap, "Python %s without its shared libpython%s: %s", c->version, c->version,
                        library_hint(c, hint, sizeof hint)), why;
    if (c->carried) {
        snprintf(path, sizeof path, "%s/lib/python3%d.zip", c->home, minor);
        if (!is_file(path)) return snprintf(why, cap, "no standard library at %s", path), why;
    } else {
        snprintf(path, sizeof path, "%s/lib/python%s/encodings/__init__.py", c->home, c->version);
        if (!is_file(path))
            return snprintf(why, cap, "no standard library at %s/lib/python%s", c->home, c->version), why;
    }
    if (*c->missing) return snprintf(why, cap, "no %s", c->missing), why;
    return NULL;
}

/* Run `exe probe requires` and read its KEY=VALUE lines (at most 20 s). */
static int probe_executable(const char *exe, const char *probe, const char *requires, Candidate *c, char *why,
                            size_t cap)
{
    int fds[2], status = 0, devnull;
    pid_t pid;
    posix_spawn_file_actions_t acts;
    char *argv[4];
    Text out = {0};
    struct timespec t0, t1;
    if (access(exe, X_OK) != 0) return snprintf(why, cap, "not an executable file"), -1;
    if (!is_file(probe)) return snprintf(why, cap, "the FMU's %s is missing", PROBE_FILE), -1;
    if (pipe(fds) != 0) return snprintf(why, cap, "pipe: %s", strerror(errno)), -1;
    fcntl(fds[0], F_SETFD, FD_CLOEXEC);
    devnull = open("/dev/null", O_RDWR | O_CLOEXEC);
    posix_spawn_file_actions_init(&acts);
    posix_spawn_file_actions_adddup2(&acts, fds[1], 1);
    if (devnull >= 0) {
        posix_spawn_file_actions_adddup2(&acts, devnull, 0);
        posix_spawn_file_actions_adddup2(&acts, devnull, 2);
    }
    argv[0] = (char *)exe;
    argv[1] = (char *)probe;
    argv[2] = (char *)requires;
    argv[3] = NULL;
    status = posix_spawn(&pid, exe, &acts, NULL, argv, environ);
    posix_spawn_file_actions_destroy(&acts);
    close(fds[1]);
    if (devnull >= 0) close(devnull);
    if (status != 0) {
        close(fds[0]);
        return snprintf(why, cap, "could not run it (%s)", strerror(status)), -1;
    }
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (;;) {
        char buf[4096];
        struct pollfd p = {fds[0], POLLIN, 0};
        long waited;
        ssize_t n;
        clock_gettime(CLOCK_MONOTONIC, &t1);
        waited = (t1.tv_sec - t0.tv_sec) * 1000 + (t1.tv_nsec - t0.tv_nsec) / 1000000;
        if (waited > 20000 || poll(&p, 1, (int)(20000 - waited)) == 0) {
            kill(pid, SIGKILL);
            break;
        }
        n = read(fds[0], buf, sizeof buf);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) break;
        if (out.n < 65536) text_add(&out, "%.*s", (int)n, buf);
    }
    close(fds[0]);
    while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {}
    if (!out.s || !strstr(out.s, "version=")) {
        free(out.s);
        return snprintf(why, cap, "it did not run the probe"), -1;
    }
    each_line(out.s, probe_line, c);
    free(out.s);
    return 0;
}

/* ---- finding and starting Python (once per process) -------------------------------- */
static pthread_mutex_t py_lock = PTHREAD_MUTEX_INITIALIZER;
static int py_ready = 0;  /* 1: py.* resolved, an interpreter runs */
static char py_failure[16384]; /* why not, after a failed attempt (reported again) */
static char py_origin[PATH_MAX + 64];

static int resolve(void *handle, char *why, size_t cap)
{
    size_t i;
    for (i = 0; i < sizeof PY_SYMBOLS / sizeof PY_SYMBOLS[0]; i++) {
        void *f = dlsym(handle, PY_SYMBOLS[i].name);
        if (!f && !PY_SYMBOLS[i].optional) {
            snprintf(why, cap, "its libpython lacks %s", PY_SYMBOLS[i].name);
            return -1;
        }
        memcpy((char *)&py + PY_SYMBOLS[i].offset, &f, sizeof f);
    }
    return 0;
}

/* The helper module (made on first use in this interpreter); a new reference. GIL held. */
static PyObject *helper_module(void)
{
    PyObject *sys = NULL, *modules = NULL, *name = NULL, *mod = NULL, *types = NULL, *ctor = NULL;
    PyObject *args = NULL, *dict = NULL, *builtins = NULL, *exec = NULL, *src = NULL, *res = NULL;
    sys = py.ImportModule("sys");
    if (!sys) goto done;
    modules = py.GetAttrString(sys, "modules");
    name = py.UnicodeFromString(HELPER_NAME);
    if (!modules || !name) goto done;
    mod = py.GetItem(modules, name);
    if (mod) goto done;
    py.ErrClear();
    types = py.ImportModule("types");
    ctor = types ? py.GetAttrString(types, "ModuleType") : NULL;
    args = py.TupleNew(1);
    if (!ctor || !args) goto done;
    py.IncRef(name);
    py.TupleSetItem(args, 0, name);
    mod = py.CallObject(ctor, args);
    if (!mod) goto done;
    dict = py.GetAttrString(mod, "__dict__");
    builtins = py.ImportModule("builtins");
    exec = builtins ? py.GetAttrString(builtins, "exec") : NULL;
    src = py.UnicodeFromString(HELPER_SOURCE);
    XDECREF(args);
    args = py.TupleNew(2);
    if (!dict || !exec || !src || !args) goto fail;
    py.TupleSetItem(args, 0, src);
    src = NULL;
    py.IncRef(dict);
    py.TupleSetItem(args, 1, dict);
    res = py.CallObject(exec, args);
    if (!res || py.SetItem(modules, name, mod) != 0) goto fail;
    goto done;
fail:
    XDECREF(mod);
    mod = NULL;
done:
    XDECREF(sys); XDECREF(modules); XDECREF(name); XDECREF(types); XDECREF(ctor); XDECREF(args);
    XDECREF(dict); XDECREF(builtins); XDECREF(exec); XDECREF(src); XDECREF(res);
    return mod;
}

/* helper.<fn>(*args): a new reference or NULL with a Python error. GIL held; steals args. */
static PyObject *helper_call(const char *fn, PyObject *args)
{
    PyObject *mod = helper_module(), *f = NULL, *res = NULL;
    if (mod) f = py.GetAttrString(mod, fn);
    if (f && args) res = py.CallObject(f, args);
    XDECREF(f);
    XDECREF(mod);
    XDECREF(args);
    return res;
}

/* A list of the '\n'-separated lines of `text` (empty ones left out), a new reference. GIL held. */
static PyObject *lines_list(const char *text)
{
    PyObject *list = py.ListNew(0), *append = list ? py.GetAttrString(list, "append") : NULL;
    const char *s = text;
    while (append && s && *s) {
        const char *e = strchr(s, '\n');
        size_t n = e ? (size_t)(e - s) : strlen(s);
        if (n) {
            char item[PATH_MAX + 64];
            PyObject *a = py.TupleNew(1), *r;
            copy_field(item, sizeof item, s, n);
            py.TupleSetItem(a, 0, py.UnicodeFromString(item));
            r = py.CallObject(append, a);
            XDECREF(r);
            XDECREF(a);
        }
        s = e ? e + 1 : NULL;
    }
    XDECREF(append);
    return list;
}

/* The modules of `requires` that the running interpreter cannot import (", "-separated). */
static void missing_in_running(const char *requires, char *out, size_t cap)
{
    int g;
    PyObject *res;
    const char *s;
    out[0] = '\0';
    if (!requires || !*requires) return;
    g = py.GILEnsure();
    res = helper_call("missing", tuple_of(1, lines_list(requires)));
    s = res ? py.UnicodeAsUTF8AndSize(res, NULL) : NULL;
    if (s) copy_field(out, cap, s, strlen(s));
    else snprintf(out, cap, "%s (the check failed)", requires);
    if (py.ErrOccurred()) py.ErrClear();
    XDECREF(res);
    py.GILRelease(g);
}

static void set_flag(void *lib, const char *name, int value)
{
    int *flag = dlsym(lib, name);
    if (flag) *flag = value;
}

/* Start the interpreter of a candidate: load its libpython, initialise, add its sites. A
 * carried one is started isolated: its own home, no site, no environment variable, no user
 * folder, no bytecode written. */
static int start_candidate(const Candidate *c, char *why, size_t cap)
{
    void *lib;
    wchar_t *home = NULL, *program = NULL;
    char *old_home = NULL, exe[PATH_MAX + 32];
    int used_env = 0, used_utf8_env = 0, *utf8;
    if (c->carried) { /* the libraries beyond glibc its extension modules need (libz), first: found by name */
        char pattern[PATH_MAX + 32];
        glob_t g;
        size_t k;
        snprintf(pattern, sizeof pattern, "%s/lib/lib*.so*", c->home);
        if (glob(pattern, 0, NULL, &g) == 0)
            for (k = 0; k < g.gl_pathc; k++)
                if (!strstr(g.gl_pathv[k], "/libpython") && !dlopen(g.gl_pathv[k], RTLD_NOW | RTLD_GLOBAL)) {
                    snprintf(why, cap, "dlopen %s failed: %s", g.gl_pathv[k], dlerror());
                    globfree(&g);
                    return -1;
                }
        globfree(&g);
    }
    lib = dlopen(c->library, RTLD_NOW | RTLD_GLOBAL);
    if (!lib) return snprintf(why, cap, "dlopen failed: %s", dlerror()), -1;
    if (resolve(lib, why, cap) != 0) return -1;
    if (version_minor(py.GetVersion()) < MIN_MINOR)
        return snprintf(why, cap, "its libpython is version %.8s", py.GetVersion()), -1;
    if (!py.IsInitialized()) {
        home = py.DecodeLocale(c->home, NULL);
        if (c->carried) {
            if (!py.SetPythonHome || !home) return snprintf(why, cap, "its libpython lacks Py_SetPythonHome"), -1;
            set_flag(lib, "Py_IsolatedFlag", 1);
            set_flag(lib, "Py_IgnoreEnvironmentFlag", 1);
            set_flag(lib, "Py_NoUserSiteDirectory", 1);
            set_flag(lib, "Py_NoSiteFlag", 1);
            set_flag(lib, "Py_DontWriteBytecodeFlag", 1);
            set_flag(lib, "Py_FrozenFlag", 1); /* no warning about the prefix: home is given */
            py.SetPythonHome(home);
            snprintf(exe, sizeof exe, "%s/bin/python3", c->home); /* not run: no PATH search, no pyvenv.cfg */
        } else if (py.SetPythonHome && home) {
            py.SetPythonHome(home);
        } else {
            const char *h = getenv("PYTHONHOME");
            old_home = h ? dup_str(h) : NULL;
            setenv("PYTHONHOME", c->home, 1);
            used_env = 1;
        }
        if (!c->carried) copy_field(exe, sizeof exe, c->executable, strlen(c->executable));
        if (py.SetProgramName && *exe) {
            program = py.DecodeLocale(exe, NULL);
            if (program) py.SetProgramName(program);
        }
        /* UTF-8 mode, as the python3 command has it in a C or POSIX locale (the usual one of a
         * host started with an empty environment): paths are UTF-8 whatever the locale says */
        utf8 = dlsym(lib, "Py_UTF8Mode");
        if (c->carried || !getenv("PYTHONUTF8")) {
            if (utf8) {
                *utf8 = 1;
            } else if (!c->carried) {
                setenv("PYTHONUTF8", "1", 1);
                used_utf8_env = 1;
            }
        }
        py.InitializeEx(0); /* no signal handlers: the host keeps its own */
        if (used_utf8_env) unsetenv("PYTHONUTF8");
        if (used_env) {
            if (old_home) setenv("PYTHONHOME", old_home, 1);
            else unsetenv("PYTHONHOME");
            free(old_home);
        }
        /* home and program stay allocated: Python keeps pointers to them */
        py.SaveThread(); /* release the GIL: every call takes it with PyGILState_Ensure */
    }
    if (!c->carried && c->sites.s) {
        int g = py.GILEnsure();
        PyObject *res = helper_call("add_sites", tuple_of(1, lines_list(c->sites.s)));
        if (!res) py.ErrClear();
        XDECREF(res);
        py.GILRelease(g);
    }
    return 0;
}

/* Derive a candidate from a libpython path: home by the standard library's landmark; the
 * required modules looked for in its site-packages. */
static int candidate_from_library(Candidate *c, const char *library, const char *requires, char *why, size_t cap)
{
    const char *base = strrchr(library, '/');
    char dir[PATH_MAX], path[PATH_MAX + 64];
    int i;
    base = base ? base + 1 : library;
    if (sscanf(base, "libpython%15[0-9.]", c->version) != 1) return snprintf(why, cap, "not a libpython"), -1;
    if (c->version[strlen(c->version) - 1] == '.') c->version[strlen(c->version) - 1] = '\0';
    if (!realpath(library, c->library)) return snprintf(why, cap, "%s", strerror(errno)), -1;
    copy_field(dir, sizeof dir, c->library, (size_t)(strrchr(c->library, '/') - c->library));
    for (i = 0; i < 4 && *dir; i++) {
        char *slash;
        snprintf(path, sizeof path, "%s/lib/python%s/os.py", dir, c->version);
        if (is_file(path)) {
            copy_field(c->home, sizeof c->home, dir, strlen(dir));
            break;
        }
        slash = strrchr(dir, '/');
        if (!slash) break;
        *slash = '\0';
    }
    if (!*c->home) return snprintf(why, cap, "no lib/python%s/os.py above it", c->version), -1;
    text_add(&c->sites, "%s/lib/python%s/site-packages\n%s/lib/python3/dist-packages\n", c->home, c->version,
             c->home);
    missing_in(requires, &c->sites, c->missing, sizeof c->missing);
    return 0;
}

/* What one search for a Python has at hand, and what it tried. */
typedef struct {
    const char *resources;
    char probe[PATH_MAX + 64];
    char requires_path[PATH_MAX + 64];
    const char *requires; /* the required modules, one a line ("" for the standard library only) */
    Text tried;
    Text seen; /* the real paths of the executables probed, '\n'-framed */
} Search;

/* 1. The interpreter of the process, if it has one: the only one that can serve then. Returns
 * 1 (none in the process), 0 (joined or started) or -1 (it cannot serve). */
static int from_process(Search *s)
{
    void *sym = dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    void *gv = dlsym(RTLD_DEFAULT, "Py_GetVersion");
    const char *(*get_version)(void) = NULL;
    const char *version;
    Dl_info info;
    const char *where;
    char why[1024];
    Candidate c;
    if (!sym) {
        text_add(&s->tried, "the process (no Python in it); ");
        return 1;
    }
    where = dladdr(sym, &info) && info.dli_fname ? info.dli_fname : "the process";
    memcpy(&get_version, &gv, sizeof gv);
    version = get_version ? get_version() : "?";
    if (version_minor(version) < MIN_MINOR) {
        text_add(&s->tried, "the Python in the process, %s (Python %.*s, older than 3.%d; no other Python can be "
                 "loaded beside it)", where, (int)strcspn(version, " "), version, MIN_MINOR);
        return -1;
    }
    if (resolve(RTLD_DEFAULT, why, sizeof why) != 0) {
        text_add(&s->tried, "the Python in the process, %s (%s)", where, why);
        return -1;
    }
    if (py.IsInitialized()) {
        char missing[512];
        missing_in_running(s->requires, missing, sizeof missing);
        if (*missing) {
            text_add(&s->tried, "the running interpreter, %s (no %s; no other Python can be loaded beside it)",
                     where, missing);
            return -1;
        }
        snprintf(py_origin, sizeof py_origin, "the running interpreter (%s)", where);
        return 0;
    }
    /* libpython is loaded (LD_PRELOAD, or a host linked it) but not started: start it */
    memset(&c, 0, sizeof c);
    if (candidate_from_library(&c, where, s->requires, why, sizeof why) == 0 &&
        !candidate_problem(&c, why, sizeof why) && start_candidate(&c, why, sizeof why) == 0) {
        snprintf(py_origin, sizeof py_origin, "%s, loaded before the FMU", where);
        free(c.sites.s);
        return 0;
    }
    free(c.sites.s);
    text_add(&s->tried, "the libpython already in the process, %s (%s)", where, why);
    return -1;
}

/* 2. $SUSPENSION_FMU_PYTHON: a python3 executable or a libpython3.x.so, not second-guessed. */
static int from_setting(Search *s, const char *setting)
{
    Candidate c;
    char why[1024];
    int ok = -1;
    memset(&c, 0, sizeof c);
    if (strstr(setting, "libpython") && strstr(setting, ".so")) {
        if (candidate_from_library(&c, setting, s->requires, why, sizeof why) == 0 &&
            !candidate_problem(&c, why, sizeof why) && start_candidate(&c, why, sizeof why) == 0)
            ok = 0;
    } else if (probe_executable(setting, s->probe, s->requires_path, &c, why, sizeof why) == 0 &&
               !candidate_problem(&c, why, sizeof why) && start_candidate(&c, why, sizeof why) == 0) {
        ok = 0;
    }
    free(c.sites.s);
    if (ok == 0) snprintf(py_origin, sizeof py_origin, "%s=%s", PYTHON_ENV, setting);
    else text_add(&s->tried, "%s=%s (%s)", PYTHON_ENV, setting, why);
    return ok;
}

/* The home of a carried interpreter from its libpython: <home>/lib/libpython3.x.so.1.0. */
static void carried_home(const char *library, char *home, size_t cap)
{
    char *slash;
    int up;
    copy_field(home, cap, library, strlen(library));
    for (up = 0; up < 2; up++)
        if ((slash = strrchr(home, '/'))) *slash = '\0';
}

/* 3. The interpreter a self-contained FMU carries: resources/<carried> (its libpython), its home
 * two folders up. */
static int from_carried(Search *s, const char *carried, const char *version)
{
    Candidate c;
    char why[1024];
    int ok;
    memset(&c, 0, sizeof c);
    c.carried = 1;
    copy_field(c.version, sizeof c.version, version, strlen(version));
    snprintf(c.library, sizeof c.library, "%s/%s", s->resources, carried);
    carried_home(c.library, c.home, sizeof c.home);
    ok = !candidate_problem(&c, why, sizeof why) && start_candidate(&c, why, sizeof why) == 0 ? 0 : -1;
    if (ok == 0) snprintf(py_origin, sizeof py_origin, "the FMU's own (resources/%s)", carried);
    else text_add(&s->tried, "the FMU's own Python, resources/%s (%s); ", carried, why);
    free(c.sites.s);
    return ok;
}

/* One python3 executable of the machine: 0 when it runs now, 1 when not (said why in tried). */
static int try_executable(Search *s, const char *exe)
{
    char real[PATH_MAX], why[1024], framed[PATH_MAX + 2];
    Candidate c;
    int ok;
    if (access(exe, X_OK) != 0 || !realpath(exe, real) || !is_file(real)) return 1;
    snprintf(framed, sizeof framed, "\n%s\n", real);
    if (s->seen.s && strstr(s->seen.s, framed)) return 1; /* the same interpreter by another name */
    text_add(&s->seen, "%s", s->seen.n ? framed + 1 : framed);
    memset(&c, 0, sizeof c);
    ok = probe_executable(exe, s->probe, s->requires_path, &c, why, sizeof why) == 0 &&
         !candidate_problem(&c, why, sizeof why) && start_candidate(&c, why, sizeof why) == 0;
    free(c.sites.s);
    if (ok) {
        snprintf(py_origin, sizeof py_origin, "%s", exe);
        return 0;
    }
    text_add(&s->tried, "%s (%s); ", exe, why);
    return 1;
}

/* Folders where a python3 is usually installed, after those on PATH ('~' is the user's home;
 * patterns as glob(3) takes them). */
static const char *const PLACES[] = {
    "/usr/local/bin", "/usr/bin", "/bin", "/opt/*/bin", "/opt/*/*/bin", "/opt/hostedtoolcache/Python/*/x64/bin",
    "~/.pyenv/versions/*/bin", "~/.local/share/uv/python/*/bin", "~/.local/bin", "~/miniconda3/bin",
    "~/miniforge3/bin", "~/anaconda3/bin", "/usr/local/python*/bin",
};

/* 4. python3, python3.14 ... python3.10 in each folder of PATH, then in the usual places. */
static int from_machine(Search *s)
{
    const char *path = getenv("PATH"), *home = getenv("HOME");
    Text dirs = {0};
    char *d, *save = NULL, *copy;
    size_t i;
    int found = 0;
    struct passwd *pw;
    if (!home || !*home) {
        pw = getpwuid(getuid());
        home = pw && pw->pw_dir ? pw->pw_dir : "";
    }
    copy = dup_str(path && *path ? path : "/usr/local/bin:/usr/bin:/bin");
    for (d = strtok_r(copy, ":", &save); d; d = strtok_r(NULL, ":", &save)) text_add(&dirs, "%s\n", *d ? d : ".");
    free(copy);
    for (i = 0; i < sizeof PLACES / sizeof PLACES[0]; i++) {
        char pattern[PATH_MAX];
        glob_t g;
        size_t k;
        snprintf(pattern, sizeof pattern, "%s%s", PLACES[i][0] == '~' ? home : "", PLACES[i] + (PLACES[i][0] == '~'));
        if (PLACES[i][0] == '~' && !*home) continue;
        if (glob(pattern, GLOB_ONLYDIR, NULL, &g) == 0)
            for (k = 0; k < g.gl_pathc; k++) text_add(&dirs, "%s\n", g.gl_pathv[k]);
        globfree(&g);
    }
    for (d = dirs.s; d && *d && !found;) {
        char *e = strchr(d, '\n');
        int minor;
        *e = '\0';
        for (minor = -1; minor <= MAX_MINOR - MIN_MINOR && !found; minor++) {
            char exe[PATH_MAX + 32];
            if (minor < 0) snprintf(exe, sizeof exe, "%s/python3", d);
            else snprintf(exe, sizeof exe, "%s/python3.%d", d, MAX_MINOR - minor);
            found = try_executable(s, exe) == 0;
        }
        d = e + 1;
    }
    free(dirs.s);
    if (!found && !s->seen.n) text_add(&s->tried, "python3 on PATH and in the usual places (none); ");
    return found ? 0 : -1;
}

/* Make sure py.* works and an interpreter runs; on failure, `py_failure` says why. */
static int ensure_python(const char *resources)
{
    Search s;
    char record_path[PATH_MAX + 64], carried[PATH_MAX], version[16];
    char *record = NULL, *requires = NULL, *r, *w;
    const char *setting = getenv(PYTHON_ENV);
    int ok = -1, started_carried = 0;

    pthread_mutex_lock(&py_lock);
    if (py_ready) {
        pthread_mutex_unlock(&py_lock);
        return 0;
    }
    memset(&s, 0, sizeof s);
    s.resources = resources;
    snprintf(s.probe, sizeof s.probe, "%s/%s", resources, PROBE_FILE);
    snprintf(s.requires_path, sizeof s.requires_path, "%s/%s", resources, REQUIRES_FILE);
    snprintf(record_path, sizeof record_path, "%s/%s", resources, RECORD_FILE);
    record = read_file(record_path, 1 << 16);
    record_value(record, "carried", carried, sizeof carried);
    record_value(record, "python", version, sizeof version);
    requires = read_file(s.requires_path, 1 << 16);
    if (!requires) requires = dup_str("");
    for (r = w = requires; requires && *r; r++) /* no '\r', no blank line */
        if (*r != '\r' && !(*r == '\n' && (w == requires || w[-1] == '\n'))) *w++ = *r;
    if (requires) *w = '\0';
    s.requires = requires ? requires : "";

    ok = from_process(&s);
    if (ok <= 0) goto out; /* the process has a Python: only it can serve */
    if (setting && *setting) {
        ok = from_setting(&s, setting);
        goto out;
    }
    text_add(&s.tried, "%s (not set); ", PYTHON_ENV);
    if (*carried && (ok = from_carried(&s, carried, version)) == 0) {
        started_carried = 1;
        goto out;
    }
    ok = from_machine(&s);
out:
    if (ok == 0) {
        py_ready = 1;
        if (*carried && !started_carried && strncmp(py.GetVersion(), version, strlen(version)) == 0 &&
            py.GetVersion()[strlen(version)] == '.') {
            /* another interpreter of the carried one's version (another self-contained FMU's, say):
             * what this FMU's slave imports is there in any case */
            char lib[PATH_MAX + 64], home[PATH_MAX + 64], both[2 * PATH_MAX + 200];
            int g;
            PyObject *res;
            snprintf(lib, sizeof lib, "%s/%s", resources, carried);
            carried_home(lib, home, sizeof home);
            snprintf(both, sizeof both, "%s/lib/python3%d.zip\n%s/lib/python%s/lib-dynload", home,
                     version_minor(version), home, version);
            g = py.GILEnsure();
            res = helper_call("add_paths", tuple_of(1, lines_list(both)));
            if (!res) py.ErrClear();
            XDECREF(res);
            py.GILRelease(g);
        }
    } else {
        Text shown = {0}; /* the required modules as a list: "numpy, scipy" */
        for (r = requires; r && *r; r++) {
            if (*r != '\n') text_add(&shown, "%c", *r);
            else if (r[1]) text_add(&shown, ", ");
        }
        snprintf(py_failure, sizeof py_failure,
                 "no usable Python found (the FMU needs CPython >= 3.%d with its shared libpython%s%s). Tried: %s. "
                 "Set %s to a python3 executable or a libpython3.x.so%s%s, or use the self-contained FMU "
                 "(suspension build-fmus --self-contained), which carries its Python.",
                 MIN_MINOR, shown.n ? " and " : "", shown.n ? shown.s : "", s.tried.s ? s.tried.s : "nothing",
                 PYTHON_ENV, shown.n ? " that has " : "", shown.n ? shown.s : "");
        free(shown.s);
        {
            char *bad = strstr(py_failure, "; . "); /* "; " before ". " reads badly */
            if (bad) memmove(bad, bad + 2, strlen(bad + 2) + 1);
        }
    }
    free(s.tried.s);
    free(s.seen.s);
    free(record);
    free(requires);
    pthread_mutex_unlock(&py_lock);
    return ok;
}

/* ---- resource URI -------------------------------------------------------------------- */
static int hexval(int ch)
{
    if (ch >= '0' && ch <= '9') return ch - '0';
    if (ch >= 'a' && ch <= 'f') return ch - 'a' + 10;
    if (ch >= 'A' && ch <= 'F') return ch - 'A' + 10;
    return -1;
}

/* fmuResourceLocation (file:///p, file:/p, file://localhost/p, percent-escapes) -> path. */
static int uri_to_path(const char *uri, char *out, size_t cap, char *why, size_t whycap)
{
    const char *p;
    size_t n = 0;
    if (!uri) return snprintf(why, whycap, "fmuResourceLocation is NULL"), -1;
    if (strncasecmp(uri, "file:", 5) != 0)
        return snprintf(why, whycap, "fmuResourceLocation '%s' is not a file: URI (expected file:///absolute/path)",
                        uri), -1;
    p = uri + 5;
    if (p[0] == '/' && p[1] == '/') {
        const char *host = p + 2, *slash = strchr(host, '/');
        size_t hl = slash ? (size_t)(slash - host) : strlen(host);
        if (!slash) return snprintf(why, whycap, "fmuResourceLocation '%s' has no path", uri), -1;
        if (hl != 0 && !(hl == 9 && strncasecmp(host, "localhost", 9) == 0))
            return snprintf(why, whycap, "fmuResourceLocation '%s' names host '%.*s', not this machine", uri,
                            (int)hl, host), -1;
        p = slash;
    } else if (p[0] != '/') {
        return snprintf(why, whycap, "fmuResourceLocation '%s' is not an absolute file: URI", uri), -1;
    }
    for (; *p; p++) {
        int ch = (unsigned char)*p;
        if (ch == '%') {
            int hi = hexval(p[1]), lo = hi >= 0 ? hexval(p[2]) : -1;
            if (hi < 0 || lo < 0)
                return snprintf(why, whycap, "fmuResourceLocation '%s': '%%' not followed by two hex digits", uri), -1;
            ch = hi * 16 + lo;
            if (ch == 0) return snprintf(why, whycap, "fmuResourceLocation '%s' encodes a NUL byte", uri), -1;
            p += 2;
        }
        if (n + 1 >= cap) return snprintf(why, whycap, "fmuResourceLocation is too long"), -1;
        out[n++] = (char)ch;
    }
    while (n > 1 && out[n - 1] == '/') n--;
    out[n] = '\0';
    return 0;
}

/* ---- instances -------------------------------------------------------------------------- */
#define INSTANCE_MAGIC 0x46a1c0deu
#define STATE_MAGIC 0x5a7e5a7eu

typedef struct Instance Instance;

typedef struct State {
    uint32_t magic;
    Instance *owner;
    PyObject *obj;   /* the slave's state object */
    PyObject *bytes; /* its serialisation, kept between fmi2SerializedFMUstateSize and fmi2SerializeFMUstate */
    struct State *next;
} State;

struct Instance {
    uint32_t magic;
    char *name;
    char *resources;
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment env;
    int logging_on;
    char **categories; /* fmi2SetDebugLogging; NULL: every category */
    size_t n_categories;
    int broken;        /* the slave object is lost: every call answers fmi2Error */
    fmi2Status logged; /* worst status the slave logged during the current call */
    PyObject *cls, *slave, *queue, *port;
    port_set_real_fn c_set_real;
    port_get_real_fn c_get_real;
    port_do_step_fn c_do_step;
    port_sync_fn c_sync; /* NULL: the port keeps nothing in C (and none of the three is used) */
    State *states;
    char **strings; /* what the last fmi2GetString returned */
    size_t n_strings;
    int visible;
    int terminated; /* fmi2Terminate answered */
    int closed;     /* its Python objects were released at the interpreter's exit (release_all) */
    Instance *next_live;
};

/* Every instance of this library that Python objects hang on, for the interpreter's exit. */
static pthread_mutex_t live_lock = PTHREAD_MUTEX_INITIALIZER;
static Instance *live = NULL;

static const char *status_category(fmi2Status s)
{
    switch (s) {
    case fmi2Warning: return "logStatusWarning";
    case fmi2Discard: return "logStatusDiscard";
    case fmi2Error: return "logStatusError";
    case fmi2Fatal: return "logStatusFatal";
    default: return "logAll";
    }
}

static int category_on(const Instance *in, const char *category)
{
    size_t i;
    if (!in->categories) return 1;
    for (i = 0; i < in->n_categories; i++)
        if (strcmp(in->categories[i], "logAll") == 0 || (category && strcmp(in->categories[i], category) == 0))
            return 1;
    return 0;
}

/* Hand a message to the host's logger, as data. Warnings and worse always reach it. */
static void emit(const Instance *in, fmi2Status status, const char *category, const char *msg)
{
    if (!in->logger) return;
    if (!category) category = status_category(status);
    if (status < fmi2Warning && !(in->logging_on && category_on(in, category))) return;
    in->logger(in->env, in->name, status, category, "%s", msg);
}

static void logf_(const Instance *in, fmi2Status status, const char *fmt, ...)
{
    char buf[4096];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    emit(in, status, NULL, buf);
}

/* Pass on what the slave logged (pythonfmu's log queue); note the worst status. GIL held. */
static void drain(Instance *in)
{
    PyObject *items, *args;
    Py_ssize_t i, n;
    if (!in->queue || py.ListSize(in->queue) <= 0) {
        if (in->queue && py.ErrOccurred()) py.ErrClear();
        return;
    }
    args = py.TupleNew(1);
    py.IncRef(in->queue);
    py.TupleSetItem(args, 0, in->queue);
    items = helper_call("drain", args);
    if (!items) {
        py.ErrClear();
        return;
    }
    n = py.SequenceSize(items);
    for (i = 0; i < n; i++) {
        PyObject *t = py.SequenceGetItem(items, i), *st = NULL, *cat = NULL, *msg = NULL;
        long status = 0;
        const char *category = NULL, *text = NULL;
        if (t) {
            st = py.SequenceGetItem(t, 0);
            cat = py.SequenceGetItem(t, 1);
            msg = py.SequenceGetItem(t, 2);
        }
        if (st) status = py.LongAsLong(st);
        if (cat && cat != py.None) category = py.UnicodeAsUTF8AndSize(cat, NULL);
        if (msg) text = py.UnicodeAsUTF8AndSize(msg, NULL);
        if (py.ErrOccurred()) py.ErrClear();
        if (status < fmi2OK || status > fmi2Fatal) status = fmi2Error;
        if ((fmi2Status)status > in->logged) in->logged = (fmi2Status)status;
        emit(in, (fmi2Status)status, category, text ? text : "(message not readable)");
        XDECREF(st); XDECREF(cat); XDECREF(msg); XDECREF(t);
    }
    XDECREF(items);
}

/* Log the pending Python exception of `call` as an error. GIL held. */
static void report_exception(Instance *in, const char *call)
{
    PyObject *kind = NULL, *value = NULL, *tb = NULL, *args, *text;
    const char *s = NULL;
    py.ErrFetch(&kind, &value, &tb);
    args = py.TupleNew(2);
    py.TupleSetItem(args, 0, kind ? kind : (py.IncRef(py.None), py.None));
    py.TupleSetItem(args, 1, value ? value : (py.IncRef(py.None), py.None));
    text = helper_call("describe", args);
    if (text) s = py.UnicodeAsUTF8AndSize(text, NULL);
    if (!s) py.ErrClear();
    drain(in);
    logf_(in, fmi2Error, "%s: %s: Python exception %s", in->name, call, s ? s : "(not readable)");
    XDECREF(text);
    XDECREF(tb);
}

/* Whether Python may be called: initialised and not shutting down (a host that frees its
 * instances in its own exit handlers, after its interpreter's finalisation began). */
static int python_alive(void)
{
    if (!py.IsInitialized()) return 0;
    if (py.IsFinalizing) return !py.IsFinalizing();
    if (py.IsFinalizingPrivate) return !py.IsFinalizingPrivate();
    return 1;
}

/* A Python host that ends without freeing its instances (a script that keeps its libcosim
 * execution to the end) frees them only after its interpreter has shut down. While instances of
 * this library live, Python's atexit holds release_all: it terminates each instance the host has
 * not terminated and releases its Python objects while the interpreter is still whole; the
 * host's late fmi2Terminate then answers fmi2OK and its fmi2FreeInstance frees the rest, without
 * a word. Unregistered when the last instance is freed, so that the library may be unloaded. */
static void release_python(Instance *in, int terminate);

static PyObject *release_all_fn = NULL; /* registered with atexit while `live` is not empty */

static PyObject *release_all(PyObject *self, PyObject *unused)
{
    Instance *in;
    (void)self;
    (void)unused;
    pthread_mutex_lock(&live_lock);
    for (in = live; in; in = in->next_live) release_python(in, 1);
    pthread_mutex_unlock(&live_lock);
    /* done: atexit drops the function right after the call, while this library is still loaded
     * (a host may unload it later, during the interpreter's finalisation) */
    XDECREF(release_all_fn);
    release_all_fn = NULL;
    py.IncRef(py.None);
    return py.None;
}

/* PyMethodDef of the stable ABI */
typedef struct {
    const char *name;
    PyObject *(*meth)(PyObject *, PyObject *);
    int flags;
    const char *doc;
} MethodDef;

/* (Un)register release_all with atexit. GIL held. */
static void hook_exit(int on)
{
    PyObject *res;
    if (on == (release_all_fn != NULL)) return;
    if (on) {
        /* the definition on the heap, never freed: the interpreter's collector reads it for as long
         * as the function object lives, which may outlast this library */
        static MethodDef *def = NULL;
        if (!def && (def = calloc(1, sizeof *def))) {
            def->name = dup_str("release_fmu_instances");
            def->meth = release_all;
            def->flags = 0x0004; /* METH_NOARGS */
        }
        release_all_fn = def && def->name && py.CFunctionNewEx ? py.CFunctionNewEx(def, NULL, NULL) : NULL;
        if (!release_all_fn) {
            if (py.ErrOccurred()) py.ErrClear();
            return;
        }
    }
    py.IncRef(release_all_fn);
    res = helper_call("at_exit", tuple_of(2, release_all_fn, py.BoolFromLong(on)));
    if (!res) py.ErrClear();
    XDECREF(res);
    if (!on) {
        py.DecRef(release_all_fn);
        release_all_fn = NULL;
    }
}

static Instance *checked(fmi2Component c, const char *call)
{
    Instance *in = (Instance *)c;
    (void)call;
    if (!in || in->magic != INSTANCE_MAGIC) return NULL;
    return in;
}

/* The status of a call: `status`, or worse when the slave logged worse during it. */
static fmi2Status finish_call(Instance *in, fmi2Status status)
{
    fmi2Status logged = in->logged;
    if (logged == fmi2Discard) logged = fmi2Warning; /* a Discard is doStep's answer only */
    if (logged == fmi2Fatal) {
        in->broken = 1;
        return fmi2Fatal;
    }
    return logged > status ? logged : status;
}

#define BEGIN(call)                                                                                  \
    Instance *in = checked(c, call);                                                                 \
    int gil_;                                                                                        \
    fmi2Status status_ = fmi2OK;                                                                     \
    if (!in) return fmi2Error;                                                                       \
    if (in->broken || in->closed || !python_alive()) {                                               \
        logf_(in, fmi2Error, "%s: %s: %s", in->name, call, in->broken ?                              \
              "the instance cannot go on after an earlier fatal error" :                             \
              "the process's Python interpreter has been shut down");                                \
        return fmi2Error;                                                                            \
    }                                                                                                \
    gil_ = py.GILEnsure();                                                                           \
    in->logged = fmi2OK

#define END()                                                                                        \
    drain(in);                                                                                       \
    status_ = finish_call(in, status_);                                                              \
    py.GILRelease(gil_);                                                                             \
    return status_

/* slave.<name>(*args); NULL (and the exception logged) on failure. GIL held; steals args. */
static PyObject *call_method(Instance *in, PyObject *obj, const char *name, PyObject *args, const char *call)
{
    PyObject *f, *res = NULL;
    if (obj == in->slave && in->c_sync && in->c_sync(in->port) != 0) { /* what the port kept in C, first */
        XDECREF(args);
        report_exception(in, call);
        return NULL;
    }
    f = py.GetAttrString(obj, name);
    if (f) res = args ? py.CallObject(f, args) : NULL;
    XDECREF(f);
    XDECREF(args);
    if (!res) report_exception(in, call);
    return res;
}

/* A tuple of the n new references given (stolen), or NULL when one of them is NULL. */
static PyObject *tuple_of(int n, ...)
{
    va_list ap;
    int i, missing = 0;
    PyObject *t = py.TupleNew(n);
    va_start(ap, n);
    for (i = 0; i < n; i++) {
        PyObject *item = va_arg(ap, PyObject *);
        if (!item) missing = 1;
        if (t && item) py.TupleSetItem(t, i, item);
        else if (item) py.DecRef(item);
    }
    va_end(ap);
    if (missing && t) {
        py.DecRef(t); /* the NULL slots are skipped by the tuple's deallocator */
        t = NULL;
    }
    return t;
}

/* A new slave object of the instance's class (instantiate, reset). GIL held. */
static int make_slave(Instance *in)
{
    PyObject *res, *item;
    XDECREF(in->slave); XDECREF(in->queue); XDECREF(in->port);
    in->slave = in->queue = in->port = NULL;
    in->c_set_real = NULL;
    in->c_get_real = NULL;
    in->c_do_step = NULL;
    in->c_sync = NULL;
    py.IncRef(in->cls);
    res = helper_call("make", tuple_of(4, in->cls, py.UnicodeFromString(in->name), py.UnicodeFromString(in->resources),
                                       py.BoolFromLong(in->visible)));
    if (!res) {
        report_exception(in, "fmi2Instantiate");
        return -1;
    }
    in->slave = py.SequenceGetItem(res, 0);
    in->queue = py.SequenceGetItem(res, 1);
    in->port = py.SequenceGetItem(res, 2);
    item = py.SequenceGetItem(res, 3);
    if (item && item != py.None && in->port && in->port != py.None) {
        PyObject *cap[4];
        int k;
        for (k = 0; k < 4; k++) {
            void *f = NULL;
            cap[k] = py.SequenceGetItem(item, k);
            if (cap[k] && py.CapsuleIsValid(cap[k], PORT_CAPSULES[k])) f = py.CapsuleGetPointer(cap[k], PORT_CAPSULES[k]);
            if (k == 0) memcpy(&in->c_set_real, &f, sizeof f);
            if (k == 1) memcpy(&in->c_get_real, &f, sizeof f);
            if (k == 2) memcpy(&in->c_do_step, &f, sizeof f);
            if (k == 3) memcpy(&in->c_sync, &f, sizeof f);
            XDECREF(cap[k]);
        }
        if (!in->c_sync) /* a port without sync may not keep values in C: none of its entries is used */
            in->c_set_real = NULL, in->c_get_real = NULL, in->c_do_step = NULL;
    }
    if (py.ErrOccurred()) py.ErrClear();
    XDECREF(item);
    XDECREF(res);
    if (!in->queue || in->queue == py.None || py.ListSize(in->queue) < 0) {
        if (py.ErrOccurred()) py.ErrClear();
        XDECREF(in->queue);
        in->queue = NULL; /* not a list: nothing is read from it */
    }
    return in->slave ? 0 : -1;
}

static void free_strings(Instance *in)
{
    size_t i;
    for (i = 0; i < in->n_strings; i++) free(in->strings[i]);
    free(in->strings);
    in->strings = NULL;
    in->n_strings = 0;
}

static void free_categories(Instance *in)
{
    size_t i;
    for (i = 0; i < in->n_categories; i++) free(in->categories[i]);
    free(in->categories);
    in->categories = NULL;
    in->n_categories = 0;
}

/* Terminate the slave where the host has not (with `terminate`), then release every Python
 * object of the instance: later calls find it closed. GIL held. */
static void release_python(Instance *in, int terminate)
{
    State *s;
    if (in->closed) return;
    if (terminate && in->slave && !in->terminated && !in->broken) {
        PyObject *res;
        in->logged = fmi2OK;
        res = call_method(in, in->slave, "terminate", py.TupleNew(0), "fmi2Terminate (at the interpreter's exit)");
        XDECREF(res);
        in->terminated = 1;
    }
    if (in->slave) drain(in);
    for (s = in->states; s; s = s->next) {
        XDECREF(s->obj);
        XDECREF(s->bytes);
        s->obj = s->bytes = NULL;
    }
    XDECREF(in->slave); XDECREF(in->queue); XDECREF(in->port); XDECREF(in->cls);
    in->slave = in->queue = in->port = in->cls = NULL;
    in->c_set_real = NULL;
    in->c_get_real = NULL;
    in->c_do_step = NULL;
    in->c_sync = NULL;
    in->closed = 1;
}

static void free_instance(Instance *in)
{
    free_strings(in);
    free_categories(in);
    free(in->name);
    free(in->resources);
    in->magic = 0;
    free(in);
}

/* ---- FMI functions --------------------------------------------------------------------- */
EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                     fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                                     fmi2Boolean visible, fmi2Boolean loggingOn)
{
    Instance *in;
    char path[PATH_MAX], why[PATH_MAX + 256], file[PATH_MAX + 64];
    char *module = NULL, *record = NULL;
    int gil;
    if (!functions) {
        fprintf(stderr, "fmi2Instantiate: functions is NULL (no logger to report to)\n");
        return NULL;
    }
    in = calloc(1, sizeof *in);
    if (!in) return NULL;
    in->magic = INSTANCE_MAGIC;
    in->logger = functions->logger;
    in->env = functions->componentEnvironment;
    in->logging_on = loggingOn ? 1 : 0;
    in->visible = visible ? 1 : 0;
    in->name = dup_str(instanceName ? instanceName : "");
    if (!in->name) goto fail;
    if (!instanceName || !*instanceName) {
        logf_(in, fmi2Error, "fmi2Instantiate: instanceName is empty");
        goto fail;
    }
    if (fmuType != fmi2CoSimulation) {
        logf_(in, fmi2Error, "%s: fmi2Instantiate: this FMU is for Co-Simulation only (fmuType %d)", in->name,
              (int)fmuType);
        goto fail;
    }
    if (uri_to_path(fmuResourceLocation, path, sizeof path, why, sizeof why) != 0) {
        logf_(in, fmi2Error, "%s: fmi2Instantiate: %s", in->name, why);
        goto fail;
    }
    snprintf(file, sizeof file, "%s/slavemodule.txt", path);
    module = read_file(file, 4096);
    if (!module) {
        logf_(in, fmi2Error, "%s: fmi2Instantiate: %s is not this FMU's resources folder (no slavemodule.txt)",
              in->name, path);
        goto fail;
    }
    module[strcspn(module, "\r\n")] = '\0';
    snprintf(file, sizeof file, "%s/%s", path, RECORD_FILE);
    record = read_file(file, 1 << 16);
    if (record) {
        char guid[128];
        record_value(record, "guid", guid, sizeof guid);
        if (*guid && (!fmuGUID || strcmp(guid, fmuGUID) != 0)) {
            logf_(in, fmi2Error, "%s: fmi2Instantiate: fmuGUID '%s' is not this FMU's guid %s (a modelDescription.xml of "
                  "another build?)", in->name, fmuGUID ? fmuGUID : "(NULL)", guid);
            goto fail;
        }
    }
    in->resources = dup_str(path);
    if (!in->resources) goto fail;
    if (ensure_python(path) != 0) {
        logf_(in, fmi2Error, "%s: fmi2Instantiate: %s", in->name, py_failure);
        goto fail;
    }
    gil = py.GILEnsure();
    {
        PyObject *res = helper_call("find_class", tuple_of(2, py.UnicodeFromString(path),
                                                           py.UnicodeFromString(module)));
        if (!res) {
            report_exception(in, "fmi2Instantiate (loading the slave class)");
        } else {
            in->cls = res;
            if (make_slave(in) == 0) {
                drain(in);
                logf_(in, fmi2OK, "%s: runtime %s, Python %.*s from %s; %s", in->name, FMI2_RUNTIME_VERSION,
                      (int)strcspn(py.GetVersion(), " "), py.GetVersion(), py_origin,
                      in->c_do_step ? "compiled port" : "the slave's Python methods");
            }
        }
    }
    if (!in->slave) {
        XDECREF(in->cls);
        in->cls = NULL;
        py.GILRelease(gil);
        goto fail;
    }
    pthread_mutex_lock(&live_lock);
    in->next_live = live;
    live = in;
    hook_exit(1);
    pthread_mutex_unlock(&live_lock);
    py.GILRelease(gil);
    free(module);
    free(record);
    return in;
fail:
    free(module);
    free(record);
    free_instance(in);
    return NULL;
}

EXPORT void fmi2FreeInstance(fmi2Component c)
{
    Instance *in = checked(c, "fmi2FreeInstance"), **link;
    int gil = 0, alive;
    State *s;
    if (!in) return;
    alive = python_alive(); /* else the Python objects are left to the dead interpreter */
    if (alive) gil = py.GILEnsure(); /* before live_lock, as release_all has them */
    pthread_mutex_lock(&live_lock);
    for (link = &live; *link; link = &(*link)->next_live) {
        if (*link == in) {
            *link = in->next_live;
            break;
        }
    }
    if (alive) {
        release_python(in, 0);
        if (!live) hook_exit(0);
    }
    pthread_mutex_unlock(&live_lock);
    if (alive) py.GILRelease(gil);
    for (s = in->states; s;) {
        State *next = s->next;
        s->magic = 0;
        free(s);
        s = next;
    }
    in->states = NULL;
    free_instance(in);
}

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                                      const fmi2String categories[])
{
    Instance *in = checked(c, "fmi2SetDebugLogging");
    size_t i;
    if (!in) return fmi2Error;
    in->logging_on = loggingOn ? 1 : 0;
    free_categories(in);
    if (nCategories > 0 && categories) {
        in->categories = calloc(nCategories, sizeof *in->categories);
        if (!in->categories) return fmi2Error;
        for (i = 0; i < nCategories; i++) in->categories[i] = dup_str(categories[i] ? categories[i] : "");
        in->n_categories = nCategories;
    }
    return fmi2OK;
}

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                                      fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    PyObject *res;
    BEGIN("fmi2SetupExperiment");
    res = call_method(in, in->slave, "setup_experiment",
                      tuple_of(3, py.FloatFromDouble(startTime),
                               stopTimeDefined ? py.FloatFromDouble(stopTime) : (py.IncRef(py.None), py.None),
                               toleranceDefined ? py.FloatFromDouble(tolerance) : (py.IncRef(py.None), py.None)),
                      "fmi2SetupExperiment");
    if (!res) status_ = fmi2Error;
    XDECREF(res);
    END();
}

static fmi2Status simple_call(fmi2Component c, const char *call, const char *method)
{
    PyObject *res;
    BEGIN(call);
    res = call_method(in, in->slave, method, py.TupleNew(0), call);
    if (!res) status_ = fmi2Error;
    XDECREF(res);
    END();
}

EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    return simple_call(c, "fmi2EnterInitializationMode", "enter_initialization_mode");
}

EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    return simple_call(c, "fmi2ExitInitializationMode", "exit_initialization_mode");
}

EXPORT fmi2Status fmi2Terminate(fmi2Component c)
{
    Instance *in = checked(c, "fmi2Terminate");
    fmi2Status status;
    if (in && !in->broken && (in->closed || !python_alive()))
        return fmi2OK; /* terminated at the interpreter's exit (release_all), or nothing is left to end */
    status = simple_call(c, "fmi2Terminate", "terminate");
    if (in && status <= fmi2Warning) in->terminated = 1;
    return status;
}

EXPORT fmi2Status fmi2Reset(fmi2Component c)
{
    BEGIN("fmi2Reset");
    if (make_slave(in) != 0) {
        logf_(in, fmi2Fatal, "%s: fmi2Reset: the slave could not be made again; the instance cannot go on", in->name);
        in->broken = 1;
        py.GILRelease(gil_);
        return fmi2Fatal;
    }
    in->terminated = 0;
    END();
}

/* A list of value references (Python ints). */
static PyObject *vr_list(const fmi2ValueReference vr[], size_t n)
{
    PyObject *l = py.ListNew((Py_ssize_t)n);
    size_t i;
    for (i = 0; l && i < n; i++) py.ListSetItem(l, (Py_ssize_t)i, py.LongFromUnsignedLong(vr[i]));
    return l;
}

static int args_ok(Instance *in, const char *call, const void *vr, size_t n, const void *values)
{
    if (n > 0 && (!vr || !values)) {
        logf_(in, fmi2Error, "%s: %s: NULL array for %zu values", in->name, call, n);
        return 0;
    }
    return 1;
}

/* The setters: the slave's set_<kind>(vrs, values), or the port's C entry point. */
typedef enum { K_REAL, K_INTEGER, K_BOOLEAN, K_STRING } Kind;

static fmi2Status set_values(fmi2Component c, const char *call, Kind kind, const fmi2ValueReference vr[], size_t n,
                             const void *values)
{
    static const char *const methods[] = {"set_real", "set_integer", "set_boolean", "set_string"};
    PyObject *vals, *res;
    size_t i;
    BEGIN(call);
    if (!args_ok(in, call, vr, n, values)) {
        status_ = fmi2Error;
        END();
    }
    if (kind == K_REAL && in->c_set_real) {
        if (in->c_set_real(in->port, vr, n, (const fmi2Real *)values) != 0) {
            report_exception(in, call);
            status_ = fmi2Error;
        }
        END();
    }
    vals = py.ListNew((Py_ssize_t)n);
    for (i = 0; vals && i < n; i++) {
        PyObject *v = NULL;
        switch (kind) {
        case K_REAL: v = py.FloatFromDouble(((const fmi2Real *)values)[i]); break;
        case K_INTEGER: v = py.LongFromLong(((const fmi2Integer *)values)[i]); break;
        case K_BOOLEAN: v = py.BoolFromLong(((const fmi2Boolean *)values)[i]); break;
        case K_STRING: {
            fmi2String s = ((const fmi2String *)values)[i];
            if (!s) {
                logf_(in, fmi2Error, "%s: %s: value %zu is NULL", in->name, call, i);
                XDECREF(vals);
                status_ = fmi2Error;
                END();
            }
            v = py.UnicodeFromString(s);
            break;
        }
        }
        if (!v) break;
        py.ListSetItem(vals, (Py_ssize_t)i, v);
    }
    if (py.ErrOccurred()) {
        report_exception(in, call);
        XDECREF(vals);
        status_ = fmi2Error;
        END();
    }
    res = call_method(in, in->slave, methods[kind], tuple_of(2, vr_list(vr, n), vals), call);
    if (!res) status_ = fmi2Error;
    XDECREF(res);
    END();
}

EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    return set_values(c, "fmi2SetReal", K_REAL, vr, nvr, value);
}

EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                 const fmi2Integer value[])
{
    return set_values(c, "fmi2SetInteger", K_INTEGER, vr, nvr, value);
}

EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                 const fmi2Boolean value[])
{
    return set_values(c, "fmi2SetBoolean", K_BOOLEAN, vr, nvr, value);
}

EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    return set_values(c, "fmi2SetString", K_STRING, vr, nvr, value);
}

static fmi2Status get_values(fmi2Component c, const char *call, Kind kind, const fmi2ValueReference vr[], size_t n,
                             void *values)
{
    static const char *const methods[] = {"get_real", "get_integer", "get_boolean", "get_string"};
    PyObject *res;
    Py_ssize_t got;
    size_t i;
    BEGIN(call);
    if (!args_ok(in, call, vr, n, values)) {
        status_ = fmi2Error;
        END();
    }
    if (kind == K_REAL && in->c_get_real) {
        if (in->c_get_real(in->port, vr, n, (fmi2Real *)values) != 0) {
            report_exception(in, call);
            status_ = fmi2Error;
        }
        END();
    }
    if (kind == K_STRING) free_strings(in);
    res = call_method(in, in->slave, methods[kind], tuple_of(1, vr_list(vr, n)), call);
    if (!res) {
        status_ = fmi2Error;
        END();
    }
    got = py.SequenceSize(res);
    if (got != (Py_ssize_t)n) {
        if (py.ErrOccurred()) py.ErrClear();
        logf_(in, fmi2Error, "%s: %s: the slave returned %zd values for %zu value references", in->name, call, got, n);
        XDECREF(res);
        status_ = fmi2Error;
        END();
    }
    if (kind == K_STRING) {
        in->strings = calloc(n ? n : 1, sizeof *in->strings);
        in->n_strings = in->strings ? n : 0;
    }
    for (i = 0; i < n; i++) {
        PyObject *v = py.SequenceGetItem(res, (Py_ssize_t)i);
        if (!v) break;
        switch (kind) {
        case K_REAL: ((fmi2Real *)values)[i] = py.FloatAsDouble(v); break;
        case K_INTEGER: ((fmi2Integer *)values)[i] = (fmi2Integer)py.LongAsLong(v); break;
        case K_BOOLEAN: ((fmi2Boolean *)values)[i] = py.IsTrue(v) > 0 ? fmi2True : fmi2False; break;
        case K_STRING: {
            const char *s = py.UnicodeAsUTF8AndSize(v, NULL);
            if (s && in->strings) in->strings[i] = dup_str(s);
            ((fmi2String *)values)[i] = (s && in->strings && in->strings[i]) ? in->strings[i] : "";
            break;
        }
        }
        py.DecRef(v);
        if (py.ErrOccurred()) break;
    }
    if (py.ErrOccurred()) {
        report_exception(in, call);
        status_ = fmi2Error;
    }
    XDECREF(res);
    END();
}

EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    return get_values(c, "fmi2GetReal", K_REAL, vr, nvr, value);
}

EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    return get_values(c, "fmi2GetInteger", K_INTEGER, vr, nvr, value);
}

EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    return get_values(c, "fmi2GetBoolean", K_BOOLEAN, vr, nvr, value);
}

EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    return get_values(c, "fmi2GetString", K_STRING, vr, nvr, value);
}

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                             fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    int done;
    BEGIN("fmi2DoStep");
    (void)noSetFMUStatePriorToCurrentPoint;
    if (in->c_do_step) {
        done = in->c_do_step(in->port, currentCommunicationPoint, communicationStepSize);
    } else {
        PyObject *res = call_method(in, in->slave, "do_step",
                                    tuple_of(2, py.FloatFromDouble(currentCommunicationPoint),
                                             py.FloatFromDouble(communicationStepSize)), "fmi2DoStep");
        done = res ? py.IsTrue(res) : -2;
        XDECREF(res);
    }
    if (done == -1) report_exception(in, "fmi2DoStep");
    if (done < 0) {
        status_ = fmi2Error;
    } else if (done == 0) {
        /* refused: fmi2Error, whatever status the refusal message has (a host ends on it; on a Discard
         * fmpy and fmusim call the same step again, for ever); the instance is unchanged and goes on */
        drain(in);
        in->logged = in->logged == fmi2Fatal ? fmi2Fatal : fmi2OK;
        status_ = fmi2Error;
    }
    END();
}

EXPORT fmi2Status fmi2CancelStep(fmi2Component c)
{
    Instance *in = checked(c, "fmi2CancelStep");
    if (!in) return fmi2Error;
    logf_(in, fmi2Error, "%s: fmi2CancelStep: not supported (fmi2DoStep always completes before it returns)",
          in->name);
    return fmi2Error;
}

static fmi2Status not_supported(fmi2Component c, const char *call, const char *why)
{
    Instance *in = checked(c, call);
    if (!in) return fmi2Error;
    logf_(in, fmi2Error, "%s: %s: not supported (%s)", in->name, call, why);
    return fmi2Error;
}

EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s;
    (void)value;
    return not_supported(c, "fmi2GetStatus", "fmi2DoStep never returns fmi2Pending");
}

/* Where the next step must start: the port's time, as fmi2SetFMUstate and fmi2Reset leave it. GIL held.
 * 1: *when is that time; 0: the slave has no port time; -1: no time yet (NaN: not set up). */
static int port_time(Instance *in, double *when)
{
    PyObject *t = in->port && in->port != py.None ? py.GetAttrString(in->port, "t_next") : NULL;
    *when = t ? py.FloatAsDouble(t) : 0.0;
    XDECREF(t);
    if (!t || py.ErrOccurred()) {
        if (py.ErrOccurred()) py.ErrClear();
        return 0;
    }
    return *when == *when ? 1 : -1;
}

EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    double when;
    int have;
    if (s != fmi2LastSuccessfulTime || !value)
        return not_supported(c, "fmi2GetRealStatus", value ? "only fmi2LastSuccessfulTime" : "value is NULL");
    {
        BEGIN("fmi2GetRealStatus");
        have = port_time(in, &when);
        if (have == 0) {
            logf_(in, fmi2Error, "%s: fmi2GetRealStatus: the slave has no port time to answer with", in->name);
            status_ = fmi2Error;
        } else if (have < 0) {
            logf_(in, fmi2Error, "%s: fmi2GetRealStatus: no time yet (fmi2SetupExperiment has not been called)",
                  in->name);
            status_ = fmi2Error;
        } else {
            *value = when;
        }
        END();
    }
}

EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s;
    (void)value;
    return not_supported(c, "fmi2GetIntegerStatus", "no integer status");
}

EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    Instance *in = checked(c, "fmi2GetBooleanStatus");
    if (in && s == fmi2Terminated && value) {
        *value = fmi2False; /* the slave never asks to end the simulation */
        return fmi2OK;
    }
    return not_supported(c, "fmi2GetBooleanStatus", "only fmi2Terminated");
}

EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s;
    (void)value;
    return not_supported(c, "fmi2GetStringStatus", "fmi2DoStep never returns fmi2Pending");
}

EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                              const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return not_supported(c, "fmi2SetRealInputDerivatives", "canInterpolateInputs is false");
}

EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                               const fmi2Integer order[], fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return not_supported(c, "fmi2GetRealOutputDerivatives", "maxOutputDerivativeOrder is 0");
}

EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                               size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                               size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    return not_supported(c, "fmi2GetDirectionalDerivative", "providesDirectionalDerivative is false");
}

/* ---- FMU state ------------------------------------------------------------------------------ */
/* The state `ptr` if it is a live state of `in` (found in its list: a foreign or freed pointer is
 * never dereferenced), else NULL with an error logged. */
static State *own_state(Instance *in, const char *call, fmi2FMUstate ptr)
{
    State *s;
    if (!ptr) {
        logf_(in, fmi2Error, "%s: %s: the FMU state is NULL", in->name, call);
        return NULL;
    }
    for (s = in->states; s; s = s->next)
        if ((void *)s == ptr) return s;
    logf_(in, fmi2Error, "%s: %s: %p is not an FMU state of this instance (freed, or of another instance)", in->name,
          call, ptr);
    return NULL;
}

static State *new_state(Instance *in, PyObject *obj)
{
    State *s = calloc(1, sizeof *s);
    if (!s) return NULL;
    s->magic = STATE_MAGIC;
    s->owner = in;
    s->obj = obj;
    s->next = in->states;
    in->states = s;
    return s;
}

EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    PyObject *obj;
    State *s = NULL;
    BEGIN("fmi2GetFMUstate");
    if (!FMUstate) {
        logf_(in, fmi2Error, "%s: fmi2GetFMUstate: FMUstate is NULL", in->name);
        status_ = fmi2Error;
        END();
    }
    if (*FMUstate && !(s = own_state(in, "fmi2GetFMUstate", *FMUstate))) {
        status_ = fmi2Error;
        END();
    }
    obj = call_method(in, in->slave, "_get_fmu_state", py.TupleNew(0), "fmi2GetFMUstate");
    if (!obj) {
        status_ = fmi2Error;
        END();
    }
    if (s) {
        XDECREF(s->obj);
        XDECREF(s->bytes);
        s->bytes = NULL;
        s->obj = obj;
    } else if (!(s = new_state(in, obj))) {
        XDECREF(obj);
        status_ = fmi2Error;
        END();
    }
    *FMUstate = s;
    END();
}

EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    State *s;
    PyObject *res;
    BEGIN("fmi2SetFMUstate");
    if (!(s = own_state(in, "fmi2SetFMUstate", FMUstate))) {
        status_ = fmi2Error;
        END();
    }
    py.IncRef(s->obj);
    res = call_method(in, in->slave, "_set_fmu_state", tuple_of(1, s->obj), "fmi2SetFMUstate");
    if (!res) status_ = fmi2Error;
    XDECREF(res);
    END();
}

EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    State *s, **link;
    BEGIN("fmi2FreeFMUstate");
    if (!FMUstate) {
        logf_(in, fmi2Error, "%s: fmi2FreeFMUstate: FMUstate is NULL", in->name);
        status_ = fmi2Error;
        END();
    }
    if (!*FMUstate) { /* nothing to free */
        END();
    }
    if (!(s = own_state(in, "fmi2FreeFMUstate", *FMUstate))) {
        status_ = fmi2Error;
        END();
    }
    for (link = &in->states; *link != s; link = &(*link)->next) {}
    *link = s->next;
    XDECREF(s->obj);
    XDECREF(s->bytes);
    s->magic = 0;
    free(s);
    *FMUstate = NULL;
    END();
}

/* The serialisation of a state (kept in the state until it changes). GIL held. */
static int state_bytes(Instance *in, State *s, const char *call, char **data, Py_ssize_t *size)
{
    if (!s->bytes) {
        py.IncRef(s->obj);
        s->bytes = call_method(in, in->cls, "_fmu_state_to_bytes", tuple_of(1, s->obj), call);
        if (!s->bytes) return -1;
    }
    if (py.BytesAsStringAndSize(s->bytes, data, size) != 0) {
        report_exception(in, call);
        XDECREF(s->bytes);
        s->bytes = NULL;
        return -1;
    }
    return 0;
}

EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    State *s;
    char *data;
    Py_ssize_t n;
    BEGIN("fmi2SerializedFMUstateSize");
    if (!size) {
        logf_(in, fmi2Error, "%s: fmi2SerializedFMUstateSize: size is NULL", in->name);
        status_ = fmi2Error;
        END();
    }
    if (!(s = own_state(in, "fmi2SerializedFMUstateSize", FMUstate)) ||
        state_bytes(in, s, "fmi2SerializedFMUstateSize", &data, &n) != 0) {
        status_ = fmi2Error;
        END();
    }
    *size = (size_t)n;
    END();
}

EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                        size_t size)
{
    State *s;
    char *data;
    Py_ssize_t n;
    BEGIN("fmi2SerializeFMUstate");
    if (!(s = own_state(in, "fmi2SerializeFMUstate", FMUstate)) ||
        state_bytes(in, s, "fmi2SerializeFMUstate", &data, &n) != 0) {
        status_ = fmi2Error;
        END();
    }
    if (!serializedState || size < (size_t)n) {
        logf_(in, fmi2Error, "%s: fmi2SerializeFMUstate: buffer of %zu bytes for a state of %zd bytes "
              "(fmi2SerializedFMUstateSize)", in->name, serializedState ? size : 0, n);
        status_ = fmi2Error;
        END();
    }
    memcpy(serializedState, data, (size_t)n);
    END();
}

EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                          fmi2FMUstate *FMUstate)
{
    PyObject *obj;
    State *s;
    BEGIN("fmi2DeSerializeFMUstate");
    if (!FMUstate || (size > 0 && !serializedState)) {
        logf_(in, fmi2Error, "%s: fmi2DeSerializeFMUstate: NULL %s", in->name, FMUstate ? "serializedState" : "FMUstate");
        status_ = fmi2Error;
        END();
    }
    if (*FMUstate && !own_state(in, "fmi2DeSerializeFMUstate", *FMUstate)) {
        status_ = fmi2Error;
        END();
    }
    obj = call_method(in, in->cls, "_fmu_state_from_bytes",
                      tuple_of(1, py.BytesFromStringAndSize(serializedState ? serializedState : "",
                                                            (Py_ssize_t)size)), "fmi2DeSerializeFMUstate");
    if (!obj) {
        status_ = fmi2Error;
        END();
    }
    if (*FMUstate) {
        s = (State *)*FMUstate;
        XDECREF(s->obj);
        XDECREF(s->bytes);
        s->bytes = NULL;
        s->obj = obj;
    } else if (!(s = new_state(in, obj))) {
        XDECREF(obj);
        status_ = fmi2Error;
        END();
    }
    *FMUstate = s;
    END();
}
