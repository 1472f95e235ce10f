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
 *   --set-string VR=TEXT  fmi2SetString(VR, TEXT) with --set's timing
 *   --in VR=VALUE     a constant Real input: set with --set's timing and again
 *                     before every fmi2DoStep
 *   --out VR[=NAME]   print Real VR as a CSV column, in the order given; NAME is its
 *                     header (default "vrVR")
 *   --log             fmi2Instantiate(..., loggingOn = fmi2True)
 *   --resources URI   pass URI as fmuResourceLocation instead of the default
 *                     file:///<absolute FMU_DIR>/resources (spaces written %20)
 *   --instances K     K instances of the FMU in lockstep (same calls); the CSV is the
 *                     first one's, and every other must give the same numbers (else exit 1)
 *   --cycles K        the whole run K times in this process: dlopen, instantiate, run,
 *                     free, dlclose; the CSV is printed once, and every cycle must give
 *                     the same numbers (else exit 1)
 *   --also DIR,MODEL,GUID  another FMU (its own library) instantiated, initialised and
 *                     stepped beside the first with its start values; its statuses are
 *                     checked like the first's, nothing of it is printed
 *   --exit-fast       end with fflush + _Exit() instead of returning from main, see "Exit"
 *
 * Output (stdout): a header line "time,NAME,..." and then N + 1 rows "t,v1,v2,..."
 * (t = 0 after fmi2ExitInitializationMode, then after each step), all numbers
 * written with %.17g.  FMU log messages go to stderr: the message is a printf format
 * with its arguments, as FMI 2 defines it.
 *
 * Exit status: 0 success; 1 an FMI call returned a status worse than fmi2Warning
 * (message on stderr naming the call and the time), or instances/cycles disagreed;
 * 2 usage error; 3 the shared library or one of its functions could not be loaded.
 *
 * Exit: the host frees every instance, dlcloses every library and returns from main,
 * so atexit handlers and library destructors run.  A pythonfmu 0.7 binary (not the
 * bundle's own runtime) aborts the process there: it cannot be unloaded and at exit it
 * destroys its static interpreter state twice (heap corruption, SIGABRT, status 134,
 * after all the output).  --exit-fast skips that teardown for such a binary.
 *
 * Portable C99 plus POSIX (dlopen, realpath).  Build:
 *   cc -std=c99 -Wall -Wextra -pedantic -O2 -I<fmpy>/c-code host.c -o host -ldl -lm
 */
#define _XOPEN_SOURCE 700 /* POSIX.1-2008 with XSI: realpath, PATH_MAX */

#include <dlfcn.h>
#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "fmi2Functions.h"

#define MAX_VARS 256
#define MAX_INSTANCES 8
#define MAX_ALSO 8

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
    fmi2SetStringTYPE *SetString;
    fmi2GetRealTYPE *GetReal;
    fmi2DoStepTYPE *DoStep;
} Api;

/* One loaded FMU library and its instances. */
typedef struct {
    const char *dir, *model, *guid;
    void *lib;
    Api api;
    fmi2Component inst[MAX_INSTANCES];
    int n_inst;
} Fmu;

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

/* The FMU's logger: `message` is a printf format with the arguments that follow (FMI 2). */
static void logger(fmi2ComponentEnvironment env, fmi2String instanceName, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    char text[8192];
    va_list ap;
    (void)env;
    text[0] = '\0';
    if (message) {
        va_start(ap, message);
        vsnprintf(text, sizeof text, message, ap);
        va_end(ap);
    }
    fprintf(stderr, "[%s] %s [%s]: %s\n", status_name(status),
            instanceName ? instanceName : "?", category ? category : "", text);
}

static void *alloc_memory(size_t nobj, size_t size) { return calloc(nobj, size); }
static void free_memory(void *obj) { free(obj); }

static void usage(void)
{
    fputs("usage: host FMU_DIR MODEL_IDENTIFIER GUID STOP_TIME STEP"
          " [--set VR=VALUE] [--set-string VR=TEXT] [--in VR=VALUE] [--out VR[=NAME]] [--log] [--resources URI]"
          " [--instances K] [--cycles K] [--also DIR,MODEL,GUID] [--exit-fast]\n"
          "(see the comment at the top of host.c)\n", stderr);
}

