/*
 * fmi3_runtime.c -- the FMI 3.0 co-simulation face of the bundle's runtime: the binary
 * (binaries/x86_64-linux/<modelIdentifier>.so) of every FMI 3 FMU that `suspension build-fmus`
 * builds (fmus/fmi3/).  It drives the same slaves through the same glue and compiled port as the
 * FMI 2 runtime, and shares all of it: this file includes fmi2_runtime.c (Python discovery, the
 * helpers in Python, instances, FMU states, logging, the FMI 2 calls), compiled with SUSPENSION_FMI3
 * so that only the fmi3* functions are exported, and answers every FMI 3 call through it.  One
 * translation unit, one cc call per build (orchestrator/fmubuild/runtime.py):
 *   cc -std=c99 -O2 -fPIC -shared -fvisibility=hidden -o X.so fmi3_runtime.c -ldl -lpthread
 *
 * What differs from FMI 2, for a host:
 *   - fmi3InstantiateCoSimulation takes the resources folder as a native path (with or without its
 *     trailing '/'; NULL is an error: the FMU needs its resources), eventModeUsed and intermediate
 *     variables are refused (the model description says hasEventMode="false",
 *     providesIntermediateUpdate="false"), earlyReturnAllowed is accepted (it never returns early).
 *   - The variables are those of fmu_glue/fmi3.py (the slave's declarations): Float64, Int32,
 *     Boolean and String scalars with the FMI 2 value references, Float64 arrays (the damper table,
 *     the gain vectors) and the independent variable time.  Every getter and setter checks each value
 *     reference (known, of the call's type) and nValues against the sum of the variables' sizes, and
 *     answers fmi3Error naming what is wrong before the slave sees anything; the getters and setters of
 *     the other types answer the same way (no variable has their type).
 *   - fmi3DoStep sets its out-arguments: eventHandlingNeeded and earlyReturn false, lastSuccessfulTime
 *     the end of the last step done, terminateSimulation false.  A refused step (one that is not a
 *     whole multiple of dt, the model description's fixedInternalStepSize, among others) answers
 *     fmi3Error with a message, as in FMI 2.
 *   - The messages name the FMI 3 calls (the shared part's and the slave's FMI 2 names are turned
 *     into FMI 3 ones on their way to the host's logMessage).
 *   - Every other fmi3 function is exported and answers fmi3Error: not supported by a co-simulation
 *     FMU without event mode.
 *
 * The per-step calls stay what they are in FMI 2: fmi3SetFloat64/fmi3DoStep/fmi3GetFloat64 of scalars
 * go to the port's C entry points with the host's arrays after the checks above (a loop over the value
 * references).
 */
#define SUSPENSION_FMI3 1
#include "fmi2_runtime.c"

#include <stdbool.h>

#define FMI3_EXPORT __attribute__((visibility("default")))
__attribute__((used)) static const char FMI3_MARK[] = "suspension-fmi3-runtime " FMI2_RUNTIME_VERSION;

/* ---- FMI 3.0 types (fmi3PlatformTypes.h, fmi3FunctionTypes.h) ------------------------ */
#ifdef FMI3_CHECK_HEADERS /* the tests compile this file against the standard's headers too */
#include "fmi3Functions.h"
#else
typedef void *fmi3Instance;
typedef void *fmi3InstanceEnvironment;
typedef void *fmi3FMUState;
typedef uint32_t fmi3ValueReference;
typedef float fmi3Float32;
typedef double fmi3Float64;
typedef int8_t fmi3Int8;
typedef uint8_t fmi3UInt8;
typedef int16_t fmi3Int16;
typedef uint16_t fmi3UInt16;
typedef int32_t fmi3Int32;
typedef uint32_t fmi3UInt32;
typedef int64_t fmi3Int64;
typedef uint64_t fmi3UInt64;
typedef bool fmi3Boolean;
typedef char fmi3Char;
typedef const fmi3Char *fmi3String;
typedef uint8_t fmi3Byte;
typedef const fmi3Byte *fmi3Binary;
typedef bool fmi3Clock;
typedef enum { fmi3OK, fmi3Warning, fmi3Discard, fmi3Error, fmi3Fatal } fmi3Status;
typedef enum { fmi3Independent, fmi3Constant, fmi3Fixed, fmi3Tunable, fmi3Discrete, fmi3Dependent } fmi3DependencyKind;
typedef enum { fmi3IntervalNotYetKnown, fmi3IntervalUnchanged, fmi3IntervalChanged } fmi3IntervalQualifier;
typedef void (*fmi3LogMessageCallback)(fmi3InstanceEnvironment, fmi3Status, fmi3String, fmi3String);
typedef void (*fmi3ClockUpdateCallback)(fmi3InstanceEnvironment);
typedef void (*fmi3IntermediateUpdateCallback)(fmi3InstanceEnvironment, fmi3Float64, fmi3Boolean, fmi3Boolean,
                                               fmi3Boolean, fmi3Boolean, fmi3Boolean *, fmi3Float64 *);
