/* The master's macro-step loop in C (orchestrator/cosim/cloop.py calls it through ctypes), and what
 * the recorders of a streamed run do to each block off the stepping thread: its rows as CSV text
 * (the shortest decimal that reads back as the same double) and the KPIs' sums and extremes with
 * the comfort filter's recursion (orchestrator/results.py, orchestrator/analysis/kpis.py).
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
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <errno.h>
#ifdef _WIN32
#include <io.h>
#define WRITE(fd, p, n) _write(fd, p, (unsigned int)(n))
typedef int write_result;
#else
#include <unistd.h>
#define WRITE(fd, p, n) write(fd, p, (size_t)(n))
typedef ssize_t write_result;
#endif

#ifdef _WIN32
#define EXPORT __declspec(dllexport)
#else
#define EXPORT __attribute__((visibility("default")))
#endif

/* Raised whenever the signature of suspension_steps changes: cloop.py refuses a binary built
 * from another version of this file (an editable install not rebuilt) rather than call it wrongly. */
EXPORT int suspension_cloop_version(void) { return 5; }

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

/* The GIL around the calls of FMU i: called with the GIL held (cloop.py calls through ctypes.PyDLL when
 * some FMU may be called so), release[i] says to let it go for FMU i's calls (an FMU that does not say
 * its calls take the GIL in the calling thread alone: one that may wait on a thread of its own that logs
 * through the master's Python callback); called without it (ctypes.CDLL), every release[i] is 0. */
#define RELEASED(i, call)                                      \
    do {                                                       \
        if (release[i]) {                                      \
            PyThreadState *saved_ = PyEval_SaveThread();       \
            call;                                              \
            PyEval_RestoreThread(saved_);                      \
        } else {                                               \
            call;                                              \
        }                                                      \
    } while (0)

/* Steps n0 .. n1-1; the row of tick m is rows + (m - row0) * n_cols (the recording block starts at
 * tick row0); kinds[i] is the FMI version of FMU i's functions (2 or 3), release[i] as RELEASED says.
 * Returns the number of the step that failed, or n1. On failure fail[0] = FMU index, fail[1] = call
 * (0 set, 1 step, 2 get), fail[2] = status. */
EXPORT long long suspension_steps(long long n0, long long n1, double h, int jacobi, int held, long long nf,
                                  void *const *comps, const long long *kinds, const long long *release,
                                  void *const *sets, void *const *steps, void *const *gets,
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
            int st = 0, call = 0;
            /* Gauss-Seidel: set, step, get of one FMU in one hold (or release) of the GIL */
            RELEASED(i, {
                if (n_in[i] > 0)
                    st = set_in(kinds[i], sets[i], comps[i], in_vr[i], (size_t)n_in[i], in_val[i]);
                if (st <= 1 && !jacobi) {
                    call = 1;
                    st = step(kinds[i], steps[i], comps[i], t, h);
                    if (st <= 1 && n_out[i] > 0) {
                        call = 2;
                        st = get_out(kinds[i], gets[i], comps[i], out_vr[i], (size_t)n_out[i], out_val[i]);
                    }
                }
            });
            if (st > 1) { fail[0] = i; fail[1] = call; fail[2] = st; return n; }
        }
        if (jacobi) {
            for (long long i = 0; i < nf; i++) {
                int st;
                RELEASED(i, st = step(kinds[i], steps[i], comps[i], t, h));
                if (st > 1) { fail[0] = i; fail[1] = 1; fail[2] = st; return n; }
            }
            for (long long i = 0; i < nf; i++) {
                if (n_out[i] > 0) {
                    int st;
                    RELEASED(i, st = get_out(kinds[i], gets[i], comps[i], out_vr[i], (size_t)n_out[i], out_val[i]));
                    if (st > 1) { fail[0] = i; fail[1] = 2; fail[2] = st; return n; }
                }
            }
        }
        double *row = rows + (n + 1 - row0) * n_cols;
        for (long long k = 0; k < n_cols; k++)
            row[k] = *col_src[k];
        if (held) { /* once per macro step, as the interpreter's loop does: another thread may take the GIL */
            PyThreadState *saved = PyEval_SaveThread();
            PyEval_RestoreThread(saved);
        }
    }
    return n1;
}

