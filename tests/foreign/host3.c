/*
 * host3.c -- a tiny FMI 3.0 co-simulation master, written in C (no Python), the FMI 3 twin of host.c.
 *
 * Usage:
 *   host3 FMU_DIR MODEL_IDENTIFIER TOKEN STOP_TIME STEP [--in VR=VALUE] ... [--out VR[=NAME]] ... [--log]
 *
 *   FMU_DIR/binaries/x86_64-linux/MODEL_IDENTIFIER.so is loaded; the resources folder passed is
 *   FMU_DIR/resources/ (a native path, as FMI 3 has it). TOKEN is the instantiationToken. The host takes
 *   N = round(STOP_TIME / STEP) steps at t = n * STEP; --in sets a constant Float64 input before
 *   fmi3EnterInitializationMode and before every fmi3DoStep; --out prints a Float64 as a CSV column.
 *
 * Output (stdout): "time,NAME,..." and N + 1 rows written with %.17g (t = 0 after
 * fmi3ExitInitializationMode, then after each step). Log messages go to stderr.
 * Exit status: 0 success; 1 an FMI call answered worse than fmi3Warning; 2 usage; 3 loading failed.
 *
 * Build: cc -std=c99 -Wall -Wextra -pedantic -O2 -I<fmpy>/c-code host3.c -o host3 -ldl -lm
 */
#define _XOPEN_SOURCE 700

#include <dlfcn.h>
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3FunctionTypes.h"

#define MAX_VARS 256

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message)
{
    (void)env;
    fprintf(stderr, "[%d] %s: %s\n", (int)status, category ? category : "", message ? message : "");
}

static void *sym(void *lib, const char *name)
{
    void *f = dlsym(lib, name);
    if (!f) {
        fprintf(stderr, "host3: %s not found: %s\n", name, dlerror());
        exit(3);
    }
    return f;
}

#define CHECK(call, what, t)                                                               \
    do {                                                                                   \
        fmi3Status st_ = (call);                                                           \
        if (st_ > fmi3Warning) {                                                           \
            fprintf(stderr, "host3: %s returned %d at t = %.17g\n", what, (int)st_, (t));  \
            return 1;                                                                      \
        }                                                                                  \
    } while (0)

