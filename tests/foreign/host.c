/*
 * host.c -- a tiny FMI 2.0 Co-Simulation master, written in C (no Python).
 *
 * It reads no XML: the caller (tests/foreign/build.py, run_host) reads the
 * modelDescription.xml and passes the GUID and value references.
 *
 * Usage:
 *   host FMU_DIR MODEL_IDENTIFIER GUID STOP_TIME STEP [option ...]
 *
 *   FMU_DIR           an unzipped FMU; FMU_DIR/binaries/linux64/MODEL_IDENTIFIER.so is loaded
 *   MODEL_IDENTIFIER  CoSimulation/@modelIdentifier (also the instance name)
 *   GUID              fmiModelDescription/@guid
 *   STOP_TIME, STEP   seconds; the host takes N = round(STOP_TIME / STEP) steps, the
 *                     communication point of step n being t = n * STEP (integer counter,
 *                     no accumulated sum), and it refuses a STOP_TIME that is not a whole
 *                     number of steps (relative mismatch > 1e-9).
 *
 * Options (each may repeat; value references are decimal fmi2ValueReference):
 *   --set VR=VALUE    fmi2SetReal(VR, VALUE) after fmi2SetupExperiment and before
 *                     fmi2EnterInitializationMode (parameters, start values)
 *   --in VR=VALUE     a constant Real input: set with --set's timing and again
 *                     before every fmi2DoStep
 *   --out VR[=NAME]   print Real VR as a CSV column, in the order given; NAME is its
 *                     header (default "vrVR")
 *   --log             fmi2Instantiate(..., loggingOn = fmi2True)
 *   --resources URI   pass URI as fmuResourceLocation instead of the default
 *                     file:///<absolute FMU_DIR>/resources  (three slashes; spaces are
 *                     written %20, the only escape pythonfmu 0.7 decodes)
 *   --exit-normally   end with exit() instead of _Exit(), see "Exit" below
 *
 * Output (stdout): a header line "time,NAME,..." and then N + 1 rows "t,v1,v2,..."
 * (t = 0 after fmi2ExitInitializationMode, then after each step), all numbers
 * written with %.17g.  FMU log messages go to stderr, printed with "%s" and never
 * used as a printf format (pythonfmu hands arbitrary text as the format argument),
 * so a C FMU's printf conversions show unexpanded.
 *
 * Exit status: 0 success; 1 an FMI call returned a status worse than fmi2Warning
 * (message on stderr naming the call and the time); 2 usage error; 3 the shared
 * library or one of its functions could not be loaded.
 *
 * Exit: once the library is loaded the host ends with fflush + _Exit(), skipping
 * atexit handlers and library destructors.  A pythonfmu 0.7 library cannot be
 * unloaded (dlclose leaves it mapped) and at process exit it destroys its static
 * interpreter state twice (C++ static destructor, then its __attribute__((destructor))
 * finalizePythonInterpreter on the freed shared_ptr; valgrind: invalid read in
 * finalizePythonInterpreter); the heap corruption then aborts the process with
 * "free(): corrupted unsorted chunks" (SIGABRT, status 134) in libgfortran's
 * destructor, after all the output was written.  --exit-normally shows it.
 *
 * Portable C99 plus POSIX (dlopen, realpath).  Build:
 *   cc -std=c99 -Wall -Wextra -pedantic -O2 -I<fmpy>/c-code host.c -o host -ldl -lm
 */
#define _XOPEN_SOURCE 700 /* POSIX.1-2008 with XSI: realpath, PATH_MAX */

#include <dlfcn.h>
#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "fmi2Functions.h"

#define MAX_VARS 256

static int exit_normally = 0;

/* End the process once the FMU library is loaded (see "Exit" above). */
static int finish(int code)
{
    fflush(stdout);
    fflush(stderr);
    if (exit_normally) exit(code);
    _Exit(code);
}

typedef struct {
    fmi2ValueReference vr;
    fmi2Real value;
} RealSetting;

typedef struct {
    fmi2GetTypesPlatformTYPE *GetTypesPlatform;
    fmi2GetVersionTYPE *GetVersion;
    fmi2InstantiateTYPE *Instantiate;
    fmi2FreeInstanceTYPE *FreeInstance;
    fmi2SetupExperimentTYPE *SetupExperiment;
    fmi2EnterInitializationModeTYPE *EnterInitializationMode;
    fmi2ExitInitializationModeTYPE *ExitInitializationMode;
    fmi2TerminateTYPE *Terminate;
    fmi2SetRealTYPE *SetReal;
    fmi2GetRealTYPE *GetReal;
    fmi2DoStepTYPE *DoStep;
} Api;