/* --- a double as the shortest decimal text that reads back as it ------------------------------------------
 *
 * Ryu (Ulf Adams, "Ryu: fast float-to-string conversion", PLDI 2018), its general case: the decimal of
 * fewest digits inside the interval of reals that round to v, the closest to v among those (ties to even),
 * so the digits are those of Python's repr and of Arrow's formatter. The two tables of 125-bit powers of
 * five (5^i and 2^k / 5^i) are computed by cloop.py with Python's integers and handed over once
 * (suspension_format_tables). Laid out as Arrow writes a double: plain from 1e-6 up to 1e10, else
 * d.ddde+X / d.ddde-X; "nan", "inf", "-inf", "-0". */

#ifdef __SIZEOF_INT128__ /* GCC and Clang; elsewhere the tables are refused and the writer uses Arrow's */
#define POW5_INV_COUNT 342
#define POW5_COUNT 326
#define POW5_BITS 125

typedef unsigned __int128 u128;
static uint64_t pow5_inv[POW5_INV_COUNT][2], pow5[POW5_COUNT][2]; /* [low, high] 64 bits */
static int tables_ready;

/* The tables as cloop.py computes them: pow5_inv[i] = floor(2^(bits(5^i) - 1 + 125) / 5^i) + 1 and
 * pow5[i] = the top 125 bits of 5^i, each as (low, high) 64-bit words. Returns 0. */
EXPORT int suspension_format_tables(const uint64_t *inv, const uint64_t *pos)
{
    memcpy(pow5_inv, inv, sizeof pow5_inv);
    memcpy(pow5, pos, sizeof pow5);
    tables_ready = 1;
    return 0;
}

static inline int32_t pow5bits(int32_t e) { return (int32_t)((((uint32_t)e) * 1217359) >> 19) + 1; }
static inline uint32_t log10pow2(int32_t e) { return (((uint32_t)e) * 78913) >> 18; }
static inline uint32_t log10pow5(int32_t e) { return (((uint32_t)e) * 732923) >> 20; }

static inline uint32_t pow5factor(uint64_t v)
{
    uint32_t count = 0;
    while (v % 5 == 0) {
        v /= 5;
        count++;
    }
    return count;
}

static inline uint64_t mul_shift(uint64_t m, const uint64_t *mul, int32_t j)
{
    const u128 b0 = (u128)m * mul[0], b2 = (u128)m * mul[1];
    return (uint64_t)(((b0 >> 64) + b2) >> (j - 64));
}