static int parse_double(const char *s, double *out)
{
    char *end;
    errno = 0;
    *out = strtod(s, &end);
    return errno == 0 && end != s && *end == '\0' && isfinite(*out);
}

static int parse_count(const char *s, int max, int *out)
{
    char *end;
    long v;
    errno = 0;
    v = strtol(s, &end, 10);
    if (errno != 0 || end == s || *end != '\0' || v < 1 || v > max) return 0;
    *out = (int)v;
    return 1;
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

/* file:///abs/path/resources with spaces as %20; *has_dir tells whether that directory exists. */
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

/* dlopen the library of `f` and find its functions; 0, or 3 (exit status) on failure. */
static int load(Fmu *f)
{
    char *path = malloc(strlen(f->dir) + strlen(f->model) + sizeof "/binaries/linux64/.so");
    int missing = 0;
    if (path == NULL) return 3;
    sprintf(path, "%s/binaries/linux64/%s.so", f->dir, f->model);
    f->lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (f->lib == NULL) {
        fprintf(stderr, "host: cannot load %s: %s\n", path, dlerror());
        free(path);
        return 3;
    }
    free(path);
    /* POSIX guarantees that dlsym's void * converts to a function pointer; writing it
       through a void ** keeps -pedantic quiet (ISO C alone does not allow that cast). */
#define LOAD(field, name)                                                            \
    if ((*(void **)(&f->api.field) = dlsym(f->lib, name)) == NULL) {                 \
        fprintf(stderr, "host: %s not found in the library of %s\n", name, f->model); \
        missing = 1;                                                                  \
    }
    LOAD(GetTypesPlatform, "fmi2GetTypesPlatform");
    LOAD(GetVersion, "fmi2GetVersion");
    LOAD(Instantiate, "fmi2Instantiate");
    LOAD(FreeInstance, "fmi2FreeInstance");
    LOAD(SetupExperiment, "fmi2SetupExperiment");
    LOAD(EnterInitializationMode, "fmi2EnterInitializationMode");
    LOAD(ExitInitializationMode, "fmi2ExitInitializationMode");
    LOAD(Terminate, "fmi2Terminate");
    LOAD(SetReal, "fmi2SetReal");
    LOAD(SetString, "fmi2SetString");
    LOAD(GetReal, "fmi2GetReal");
    LOAD(DoStep, "fmi2DoStep");
#undef LOAD
    if (missing) return 3;
    if (strcmp(f->api.GetVersion(), fmi2Version) != 0)
        fprintf(stderr, "host: warning: fmi2GetVersion() = '%s', expected '%s'\n", f->api.GetVersion(), fmi2Version);
    if (strcmp(f->api.GetTypesPlatform(), fmi2TypesPlatform) != 0) {
        fprintf(stderr, "host: fmi2GetTypesPlatform() = '%s', expected '%s'\n", f->api.GetTypesPlatform(),
                fmi2TypesPlatform);
        return 3;
    }
    return 0;
}

/* Free every instance of `f` (after a failure, all but those that returned Fatal) and unload it. */
static void unload(Fmu *f)
{
    int k;
    for (k = 0; k < f->n_inst; ++k)
        if (f->inst[k] != NULL) f->api.FreeInstance(f->inst[k]);
    f->n_inst = 0;
    if (f->lib != NULL) dlclose(f->lib);
    f->lib = NULL;
}

typedef struct {
    double stop, step;
    long n_steps;
    RealSetting sets[MAX_VARS];
    fmi2ValueReference string_vrs[MAX_VARS];
    const char *strings[MAX_VARS];
    size_t n_strings;
    fmi2ValueReference outs[MAX_VARS], in_vrs[MAX_VARS];
    fmi2Real in_vals[MAX_VARS];
    const char *out_names[MAX_VARS];
    size_t n_sets, n_ins, n_outs;
    int logging_on, instances, cycles, exit_fast;
    const char *uri_arg;
    Fmu main;
    Fmu also[MAX_ALSO];
    int n_also;
} Run;

static const fmi2CallbackFunctions callbacks = {logger, alloc_memory, free_memory, NULL, NULL};

#define CHECK(call, f, k, expr, t)                                                                    \
    do {                                                                                              \
        fmi2Status st_ = (expr);                                                                      \
        if (st_ > fmi2Warning) {                                                                      \
            fprintf(stderr, "host: %s (%s #%d) returned %s at t = %.17g\n", (call), (f)->model, (k) + 1, \
                    status_name(st_), (double)(t));                                                   \
            if (st_ == fmi2Fatal || st_ == fmi2Pending) (f)->inst[k] = NULL;                          \
            return 1;                                                                                 \
        }                                                                                             \
    } while (0)

/* Instantiate and initialise the instances of `f`; `main_fmu` gets the --set/--in values. */
static int start(Run *r, Fmu *f, int n_inst, int main_fmu)
{
    int has_dir = 0, k;
    size_t i;
    char *uri;
    if (main_fmu && r->uri_arg != NULL) {
        uri = malloc(strlen(r->uri_arg) + 1);
        if (uri != NULL) strcpy(uri, r->uri_arg);
    } else {
        uri = resource_uri(f->dir, &has_dir);
        if (uri != NULL && !has_dir)
            fprintf(stderr, "host: note: no directory %s (fine for an FMU without resources)\n",
                    uri + strlen("file://"));
    }
    if (uri == NULL) { fprintf(stderr, "host: cannot make the resource URI of %s\n", f->dir); return 3; }
    for (k = 0; k < n_inst; ++k) {
        char name[256];
        if (k == 0) snprintf(name, sizeof name, "%s", f->model);
        else snprintf(name, sizeof name, "%s#%d", f->model, k + 1);
        f->inst[k] = f->api.Instantiate(name, fmi2CoSimulation, f->guid, uri, &callbacks, fmi2False,
                                        r->logging_on ? fmi2True : fmi2False);
        f->n_inst = k + 1;
        if (f->inst[k] == NULL) {
            fprintf(stderr, "host: fmi2Instantiate returned NULL (resource location %s)\n", uri);
            free(uri);
            return 1;
        }
    }
    free(uri);
    for (k = 0; k < n_inst; ++k) {
        CHECK("fmi2SetupExperiment", f, k, f->api.SetupExperiment(f->inst[k], fmi2False, 0.0, 0.0, fmi2True, r->stop),
              0.0);
        if (main_fmu) {
            for (i = 0; i < r->n_sets; ++i)
                CHECK("fmi2SetReal (--set)", f, k, f->api.SetReal(f->inst[k], &r->sets[i].vr, 1, &r->sets[i].value),
                      0.0);
            if (r->n_ins > 0)
                CHECK("fmi2SetReal (--in)", f, k, f->api.SetReal(f->inst[k], r->in_vrs, r->n_ins, r->in_vals), 0.0);
            for (i = 0; i < r->n_strings; ++i)
                CHECK("fmi2SetString (--set-string)", f, k,
                      f->api.SetString(f->inst[k], &r->string_vrs[i], 1, &r->strings[i]), 0.0);
        }
        CHECK("fmi2EnterInitializationMode", f, k, f->api.EnterInitializationMode(f->inst[k]), 0.0);
        CHECK("fmi2ExitInitializationMode", f, k, f->api.ExitInitializationMode(f->inst[k]), 0.0);
    }
    return 0;
}

/* One whole run; the first instance's outputs go to `rows` ((n_steps + 1) * n_outs values). */
static int run_once(Run *r, double *rows)
{
    long n;
    int k, j, rc;
    size_t i;
    fmi2Real values[MAX_VARS];
    Fmu *f = &r->main;
    if ((rc = load(f)) != 0) return rc;
    for (j = 0; j < r->n_also; ++j)
        if ((rc = load(&r->also[j])) != 0) return rc;
    if ((rc = start(r, f, r->instances, 1)) != 0) return rc;
    for (j = 0; j < r->n_also; ++j)
        if ((rc = start(r, &r->also[j], 1, 0)) != 0) return rc;
    for (n = 0;; ++n) {
        double t = (double)n * r->step;
        for (k = 0; k < f->n_inst; ++k) {
            if (r->n_outs > 0) CHECK("fmi2GetReal", f, k, f->api.GetReal(f->inst[k], r->outs, r->n_outs, values), t);
            for (i = 0; i < r->n_outs; ++i) {
                double *cell = &rows[(size_t)n * r->n_outs + i];
                if (k == 0) {
                    *cell = values[i];
                } else if (memcmp(cell, &values[i], sizeof *cell) != 0) {
                    fprintf(stderr, "host: instance #%d differs from #1 at t = %.17g (vr %lu: %.17g, %.17g)\n", k + 1,
                            t, (unsigned long)r->outs[i], values[i], *cell);
                    return 1;
                }
            }
        }
        if (n == r->n_steps) break;
        for (k = 0; k < f->n_inst; ++k) {
            if (r->n_ins > 0)
                CHECK("fmi2SetReal (--in)", f, k, f->api.SetReal(f->inst[k], r->in_vrs, r->n_ins, r->in_vals), t);
            CHECK("fmi2DoStep", f, k, f->api.DoStep(f->inst[k], t, r->step, fmi2True), t);
        }
        for (j = 0; j < r->n_also; ++j)
            CHECK("fmi2DoStep", &r->also[j], 0, r->also[j].api.DoStep(r->also[j].inst[0], t, r->step, fmi2True), t);
    }
    for (k = 0; k < f->n_inst; ++k) CHECK("fmi2Terminate", f, k, f->api.Terminate(f->inst[k]), r->stop);
    for (j = 0; j < r->n_also; ++j)
        CHECK("fmi2Terminate", &r->also[j], 0, r->also[j].api.Terminate(r->also[j].inst[0]), r->stop);
    return 0;
}

static Run run; /* static: a few MB of settings */

int main(int argc, char **argv)
{
    double nd;
    long n;
    size_t i;
    int a, c, rc = 0;
    RealSetting ins[MAX_VARS];
    double *rows = NULL, *first = NULL;
    Run *r = &run;

    if (argc < 6) { usage(); return 2; }
    r->main.dir = argv[1];
    r->main.model = argv[2];
    r->main.guid = argv[3];
    r->instances = r->cycles = 1;
    if (!parse_double(argv[4], &r->stop) || !parse_double(argv[5], &r->step) || r->step <= 0 || r->stop < 0) {
        fputs("host: STOP_TIME and STEP must be finite numbers, STEP > 0, STOP_TIME >= 0\n", stderr);
        return 2;
    }
    nd = floor(r->stop / r->step + 0.5);
    if (nd > 1e9 || fabs(nd * r->step - r->stop) > 1e-9 * (r->stop > r->step ? r->stop : r->step)) {
        fputs("host: STOP_TIME must be a whole number of STEPs\n", stderr);
        return 2;
    }
    r->n_steps = (long)nd;

    for (a = 6; a < argc; ++a) {
        const char *opt = argv[a];
        int takes_value = strcmp(opt, "--set") == 0 || strcmp(opt, "--in") == 0 || strcmp(opt, "--out") == 0 ||
                          strcmp(opt, "--resources") == 0 || strcmp(opt, "--instances") == 0 ||
                          strcmp(opt, "--cycles") == 0 || strcmp(opt, "--also") == 0 ||
                          strcmp(opt, "--set-string") == 0;
        const char *val = NULL;
        if (takes_value) {
            if (a + 1 >= argc) { fprintf(stderr, "host: %s needs a value\n", opt); return 2; }
            val = argv[++a];
        }
        if (strcmp(opt, "--set") == 0 || strcmp(opt, "--in") == 0) {
            int is_set = opt[2] == 's';
            RealSetting *dst = is_set ? &r->sets[r->n_sets] : &ins[r->n_ins];
            if ((is_set ? r->n_sets : r->n_ins) >= MAX_VARS) { fputs("host: too many variables\n", stderr); return 2; }
            if (!parse_setting(val, dst)) {
                fprintf(stderr, "host: %s wants VR=VALUE, got '%s'\n", opt, val);
                return 2;
            }
            if (is_set) ++r->n_sets; else ++r->n_ins;
        } else if (strcmp(opt, "--set-string") == 0) {
            const char *rest;
            if (r->n_strings >= MAX_VARS) { fputs("host: too many strings\n", stderr); return 2; }
            if (!parse_vr(val, &rest, &r->string_vrs[r->n_strings]) || *rest != '=') {
                fprintf(stderr, "host: --set-string wants VR=TEXT, got '%s'\n", val);
                return 2;
            }
            r->strings[r->n_strings++] = rest + 1;
        } else if (strcmp(opt, "--out") == 0) {
            const char *rest;
            if (r->n_outs >= MAX_VARS) { fputs("host: too many outputs\n", stderr); return 2; }
            if (!parse_vr(val, &rest, &r->outs[r->n_outs]) || (*rest != '\0' && (*rest != '=' || rest[1] == '\0'))) {
                fprintf(stderr, "host: --out wants VR or VR=NAME, got '%s'\n", val);
                return 2;
            }
            r->out_names[r->n_outs++] = *rest == '=' ? rest + 1 : NULL;
        } else if (strcmp(opt, "--resources") == 0) {
            r->uri_arg = val;
        } else if (strcmp(opt, "--instances") == 0 || strcmp(opt, "--cycles") == 0) {
            int is_inst = opt[2] == 'i';
            if (!parse_count(val, is_inst ? MAX_INSTANCES : 100000, is_inst ? &r->instances : &r->cycles)) {
                fprintf(stderr, "host: %s wants a count from 1 to %d, got '%s'\n", opt, is_inst ? MAX_INSTANCES : 100000,
                        val);
                return 2;
            }
        } else if (strcmp(opt, "--also") == 0) {
            char *spec, *c1, *c2;
            Fmu *f = &r->also[r->n_also];
            if (r->n_also >= MAX_ALSO) { fputs("host: too many --also\n", stderr); return 2; }
            spec = malloc(strlen(val) + 1);
            if (spec == NULL) return 2;
            strcpy(spec, val);
            c1 = strchr(spec, ',');
            c2 = c1 ? strchr(c1 + 1, ',') : NULL;
            if (!c1 || !c2 || strchr(c2 + 1, ',')) {
                fprintf(stderr, "host: --also wants DIR,MODEL,GUID, got '%s'\n", val);
                free(spec);
                return 2;
            }
            *c1 = *c2 = '\0';
            f->dir = spec; /* kept until exit: model and guid point into it */
            f->model = c1 + 1;
            f->guid = c2 + 1;
            ++r->n_also;
        } else if (strcmp(opt, "--log") == 0) {
            r->logging_on = 1;
        } else if (strcmp(opt, "--exit-fast") == 0) {
            r->exit_fast = 1;
        } else {
            fprintf(stderr, "host: unknown option '%s'\n", opt);
            usage();
            return 2;
        }
    }
    for (i = 0; i < r->n_ins; ++i) { r->in_vrs[i] = ins[i].vr; r->in_vals[i] = ins[i].value; }

    rows = calloc((size_t)(r->n_steps + 1) * (r->n_outs ? r->n_outs : 1), sizeof *rows);
    first = r->cycles > 1 ? calloc((size_t)(r->n_steps + 1) * (r->n_outs ? r->n_outs : 1), sizeof *first) : NULL;
    if (rows == NULL || (r->cycles > 1 && first == NULL)) { fputs("host: out of memory\n", stderr); return 2; }
    for (c = 0; c < r->cycles && rc == 0; ++c) {
        int j;
        rc = run_once(r, rows);
        unload(&r->main);
        for (j = 0; j < r->n_also; ++j) unload(&r->also[j]);
        if (rc == 0 && r->cycles > 1) {
            size_t bytes = (size_t)(r->n_steps + 1) * r->n_outs * sizeof *rows;
            if (c == 0) memcpy(first, rows, bytes);
            else if (memcmp(first, rows, bytes) != 0) {
                fprintf(stderr, "host: cycle %d gave other numbers than cycle 1\n", c + 1);
                rc = 1;
            }
        }
    }
    if (rc == 0) {
        fputs("time", stdout);
        for (i = 0; i < r->n_outs; ++i) {
            if (r->out_names[i] != NULL) printf(",%s", r->out_names[i]);
            else printf(",vr%lu", (unsigned long)r->outs[i]);
        }
        putchar('\n');
        for (n = 0; n <= r->n_steps; ++n) {
            printf("%.17g", (double)n * r->step);
            for (i = 0; i < r->n_outs; ++i) printf(",%.17g", rows[(size_t)n * r->n_outs + i]);
            putchar('\n');
        }
        if (fflush(stdout) != 0) { perror("host: stdout"); rc = 1; }
    }
    free(rows);
    free(first);
    for (a = 0; a < r->n_also; ++a) free((char *)r->also[a].dir);
    if (r->exit_fast) {
        fflush(stdout);
        fflush(stderr);
        _Exit(rc);
    }
    return rc;
}
