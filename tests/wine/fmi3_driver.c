/*
 * fmi3_driver.c - a minimal FMI 3.0 importer for this project's
 * cross-platform test of the FMI 3.0 FMU (tests/wine/run_wine_fmi3.py).
 *
 * Compiled natively with gcc (it then loads binaries/x86_64-linux/<id>.so)
 * and with mingw-w64 (binaries/x86_64-windows/<id>.dll, run under Wine). It
 * runs, through the FMI 3.0 C functions:
 *
 *   Co-Simulation, for solver 0 and 1, the paper's three manoeuvres (4/4,
 *   4/2, 2/4 rad/s, 10 s) and a stop-and-go (inputs switched every second):
 *     fmi3InstantiateCoSimulation, fmi3SetInt64(solver),
 *     fmi3EnterInitializationMode, fmi3SetFloat64(inputs),
 *     fmi3ExitInitializationMode, fmi3DoStep/fmi3GetFloat64 every 10 ms to
 *     10 s (fmi3GetFMUState + fmi3SerializeFMUState at 5 s), fmi3SetFMUState
 *     back to 5 s and again (must repeat bitwise), fmi3DeserializeFMUState
 *     and again (bitwise), fmi3Reset and the whole case again (bitwise);
 *   Model Exchange: the stop-and-go with explicit Euler (1 ms) and the state
 *     events of the event indicators (fmi3EnterEventMode,
 *     fmi3UpdateDiscreteStates, fmi3EnterContinuousTimeMode);
 *   the adjoint derivative at a point of the turn;
 *   misuse: a wrong instantiation token, fmi3DoStep before initialization,
 *     a NaN input, a parameter out of its range (statuses and messages).
 *
 * Output, one record per line (the runner compares the two files):
 *   R <case> <hex bits of t> <hex bits of each value> ...
 *   S <case> <label> <value>           statuses and discrete results
 *   L <case> <status> <category> <message>   every logMessage call
 *   B <case> <hex bytes>               the serialized FMU state at 5 s
 *   C <case> ok|FAIL <label>           the driver's own checks
 *
 * Usage: fmi3_driver LIBRARY RESOURCE_DIR OUT_FILE TOKEN VR_OF_OUTPUT...
 * (the runner reads the token and the outputs' value references from
 * modelDescription.xml). Exit 0 when every own check passed, 1 otherwise,
 * 2 on a setup error.
 */
#define __USE_MINGW_ANSI_STDIO 1
#include <math.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef _WIN32
#include <windows.h>
#else
#include <dlfcn.h>
#endif

/* ---- the FMI 3.0 C types (from the standard's text) ---------------------- */
typedef void *fmi3Instance;
typedef void *fmi3FMUState;
typedef uint32_t fmi3ValueReference;
typedef enum { fmi3OK, fmi3Warning, fmi3Discard, fmi3Error, fmi3Fatal } fmi3Status;
typedef void (*fmi3LogMessageCallback)(void *env, fmi3Status status, const char *category, const char *message);