typedef void (*fmi3LockPreemptionCallback)(void);
typedef void (*fmi3UnlockPreemptionCallback)(void);
#endif

/* the type codes of fmu_glue/fmi3.py (TYPE_CODES); the others are never a variable's */
enum { T_FLOAT64, T_INT32, T_BOOLEAN, T_STRING, T_FLOAT32, T_INT8, T_UINT8, T_INT16, T_UINT16, T_UINT32, T_INT64,
       T_UINT64, T_BINARY, T_CLOCK, N_TYPES };
static const char *const TYPE_NAMES[N_TYPES] = {"Float64", "Int32", "Boolean", "String", "Float32", "Int8", "UInt8",
                                                "Int16", "UInt16", "UInt32", "Int64", "UInt64", "Binary", "Clock"};
enum { HOW_SCALAR, HOW_ARRAY, HOW_TIME };  /* fmu_glue/fmi3.py SCALAR, ARRAY, TIME */
enum { C_PARAMETER, C_INPUT, C_OUTPUT, C_INDEPENDENT };

#define FACE_MAGIC 0x46336661u

/* One FMI 3 instance: the shared part's instance and what FMI 3 adds. */
typedef struct {
    uint32_t magic;
    Instance *in;
    fmi3LogMessageCallback log;
    fmi3InstanceEnvironment env;
    char name[256];
    size_t n_vr;         /* value references 0 .. n_vr-1 */
    signed char *type;   /* by value reference: T_*, or -1 for none */
    unsigned char *how;  /* HOW_* */
    unsigned char *causality;
    uint32_t *size;      /* values it holds (1 for a scalar) */
    char **names;
} Face;

static Face *face_of(fmi3Instance instance)
{
    Face *f = (Face *)instance;
    if (!f || f->magic != FACE_MAGIC || !f->in) return NULL;
    return f;
}

/* The instance's time (the port's, as fmi2GetRealStatus answers it), 0 before there is one. */
static double face_time(Face *f)
{
    double when = 0.0;
    int gil;
    if (f->in->broken || f->in->closed || !python_alive()) return 0.0;
    gil = py.GILEnsure();
    if (port_time(f->in, &when) != 1) when = 0.0;
    py.GILRelease(gil);
    return when;
}

/* ---- messages: the shared part's (FMI 2) words become FMI 3 ones -------------------- */
static const char *const RENAMES[][2] = {
    {"fmi2SetReal", "fmi3SetFloat64"}, {"fmi2GetReal", "fmi3GetFloat64"}, {"fmi2SetInteger", "fmi3SetInt32"},
    {"fmi2GetInteger", "fmi3GetInt32"}, {"fmi2SetupExperiment", "fmi3EnterInitializationMode"},
    {"fmi2Instantiate", "fmi3InstantiateCoSimulation"}, {"fmi2GetFMUstate", "fmi3GetFMUState"},
    {"fmi2SetFMUstate", "fmi3SetFMUState"}, {"fmi2FreeFMUstate", "fmi3FreeFMUState"},
    {"fmi2SerializedFMUstateSize", "fmi3SerializedFMUStateSize"}, {"fmi2SerializeFMUstate", "fmi3SerializeFMUState"},
    {"fmi2DeSerializeFMUstate", "fmi3DeserializeFMUState"}, {"fmuGUID", "instantiationToken"},
    {"fmuResourceLocation", "resourcePath"}, {"fmi2Discard", "fmi3Discard"}, {"fmi2Error", "fmi3Error"},
    {"this FMU's guid", "this FMU's instantiationToken"},
};

static void fmi3_words(const char *msg, char *out, size_t cap)
{
    size_t n = 0;
    while (*msg && n + 1 < cap) {
        size_t k, hit = 0;
        for (k = 0; k < sizeof RENAMES / sizeof RENAMES[0]; k++) {
            size_t len = strlen(RENAMES[k][0]);
            if (strncmp(msg, RENAMES[k][0], len) == 0) {
                int w = snprintf(out + n, cap - n, "%s", RENAMES[k][1]);
                n += w > 0 ? (size_t)w : 0;
                if (n >= cap) n = cap - 1;
                msg += len;
                hit = 1;
                break;
            }
        }
        if (hit) continue;
        if (strncmp(msg, "fmi2", 4) == 0) { /* any other FMI 2 call has the same name in FMI 3 */
            out[n++] = 'f';
            if (n + 3 < cap) memcpy(out + n, "mi3", 3), n += 3;
            msg += 4;
            continue;
        }
        out[n++] = *msg++;
    }
    out[n] = '\0';
}

/* The logger the shared part calls (FMI 2's form: a printf format and its arguments). */
static void face_logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                        fmi2String fmt, ...)
{
    Face *f = (Face *)env;
    char msg[4096], out[4600];
    va_list ap;
    (void)name;
    if (!f || !f->log) return;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    fmi3_words(msg, out, sizeof out);
    f->log(f->env, (fmi3Status)status, category, out);
}