static const char *status_name(fmi2Status s)
{
    switch (s) {
    case fmi2OK: return "fmi2OK";
    case fmi2Warning: return "fmi2Warning";
    case fmi2Discard: return "fmi2Discard";
    case fmi2Error: return "fmi2Error";
    case fmi2Fatal: return "fmi2Fatal";
    case fmi2Pending: return "fmi2Pending";
    default: return "unknown status";
    }
}

/* The FMU's logger.  The message is printed as data, never as a format. */
static void logger(fmi2ComponentEnvironment env, fmi2String instanceName, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    (void)env;
    fprintf(stderr, "[%s] %s [%s]: %s\n", status_name(status),
            instanceName ? instanceName : "?", category ? category : "",
            message ? message : "");
}

static void *alloc_memory(size_t nobj, size_t size) { return calloc(nobj, size); }
static void free_memory(void *obj) { free(obj); }

static void usage(void)
{
    fputs("usage: host FMU_DIR MODEL_IDENTIFIER GUID STOP_TIME STEP"
          " [--set VR=VALUE] [--in VR=VALUE] [--out VR[=NAME]] [--log] [--resources URI]\n"
          "(see the comment at the top of host.c)\n", stderr);
}

static int parse_double(const char *s, double *out)
{
    char *end;
    errno = 0;
    *out = strtod(s, &end);
    return errno == 0 && end != s && *end == '\0' && isfinite(*out);
}

static int parse_vr(const char *s, const char **rest, fmi2ValueReference *out)
{
    char *end;
    unsigned long v;
    if (*s < '0' || *s > '9') return 0;
    errno = 0;
    v = strtoul(s, &end, 10);
    if (errno != 0 || v > 0xFFFFFFFFUL) return 0;
    *out = (fmi2ValueReference)v;
    *rest = end;
    return 1;
}

static int parse_setting(const char *s, RealSetting *out)
{
    const char *rest;
    if (!parse_vr(s, &rest, &out->vr) || *rest != '=') return 0;
    return parse_double(rest + 1, &out->value);
}

static void *load(void *lib, const char *name, int *missing)
{
    void *p = dlsym(lib, name);
    if (p == NULL) {
        fprintf(stderr, "host: %s not found in the FMU library\n", name);
        *missing = 1;
    }
    return p;
}

/* file:///abs/path/resources with spaces as %20 (the only escape pythonfmu decodes);
   *has_dir tells whether that directory exists. */
static char *resource_uri(const char *fmu_dir, int *has_dir)
{
    char abs[PATH_MAX];
    const char *p;
    char *uri, *q;
    size_t n = 0;
    struct stat sb;
    if (realpath(fmu_dir, abs) == NULL || strlen(abs) + sizeof "/resources" > sizeof abs) return NULL;
    strcat(abs, "/resources");
    *has_dir = stat(abs, &sb) == 0 && S_ISDIR(sb.st_mode);
    for (p = abs; *p; ++p) n += (*p == ' ') ? 3 : 1;
    uri = malloc(sizeof "file://" + n);
    if (uri == NULL) return NULL;
    q = uri + sprintf(uri, "file://");
    for (p = abs; *p; ++p) {
        if (*p == ' ') { memcpy(q, "%20", 3); q += 3; }
        else *q++ = *p;
    }
    *q = '\0';
    return uri;
}

static fmi2Component instance = NULL;
static Api *api_for_cleanup = NULL;

/* Report a failed call and end the instance as the standard allows. */
static int fail(const char *call, fmi2Status s, double t)
{
    fprintf(stderr, "host: %s returned %s at t = %.17g\n", call, status_name(s), t);
    if (instance != NULL && api_for_cleanup != NULL && s != fmi2Fatal && s != fmi2Pending)
        api_for_cleanup->FreeInstance(instance);
    instance = NULL;
    return finish(1);
}

#define CHECK(call, expr, t)                                       \
    do {                                                           \
        fmi2Status st_ = (expr);                                   \
        if (st_ > fmi2Warning) return fail((call), st_, (t));      \
    } while (0)