typedef struct {
    fmi3Instance (*InstantiateCoSimulation)(const char *, const char *, const char *, bool, bool, bool, bool,
                                            const fmi3ValueReference[], size_t, void *, fmi3LogMessageCallback,
                                            void *);
    fmi3Instance (*InstantiateModelExchange)(const char *, const char *, const char *, bool, bool, void *,
                                             fmi3LogMessageCallback);
    void (*FreeInstance)(fmi3Instance);
    fmi3Status (*EnterInitializationMode)(fmi3Instance, bool, double, double, bool, double);
    fmi3Status (*ExitInitializationMode)(fmi3Instance);
    fmi3Status (*EnterEventMode)(fmi3Instance);
    fmi3Status (*Terminate)(fmi3Instance);
    fmi3Status (*Reset)(fmi3Instance);
    fmi3Status (*GetFloat64)(fmi3Instance, const fmi3ValueReference[], size_t, double[], size_t);
    fmi3Status (*SetFloat64)(fmi3Instance, const fmi3ValueReference[], size_t, const double[], size_t);
    fmi3Status (*SetInt64)(fmi3Instance, const fmi3ValueReference[], size_t, const int64_t[], size_t);
    fmi3Status (*GetFMUState)(fmi3Instance, fmi3FMUState *);
    fmi3Status (*SetFMUState)(fmi3Instance, fmi3FMUState);
    fmi3Status (*FreeFMUState)(fmi3Instance, fmi3FMUState *);
    fmi3Status (*SerializedFMUStateSize)(fmi3Instance, fmi3FMUState, size_t *);
    fmi3Status (*SerializeFMUState)(fmi3Instance, fmi3FMUState, uint8_t[], size_t);
    fmi3Status (*DeserializeFMUState)(fmi3Instance, const uint8_t[], size_t, fmi3FMUState *);
    fmi3Status (*GetDirectionalDerivative)(fmi3Instance, const fmi3ValueReference[], size_t,
                                           const fmi3ValueReference[], size_t, const double[], size_t, double[],
                                           size_t);
    fmi3Status (*GetAdjointDerivative)(fmi3Instance, const fmi3ValueReference[], size_t,
                                       const fmi3ValueReference[], size_t, const double[], size_t, double[], size_t);
    fmi3Status (*UpdateDiscreteStates)(fmi3Instance, bool *, bool *, bool *, bool *, bool *, double *);
    fmi3Status (*EnterContinuousTimeMode)(fmi3Instance);
    fmi3Status (*SetTime)(fmi3Instance, double);
    fmi3Status (*SetContinuousStates)(fmi3Instance, const double[], size_t);
    fmi3Status (*GetContinuousStateDerivatives)(fmi3Instance, double[], size_t);
    fmi3Status (*GetEventIndicators)(fmi3Instance, double[], size_t);
    fmi3Status (*GetContinuousStates)(fmi3Instance, double[], size_t);
    fmi3Status (*DoStep)(fmi3Instance, double, double, bool, bool *, bool *, bool *, double *);
} Api;

/* The table's value references (modelDescription/src/tracked_vehicle.rs). */
enum { VR_OMEGA_L = 0, VR_OMEGA_R = 1, VR_X = 10, VR_VX = 13, VR_VY = 14, VR_YAW_RATE = 15, VR_AX = 16,
       VR_MU_Y = 105, VR_SOLVER = 201, VR_DER_VX = 33, VR_DER_YAW_RATE = 35 };

static Api api;
static FILE *out;
static const char *token, *resources, *log_case = "-";
static fmi3ValueReference outputs[64];
static size_t n_outputs;
static int failures;

static void *load(const char *path) {
#ifdef _WIN32
    return (void *)LoadLibraryA(path);
#else
    return dlopen(path, RTLD_NOW | RTLD_LOCAL);
#endif
}

static void *sym(void *lib, const char *name) {
#ifdef _WIN32
    void *p = (void *)GetProcAddress((HMODULE)lib, name);
#else
    void *p = dlsym(lib, name);
#endif
    if (!p) {
        fprintf(stderr, "fmi3_driver: %s is not exported\n", name);
        exit(2);
    }
    return p;
}

static void log_message(void *env, fmi3Status status, const char *category, const char *message) {
    (void)env;
    fprintf(out, "L %s %d %s %s\n", log_case, (int)status, category ? category : "-", message);
}

static uint64_t bits(double x) {
    uint64_t b;
    memcpy(&b, &x, sizeof b);
    return b;
}

static void check(const char *c, bool ok, const char *label) {
    fprintf(out, "C %s %s %s\n", c, ok ? "ok" : "FAIL", label);
    if (!ok)
        failures++;
}

static void status(const char *c, const char *label, fmi3Status s) {
    fprintf(out, "S %s %s %d\n", c, label, (int)s);
}

static fmi3Instance cs_instance(void) {
    return api.InstantiateCoSimulation("tv3", token, resources, false, true, false, false, NULL, 0, NULL,
                                       log_message, NULL);
}

/* The inputs of a case at time ms: the paper's manoeuvres; a stop-and-go
 * (forward, stop, right turn, stop, reverse, left turn: the FMI 2.0 Wine
 * test's); a slow stop-and-go for Model Exchange (1.0/0.6 rad/s and stops,
 * every second). */
static void inputs_at(int which, long ms, double w[2]) {
    static const double paper[3][2] = {{4, 4}, {4, 2}, {2, 4}};
    static const struct { long until_ms; double l, r; } seg[] = {
        {2000, 4, 4}, {3500, 0, 0}, {5500, 4, 2}, {6500, 0, 0}, {8000, -3, -3}, {10000, 1.5, 5},
    };
    if (which < 3) {
        w[0] = paper[which][0];
        w[1] = paper[which][1];
    } else if (which == 3) {
        w[0] = w[1] = 0;
        for (size_t i = 0; i < sizeof seg / sizeof seg[0]; i++)
            if (ms < seg[i].until_ms) {
                w[0] = seg[i].l;
                w[1] = seg[i].r;
                break;
            }
    } else {
        int k = (int)(ms / 1000);
        w[0] = k % 2 == 0 ? 1.0 : 0.0;
        w[1] = k % 2 == 0 ? 0.6 : 0.0;
    }
}