/* A message of the face itself (before the shared part has an instance too). */
static void face_log(const Face *f, fmi3Status status, const char *fmt, ...)
{
    char msg[4096];
    va_list ap;
    if (!f->in) {
        if (!f->log) return;
        va_start(ap, fmt);
        vsnprintf(msg, sizeof msg, fmt, ap);
        va_end(ap);
        f->log(f->env, status, status == fmi3Error ? "logStatusError" : "logAll", msg);
        return;
    }
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    emit(f->in, (fmi2Status)status, NULL, msg);
}

static void free_face(Face *f)
{
    size_t i;
    if (!f) return;
    for (i = 0; f->names && i < f->n_vr; i++) free(f->names[i]);
    free(f->names);
    free(f->type);
    free(f->how);
    free(f->causality);
    free(f->size);
    f->magic = 0;
    free(f);
}

/* Read the slave's FMI 3 variables (fmu_glue/fmi3.py table) into the face. GIL not held. */
static int load_table(Face *f)
{
    Instance *in = f->in;
    PyObject *res;
    Py_ssize_t n, i;
    int gil = py.GILEnsure(), ok = -1;
    uint32_t max_vr = 0;
    res = call_method(in, in->slave, "_fmi3_table", py.TupleNew(0), "fmi3InstantiateCoSimulation");
    if (!res) goto done;
    n = py.SequenceSize(res);
    for (i = 0; i < n; i++) {
        PyObject *t = py.SequenceGetItem(res, i), *v = t ? py.SequenceGetItem(t, 0) : NULL;
        long vr = v ? py.LongAsLong(v) : -1;
        XDECREF(v);
        XDECREF(t);
        if (vr < 0 || vr > 1000000) goto bad;
        if ((uint32_t)vr + 1 > max_vr) max_vr = (uint32_t)vr + 1;
    }
    f->n_vr = max_vr;
    f->type = malloc(max_vr ? max_vr : 1);
    f->how = calloc(max_vr ? max_vr : 1, 1);
    f->causality = calloc(max_vr ? max_vr : 1, 1);
    f->size = calloc(max_vr ? max_vr : 1, sizeof *f->size);
    f->names = calloc(max_vr ? max_vr : 1, sizeof *f->names);
    if (!f->type || !f->how || !f->causality || !f->size || !f->names) goto done;
    memset(f->type, -1, max_vr ? max_vr : 1);
    for (i = 0; i < n; i++) {
        PyObject *t = py.SequenceGetItem(res, i), *item[6] = {0};
        long x[5] = {0};
        const char *name = NULL;
        int k;
        for (k = 0; t && k < 6; k++) item[k] = py.SequenceGetItem(t, k);
        for (k = 0; k < 5; k++) x[k] = item[k] ? py.LongAsLong(item[k]) : -1;
        if (item[5]) name = py.UnicodeAsUTF8AndSize(item[5], NULL);
        if (x[1] >= 0 && x[1] <= T_STRING && x[2] >= 1 && x[3] >= 0 && x[3] <= HOW_TIME && x[4] >= 0 && x[4] <= 3) {
            f->type[x[0]] = (signed char)x[1];
            f->size[x[0]] = (uint32_t)x[2];
            f->how[x[0]] = (unsigned char)x[3];
            f->causality[x[0]] = (unsigned char)x[4];
            f->names[x[0]] = dup_str(name ? name : "?");
        }
        for (k = 0; k < 6; k++) XDECREF(item[k]);
        XDECREF(t);
    }
    if (py.ErrOccurred()) goto bad;
    ok = 0;
    goto done;
bad:
    if (py.ErrOccurred()) py.ErrClear();
    logf_(in, fmi2Error, "%s: fmi3InstantiateCoSimulation: the slave's FMI 3 variables are not readable", in->name);
done:
    XDECREF(res);
    drain(in);
    py.GILRelease(gil);
    return ok;
}

/* ---- instantiation ---------------------------------------------------------------------- */
FMI3_EXPORT const char *fmi3GetVersion(void) { return "3.0"; }