/* The shortest decimal of a finite nonzero double's bits: *digits x 10^*exp10. */
static void shortest(uint64_t mantissa, uint32_t exponent, uint64_t *digits, int32_t *exp10)
{
    int32_t e2;
    uint64_t m2;
    if (exponent == 0) {
        e2 = 1 - 1023 - 52 - 2;
        m2 = mantissa;
    } else {
        e2 = (int32_t)exponent - 1023 - 52 - 2;
        m2 = (1ull << 52) | mantissa;
    }
    const int accept_bounds = (m2 & 1) == 0;
    const uint64_t mv = 4 * m2;
    const uint32_t mm_shift = mantissa != 0 || exponent <= 1;
    uint64_t vr, vp, vm;
    int32_t e10;
    int vm_zeros = 0, vr_zeros = 0;
    if (e2 >= 0) {
        const uint32_t q = log10pow2(e2) - (e2 > 3);
        const int32_t k = POW5_BITS + pow5bits((int32_t)q) - 1;
        const int32_t i = -e2 + (int32_t)q + k;
        e10 = (int32_t)q;
        vr = mul_shift(4 * m2, pow5_inv[q], i);
        vp = mul_shift(4 * m2 + 2, pow5_inv[q], i);
        vm = mul_shift(4 * m2 - 1 - mm_shift, pow5_inv[q], i);
        if (q <= 21) {
            if (mv % 5 == 0)
                vr_zeros = pow5factor(mv) >= q;
            else if (accept_bounds)
                vm_zeros = pow5factor(mv - 1 - mm_shift) >= q;
            else
                vp -= pow5factor(mv + 2) >= q;
        }
    } else {
        const uint32_t q = log10pow5(-e2) - (-e2 > 1);
        const int32_t i = -e2 - (int32_t)q;
        const int32_t k = pow5bits(i) - POW5_BITS;
        const int32_t j = (int32_t)q - k;
        e10 = (int32_t)q + e2;
        vr = mul_shift(4 * m2, pow5[i], j);
        vp = mul_shift(4 * m2 + 2, pow5[i], j);
        vm = mul_shift(4 * m2 - 1 - mm_shift, pow5[i], j);
        if (q <= 1) {
            vr_zeros = 1;
            if (accept_bounds)
                vm_zeros = mm_shift == 1;
            else
                --vp;
        } else if (q < 63) {
            vr_zeros = (mv & ((1ull << q) - 1)) == 0;
        }
    }
    int32_t removed = 0;
    uint64_t out;
    if (vm_zeros || vr_zeros) { /* the rare case: trailing zeros decide the rounding */
        uint32_t last = 0;
        while (vp / 10 > vm / 10) {
            vm_zeros &= vm % 10 == 0;
            vr_zeros &= last == 0;
            last = (uint32_t)(vr % 10);
            vr /= 10;
            vp /= 10;
            vm /= 10;
            ++removed;
        }
        if (vm_zeros) {
            while (vm % 10 == 0) {
                vr_zeros &= last == 0;
                last = (uint32_t)(vr % 10);
                vr /= 10;
                vp /= 10;
                vm /= 10;
                ++removed;
            }
        }
        if (vr_zeros && last == 5 && vr % 2 == 0)
            last = 4; /* exactly ...50...0: to even */
        out = vr + ((vr == vm && (!accept_bounds || !vm_zeros)) || last >= 5);
    } else {
        int round_up = 0;
        if (vp / 100 > vm / 100) {
            round_up = vr % 100 >= 50;
            vr /= 100;
            vp /= 100;
            vm /= 100;
            removed += 2;
        }
        while (vp / 10 > vm / 10) {
            round_up = vr % 10 >= 5;
            vr /= 10;
            vp /= 10;
            vm /= 10;
            ++removed;
        }
        out = vr + (vr == vm || round_up);
    }
    *digits = out;
    *exp10 = e10 + removed;
}

static const char DIGIT_PAIRS[201] = "00010203040506070809101112131415161718192021222324252627282930313233343536373839"
                                     "40414243444546474849505152535455565758596061626364656667686970717273747576777879"
                                     "8081828384858687888990919293949596979899";

static inline int decimal_length(uint64_t v) /* v < 10^17 */
{
    if (v >= 10000000000000000ull) return 17;
    if (v >= 1000000000000000ull) return 16;
    if (v >= 100000000000000ull) return 15;
    if (v >= 10000000000000ull) return 14;
    if (v >= 1000000000000ull) return 13;
    if (v >= 100000000000ull) return 12;
    if (v >= 10000000000ull) return 11;
    if (v >= 1000000000ull) return 10;
    if (v >= 100000000ull) return 9;
    if (v >= 10000000ull) return 8;
    if (v >= 1000000ull) return 7;
    if (v >= 100000ull) return 6;
    if (v >= 10000ull) return 5;
    if (v >= 1000ull) return 4;
    if (v >= 100ull) return 3;
    if (v >= 10ull) return 2;
    return 1;
}

