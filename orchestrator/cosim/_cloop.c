/* The master's macro-step loop in C (orchestrator/cosim/cloop.py calls it through ctypes).
 *
 * It does what loop.PythonLoop does (both fed from the same StepRecords), in the same order and
 * with the same arithmetic: per macro step and per FMU (in the system's order) copy the connected outputs into the
 * inputs (converted ones as a * v + b), fmi2SetReal, fmi2DoStep, fmi2GetReal (Jacobi: every
 * fmi2DoStep, then every fmi2GetReal), then record one row. It only saves the interpreter's
 * and ctypes' cost per call. Built by pip as an optional extension: without a C compiler the
 * master runs its Python loop, with the same results.
 *
 * Compiled with -ffp-contract=off: a * v + b must not become a fused multiply-add, so that the
 * results equal the Python loop's bit for bit.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stdbool.h>
#include <stddef.h>

#ifdef _WIN32
#define EXPORT __declspec(dllexport)
#else
#define EXPORT __attribute__((visibility("default")))
#endif

/* Raised whenever the signature of suspension_steps changes: cloop.py refuses a binary built
 * from another version of this file (an editable install not rebuilt) rather than call it wrongly. */
EXPORT int suspension_cloop_version(void) { return 3; }

typedef int (*set_real_t)(void *, const unsigned int *, size_t, const double *);
typedef int (*do_step_t)(void *, double, double, int);
typedef int (*get_real_t)(void *, const unsigned int *, size_t, double *);
/* FMI 3: fmi3SetFloat64/fmi3GetFloat64 take nValues too, fmi3DoStep four out-arguments (fmi3Boolean is bool) */
typedef int (*set3_t)(void *, const unsigned int *, size_t, const double *, size_t);
typedef int (*do_step3_t)(void *, double, double, bool, bool *, bool *, bool *, double *);
typedef int (*get3_t)(void *, const unsigned int *, size_t, double *, size_t);

static int set_in(long long kind, void *f, void *c, const unsigned int *vr, size_t n, const double *v)
{
    return kind == 3 ? ((set3_t)f)(c, vr, n, v, n) : ((set_real_t)f)(c, vr, n, v);
}

static int get_out(long long kind, void *f, void *c, const unsigned int *vr, size_t n, double *v)
{
    return kind == 3 ? ((get3_t)f)(c, vr, n, v, n) : ((get_real_t)f)(c, vr, n, v);
}

static int step(long long kind, void *f, void *c, double t, double h)
{
    bool event = false, terminate = false, early = false;
    double last = t;
    return kind == 3 ? ((do_step3_t)f)(c, t, h, true, &event, &terminate, &early, &last) : ((do_step_t)f)(c, t, h, 1);
}

/* Steps n0 .. n1-1; the row of tick m is rows + (m - row0) * n_cols (the recording block starts at
 * tick row0); kinds[i] is the FMI version of FMU i's functions (2 or 3). Returns the number of the step
 * that failed, or n1. On failure fail[0] = FMU index, fail[1] = call (0 set, 1 step, 2 get), fail[2] = status. */
EXPORT long long suspension_steps(long long n0, long long n1, double h, int jacobi, long long nf,
                                  void *const *comps, const long long *kinds, void *const *sets, void *const *steps, void *const *gets,
                                  const unsigned int *const *in_vr, const long long *n_in, double *const *in_val,
                                  const unsigned int *const *out_vr, const long long *n_out, double *const *out_val,
                                  const long long *cp_start, double *const *cp_dst, double *const *cp_src,
                                  const long long *cv_start, double *const *cv_dst, double *const *cv_src,
                                  const double *cv_a, const double *cv_b,
                                  double *rows, long long row0, long long n_cols, double *const *col_src,
                                  long long *fail)
{
    for (long long n = n0; n < n1; n++) {
        const double t = (double)n * h;
        for (long long i = 0; i < nf; i++) {
            for (long long c = cp_start[i]; c < cp_start[i + 1]; c++)
                *cp_dst[c] = *cp_src[c];
            for (long long c = cv_start[i]; c < cv_start[i + 1]; c++)
                *cv_dst[c] = cv_a[c] * *cv_src[c] + cv_b[c];
            if (n_in[i] > 0) {
                int st = set_in(kinds[i], sets[i], comps[i], in_vr[i], (size_t)n_in[i], in_val[i]);
                if (st > 1) { fail[0] = i; fail[1] = 0; fail[2] = st; return n; }
            }
            if (!jacobi) {
                int st = step(kinds[i], steps[i], comps[i], t, h);
                if (st > 1) { fail[0] = i; fail[1] = 1; fail[2] = st; return n; }
                if (n_out[i] > 0) {
                    st = get_out(kinds[i], gets[i], comps[i], out_vr[i], (size_t)n_out[i], out_val[i]);
                    if (st > 1) { fail[0] = i; fail[1] = 2; fail[2] = st; return n; }
                }
            }
        }
        if (jacobi) {
            for (long long i = 0; i < nf; i++) {
                int st = step(kinds[i], steps[i], comps[i], t, h);
                if (st > 1) { fail[0] = i; fail[1] = 1; fail[2] = st; return n; }
            }
            for (long long i = 0; i < nf; i++) {
                if (n_out[i] > 0) {
                    int st = get_out(kinds[i], gets[i], comps[i], out_vr[i], (size_t)n_out[i], out_val[i]);
                    if (st > 1) { fail[0] = i; fail[1] = 2; fail[2] = st; return n; }
                }
            }
        }
        double *row = rows + (n + 1 - row0) * n_cols;
        for (long long k = 0; k < n_cols; k++)
            row[k] = *col_src[k];
    }
    return n1;
}

static struct PyModuleDef cloop_module = {PyModuleDef_HEAD_INIT, "_cloop",
                                          "The master's macro-step loop in C (called through ctypes).", -1, NULL};

PyMODINIT_FUNC PyInit__cloop(void) { return PyModule_Create(&cloop_module); }