FMI3_EXPORT fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                                     fmi3String resourcePath, fmi3Boolean visible,
                                                     fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                                     fmi3Boolean earlyReturnAllowed,
                                                     const fmi3ValueReference requiredIntermediateVariables[],
                                                     size_t nRequiredIntermediateVariables,
                                                     fmi3InstanceEnvironment instanceEnvironment,
                                                     fmi3LogMessageCallback logMessage,
                                                     fmi3IntermediateUpdateCallback intermediateUpdate)
{
    Face *f = calloc(1, sizeof *f);
    char path[PATH_MAX], *uri = NULL;
    const char *p;
    size_t n = 0;
    (void)earlyReturnAllowed; /* it never returns early */
    (void)requiredIntermediateVariables;
    (void)intermediateUpdate;
    if (!f) return NULL;
    f->log = logMessage;
    f->env = instanceEnvironment;
    snprintf(f->name, sizeof f->name, "%s", instanceName ? instanceName : "");
    if (eventModeUsed) {
        face_log(f, fmi3Error, "%s: fmi3InstantiateCoSimulation: eventModeUsed is true, but this FMU has no event "
                 "mode (hasEventMode=\"false\")", f->name);
        goto fail;
    }
    if (nRequiredIntermediateVariables > 0) {
        face_log(f, fmi3Error, "%s: fmi3InstantiateCoSimulation: %zu required intermediate variables, but this FMU "
                 "provides no intermediate update (providesIntermediateUpdate=\"false\")", f->name,
                 nRequiredIntermediateVariables);
        goto fail;
    }
    if (!resourcePath || !*resourcePath) {
        face_log(f, fmi3Error, "%s: fmi3InstantiateCoSimulation: resourcePath is %s: this FMU needs its resources "
                 "folder (<unzipped FMU>/resources/)", f->name, resourcePath ? "empty" : "NULL");
        goto fail;
    }
    if (resourcePath[0] != '/') { /* a relative path: from the current folder, as a native path is */
        if (!realpath(resourcePath, path)) {
            face_log(f, fmi3Error, "%s: fmi3InstantiateCoSimulation: resourcePath '%s': %s", f->name, resourcePath,
                     strerror(errno));
            goto fail;
        }
    } else {
        snprintf(path, sizeof path, "%s", resourcePath);
    }
    /* the shared part takes a file: URI: '%' is its only special character */
    uri = malloc(3 * strlen(path) + 16);
    if (!uri) goto fail;
    n = (size_t)sprintf(uri, "file://");
    for (p = path; *p; p++) {
        if (*p == '%') n += (size_t)sprintf(uri + n, "%%25");
        else uri[n++] = *p;
    }
    uri[n] = '\0';
    {
        fmi2CallbackFunctions cbs = {face_logger, NULL, NULL, NULL, f};
        f->in = fmi2Instantiate(instanceName, fmi2CoSimulation, instantiationToken, uri, &cbs, visible ? 1 : 0,
                                loggingOn ? 1 : 0);
    }
    free(uri);
    uri = NULL;
    if (!f->in) goto fail;
    if (load_table(f) != 0) {
        fmi2FreeInstance(f->in);
        f->in = NULL;
        goto fail;
    }
    f->magic = FACE_MAGIC;
    return f;
fail:
    free(uri);
    free_face(f);
    return NULL;
}

FMI3_EXPORT fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                                      fmi3String resourcePath, fmi3Boolean visible,
                                                      fmi3Boolean loggingOn,
                                                      fmi3InstanceEnvironment instanceEnvironment,
                                                      fmi3LogMessageCallback logMessage)
{
    (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateModelExchange: this FMU is for co-simulation only (fmi3InstantiateCoSimulation)");
    (void)instanceName;
    return NULL;
}

FMI3_EXPORT fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath, fmi3Boolean visible,
    fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage,
    fmi3ClockUpdateCallback clockUpdate, fmi3LockPreemptionCallback lockPreemption,
    fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateScheduledExecution: this FMU is for co-simulation only "
                   "(fmi3InstantiateCoSimulation)");
    return NULL;
}

FMI3_EXPORT void fmi3FreeInstance(fmi3Instance instance)
{
    Face *f = face_of(instance);
    if (!f) return;
    fmi2FreeInstance(f->in);
    f->in = NULL;
    free_face(f);
}

FMI3_EXPORT fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                                           const fmi3String categories[])
{
    Face *f = face_of(instance);
    if (!f) return fmi3Error;
    return (fmi3Status)fmi2SetDebugLogging(f->in, loggingOn ? 1 : 0, nCategories, categories);
}

/* ---- lifecycle ----------------------------------------------------------------------------- */
static fmi3Status worse(fmi3Status a, fmi2Status b) { return (fmi3Status)b > a ? (fmi3Status)b : a; }

FMI3_EXPORT fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                                   fmi3Float64 tolerance, fmi3Float64 startTime,
                                                   fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    Face *f = face_of(instance);
    fmi3Status st;
    if (!f) return fmi3Error;
    st = (fmi3Status)fmi2SetupExperiment(f->in, toleranceDefined ? 1 : 0, tolerance, startTime,
                                         stopTimeDefined ? 1 : 0, stopTime);
    if (st > fmi3Warning) return st;
    return worse(st, fmi2EnterInitializationMode(f->in));
}

FMI3_EXPORT fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    Face *f = face_of(instance);
    return f ? (fmi3Status)fmi2ExitInitializationMode(f->in) : fmi3Error;
}

FMI3_EXPORT fmi3Status fmi3Terminate(fmi3Instance instance)
{
    Face *f = face_of(instance);
    return f ? (fmi3Status)fmi2Terminate(f->in) : fmi3Error;
}

FMI3_EXPORT fmi3Status fmi3Reset(fmi3Instance instance)
{
    Face *f = face_of(instance);
    return f ? (fmi3Status)fmi2Reset(f->in) : fmi3Error;
}