/* Communication steps: 10 ms for the paper's manoeuvres, 10, 25, 5, 40 ms in
 * turn for the stop-and-go. */
static long step_ms(int which, long k) {
    static const long s[] = {10, 25, 5, 40};
    return which < 3 ? 10 : s[k % 4];
}

#define STOP_MS 10000
#define SAVE_MS 5000
#define MAX_ROWS 1100

/* Steps from ms0 (step index k0) to STOP_MS, every output recorded into
 * rows (n_rows counts them); `save`: the step index where ms == SAVE_MS. */
static bool run_steps(fmi3Instance c, const char *name, int which, long ms0, long k0, bool record,
                      uint64_t *rows, int *n_rows, long *save) {
    double y[64], w[2];
    const fmi3ValueReference in[2] = {VR_OMEGA_L, VR_OMEGA_R};
    long ms = ms0, k = k0;
    *n_rows = 0;
    while (ms < STOP_MS) {
        long h = step_ms(which, k);
        double last = 0;
        bool eh, term, early;
        inputs_at(which, ms, w);
        if (api.SetFloat64(c, in, 2, w, 2) != fmi3OK)
            return false;
        fmi3Status s = api.DoStep(c, ms / 1000.0, h / 1000.0, false, &eh, &term, &early, &last);
        ms += h;
        k++;
        if (s != fmi3OK || eh || term || early || fabs(last - ms / 1000.0) > 1e-9)
            return false;
        if (api.GetFloat64(c, outputs, n_outputs, y, n_outputs) != fmi3OK)
            return false;
        if (record) {
            fprintf(out, "R %s %016llx", name, (unsigned long long)bits(ms / 1000.0));
            for (size_t j = 0; j < n_outputs; j++)
                fprintf(out, " %016llx", (unsigned long long)bits(y[j]));
            fputc('\n', out);
        }
        if (*n_rows < MAX_ROWS) {
            for (size_t j = 0; j < n_outputs; j++)
                rows[(size_t)*n_rows * n_outputs + j] = bits(y[j]);
            (*n_rows)++;
        }
        if (save && ms == SAVE_MS) {
            *save = k;
            return true;
        }
    }
    return true;
}

