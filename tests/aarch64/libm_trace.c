/*
 * libm_trace.c - an LD_PRELOAD library that records every call the FMU makes
 * to the C maths functions it imports (exp, expm1, log2, tan, sincos; cbrt,
 * sin, cos for completeness): one line per call, the function and the IEEE
 * bits of its argument and result, in the file named by $TV_LIBM_TRACE.
 *
 * tests/aarch64/run_qemu_test.py --libm-trace preloads it into both test
 * hosts (natively, and under qemu-aarch64 with -E LD_PRELOAD=...) and
 * compares the two traces call by call: a result that differs for the same
 * argument is the C library rounding differently; an argument that differs
 * is a difference that arose earlier (in the model, or in an earlier call).
 * A diagnostic tool only: never part of an FMU.
 *
 * The real functions are looked up in libm.so.6 itself (the hosts do not
 * link libm, and the FMU is loaded RTLD_LOCAL, so RTLD_NEXT would not find
 * them).
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static FILE *trace;

static void *real(const char *name)
{
    static void *libm;
    if (!libm && !(libm = dlopen("libm.so.6", RTLD_NOW | RTLD_LOCAL)))
        abort();
    void *f = dlsym(libm, name);
    if (!f)
        abort();
    return f;
}

static unsigned long long bits(double x)
{
    uint64_t u;
    memcpy(&u, &x, sizeof u);
    return (unsigned long long)u;
}

static void record(const char *name, double x, double y)
{
    if (!trace) {
        const char *path = getenv("TV_LIBM_TRACE");
        if (!path || !(trace = fopen(path, "w")))
            abort();
    }
    fprintf(trace, "%s %016llx %016llx\n", name, bits(x), bits(y));
}

#define TRACED(name)                                                                               \
    double name(double x)                                                                          \
    {                                                                                              \
        static double (*f)(double);                                                                \
        if (!f)                                                                                    \
            *(void **)&f = real(#name);                                                            \
        double y = f(x);                                                                           \
        record(#name, x, y);                                                                       \
        return y;                                                                                  \
    }

TRACED(exp)
TRACED(expm1)
TRACED(log2)
TRACED(tan)
TRACED(cbrt)
TRACED(sin)
TRACED(cos)

/* Rust's f64::sin_cos: LLVM turns the sin and cos of one argument into sincos. */
void sincos(double x, double *s, double *c)
{
    static void (*f)(double, double *, double *);
    if (!f)
        *(void **)&f = real("sincos");
    f(x, s, c);
    record("sincos.sin", x, *s);
    record("sincos.cos", x, *c);
}

/* Flushed when the host exits. */
__attribute__((destructor)) static void done(void)
{
    if (trace)
        fclose(trace);
}