/* ---- getters and setters --------------------------------------------------------------------- */
/* The values the value references hold, or (size_t)-1 with an error logged: an unknown value
 * reference, one of another type, a NULL array. */
static size_t values_of(Face *f, const char *call, int type, const fmi3ValueReference vr[], size_t nvr,
                        const void *values, size_t nValues, int *arrays)
{
    size_t i, total = 0;
    *arrays = 0;
    if (nvr > 0 && !vr) {
        face_log(f, fmi3Error, "%s: %s: valueReferences is NULL for %zu value references", f->name, call, nvr);
        return (size_t)-1;
    }
    for (i = 0; i < nvr; i++) {
        fmi3ValueReference r = vr[i];
        if (r >= f->n_vr || f->type[r] < 0) {
            face_log(f, fmi3Error, "%s: %s: no variable has value reference %u", f->name, call, (unsigned)r);
            return (size_t)-1;
        }
        if (f->type[r] != type) {
            face_log(f, fmi3Error, "%s: %s: %s (value reference %u) is of type %s, not %s", f->name, call,
                     f->names[r], (unsigned)r, TYPE_NAMES[(int)f->type[r]], TYPE_NAMES[type]);
            return (size_t)-1;
        }
        total += f->size[r];
        if (f->how[r] != HOW_SCALAR) *arrays = 1;
    }
    if (total != nValues) {
        face_log(f, fmi3Error, "%s: %s: nValues is %zu, but the %zu value references hold %zu values (arrays count "
                 "their elements)", f->name, call, nValues, nvr, total);
        return (size_t)-1;
    }
    if (nValues > 0 && !values) {
        face_log(f, fmi3Error, "%s: %s: values is NULL for %zu values", f->name, call, nValues);
        return (size_t)-1;
    }
    return total;
}

/* An array of doubles set or got through the slave (fmu_glue/fmi3.py set_array, get_array). */
static fmi2Status array_values(fmi2Component c, const char *call, fmi3ValueReference vr, const double *from,
                               double *into, size_t n)
{
    PyObject *res, *list;
    size_t i;
    BEGIN(call);
    if (from) {
        list = py.ListNew((Py_ssize_t)n);
        for (i = 0; list && i < n; i++) py.ListSetItem(list, (Py_ssize_t)i, py.FloatFromDouble(from[i]));
        res = call_method(in, in->slave, "_fmi3_set_array", tuple_of(2, py.LongFromUnsignedLong(vr), list), call);
        if (!res) status_ = fmi2Error;
        XDECREF(res);
        END();
    }
    res = call_method(in, in->slave, "_fmi3_get_array", tuple_of(1, py.LongFromUnsignedLong(vr)), call);
    if (!res) {
        status_ = fmi2Error;
        END();
    }
    if (py.SequenceSize(res) != (Py_ssize_t)n) {
        if (py.ErrOccurred()) py.ErrClear();
        logf_(in, fmi2Error, "%s: %s: the slave returned %zd values for an array of %zu", in->name, call,
              py.SequenceSize(res), n);
        if (py.ErrOccurred()) py.ErrClear();
        status_ = fmi2Error;
    } else {
        for (i = 0; i < n; i++) {
            PyObject *v = py.SequenceGetItem(res, (Py_ssize_t)i);
            into[i] = v ? py.FloatAsDouble(v) : 0.0;
            XDECREF(v);
        }
        if (py.ErrOccurred()) {
            report_exception(in, call);
            status_ = fmi2Error;
        }
    }
    XDECREF(res);
    END();
}

/* The kind of the shared part's setters and getters for a type. */
static Kind kind_of(int type)
{
    return type == T_FLOAT64 ? K_REAL : type == T_INT32 ? K_INTEGER : type == T_BOOLEAN ? K_BOOLEAN : K_STRING;
}

/* fmi3Set<type> of scalars and arrays. */
static fmi3Status set3(fmi3Instance instance, const char *call, int type, const fmi3ValueReference vr[], size_t nvr,
                       const void *values, size_t nValues)
{
    Face *f = face_of(instance);
    int arrays;
    size_t i, at = 0;
    fmi3Status st = fmi3OK;
    if (!f) return fmi3Error;
    if (values_of(f, call, type, vr, nvr, values, nValues, &arrays) == (size_t)-1) return fmi3Error;
    if (nvr == 0) return fmi3OK;
    if (type > T_STRING) return fmi3Error; /* not reached: no variable has another type */
    if (!arrays && type != T_BOOLEAN)
        return (fmi3Status)set_values(f->in, call, kind_of(type), vr, nvr, values);
    for (i = 0; i < nvr; i++) {
        fmi3ValueReference r = vr[i];
        if (f->how[r] == HOW_TIME) {
            face_log(f, fmi3Error, "%s: %s: time is the independent variable and cannot be set", f->name, call);
            return fmi3Error;
        }
        if (f->how[r] == HOW_ARRAY) {
            st = worse(st, array_values(f->in, call, r, (const double *)values + at, NULL, f->size[r]));
        } else if (type == T_BOOLEAN) {
            fmi2Boolean b = ((const fmi3Boolean *)values)[at] ? fmi2True : fmi2False;
            st = worse(st, set_values(f->in, call, K_BOOLEAN, &r, 1, &b));
        } else {
            size_t width = type == T_FLOAT64 ? sizeof(double) : type == T_INT32 ? sizeof(int32_t) : sizeof(char *);
            st = worse(st, set_values(f->in, call, kind_of(type), &r, 1, (const char *)values + at * width));
        }
        at += f->size[r];
        if (st > fmi3Warning) break;
    }
    return st;
}