/* The n decimal digits of v into d[0 .. n-1]: eight at a time as two halves of four, each four as two
 * pairs (short chains of 32-bit divisions by constants, which the compiler makes multiplications). */
static inline void write4(uint32_t x, char *p) /* x < 10^4 as four digits at p */
{
    const uint32_t a = x / 100, b = x - 100 * a;
    memcpy(p, DIGIT_PAIRS + 2 * a, 2);
    memcpy(p + 2, DIGIT_PAIRS + 2 * b, 2);
}

static inline void write_digits(uint64_t v, int n, char *d)
{
    char *p = d + n;
    while (v >= 100000000) {
        const uint64_t q = v / 100000000;
        const uint32_t r = (uint32_t)(v - 100000000 * q), hi = r / 10000;
        write4(hi, p - 8);
        write4(r - 10000 * hi, p - 4);
        p -= 8;
        v = q;
    }
    uint32_t w = (uint32_t)v;
    if (w >= 10000) {
        const uint32_t q = w / 10000;
        write4(w - 10000 * q, p - 4);
        p -= 4;
        w = q;
    }
    if (w >= 100) {
        const uint32_t q = w / 100;
        memcpy(p - 2, DIGIT_PAIRS + 2 * (w - 100 * q), 2);
        p -= 2;
        w = q;
    }
    if (w >= 10)
        memcpy(p - 2, DIGIT_PAIRS + 2 * w, 2);
    else
        p[-1] = (char)('0' + w);
}

/* v as text into p (at most 25 bytes); returns the number of bytes. */
static int format_double(double v, char *p)
{
    uint64_t bits;
    memcpy(&bits, &v, sizeof bits);
    const int negative = (int)(bits >> 63);
    const uint64_t mantissa = bits & ((1ull << 52) - 1);
    const uint32_t exponent = (uint32_t)((bits >> 52) & 0x7ff);
    char *start = p;
    if (exponent == 0x7ff) {
        if (mantissa) {
            memcpy(p, "nan", 3);
            return 3;
        }
        if (negative)
            *p++ = '-';
        memcpy(p, "inf", 3);
        return (int)(p - start) + 3;
    }
    if (negative)
        *p++ = '-';
    if (exponent == 0 && mantissa == 0) {
        *p++ = '0';
        return (int)(p - start);
    }
    uint64_t digits;
    int32_t exp10;
    shortest(mantissa, exponent, &digits, &exp10);
    const int n = decimal_length(digits);
    const int e = exp10 + n - 1; /* v = d.ddd x 10^e; the digits are written where they stay */
    if (e >= -6 && e < 10) {
        if (e < 0) { /* 0.000ddd */
            memcpy(p, "0.000000", 8); /* the 8 bytes lie inside the value's room; the digits overwrite the rest */
            p += 1 - e;
            write_digits(digits, n, p);
            p += n;
        } else if (n <= e + 1) { /* ddd000 */
            write_digits(digits, n, p);
            p += n;
            memset(p, '0', (size_t)(e + 1 - n));
            p += e + 1 - n;
        } else { /* dd.ddd: the digits one place on, the integer part moved back over the gap */
            write_digits(digits, n, p + 1);
            for (int k = 0; k <= e; k++)
                p[k] = p[k + 1];
            p[e + 1] = '.';
            p += n + 1;
        }
    } else {
        write_digits(digits, n, p + 1);
        p[0] = p[1];
        if (n > 1) {
            p[1] = '.';
            p += n + 1;
        } else {
            p += 1;
        }
        *p++ = 'e';
        *p++ = e < 0 ? '-' : '+';
        const int a = e < 0 ? -e : e;
        if (a >= 100)
            *p++ = (char)('0' + a / 100);
        if (a >= 10)
            *p++ = (char)('0' + a / 10 % 10);
        *p++ = (char)('0' + a % 10);
    }
    return (int)(p - start);
}