static void co_simulation(int solver, int which) {
    static const char *names[4] = {"forward", "right", "left", "stopgo"};
    char name[32];
    snprintf(name, sizeof name, "cs-%s-s%d", names[which], solver);
    log_case = name;
    size_t n = MAX_ROWS * n_outputs;
    uint64_t *first = malloc(n * 8), *again = malloc(n * 8), *pass0 = malloc(2 * n * 8), *pass1 = malloc(2 * n * 8);
    fmi3Instance c = cs_instance();
    if (!c || !first || !again || !pass0 || !pass1) {
        check(name, false, "instantiate");
        return;
    }
    const fmi3ValueReference vs = VR_SOLVER;
    const int64_t sv = solver;
    int rows_a = 0, rows_b = 0, rows_c = 0, rows_d = 0;
    for (int pass = 0; pass < 2; pass++) {
        uint64_t *whole = pass ? pass1 : pass0;
        long k5 = -1;
        bool ok = api.EnterInitializationMode(c, false, 0, 0, true, STOP_MS / 1000.0) == fmi3OK &&
                  api.SetInt64(c, &vs, 1, &sv, 1) == fmi3OK && api.ExitInitializationMode(c) == fmi3OK &&
                  run_steps(c, name, which, 0, 0, pass == 0, whole, &rows_a, &k5) && k5 > 0;
        fmi3FMUState st = NULL;
        size_t size = 0;
        ok = ok && api.GetFMUState(c, &st) == fmi3OK && api.SerializedFMUStateSize(c, st, &size) == fmi3OK;
        uint8_t *blob = malloc(size ? size : 1);
        ok = ok && blob && api.SerializeFMUState(c, st, blob, size) == fmi3OK;
        if (ok && pass == 0) {
            fprintf(out, "B %s ", name);
            for (size_t i = 0; i < size; i++)
                fprintf(out, "%02x", blob[i]);
            fputc('\n', out);
        }
        ok = ok && run_steps(c, name, which, SAVE_MS, k5, pass == 0, whole + n, &rows_b, NULL);
        check(name, ok, pass ? "the run after fmi3Reset" : "the run");
        if (pass == 0) {
            bool rep = api.SetFMUState(c, st) == fmi3OK && run_steps(c, name, which, SAVE_MS, k5, false, first, &rows_c, NULL) &&
                       rows_c == rows_b && memcmp(first, whole + n, (size_t)rows_b * n_outputs * 8) == 0;
            check(name, rep, "fmi3SetFMUState(5 s) repeats 5-10 s bitwise");
            fmi3FMUState st2 = NULL;
            bool de = api.DeserializeFMUState(c, blob, size, &st2) == fmi3OK && api.SetFMUState(c, st2) == fmi3OK &&
                      run_steps(c, name, which, SAVE_MS, k5, false, again, &rows_d, NULL) && rows_d == rows_b &&
                      memcmp(again, whole + n, (size_t)rows_b * n_outputs * 8) == 0;
            check(name, de, "fmi3DeserializeFMUState(5 s) repeats 5-10 s bitwise");
            api.FreeFMUState(c, &st2);
            status(name, "terminate", api.Terminate(c));
            status(name, "reset", api.Reset(c));
        }
        api.FreeFMUState(c, &st);
        free(blob);
    }
    check(name, memcmp(pass0, pass1, 2 * n * 8) == 0, "fmi3Reset repeats the case bitwise");
    api.FreeInstance(c);
    free(first);
    free(again);
    free(pass0);
    free(pass1);
}

static void model_exchange(void) {
    const char *name = "me-stopgo-euler";
    log_case = name;
    fmi3Instance c = api.InstantiateModelExchange("tv3", token, resources, false, true, NULL, log_message);
    bool ok = c != NULL;
    double x[6], dx[6], z[6], z0[6], w[2], next;
    bool f[5];
    const fmi3ValueReference in[2] = {VR_OMEGA_L, VR_OMEGA_R};
    int events = 0;
    ok = ok && api.EnterInitializationMode(c, false, 0, 0, false, 0) == fmi3OK && api.ExitInitializationMode(c) == fmi3OK;
    inputs_at(4, 0, w);
    ok = ok && api.SetFloat64(c, in, 2, w, 2) == fmi3OK &&
         api.UpdateDiscreteStates(c, &f[0], &f[1], &f[2], &f[3], &f[4], &next) == fmi3OK &&
         api.EnterContinuousTimeMode(c) == fmi3OK && api.GetContinuousStates(c, x, 6) == fmi3OK &&
         api.GetEventIndicators(c, z0, 6) == fmi3OK;
    for (int k = 0; ok && k < 10000; k++) {
        double t1 = (k + 1) * 1e-3, w1[2];
        ok = api.GetContinuousStateDerivatives(c, dx, 6) == fmi3OK;
        for (int j = 0; j < 6; j++)
            x[j] += 1e-3 * dx[j];
        ok = ok && api.SetTime(c, t1) == fmi3OK && api.SetContinuousStates(c, x, 6) == fmi3OK &&
             api.GetEventIndicators(c, z, 6) == fmi3OK;
        inputs_at(4, (long)(k + 1), w1);
        bool input_event = w1[0] != w[0] || w1[1] != w[1];
        bool state_event = false;
        for (int j = 0; j < 6; j++)
            state_event |= (z[j] > 0) != (z0[j] > 0);
        if (ok && (input_event || state_event)) {
            events++;
            w[0] = w1[0];
            w[1] = w1[1];
            ok = api.EnterEventMode(c) == fmi3OK && api.SetFloat64(c, in, 2, w, 2) == fmi3OK &&
                 api.UpdateDiscreteStates(c, &f[0], &f[1], &f[2], &f[3], &f[4], &next) == fmi3OK &&
                 api.EnterContinuousTimeMode(c) == fmi3OK && api.GetEventIndicators(c, z, 6) == fmi3OK;
        }
        memcpy(z0, z, sizeof z);
        if (ok && (k + 1) % 10 == 0) {
            fprintf(out, "R %s %016llx", name, (unsigned long long)bits(t1));
            for (int j = 0; j < 6; j++)
                fprintf(out, " %016llx", (unsigned long long)bits(x[j]));
            fputc('\n', out);
        }
    }
    check(name, ok, "the run");
    fprintf(out, "S %s events %d\n", name, events);
    /* The adjoint at a point of the turn: seedᵀ J, as bits. */
    const fmi3ValueReference unknowns[3] = {VR_DER_VX, VR_DER_YAW_RATE, VR_AX};
    const fmi3ValueReference knowns[4] = {VR_VX, VR_YAW_RATE, VR_OMEGA_L, VR_OMEGA_R};
    const double seed[3] = {1.0, -0.5, 2.0}, x1[6] = {0, 0, 0, 0.1, 0.01, 0.3}, w2[2] = {4, 2};
    double adj[4];
    ok = api.SetContinuousStates(c, x1, 6) == fmi3OK && api.SetFloat64(c, in, 2, w2, 2) == fmi3OK &&
         api.GetAdjointDerivative(c, unknowns, 3, knowns, 4, seed, 3, adj, 4) == fmi3OK;
    check("me-adjoint", ok, "fmi3GetAdjointDerivative");
    fprintf(out, "R me-adjoint %016llx", (unsigned long long)bits(0));
    for (int j = 0; j < 4; j++)
        fprintf(out, " %016llx", (unsigned long long)bits(adj[j]));
    fputc('\n', out);
    api.FreeInstance(c);
}