/* fmi3Get<type> of scalars and arrays. */
static fmi3Status get3(fmi3Instance instance, const char *call, int type, const fmi3ValueReference vr[], size_t nvr,
                       void *values, size_t nValues)
{
    Face *f = face_of(instance);
    int arrays;
    size_t i, at = 0;
    fmi3Status st = fmi3OK;
    if (!f) return fmi3Error;
    if (values_of(f, call, type, vr, nvr, values, nValues, &arrays) == (size_t)-1) return fmi3Error;
    if (nvr == 0) return fmi3OK;
    if (type > T_STRING) return fmi3Error;
    if (!arrays && type != T_BOOLEAN)
        return (fmi3Status)get_values(f->in, call, kind_of(type), vr, nvr, values);
    for (i = 0; i < nvr; i++) {
        fmi3ValueReference r = vr[i];
        if (f->how[r] == HOW_TIME) {
            ((double *)values)[at] = face_time(f);
        } else if (f->how[r] == HOW_ARRAY) {
            st = worse(st, array_values(f->in, call, r, NULL, (double *)values + at, f->size[r]));
        } else if (type == T_BOOLEAN) {
            fmi2Boolean b = fmi2False;
            st = worse(st, get_values(f->in, call, K_BOOLEAN, &r, 1, &b));
            ((fmi3Boolean *)values)[at] = b ? true : false;
        } else {
            size_t width = type == T_FLOAT64 ? sizeof(double) : type == T_INT32 ? sizeof(int32_t) : sizeof(char *);
            st = worse(st, get_values(f->in, call, kind_of(type), &r, 1, (char *)values + at * width));
        }
        at += f->size[r];
        if (st > fmi3Warning) break;
    }
    return st;
}

#define GETSET(T, CODE)                                                                                        \
    FMI3_EXPORT fmi3Status fmi3Get##T(fmi3Instance instance, const fmi3ValueReference valueReferences[],      \
                                      size_t nValueReferences, fmi3##T values[], size_t nValues)              \
    {                                                                                                          \
        return get3(instance, "fmi3Get" #T, CODE, valueReferences, nValueReferences, values, nValues);         \
    }                                                                                                          \
    FMI3_EXPORT fmi3Status fmi3Set##T(fmi3Instance instance, const fmi3ValueReference valueReferences[],      \
                                      size_t nValueReferences, const fmi3##T values[], size_t nValues)        \
    {                                                                                                          \
        return set3(instance, "fmi3Set" #T, CODE, valueReferences, nValueReferences, values, nValues);         \
    }

GETSET(Float64, T_FLOAT64)
GETSET(Int32, T_INT32)
GETSET(Boolean, T_BOOLEAN)
GETSET(String, T_STRING)
GETSET(Float32, T_FLOAT32)
GETSET(Int8, T_INT8)
GETSET(UInt8, T_UINT8)
GETSET(Int16, T_INT16)
GETSET(UInt16, T_UINT16)
GETSET(UInt32, T_UINT32)
GETSET(Int64, T_INT64)
GETSET(UInt64, T_UINT64)

FMI3_EXPORT fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                     size_t nValueReferences, size_t valueSizes[], fmi3Binary values[],
                                     size_t nValues)
{
    (void)valueSizes;
    return get3(instance, "fmi3GetBinary", T_BINARY, valueReferences, nValueReferences, values, nValues);
}

FMI3_EXPORT fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                     size_t nValueReferences, const size_t valueSizes[], const fmi3Binary values[],
                                     size_t nValues)
{
    (void)valueSizes;
    return set3(instance, "fmi3SetBinary", T_BINARY, valueReferences, nValueReferences, values, nValues);
}

FMI3_EXPORT fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, fmi3Clock values[])
{
    return get3(instance, "fmi3GetClock", T_CLOCK, valueReferences, nValueReferences, values, nValueReferences);
}

FMI3_EXPORT fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Clock values[])
{
    return set3(instance, "fmi3SetClock", T_CLOCK, valueReferences, nValueReferences, values, nValueReferences);
}