#else
static const int tables_ready = 0;
EXPORT int suspension_format_tables(const uint64_t *inv, const uint64_t *pos)
{
    (void)inv;
    (void)pos;
    return -1;
}
static int format_double(double v, char *p)
{
    (void)v;
    (void)p;
    return 0;
}
#endif

/* Most bytes one value takes (sign, 17 digits, point, exponent) and the comma after it. */
#define CSV_VALUE_BYTES 26

/* Values as text, one a line (the formatter's test: each as cloop.format_values reads it back). */
EXPORT long long suspension_format_values(const double *v, long long n, char *out, long long cap)
{
    if (!tables_ready)
        return -1;
    char *p = out;
    for (long long k = 0; k < n; k++) {
        if (out + cap - p < CSV_VALUE_BYTES)
            return -2;
        p += format_double(v[k], p);
        *p++ = '\n';
    }
    return p - out;
}

/* Rows r, r + every, ... (below n_rows) of a block as CSV lines into p, as many as fit before end
 * (each line takes at most `line` bytes); *next is the first row not written. Returns the end of the text. */
static char *csv_lines(const double *rows, long long n_rows, long long n_cols, const long long *pick,
                       long long n_pick, long long r, long long every, long long tick0, double step, int with_time,
                       char *p, const char *end, long long line, long long *next)
{
    for (; r < n_rows && end - p >= line; r += every) {
        const double *row = rows + r * n_cols;
        if (with_time) {
            p += format_double((double)(tick0 + r) * step, p);
            if (n_pick)
                *p++ = ',';
        }
        for (long long k = 0; k < n_pick; k++) {
            p += format_double(row[pick[k]], p);
            *p++ = k + 1 < n_pick ? ',' : '\n';
        }
        if (!n_pick)
            *p++ = '\n';
    }
    *next = r;
    return p;
}

/* Rows r0, r0 + every, ... of a block (n_rows x n_cols doubles, C order) as CSV lines (with_time: first
 * (tick0 + r) * step, then the columns pick[0 .. n_pick-1] of each row, separated by commas, each line
 * ended by '\n') written to the file descriptor fd, formatted piece by piece into buf (cap bytes, room for
 * one line at least): the piece stays in the writing core's cache instead of a block's text streaming
 * through the cache the stepping thread shares, and a block is one call with the GIL released, not two.
 * Returns the bytes written, -1 before the tables, -2 if buf cannot hold a line, -3 if a write failed
 * (*err its errno). */
EXPORT long long suspension_csv_write(const double *rows, long long n_rows, long long n_cols, const long long *pick,
                                      long long n_pick, long long r0, long long every, long long tick0, double step,
                                      int with_time, int fd, char *buf, long long cap, long long *err)
{
    if (!tables_ready)
        return -1;
    if (n_pick == 0 && !with_time)
        return 0;
    const long long line = (n_pick + 1) * CSV_VALUE_BYTES + 1;
    if (cap < line)
        return -2;
    long long total = 0, r = r0;
    while (r < n_rows) {
        char *end = csv_lines(rows, n_rows, n_cols, pick, n_pick, r, every, tick0, step, with_time, buf, buf + cap,
                              line, &r);
        for (const char *q = buf; q < end;) {
            const write_result w = WRITE(fd, q, end - q);
            if (w < 0) {
                if (errno == EINTR)
                    continue;
                *err = errno;
                return -3;
            }
            q += w;
            total += w;
        }
    }
    return total;
}

/* --- a writer's own thread, in C: blocks written while the run goes on, without the GIL ----------------------
 *
 * A thread of Python that writes a block takes the GIL to get it and again after each call; while the
 * stepping thread holds the GIL through its steps, each of those hand-overs waits for the writer to be
 * scheduled, which on a machine whose other core is busy is a time slice of that core (measured: the
 * stepping thread then waited about as long as the writer worked). This thread never touches Python:
 * the run's thread queues blocks (suspension_writer_put, the block's memory kept alive by the caller
 * until suspension_writer_done counts it) and waits only when `depth` blocks are queued already. */