static void misuse(void) {
    log_case = "misuse-token";
    fmi3Instance c = api.InstantiateCoSimulation("tv3", "{00000000-0000-0000-0000-000000000000}", resources, false,
                                                 true, false, false, NULL, 0, NULL, log_message, NULL);
    fprintf(out, "S misuse-token null %d\n", c == NULL);
    log_case = "misuse-calls";
    c = cs_instance();
    bool eh, term, early;
    double last, nan = NAN, bad = -1.0;
    const fmi3ValueReference vl = VR_OMEGA_L, vm = VR_MU_Y;
    status("misuse-calls", "DoStep-before-init", api.DoStep(c, 0, 0.1, false, &eh, &term, &early, &last));
    status("misuse-calls", "Reset", api.Reset(c));
    status("misuse-calls", "SetFloat64-NaN", api.SetFloat64(c, &vl, 1, &nan, 1));
    status("misuse-calls", "Reset2", api.Reset(c));
    status("misuse-calls", "SetFloat64-range", api.SetFloat64(c, &vm, 1, &bad, 1));
    api.FreeInstance(c);
}

int main(int argc, char **argv) {
    if (argc < 6) {
        fprintf(stderr, "usage: fmi3_driver LIBRARY RESOURCE_DIR OUT_FILE TOKEN VR...\n");
        return 2;
    }
    void *lib = load(argv[1]);
    if (!lib) {
        fprintf(stderr, "fmi3_driver: cannot load %s\n", argv[1]);
        return 2;
    }
    resources = argv[2];
    token = argv[4];
    for (int i = 5; i < argc && n_outputs < 64; i++)
        outputs[n_outputs++] = (fmi3ValueReference)strtoul(argv[i], NULL, 10);
    out = fopen(argv[3], "w");
    if (!out)
        return 2;
#define GET(f) *(void **)(&api.f) = sym(lib, "fmi3" #f)
    GET(InstantiateCoSimulation); GET(InstantiateModelExchange); GET(FreeInstance);
    GET(EnterInitializationMode); GET(ExitInitializationMode); GET(EnterEventMode); GET(Terminate); GET(Reset);
    GET(GetFloat64); GET(SetFloat64); GET(SetInt64); GET(GetFMUState); GET(SetFMUState); GET(FreeFMUState);
    GET(SerializedFMUStateSize); GET(SerializeFMUState); GET(DeserializeFMUState); GET(GetDirectionalDerivative);
    GET(GetAdjointDerivative); GET(UpdateDiscreteStates); GET(EnterContinuousTimeMode); GET(SetTime);
    GET(SetContinuousStates); GET(GetContinuousStateDerivatives); GET(GetEventIndicators); GET(GetContinuousStates);
    GET(DoStep);
    for (int solver = 0; solver < 2; solver++)
        for (int which = 0; which < 4; which++)
            co_simulation(solver, which);
    model_exchange();
    misuse();
    fclose(out);
    return failures ? 1 : 0;
}