int main(int argc, char **argv)
{
    const char *fmu_dir, *model_id, *guid;
    double stop, step, nd;
    long n_steps, n;
    RealSetting sets[MAX_VARS], ins[MAX_VARS];
    fmi2ValueReference outs[MAX_VARS], in_vrs[MAX_VARS];
    fmi2Real in_vals[MAX_VARS], values[MAX_VARS];
    const char *out_names[MAX_VARS];
    size_t n_sets = 0, n_ins = 0, n_outs = 0, i;
    int logging_on = 0, missing = 0, a;
    const char *uri_arg = NULL;
    char *uri, *lib_path;
    void *lib;
    Api api;
    fmi2CallbackFunctions callbacks;

    if (argc < 6) { usage(); return 2; }
    fmu_dir = argv[1];
    model_id = argv[2];
    guid = argv[3];
    if (!parse_double(argv[4], &stop) || !parse_double(argv[5], &step) || step <= 0 || stop < 0) {
        fputs("host: STOP_TIME and STEP must be finite numbers, STEP > 0, STOP_TIME >= 0\n", stderr);
        return 2;
    }
    nd = floor(stop / step + 0.5);
    if (nd > (double)LONG_MAX / 2 || fabs(nd * step - stop) > 1e-9 * (stop > step ? stop : step)) {
        fputs("host: STOP_TIME must be a whole number of STEPs\n", stderr);
        return 2;
    }
    n_steps = (long)nd;

    for (a = 6; a < argc; ++a) {
        const char *opt = argv[a];
        int takes_value = strcmp(opt, "--set") == 0 || strcmp(opt, "--in") == 0 ||
                          strcmp(opt, "--out") == 0 || strcmp(opt, "--resources") == 0;
        const char *val = NULL;
        if (takes_value) {
            if (a + 1 >= argc) { fprintf(stderr, "host: %s needs a value\n", opt); return 2; }
            val = argv[++a];
        }
        if (strcmp(opt, "--set") == 0 || strcmp(opt, "--in") == 0) {
            int is_set = opt[2] == 's';
            RealSetting *dst = is_set ? &sets[n_sets] : &ins[n_ins];
            if ((is_set ? n_sets : n_ins) >= MAX_VARS) { fputs("host: too many variables\n", stderr); return 2; }
            if (!parse_setting(val, dst)) {
                fprintf(stderr, "host: %s wants VR=VALUE, got '%s'\n", opt, val);
                return 2;
            }
            if (is_set) ++n_sets; else ++n_ins;
        } else if (strcmp(opt, "--out") == 0) {
            const char *rest;
            if (n_outs >= MAX_VARS) { fputs("host: too many outputs\n", stderr); return 2; }
            if (!parse_vr(val, &rest, &outs[n_outs]) || (*rest != '\0' && (*rest != '=' || rest[1] == '\0'))) {
                fprintf(stderr, "host: --out wants VR or VR=NAME, got '%s'\n", val);
                return 2;
            }
            out_names[n_outs++] = *rest == '=' ? rest + 1 : NULL;
        } else if (strcmp(opt, "--resources") == 0) {
            uri_arg = val;
        } else if (strcmp(opt, "--log") == 0) {
            logging_on = 1;
        } else if (strcmp(opt, "--exit-normally") == 0) {
            exit_normally = 1;
        } else {
            fprintf(stderr, "host: unknown option '%s'\n", opt);
            usage();
            return 2;
        }
    }
    for (i = 0; i < n_ins; ++i) { in_vrs[i] = ins[i].vr; in_vals[i] = ins[i].value; }

    lib_path = malloc(strlen(fmu_dir) + strlen(model_id) + sizeof("/binaries/linux64/.so"));
    if (lib_path == NULL) return 3;
    sprintf(lib_path, "%s/binaries/linux64/%s.so", fmu_dir, model_id);
    lib = dlopen(lib_path, RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) {
        fprintf(stderr, "host: cannot load %s: %s\n", lib_path, dlerror());
        return 3;
    }
    /* POSIX guarantees that dlsym's void * converts to a function pointer; writing it
       through a void ** keeps -pedantic quiet (ISO C alone does not allow that cast). */
#define LOAD(field, name) *(void **)(&api.field) = load(lib, name, &missing)
    LOAD(GetTypesPlatform, "fmi2GetTypesPlatform");
    LOAD(GetVersion, "fmi2GetVersion");
    LOAD(Instantiate, "fmi2Instantiate");
    LOAD(FreeInstance, "fmi2FreeInstance");
    LOAD(SetupExperiment, "fmi2SetupExperiment");
    LOAD(EnterInitializationMode, "fmi2EnterInitializationMode");
    LOAD(ExitInitializationMode, "fmi2ExitInitializationMode");
    LOAD(Terminate, "fmi2Terminate");
    LOAD(SetReal, "fmi2SetReal");
    LOAD(GetReal, "fmi2GetReal");
    LOAD(DoStep, "fmi2DoStep");
#undef LOAD
    if (missing) return finish(3);
    api_for_cleanup = &api;

    if (strcmp(api.GetVersion(), fmi2Version) != 0)
        fprintf(stderr, "host: warning: fmi2GetVersion() = '%s', expected '%s'\n", api.GetVersion(), fmi2Version);
    if (strcmp(api.GetTypesPlatform(), fmi2TypesPlatform) != 0) {
        fprintf(stderr, "host: fmi2GetTypesPlatform() = '%s', expected '%s'\n", api.GetTypesPlatform(), fmi2TypesPlatform);
        return finish(3);
    }

    if (uri_arg != NULL) {
        uri = malloc(strlen(uri_arg) + 1);
        if (uri != NULL) strcpy(uri, uri_arg);
    } else {
        int has_dir = 0;
        uri = resource_uri(fmu_dir, &has_dir);
        if (uri != NULL && !has_dir)
            /* pythonfmu 0.7 dereferences NULL in fmi2Instantiate when it finds no resources */
            fprintf(stderr, "host: note: no directory %s (fine for an FMU without resources;"
                            " a pythonfmu 0.7 FMU crashes in fmi2Instantiate without it)\n",
                    uri + strlen("file://"));
    }
    if (uri == NULL) { fprintf(stderr, "host: cannot make the resource URI of %s\n", fmu_dir); return finish(3); }

    callbacks.logger = logger;
    callbacks.allocateMemory = alloc_memory;
    callbacks.freeMemory = free_memory;
    callbacks.stepFinished = NULL;
    callbacks.componentEnvironment = NULL;

    instance = api.Instantiate(model_id, fmi2CoSimulation, guid, uri, &callbacks, fmi2False,
                               logging_on ? fmi2True : fmi2False);
    if (instance == NULL) {
        fprintf(stderr, "host: fmi2Instantiate returned NULL (resource location %s)\n", uri);
        return finish(1);
    }

    CHECK("fmi2SetupExperiment", api.SetupExperiment(instance, fmi2False, 0.0, 0.0, fmi2True, stop), 0.0);
    for (i = 0; i < n_sets; ++i)
        CHECK("fmi2SetReal (--set)", api.SetReal(instance, &sets[i].vr, 1, &sets[i].value), 0.0);
    if (n_ins > 0) CHECK("fmi2SetReal (--in)", api.SetReal(instance, in_vrs, n_ins, in_vals), 0.0);
    CHECK("fmi2EnterInitializationMode", api.EnterInitializationMode(instance), 0.0);
    CHECK("fmi2ExitInitializationMode", api.ExitInitializationMode(instance), 0.0);

    fputs("time", stdout);
    for (i = 0; i < n_outs; ++i) {
        if (out_names[i] != NULL) printf(",%s", out_names[i]);
        else printf(",vr%lu", (unsigned long)outs[i]);
    }
    putchar('\n');

    for (n = 0;; ++n) {
        double t = (double)n * step;
        if (n_outs > 0) CHECK("fmi2GetReal", api.GetReal(instance, outs, n_outs, values), t);
        printf("%.17g", t);
        for (i = 0; i < n_outs; ++i) printf(",%.17g", values[i]);
        putchar('\n');
        if (n == n_steps) break;
        if (n_ins > 0) CHECK("fmi2SetReal (--in)", api.SetReal(instance, in_vrs, n_ins, in_vals), t);
        CHECK("fmi2DoStep", api.DoStep(instance, t, step, fmi2True), t);
    }
    if (fflush(stdout) != 0) { perror("host: stdout"); return finish(1); }

    CHECK("fmi2Terminate", api.Terminate(instance), stop);
    api.FreeInstance(instance);
    instance = NULL;
    free(uri);
    free(lib_path);
    dlclose(lib);
    return finish(0);
}