#ifndef _WIN32
#include <pthread.h>
#include <time.h>

typedef struct WriteTask {
    const double *rows;
    long long n_rows, n_cols, r0, tick0;
    struct WriteTask *next;
} WriteTask;

typedef struct {
    pthread_t thread;
    pthread_mutex_t mu;
    pthread_cond_t more, less; /* a task queued; a task done (or the thread ended) */
    WriteTask *head, *tail;
    long long queued, done, failed, err; /* failed: the first failure's status (-3 a write, *err its errno) */
    long long busy_ns;                   /* the time spent writing */
    int stop;
    /* what every block shares */
    const long long *pick;
    long long n_pick, every;
    double step;
    int with_time, fd;
    char *buf;
    long long cap;
} Writer;

static void *writer_main(void *arg)
{
    Writer *w = arg;
    pthread_mutex_lock(&w->mu);
    for (;;) {
        while (!w->head && !w->stop)
            pthread_cond_wait(&w->more, &w->mu);
        if (!w->head)
            break; /* stopped, nothing left */
        WriteTask *t = w->head;
        const int skip = w->failed != 0; /* after a failure the rest are dropped, not written */
        pthread_mutex_unlock(&w->mu);
        long long status = 0, err = 0;
        struct timespec t0, t1;
        clock_gettime(CLOCK_MONOTONIC, &t0);
        if (!skip)
            status = suspension_csv_write(t->rows, t->n_rows, t->n_cols, w->pick, w->n_pick, t->r0, w->every, t->tick0,
                                          w->step, w->with_time, w->fd, w->buf, w->cap, &err);
        clock_gettime(CLOCK_MONOTONIC, &t1);
        pthread_mutex_lock(&w->mu);
        w->busy_ns += (t1.tv_sec - t0.tv_sec) * 1000000000LL + (t1.tv_nsec - t0.tv_nsec);
        w->head = t->next;
        if (!w->head)
            w->tail = NULL;
        free(t);
        if (status < 0 && !w->failed) {
            w->failed = status;
            w->err = err;
        }
        w->done++;
        pthread_cond_broadcast(&w->less);
    }
    pthread_mutex_unlock(&w->mu);
    return NULL;
}

/* A writer thread for the file descriptor fd: the columns pick of every block (and time first with
 * with_time), every `every` tick, formatted in buf (cap bytes) piece by piece. NULL if it cannot start. */
EXPORT void *suspension_writer_new(int fd, const long long *pick, long long n_pick, long long every, double step,
                                   int with_time, char *buf, long long cap)
{
    Writer *w = calloc(1, sizeof *w);
    if (!w)
        return NULL;
    pthread_mutex_init(&w->mu, NULL);
    pthread_cond_init(&w->more, NULL);
    pthread_cond_init(&w->less, NULL);
    w->fd = fd;
    w->pick = pick;
    w->n_pick = n_pick;
    w->every = every;
    w->step = step;
    w->with_time = with_time;
    w->buf = buf;
    w->cap = cap;
    if (pthread_create(&w->thread, NULL, writer_main, w) != 0) {
        free(w);
        return NULL;
    }
    return w;
}

/* Queue a block (n_rows x n_cols doubles; its first row is tick tick0, its rows r0, r0 + every, ... are
 * written), first waiting while `depth` blocks are queued. Returns the blocks queued so far, or -1 when
 * out of memory. Called with the GIL released (ctypes.CDLL). */