int main(int argc, char **argv)
{
    char lib_path[PATH_MAX + 256], resources[PATH_MAX + 16], dir[PATH_MAX];
    fmi3ValueReference in_vr[MAX_VARS], out_vr[MAX_VARS];
    fmi3Float64 in_val[MAX_VARS], out_val[MAX_VARS];
    const char *out_name[MAX_VARS];
    size_t n_in = 0, n_out = 0, i;
    int log_on = 0, k;
    double stop, step;
    long n_steps, n;
    void *lib;
    fmi3Instance inst;
    if (argc < 6) {
        fprintf(stderr, "usage: host3 FMU_DIR MODEL_IDENTIFIER TOKEN STOP_TIME STEP [--in VR=V] [--out VR=NAME] "
                        "[--log]\n");
        return 2;
    }
    stop = atof(argv[4]);
    step = atof(argv[5]);
    n_steps = lround(stop / step);
    if (!(step > 0) || n_steps < 1 || fabs(n_steps * step - stop) > 1e-9 * stop) {
        fprintf(stderr, "host3: STOP_TIME %s is not a whole number of steps %s\n", argv[4], argv[5]);
        return 2;
    }
    for (k = 6; k < argc; k++) {
        if (strcmp(argv[k], "--log") == 0) {
            log_on = 1;
        } else if (k + 1 < argc && strcmp(argv[k], "--in") == 0 && n_in < MAX_VARS) {
            char *eq = strchr(argv[++k], '=');
            if (!eq) return 2;
            in_vr[n_in] = (fmi3ValueReference)strtoul(argv[k], NULL, 10);
            in_val[n_in++] = atof(eq + 1);
        } else if (k + 1 < argc && strcmp(argv[k], "--out") == 0 && n_out < MAX_VARS) {
            char *eq = strchr(argv[++k], '=');
            out_vr[n_out] = (fmi3ValueReference)strtoul(argv[k], NULL, 10);
            out_name[n_out++] = eq ? eq + 1 : argv[k];
        } else {
            fprintf(stderr, "host3: unknown option %s\n", argv[k]);
            return 2;
        }
    }
    if (!realpath(argv[1], dir)) {
        fprintf(stderr, "host3: %s: no such folder\n", argv[1]);
        return 2;
    }
    snprintf(lib_path, sizeof lib_path, "%s/binaries/x86_64-linux/%s.so", dir, argv[2]);
    snprintf(resources, sizeof resources, "%s/resources/", dir);
    lib = dlopen(lib_path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "host3: dlopen: %s\n", dlerror());
        return 3;
    }
    {
        /* POSIX guarantees that dlsym's void * converts to a function pointer; written through a
         * void ** so that ISO C's pedantic check has no cast to object */
        fmi3InstantiateCoSimulationTYPE *instantiate;
        fmi3EnterInitializationModeTYPE *enter;
        fmi3ExitInitializationModeTYPE *exit_init;
        fmi3SetFloat64TYPE *set;
        fmi3GetFloat64TYPE *get;
        fmi3DoStepTYPE *do_step;
        fmi3TerminateTYPE *terminate;
        fmi3FreeInstanceTYPE *free_instance;
        *(void **)(&instantiate) = sym(lib, "fmi3InstantiateCoSimulation");
        *(void **)(&enter) = sym(lib, "fmi3EnterInitializationMode");
        *(void **)(&exit_init) = sym(lib, "fmi3ExitInitializationMode");
        *(void **)(&set) = sym(lib, "fmi3SetFloat64");
        *(void **)(&get) = sym(lib, "fmi3GetFloat64");
        *(void **)(&do_step) = sym(lib, "fmi3DoStep");
        *(void **)(&terminate) = sym(lib, "fmi3Terminate");
        *(void **)(&free_instance) = sym(lib, "fmi3FreeInstance");
        inst = instantiate(argv[2], argv[3], resources, fmi3False, log_on ? fmi3True : fmi3False, fmi3False, fmi3False,
                           NULL, 0, NULL, logger, NULL);
        if (!inst) {
            fprintf(stderr, "host3: fmi3InstantiateCoSimulation returned NULL\n");
            return 1;
        }
        if (n_in) CHECK(set(inst, in_vr, n_in, in_val, n_in), "fmi3SetFloat64", 0.0);
        CHECK(enter(inst, fmi3False, 0.0, 0.0, fmi3True, stop), "fmi3EnterInitializationMode", 0.0);
        CHECK(exit_init(inst), "fmi3ExitInitializationMode", 0.0);
        printf("time");
        for (i = 0; i < n_out; i++) printf(",%s", out_name[i]);
        printf("\n");
        for (n = 0;; n++) {
            double t = (double)n * step;
            fmi3Boolean event = fmi3False, end = fmi3False, early = fmi3False;
            fmi3Float64 last = 0.0;
            if (n_out) CHECK(get(inst, out_vr, n_out, out_val, n_out), "fmi3GetFloat64", t);
            printf("%.17g", t);
            for (i = 0; i < n_out; i++) printf(",%.17g", out_val[i]);
            printf("\n");
            if (n == n_steps) break;
            if (n_in) CHECK(set(inst, in_vr, n_in, in_val, n_in), "fmi3SetFloat64", t);
            CHECK(do_step(inst, t, step, fmi3True, &event, &end, &early, &last), "fmi3DoStep", t);
            if (event || end || early || last != t + step) {
                fprintf(stderr, "host3: fmi3DoStep at t = %.17g: eventHandlingNeeded %d, terminateSimulation %d, "
                        "earlyReturn %d, lastSuccessfulTime %.17g\n", t, (int)event, (int)end, (int)early, last);
                return 1;
            }
        }
        CHECK(terminate(inst), "fmi3Terminate", stop);
        free_instance(inst);
    }
    dlclose(lib);
    return 0;
}