/* ---- the step ------------------------------------------------------------------------------ */
FMI3_EXPORT fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                                  fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                  fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                                  fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    Face *f = face_of(instance);
    fmi3Status st;
    if (!f) return fmi3Error;
    if (!eventHandlingNeeded || !terminateSimulation || !earlyReturn || !lastSuccessfulTime) {
        face_log(f, fmi3Error, "%s: fmi3DoStep: %s is NULL", f->name,
                 !eventHandlingNeeded ? "eventHandlingNeeded" : !terminateSimulation ? "terminateSimulation" :
                 !earlyReturn ? "earlyReturn" : "lastSuccessfulTime");
        return fmi3Error;
    }
    st = (fmi3Status)fmi2DoStep(f->in, currentCommunicationPoint, communicationStepSize,
                                noSetFMUStatePriorToCurrentPoint ? 1 : 0);
    *eventHandlingNeeded = false;
    *earlyReturn = false;
    *terminateSimulation = st == fmi3Discard;
    /* a step done ends where the port now expects the next one, current + step as the slave adds them
     * (the same double): asked of the port only after a refused step, where it is the last step's end */
    *lastSuccessfulTime = st <= fmi3Warning ? currentCommunicationPoint + communicationStepSize : face_time(f);
    return st;
}

/* ---- FMU state ------------------------------------------------------------------------------ */
FMI3_EXPORT fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    Face *f = face_of(instance);
    return f ? (fmi3Status)fmi2GetFMUstate(f->in, FMUState) : fmi3Error;
}

FMI3_EXPORT fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    Face *f = face_of(instance);
    return f ? (fmi3Status)fmi2SetFMUstate(f->in, FMUState) : fmi3Error;
}

FMI3_EXPORT fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    Face *f = face_of(instance);
    return f ? (fmi3Status)fmi2FreeFMUstate(f->in, FMUState) : fmi3Error;
}

FMI3_EXPORT fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size)
{
    Face *f = face_of(instance);
    return f ? (fmi3Status)fmi2SerializedFMUstateSize(f->in, FMUState, size) : fmi3Error;
}

FMI3_EXPORT fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState,
                                             fmi3Byte serializedState[], size_t size)
{
    Face *f = face_of(instance);
    return f ? (fmi3Status)fmi2SerializeFMUstate(f->in, FMUState, (fmi2Byte *)serializedState, size) : fmi3Error;
}

FMI3_EXPORT fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                               fmi3FMUState *FMUState)
{
    Face *f = face_of(instance);
    return f ? (fmi3Status)fmi2DeSerializeFMUstate(f->in, (const fmi2Byte *)serializedState, size, FMUState)
             : fmi3Error;
}

/* ---- the model structure ----------------------------------------------------------------------- */
/* The dependencies of the step mode: an output depends on no input (<Output dependencies="">, outputs
 * change only in fmi3DoStep), and only outputs are unknowns. */
static int unknown_ok(Face *f, const char *call, fmi3ValueReference vr)
{
    if (vr >= f->n_vr || f->type[vr] < 0) {
        face_log(f, fmi3Error, "%s: %s: no variable has value reference %u", f->name, call, (unsigned)vr);
        return 0;
    }
    if (f->causality[vr] != C_OUTPUT) {
        face_log(f, fmi3Error, "%s: %s: %s (value reference %u) is not an output: only outputs are unknowns of the "
                 "model structure", f->name, call, f->names[vr], (unsigned)vr);
        return 0;
    }
    return 1;
}

FMI3_EXPORT fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                                           size_t *nDependencies)
{
    Face *f = face_of(instance);
    if (!f) return fmi3Error;
    if (!nDependencies) {
        face_log(f, fmi3Error, "%s: fmi3GetNumberOfVariableDependencies: nDependencies is NULL", f->name);
        return fmi3Error;
    }
    if (!unknown_ok(f, "fmi3GetNumberOfVariableDependencies", valueReference)) return fmi3Error;
    *nDependencies = 0;
    return fmi3OK;
}

FMI3_EXPORT fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                                   size_t elementIndicesOfDependent[],
                                                   fmi3ValueReference independents[],
                                                   size_t elementIndicesOfIndependents[],
                                                   fmi3DependencyKind dependencyKinds[], size_t nDependencies)
{
    Face *f = face_of(instance);
    (void)elementIndicesOfDependent; (void)independents; (void)elementIndicesOfIndependents; (void)dependencyKinds;
    if (!f) return fmi3Error;
    if (!unknown_ok(f, "fmi3GetVariableDependencies", dependent)) return fmi3Error;
    if (nDependencies != 0) {
        face_log(f, fmi3Error, "%s: fmi3GetVariableDependencies: nDependencies is %zu, but %s depends on no input "
                 "(fmi3GetNumberOfVariableDependencies gives 0)", f->name, nDependencies, f->names[dependent]);
        return fmi3Error;
    }
    return fmi3OK;
}

/* ---- what a co-simulation FMU without event mode does not do ------------------------------------- */
static fmi3Status unsupported(fmi3Instance instance, const char *call)
{
    Face *f = face_of(instance);
    if (!f) return fmi3Error;
    face_log(f, fmi3Error, "%s: %s: not supported by a co-simulation FMU without event mode", f->name, call);
    return fmi3Error;
}