EXPORT long long suspension_writer_put(void *writer, const double *rows, long long n_rows, long long n_cols,
                                       long long r0, long long tick0, long long depth)
{
    Writer *w = writer;
    WriteTask *t = malloc(sizeof *t);
    if (!t)
        return -1;
    t->rows = rows;
    t->n_rows = n_rows;
    t->n_cols = n_cols;
    t->r0 = r0;
    t->tick0 = tick0;
    t->next = NULL;
    pthread_mutex_lock(&w->mu);
    while (w->queued - w->done >= depth)
        pthread_cond_wait(&w->less, &w->mu);
    if (w->tail)
        w->tail->next = t;
    else
        w->head = t;
    w->tail = t;
    const long long queued = ++w->queued;
    pthread_cond_signal(&w->more);
    pthread_mutex_unlock(&w->mu);
    return queued;
}

/* The blocks done with (written, or dropped after a failure); with wait, first waits until every block
 * queued is. out[0] = the first failure's status (0: none), out[1] its errno, out[2] the ns spent writing. */
EXPORT long long suspension_writer_done(void *writer, int wait, long long *out)
{
    Writer *w = writer;
    pthread_mutex_lock(&w->mu);
    while (wait && w->done < w->queued)
        pthread_cond_wait(&w->less, &w->mu);
    const long long done = w->done;
    out[0] = w->failed;
    out[1] = w->err;
    out[2] = w->busy_ns;
    pthread_mutex_unlock(&w->mu);
    return done;
}

/* Stop the thread once every block queued is done with, and free it. */
EXPORT void suspension_writer_free(void *writer)
{
    Writer *w = writer;
    pthread_mutex_lock(&w->mu);
    w->stop = 1;
    pthread_cond_signal(&w->more);
    pthread_mutex_unlock(&w->mu);
    pthread_join(w->thread, NULL);
    pthread_cond_destroy(&w->more);
    pthread_cond_destroy(&w->less);
    pthread_mutex_destroy(&w->mu);
    free(w);
}
#else
EXPORT void *suspension_writer_new(int fd, const long long *pick, long long n_pick, long long every, double step,
                                   int with_time, char *buf, long long cap)
{
    (void)fd, (void)pick, (void)n_pick, (void)every, (void)step, (void)with_time, (void)buf, (void)cap;
    return NULL; /* the writer's Python thread does the work */
}
#endif

/* --- the KPIs of one block ------------------------------------------------------------------------------- */

/* numpy's pairwise summation of n doubles, stride apart (np.sum of a float64 array: the same order of
 * additions, so the same bits). */
static double pairwise_sum(const double *a, long long n, long long stride)
{
    if (n < 8) {
        double res = 0.;
        for (long long i = 0; i < n; i++)
            res += a[i * stride];
        return res;
    }
    if (n <= 128) {
        double r[8];
        long long i;
        for (int j = 0; j < 8; j++)
            r[j] = a[j * stride];
        for (i = 8; i < n - (n % 8); i += 8)
            for (int j = 0; j < 8; j++)
                r[j] += a[(i + j) * stride];
        double res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for (; i < n; i++)
            res += a[i * stride];
        return res;
    }
    long long n2 = n / 2;
    n2 -= n2 % 8;
    return pairwise_sum(a, n2, stride) + pairwise_sum(a + n2 * stride, n - n2, stride);
}

static inline double max_nan(double a, double b) { return (a >= b || a != a) ? a : b; } /* np.maximum */
static inline double min_nan(double a, double b) { return (a <= b || a != a) ? a : b; } /* np.minimum */

/* Number of values suspension_kpi_block gives per signal. */
#define KPI_OUT 11

/* One block of m samples of n_sig signals of the KPIs: sig[0..4] are xdd_c, F_dyn, x_cw, F, v_act, sample
 * k of signal i at sig[s][i * sig_stride[s] + k * sample_stride[s]]. Per signal i into out[i * 11 ..]: the sums
 * of the squares of the comfort-filtered xdd_c (with comfort; the filter's state zi[i][section][2] carried
 * on), of F_dyn, of F and of max(F v_act, 0); max |xdd_c|, min F_dyn, min x_cw, max |x_cw|, max |F|; the mean
 * of x_cw and the sum of its squared deviations from it. Every number as kpis.KpiStream's numpy form makes
 * it (sosfilt's recursion, np.sum's pairwise order). work: 2 m doubles. Returns 0. */
EXPORT int suspension_kpi_block(long long m, long long n_sig, const double *const *sig, const long long *sig_stride,
                                const long long *sample_stride, int comfort, const double *sos, long long n_sec,
                                double *zi, double *work, double *out)
{
    double *a = work, *b = work + m;
    for (long long i = 0; i < n_sig; i++) {
        const double *xdd = sig[0] + i * sig_stride[0], *fdyn = sig[1] + i * sig_stride[1];
        const double *xcw = sig[2] + i * sig_stride[2], *force = sig[3] + i * sig_stride[3];
        const double *vact = sig[4] + i * sig_stride[4];
        const long long s0 = sample_stride[0], s1 = sample_stride[1], s2 = sample_stride[2];
        const long long s3 = sample_stride[3], s4 = sample_stride[4];
        double *o = out + i * KPI_OUT;
        if (comfort) { /* scipy's sosfilt: direct form II transposed, section after section */
            double *z = zi + i * n_sec * 2;
            for (long long k = 0; k < m; k++) {
                double x = xdd[k * s0];
                for (long long s = 0; s < n_sec; s++) {
                    const double *c = sos + 6 * s;
                    const double y = c[0] * x + z[2 * s];
                    z[2 * s] = c[1] * x - c[4] * y + z[2 * s + 1];
                    z[2 * s + 1] = c[2] * x - c[5] * y;
                    x = y;
                }
                a[k] = x * x;
            }
            o[0] = pairwise_sum(a, m, 1);
        } else {
            o[0] = 0.;
        }
        double mx_xdd = 0, mn_fdyn = 0, mn_xcw = 0, mx_xcw = 0, mx_f = 0;
        for (long long k = 0; k < m; k++) {
            const double x = xdd[k * s0] < 0 ? -xdd[k * s0] : xdd[k * s0];
            const double fd = fdyn[k * s1], xc = xcw[k * s2], f = force[k * s3];
            const double xa = xc < 0 ? -xc : xc, fa = f < 0 ? -f : f;
            if (k == 0) {
                mx_xdd = x, mn_fdyn = fd, mn_xcw = xc, mx_xcw = xa, mx_f = fa;
            } else {
                mx_xdd = max_nan(mx_xdd, x), mn_fdyn = min_nan(mn_fdyn, fd), mn_xcw = min_nan(mn_xcw, xc);
                mx_xcw = max_nan(mx_xcw, xa), mx_f = max_nan(mx_f, fa);
            }
            a[k] = fd * fd;
            b[k] = f * f;
        }
        o[1] = pairwise_sum(a, m, 1);
        o[2] = pairwise_sum(b, m, 1);
        for (long long k = 0; k < m; k++) {
            double pw = force[k * s3] * vact[k * s4];
            pw = max_nan(pw, 0.0);
            a[k] = pw * pw;
        }
        o[3] = pairwise_sum(a, m, 1);
        o[4] = mx_xdd, o[5] = mn_fdyn, o[6] = mn_xcw, o[7] = mx_xcw, o[8] = mx_f;
        const double mean = pairwise_sum(xcw, m, s2) / (double)m;
        for (long long k = 0; k < m; k++) {
            const double d = xcw[k * s2] - mean;
            a[k] = d * d;
        }
        o[9] = mean;
        o[10] = pairwise_sum(a, m, 1);
    }
    return 0;
}

static struct PyModuleDef cloop_module = {PyModuleDef_HEAD_INIT, "_cloop",
                                          "The master's macro-step loop in C (called through ctypes).", -1, NULL};

PyMODINIT_FUNC PyInit__cloop(void) { return PyModule_Create(&cloop_module); }