#define UNSUPPORTED(name, params, uses)                        \
    FMI3_EXPORT fmi3Status name params                         \
    {                                                          \
        uses;                                                  \
        return unsupported(instance, #name);                   \
    }

UNSUPPORTED(fmi3EnterEventMode, (fmi3Instance instance), (void)0)
UNSUPPORTED(fmi3EnterStepMode, (fmi3Instance instance), (void)0)
UNSUPPORTED(fmi3EnterConfigurationMode, (fmi3Instance instance), (void)0)
UNSUPPORTED(fmi3ExitConfigurationMode, (fmi3Instance instance), (void)0)
UNSUPPORTED(fmi3EvaluateDiscreteStates, (fmi3Instance instance), (void)0)
UNSUPPORTED(fmi3EnterContinuousTimeMode, (fmi3Instance instance), (void)0)
UNSUPPORTED(fmi3UpdateDiscreteStates,
            (fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate, fmi3Boolean *terminateSimulation,
             fmi3Boolean *nominalsOfContinuousStatesChanged, fmi3Boolean *valuesOfContinuousStatesChanged,
             fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime),
            (void)discreteStatesNeedUpdate; (void)terminateSimulation; (void)nominalsOfContinuousStatesChanged;
            (void)valuesOfContinuousStatesChanged; (void)nextEventTimeDefined; (void)nextEventTime)
UNSUPPORTED(fmi3CompletedIntegratorStep,
            (fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *enterEventMode,
             fmi3Boolean *terminateSimulation),
            (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation)
UNSUPPORTED(fmi3SetTime, (fmi3Instance instance, fmi3Float64 time), (void)time)
UNSUPPORTED(fmi3SetContinuousStates,
            (fmi3Instance instance, const fmi3Float64 continuousStates[], size_t nContinuousStates),
            (void)continuousStates; (void)nContinuousStates)
UNSUPPORTED(fmi3GetContinuousStateDerivatives,
            (fmi3Instance instance, fmi3Float64 derivatives[], size_t nContinuousStates),
            (void)derivatives; (void)nContinuousStates)
UNSUPPORTED(fmi3GetEventIndicators, (fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators),
            (void)eventIndicators; (void)nEventIndicators)
UNSUPPORTED(fmi3GetContinuousStates, (fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates),
            (void)continuousStates; (void)nContinuousStates)
UNSUPPORTED(fmi3GetNominalsOfContinuousStates, (fmi3Instance instance, fmi3Float64 nominals[],
                                                size_t nContinuousStates),
            (void)nominals; (void)nContinuousStates)
UNSUPPORTED(fmi3GetNumberOfEventIndicators, (fmi3Instance instance, size_t *nEventIndicators),
            (void)nEventIndicators)
UNSUPPORTED(fmi3GetNumberOfContinuousStates, (fmi3Instance instance, size_t *nContinuousStates),
            (void)nContinuousStates)
UNSUPPORTED(fmi3GetOutputDerivatives,
            (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
             const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues),
            (void)valueReferences; (void)nValueReferences; (void)orders; (void)values; (void)nValues)
UNSUPPORTED(fmi3ActivateModelPartition,
            (fmi3Instance instance, fmi3ValueReference clockReference, fmi3Float64 activationTime),
            (void)clockReference; (void)activationTime)
UNSUPPORTED(fmi3GetDirectionalDerivative,
            (fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
             const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
             fmi3Float64 sensitivity[], size_t nSensitivity),
            (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed;
            (void)sensitivity; (void)nSensitivity)
UNSUPPORTED(fmi3GetAdjointDerivative,
            (fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
             const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
             fmi3Float64 sensitivity[], size_t nSensitivity),
            (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed;
            (void)sensitivity; (void)nSensitivity)
UNSUPPORTED(fmi3GetIntervalDecimal,
            (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
             fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]),
            (void)valueReferences; (void)nValueReferences; (void)intervals; (void)qualifiers)
UNSUPPORTED(fmi3GetIntervalFraction,
            (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
             fmi3UInt64 counters[], fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[]),
            (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions; (void)qualifiers)
UNSUPPORTED(fmi3GetShiftDecimal,
            (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
             fmi3Float64 shifts[]),
            (void)valueReferences; (void)nValueReferences; (void)shifts)
UNSUPPORTED(fmi3GetShiftFraction,
            (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
             fmi3UInt64 counters[], fmi3UInt64 resolutions[]),
            (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions)
UNSUPPORTED(fmi3SetIntervalDecimal,
            (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
             const fmi3Float64 intervals[]),
            (void)valueReferences; (void)nValueReferences; (void)intervals)
UNSUPPORTED(fmi3SetIntervalFraction,
            (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
             const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]),
            (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions)
UNSUPPORTED(fmi3SetShiftDecimal,
            (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
             const fmi3Float64 shifts[]),
            (void)valueReferences; (void)nValueReferences; (void)shifts)
UNSUPPORTED(fmi3SetShiftFraction,
            (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
             const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]),
            (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions)
