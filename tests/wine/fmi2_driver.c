/*
 * fmi2_driver.c - a minimal FMI 2.0 Co-Simulation importer, written for this
 * project's cross-platform test (tests/wine/run_wine_test.py).
 *
 * The same source is compiled natively with gcc (it then loads
 * binaries/linux64/<id>.so), with mingw-w64 for Windows (it then loads
 * binaries/win64/<id>.dll, run under Wine) and with aarch64-linux-gnu-gcc
 * (binaries/aarch64-linux/<id>.so, run under qemu-aarch64:
 * tests/aarch64/run_qemu_test.py).  It does what an importer does:
 * reads modelDescription.xml of the unzipped FMU (GUID, modelIdentifier,
 * value references), loads the binary of its platform, instantiates with the
 * resource URI it is given, and runs the full Co-Simulation call sequence:
 *
 *   for solver 0 and 1, for the paper's three manoeuvres (4/4, 4/2, 2/4 rad/s,
 *   10 s, default V0) and a stop-and-go case with variable communication steps:
 *     Instantiate, SetDebugLogging, SetInteger(solver), SetupExperiment,
 *     EnterInitializationMode, SetReal(inputs), ExitInitializationMode,
 *     DoStep/GetReal to 10 s (GetFMUstate + Serialize at 5 s),
 *     SetFMUstate back to 5 s and run again (must repeat bitwise),
 *     DeSerializeFMUstate + SetFMUstate and run again (bitwise),
 *     Reset and run the whole case again (bitwise), Terminate, FreeInstance;
 *
 * then misuse cases (wrong GUID, wrong fmuType, NaN inputs, calls out of
 * sequence, bad arguments, foreign or damaged FMU states) and the warnings
 * of fmi2Instantiate for each resource URI given (the URIs themselves are
 * written as <URI> in logged messages, as they differ by platform).
 *
 * Output (one line per record, the runner compares two such files):
 *   I <key> <value>                  information (differs by platform)
 *   R <case> <hex bits of t> <hex bits of each Real output> ...
 *   S <case> <label> <value>         statuses and discrete results
 *   L <case> <status> <category> <message>   every logger call
 *   B <case> <hex bytes>             the serialized FMU state at 5 s
 *   C <case> ok|FAIL <label>[: detail]       the driver's own checks
 * Reals are written as the 16 hex digits of their IEEE-754 bits, so the
 * comparison can tell bitwise equality from a rounding difference.
 *
 * Usage: fmi2_driver FMU_DIR OUT_FILE MAIN_URI [URI ...]
 *   FMU_DIR   the unzipped FMU (a native path)
 *   OUT_FILE  where to write the records
 *   MAIN_URI  fmuResourceLocation for every run
 *   URI ...   further resource URIs whose warnings are recorded
 * Exit code: 0 when every own check passed, 1 otherwise, 2 on a setup error.
 */
#define __USE_MINGW_ANSI_STDIO 1 /* C99 printf/vsnprintf on Windows too */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef _WIN32
#include <windows.h>
#define PLATFORM "win64"
#define LIBEXT ".dll"
#define DIRSEP "\\"
#else
#include <dlfcn.h>
#ifdef __aarch64__
/* FMI 2.0 names no aarch64 platform; the aarch64 test (tests/aarch64/) puts
 * the binary where FMI 3.0 does, binaries/aarch64-linux/. */
#define PLATFORM "aarch64-linux"
#else
#define PLATFORM "linux64"
#endif
#define LIBEXT ".so"
#define DIRSEP "/"
#endif

/* ---- the FMI 2.0 C types (declared here from the standard's text) ------ */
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
typedef enum {
    fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime, fmi2Terminated
} fmi2StatusKind;

typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status,
                                   fmi2String, fmi2String, ...);
typedef struct {
    fmi2CallbackLogger logger;
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

typedef struct {
    const char *(*GetTypesPlatform)(void);
    const char *(*GetVersion)(void);
    fmi2Status (*SetDebugLogging)(fmi2Component, fmi2Boolean, size_t, const fmi2String[]);
    fmi2Component (*Instantiate)(fmi2String, fmi2Type, fmi2String, fmi2String,
                                 const fmi2CallbackFunctions *, fmi2Boolean, fmi2Boolean);
    void (*FreeInstance)(fmi2Component);
    fmi2Status (*SetupExperiment)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean,
                                  fmi2Real);
    fmi2Status (*EnterInitializationMode)(fmi2Component);
    fmi2Status (*ExitInitializationMode)(fmi2Component);
    fmi2Status (*Terminate)(fmi2Component);
    fmi2Status (*Reset)(fmi2Component);
    fmi2Status (*GetReal)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Real[]);
    fmi2Status (*GetInteger)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Integer[]);
    fmi2Status (*SetReal)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2Real[]);
    fmi2Status (*SetInteger)(fmi2Component, const fmi2ValueReference[], size_t,
                             const fmi2Integer[]);
    fmi2Status (*GetFMUstate)(fmi2Component, fmi2FMUstate *);
    fmi2Status (*SetFMUstate)(fmi2Component, fmi2FMUstate);
    fmi2Status (*FreeFMUstate)(fmi2Component, fmi2FMUstate *);
    fmi2Status (*SerializedFMUstateSize)(fmi2Component, fmi2FMUstate, size_t *);
    fmi2Status (*SerializeFMUstate)(fmi2Component, fmi2FMUstate, fmi2Byte[], size_t);
    fmi2Status (*DeSerializeFMUstate)(fmi2Component, const fmi2Byte[], size_t, fmi2FMUstate *);
    fmi2Status (*DoStep)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
    fmi2Status (*CancelStep)(fmi2Component);
    fmi2Status (*GetStatus)(fmi2Component, fmi2StatusKind, fmi2Status *);
    fmi2Status (*GetRealStatus)(fmi2Component, fmi2StatusKind, fmi2Real *);
    fmi2Status (*GetBooleanStatus)(fmi2Component, fmi2StatusKind, fmi2Boolean *);
} Api;

static Api fmi;
static FILE *out;
static int failures;
static const char *cur_case = "-";
/* URIs replaced by "<URI>" in logged messages (they differ by platform). */
static const char *uris[64];
static int n_uris;

/* ---- output ------------------------------------------------------------ */
static uint64_t bits(double x)
{
    uint64_t u;
    memcpy(&u, &x, sizeof u);
    return u;
}

static void check(const char *label, int ok, const char *detail)
{
    fprintf(out, "C %s %s %s%s%s\n", cur_case, ok ? "ok" : "FAIL", label, detail && *detail ? ": " : "",
            detail ? detail : "");
    if (!ok) {
        failures++;
        fprintf(stderr, "FAIL %s %s %s\n", cur_case, label, detail ? detail : "");
    }
}

static void record(const char *label, long value)
{
    fprintf(out, "S %s %s %ld\n", cur_case, label, value);
}

/* Writes s to out with every URI of uris[] replaced by <URI> and every
 * newline by "\n", so that a message stays on one line. */
static void put_message(const char *s)
{
    while (*s) {
        size_t best = 0;
        for (int i = 0; i < n_uris; i++) {
            size_t n = strlen(uris[i]);
            if (n > best && strncmp(s, uris[i], n) == 0)
                best = n;
        }
        if (best) {
            fputs("<URI>", out);
            s += best;
            continue;
        }
        if (*s == '\n')
            fputs("\\n", out);
        else if (*s != '\r')
            fputc(*s, out);
        s++;
    }
}

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    char buf[8192];
    va_list ap;
    (void)env;
    (void)name;
    va_start(ap, message);
    vsnprintf(buf, sizeof buf, message ? message : "(null)", ap);
    va_end(ap);
    fprintf(out, "L %s %d %s ", cur_case, (int)status, category ? category : "(null)");
    put_message(buf);
    fputc('\n', out);
}

static const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

/* ---- modelDescription.xml (only what this driver needs) ---------------- */
static char *xml;

static char *read_file(const char *path)
{
    FILE *f = fopen(path, "rb");
    if (!f)
        return NULL;
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *b = malloc((size_t)n + 1);
    if (!b || fread(b, 1, (size_t)n, f) != (size_t)n) {
        fclose(f);
        free(b);
        return NULL;
    }
    b[n] = 0;
    fclose(f);
    return b;
}

/* Value of attribute `attr` of the element whose start tag begins at `tag`
 * ('<'), copied to dst (entities left as they are); 0 if absent. Attributes
 * may come in any order, separated by any white space, quoted with ' or ". */
static int attribute(const char *tag, const char *attr, char *dst, size_t cap)
{
    const char *p = tag + 1;
    size_t want = strlen(attr);
    while (*p && !strchr(" \t\r\n/>", *p)) /* the element name */
        p++;
    for (;;) {
        while (*p && strchr(" \t\r\n", *p))
            p++;
        if (!*p || *p == '>' || *p == '/')
            return 0;
        const char *name = p;
        while (*p && *p != '=' && !strchr(" \t\r\n>", *p))
            p++;
        size_t name_len = (size_t)(p - name);
        while (*p && strchr(" \t\r\n", *p))
            p++;
        if (*p != '=')
            return 0;
        p++;
        while (*p && strchr(" \t\r\n", *p))
            p++;
        char quote = *p;
        if (quote != '"' && quote != '\'')
            return 0;
        const char *value = ++p;
        while (*p && *p != quote)
            p++;
        if (!*p)
            return 0;
        if (name_len == want && strncmp(name, attr, want) == 0) {
            size_t n = (size_t)(p - value);
            if (n >= cap)
                return 0;
            memcpy(dst, value, n);
            dst[n] = 0;
            return 1;
        }
        p++;
    }
}

/* The '>' that ends the start tag beginning at `tag` (quotes respected). */
static const char *tag_end(const char *tag)
{
    char quote = 0;
    for (const char *p = tag; *p; p++) {
        if (quote) {
            if (*p == quote)
                quote = 0;
        } else if (*p == '"' || *p == '\'') {
            quote = *p;
        } else if (*p == '>') {
            return p;
        }
    }
    return NULL;
}

#define MAX_OUT 64
typedef struct {
    char name[64];
    fmi2ValueReference vr;
} Var;
static Var outputs[MAX_OUT];
static int n_outputs;
static fmi2ValueReference out_vrs[MAX_OUT];

/* The value reference of variable `name`, or exits (attributes in any order). */
static fmi2ValueReference vr_of(const char *name)
{
    for (const char *p = strstr(xml, "<ScalarVariable "); p; p = strstr(p + 1, "<ScalarVariable ")) {
        char n[64], v[32];
        if (attribute(p, "name", n, sizeof n) && strcmp(n, name) == 0 &&
            attribute(p, "valueReference", v, sizeof v))
            return (fmi2ValueReference)strtoul(v, NULL, 10);
    }
    fprintf(stderr, "modelDescription.xml has no variable %s\n", name);
    exit(2);
}

/* Every Real output, in the order of modelDescription.xml. */
static void find_outputs(void)
{
    for (const char *p = strstr(xml, "<ScalarVariable "); p; p = strstr(p + 1, "<ScalarVariable ")) {
        char causality[32], name[64], vr[32];
        const char *type = tag_end(p);
        if (!attribute(p, "causality", causality, sizeof causality) ||
            strcmp(causality, "output") != 0 || !type)
            continue;
        while (*++type == ' ' || *type == '\n' || *type == '\r' || *type == '\t') {
        }
        if (strncmp(type, "<Real", 5) != 0 || n_outputs == MAX_OUT)
            continue;
        if (!attribute(p, "name", name, sizeof name) ||
            !attribute(p, "valueReference", vr, sizeof vr))
            continue;
        strcpy(outputs[n_outputs].name, name);
        outputs[n_outputs].vr = (fmi2ValueReference)strtoul(vr, NULL, 10);
        out_vrs[n_outputs] = outputs[n_outputs].vr;
        n_outputs++;
    }
}

/* ---- loading the binary ------------------------------------------------ */
static void *lib;

static void *sym(const char *name)
{
#ifdef _WIN32
    void *f = (void *)GetProcAddress((HMODULE)lib, name);
#else
    void *f = dlsym(lib, name);
#endif
    if (!f) {
        fprintf(stderr, "the binary does not export %s\n", name);
        exit(2);
    }
    return f;
}

static void load(const char *path)
{
#ifdef _WIN32
    lib = (void *)LoadLibraryA(path);
    if (!lib) {
        fprintf(stderr, "LoadLibrary(%s) failed: error %lu\n", path, GetLastError());
        exit(2);
    }
#else
    lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "dlopen(%s) failed: %s\n", path, dlerror());
        exit(2);
    }
#endif
#define LOAD(f) *(void **)(&fmi.f) = sym("fmi2" #f)
    LOAD(GetTypesPlatform);
    LOAD(GetVersion);
    LOAD(SetDebugLogging);
    LOAD(Instantiate);
    LOAD(FreeInstance);
    LOAD(SetupExperiment);
    LOAD(EnterInitializationMode);
    LOAD(ExitInitializationMode);
    LOAD(Terminate);
    LOAD(Reset);
    LOAD(GetReal);
    LOAD(GetInteger);
    LOAD(SetReal);
    LOAD(SetInteger);
    LOAD(GetFMUstate);
    LOAD(SetFMUstate);
    LOAD(FreeFMUstate);
    LOAD(SerializedFMUstateSize);
    LOAD(SerializeFMUstate);
    LOAD(DeSerializeFMUstate);
    LOAD(DoStep);
    LOAD(CancelStep);
    LOAD(GetStatus);
    LOAD(GetRealStatus);
    LOAD(GetBooleanStatus);
#undef LOAD
}

/* ---- the runs ---------------------------------------------------------- */
static char guid[128];
static const char *main_uri;
static fmi2ValueReference vr_wl, vr_wr, vr_solver;

/* One case: inputs as a function of time, communication steps in ms. */
typedef struct {
    const char *name;
    void (*inputs)(long ms, double *wl, double *wr);
    long (*step_ms)(long k); /* k-th communication step, ms */
} Case;

static double in_l, in_r;
static void const_inputs(long ms, double *wl, double *wr)
{
    (void)ms;
    *wl = in_l;
    *wr = in_r;
}

/* Stop and go: forward, stop, right turn, stop, reverse, left turn. */
static void stop_and_go(long ms, double *wl, double *wr)
{
    static const struct { long until_ms; double l, r; } seg[] = {
        {2000, 4, 4}, {3500, 0, 0}, {5500, 4, 2}, {6500, 0, 0}, {8000, -3, -3}, {10000, 1.5, 5},
    };
    for (size_t i = 0; i < sizeof seg / sizeof seg[0]; i++)
        if (ms < seg[i].until_ms) {
            *wl = seg[i].l;
            *wr = seg[i].r;
            return;
        }
    *wl = *wr = 0;
}

static long step_10ms(long k)
{
    (void)k;
    return 10;
}

/* Variable communication steps: 10, 25, 5, 40 ms, repeating. */
static long step_variable(long k)
{
    static const long s[] = {10, 25, 5, 40};
    return s[k % 4];
}

#define STOP_MS 10000
#define MAX_ROWS 2100
typedef struct {
    int n;
    double t[MAX_ROWS];
    double y[MAX_ROWS][MAX_OUT];
} Rows;

static const char *st_name(fmi2Status s)
{
    static const char *names[] = {"OK", "Warning", "Discard", "Error", "Fatal", "Pending"};
    return (s >= 0 && s <= 5) ? names[s] : "?";
}

static int expect_ok(const char *what, fmi2Status s)
{
    if (s != fmi2OK) {
        char d[128];
        snprintf(d, sizeof d, "%s returned %s", what, st_name(s));
        check(what, 0, d);
        return 0;
    }
    return 1;
}

/* Steps from ms_from to STOP_MS (k_from = index of the first step), getting
 * every Real output after each step into rows (rows->n counts). */
static int run_from(fmi2Component c, const Case *cs, long ms_from, long k_from, Rows *rows,
                    long save_ms, fmi2FMUstate *saved, long *saved_k)
{
    long ms = ms_from, k = k_from;
    rows->n = 0;
    while (ms < STOP_MS) {
        double u[2];
        long h = cs->step_ms(k);
        if (ms + h > STOP_MS)
            h = STOP_MS - ms;
        cs->inputs(ms, &u[0], &u[1]);
        fmi2ValueReference vrs[2] = {vr_wl, vr_wr};
        if (!expect_ok("fmi2SetReal", fmi.SetReal(c, vrs, 2, u)))
            return 0;
        /* communication points as an importer computes them: ms / 1000 */
        if (!expect_ok("fmi2DoStep", fmi.DoStep(c, ms / 1000.0, h / 1000.0, fmi2True)))
            return 0;
        ms += h;
        k++;
        if (rows->n < MAX_ROWS) {
            rows->t[rows->n] = ms / 1000.0;
            if (!expect_ok("fmi2GetReal",
                           fmi.GetReal(c, out_vrs, (size_t)n_outputs, rows->y[rows->n])))
                return 0;
            rows->n++;
        }
        if (saved && ms == save_ms) {
            if (!expect_ok("fmi2GetFMUstate", fmi.GetFMUstate(c, saved)))
                return 0;
            *saved_k = k;
        }
    }
    return 1;
}

static int same_rows(const Rows *a, int a_from, const Rows *b)
{
    if (a->n - a_from != b->n)
        return 0;
    for (int i = 0; i < b->n; i++) {
        if (bits(a->t[a_from + i]) != bits(b->t[i]))
            return 0;
        for (int j = 0; j < n_outputs; j++)
            if (bits(a->y[a_from + i][j]) != bits(b->y[i][j]))
                return 0;
    }
    return 1;
}

static const fmi2String log_categories[] = {"logEvents", "logStatusWarning", "logStatusError"};

/* Instantiate .. ExitInitializationMode for `solver`. */
static int start(fmi2Component c, int solver, const Case *cs)
{
    fmi2Integer s = solver;
    double u[2];
    fmi2ValueReference vrs[2] = {vr_wl, vr_wr};
    cs->inputs(0, &u[0], &u[1]);
    return expect_ok("fmi2SetDebugLogging", fmi.SetDebugLogging(c, fmi2True, 3, log_categories)) &&
           expect_ok("fmi2SetInteger", fmi.SetInteger(c, &vr_solver, 1, &s)) &&
           expect_ok("fmi2SetupExperiment",
                     fmi.SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2True, STOP_MS / 1000.0)) &&
           expect_ok("fmi2EnterInitializationMode", fmi.EnterInitializationMode(c)) &&
           expect_ok("fmi2SetReal", fmi.SetReal(c, vrs, 2, u)) &&
           expect_ok("fmi2ExitInitializationMode", fmi.ExitInitializationMode(c));
}

static Rows first, again;

static void run_case(const Case *cs, int solver)
{
    char name[64];
    snprintf(name, sizeof name, "%s/solver%d", cs->name, solver);
    cur_case = name;
    fmi2Component c = fmi.Instantiate("tv", fmi2CoSimulation, guid, main_uri, &callbacks,
                                      fmi2False, fmi2False);
    check("fmi2Instantiate", c != NULL, "");
    if (!c)
        return;
    fmi2FMUstate mid = NULL, restored = NULL;
    long mid_k = 0;
    if (start(c, solver, cs) && run_from(c, cs, 0, 0, &first, 5000, &mid, &mid_k)) {
        for (int i = 0; i < first.n; i++) {
            fprintf(out, "R %s %016llx", name, (unsigned long long)bits(first.t[i]));
            for (int j = 0; j < n_outputs; j++)
                fprintf(out, " %016llx", (unsigned long long)bits(first.y[i][j]));
            fputc('\n', out);
        }
        int i_mid = -1; /* row of t = 5 s */
        for (int i = 0; i < first.n; i++)
            if (first.t[i] == 5.0)
                i_mid = i;
        check("state at 5 s taken", mid != NULL && i_mid >= 0, "");
        if (mid && i_mid >= 0) {
            /* fmi2SetFMUstate: back to 5 s, the outputs there, the same rest. */
            double y5[MAX_OUT];
            expect_ok("fmi2SetFMUstate", fmi.SetFMUstate(c, mid));
            expect_ok("fmi2GetReal", fmi.GetReal(c, out_vrs, (size_t)n_outputs, y5));
            int same5 = 1;
            for (int j = 0; j < n_outputs; j++)
                same5 &= bits(y5[j]) == bits(first.y[i_mid][j]);
            check("outputs after fmi2SetFMUstate = outputs at 5 s", same5, "");
            check("rerun from the FMU state repeats bitwise",
                  run_from(c, cs, 5000, mid_k, &again, -1, NULL, NULL) &&
                      same_rows(&first, i_mid + 1, &again),
                  "");
            /* serialize, deserialize into a new state, set it, run again */
            size_t size = 0;
            expect_ok("fmi2SerializedFMUstateSize", fmi.SerializedFMUstateSize(c, mid, &size));
            fmi2Byte *blob = malloc(size ? size : 1);
            if (blob && expect_ok("fmi2SerializeFMUstate", fmi.SerializeFMUstate(c, mid, blob, size))) {
                record("serialized_size", (long)size);
                fprintf(out, "B %s ", name);
                for (size_t i = 0; i < size; i++)
                    fprintf(out, "%02x", (unsigned char)blob[i]);
                fputc('\n', out);
                if (expect_ok("fmi2DeSerializeFMUstate", fmi.DeSerializeFMUstate(c, blob, size, &restored)) &&
                    expect_ok("fmi2SetFMUstate", fmi.SetFMUstate(c, restored)))
                    check("rerun from the deserialized FMU state repeats bitwise",
                          run_from(c, cs, 5000, mid_k, &again, -1, NULL, NULL) &&
                              same_rows(&first, i_mid + 1, &again),
                          "");
            }
            free(blob);
        }
        fmi.FreeFMUstate(c, &mid);
        fmi.FreeFMUstate(c, &restored);
        check("fmi2FreeFMUstate sets the state to NULL", mid == NULL && restored == NULL, "");
        /* fmi2Reset: parameters back to their start values, the run again */
        if (expect_ok("fmi2Terminate", fmi.Terminate(c)) && expect_ok("fmi2Reset", fmi.Reset(c))) {
            fmi2Integer s = -1;
            expect_ok("fmi2GetInteger", fmi.GetInteger(c, &vr_solver, 1, &s));
            record("solver_after_reset", s);
            check("rerun after fmi2Reset repeats bitwise",
                  start(c, solver, cs) && run_from(c, cs, 0, 0, &again, -1, NULL, NULL) &&
                      same_rows(&first, 0, &again),
                  "");
        }
        expect_ok("fmi2Terminate", fmi.Terminate(c));
    }
    fmi.FreeInstance(c);
}

/* ---- misuse ------------------------------------------------------------ */
static fmi2Component inst(const char *uri)
{
    return fmi.Instantiate("tv", fmi2CoSimulation, guid, uri, &callbacks, fmi2False, fmi2False);
}

/* With loggingOn: warnings of fmi2Instantiate itself reach the logger. */
static fmi2Component inst_logging(const char *uri)
{
    return fmi.Instantiate("tv", fmi2CoSimulation, guid, uri, &callbacks, fmi2False, fmi2True);
}

static void misuse(void)
{
    double nan = NAN, one = 1.0, y[MAX_OUT];
    fmi2Status s;
    fmi2Component c;

    cur_case = "wrong_guid";
    c = fmi.Instantiate("tv", fmi2CoSimulation, "{00000000-0000-0000-0000-000000000000}",
                        main_uri, &callbacks, fmi2False, fmi2False);
    record("instance_is_null", c == NULL);
    if (c)
        fmi.FreeInstance(c);

    cur_case = "model_exchange";
    c = fmi.Instantiate("tv", fmi2ModelExchange, guid, main_uri, &callbacks, fmi2False, fmi2False);
    record("instance_is_null", c == NULL);
    if (c)
        fmi.FreeInstance(c);

    cur_case = "null_resource_location";
    c = inst_logging(NULL);
    record("instance_is_null", c == NULL);
    if (c)
        fmi.FreeInstance(c);

    cur_case = "out_of_sequence";
    c = inst(main_uri);
    if (c) {
        record("DoStep_in_Instantiated", fmi.DoStep(c, 0.0, 0.01, fmi2True));
        fmi.Reset(c);
        record("ExitInitializationMode_in_Instantiated", fmi.ExitInitializationMode(c));
        fmi.Reset(c);
        record("CancelStep", fmi.CancelStep(c));
        fmi.Reset(c);
        fmi.SetupExperiment(c, fmi2False, 0, 0, fmi2False, 0);
        fmi.EnterInitializationMode(c);
        fmi.ExitInitializationMode(c);
        fmi2Integer solver = 0;
        record("SetInteger_fixed_parameter_in_StepMode", fmi.SetInteger(c, &vr_solver, 1, &solver));
        fmi.Reset(c);
        record("Terminate_in_Instantiated", fmi.Terminate(c));
        fmi.FreeInstance(c);
    }

    cur_case = "nan_input";
    c = inst(main_uri);
    if (c) {
        fmi2FMUstate good = NULL;
        record("SetReal_NaN_in_Instantiated", fmi.SetReal(c, &vr_wl, 1, &nan));
        fmi.Reset(c);
        fmi.SetupExperiment(c, fmi2False, 0, 0, fmi2False, 0);
        fmi.EnterInitializationMode(c);
        fmi.ExitInitializationMode(c);
        fmi.SetReal(c, &vr_wl, 1, &one);
        record("DoStep", fmi.DoStep(c, 0.0, 0.5, fmi2True));
        record("GetFMUstate", fmi.GetFMUstate(c, &good));
        double inf = INFINITY;
        record("SetReal_inf_in_StepMode", fmi.SetReal(c, &vr_wr, 1, &inf));
        record("DoStep_after_error", fmi.DoStep(c, 0.5, 0.5, fmi2True));
        record("SetFMUstate_taken_before_the_error", fmi.SetFMUstate(c, good));
        record("DoStep_after_SetFMUstate", fmi.DoStep(c, 0.5, 0.5, fmi2True));
        s = fmi.GetReal(c, out_vrs, (size_t)n_outputs, y);
        record("GetReal", s);
        fprintf(out, "R nan_input/resumed %016llx", (unsigned long long)bits(1.0));
        for (int j = 0; j < n_outputs; j++)
            fprintf(out, " %016llx", (unsigned long long)bits(y[j]));
        fputc('\n', out);
        fmi.FreeFMUstate(c, &good);
        fmi.FreeInstance(c);
    }

    cur_case = "bad_arguments";
    c = inst(main_uri);
    if (c) {
        fmi2ValueReference bad = 9999;
        fmi2Real r;
        static const fmi2String warnings[] = {"logStatusWarning"};
        fmi.SetDebugLogging(c, fmi2True, 1, warnings);
        fmi.SetupExperiment(c, fmi2False, 0, 0, fmi2False, 0);
        fmi.EnterInitializationMode(c);
        fmi.ExitInitializationMode(c);
        record("GetReal_unknown_vr", fmi.GetReal(c, &bad, 1, &r));
        fmi.Reset(c);
        fmi.SetupExperiment(c, fmi2False, 0, 0, fmi2True, 1.0);
        fmi.EnterInitializationMode(c);
        fmi.ExitInitializationMode(c);
        record("DoStep_wrong_communication_point", fmi.DoStep(c, 0.25, 0.01, fmi2True));
        fmi.Reset(c);
        fmi.SetupExperiment(c, fmi2False, 0, 0, fmi2True, 1.0);
        fmi.EnterInitializationMode(c);
        fmi.ExitInitializationMode(c);
        record("DoStep_negative_step", fmi.DoStep(c, 0.0, -0.01, fmi2True));
        fmi.Reset(c);
        fmi.SetupExperiment(c, fmi2False, 0, 0, fmi2True, 1.0);
        fmi.EnterInitializationMode(c);
        fmi.ExitInitializationMode(c);
        record("DoStep_past_stop_time", fmi.DoStep(c, 0.0, 1.5, fmi2True));
        fmi.Reset(c);
        record("SetupExperiment_tolerance_NaN", fmi.SetupExperiment(c, fmi2True, nan, 0, fmi2False, 0));
        fmi.Reset(c);
        static const fmi2String unknown[] = {"logNoSuchCategory"};
        record("SetDebugLogging_unknown_category", fmi.SetDebugLogging(c, fmi2True, 1, unknown));
        fmi.Reset(c);
        fmi2Real when = -1;
        record("GetRealStatus_in_Instantiated", fmi.GetRealStatus(c, fmi2LastSuccessfulTime, &when));
        fmi.Reset(c);
        fmi.SetupExperiment(c, fmi2False, 0, 0, fmi2False, 0);
        fmi.EnterInitializationMode(c);
        fmi.ExitInitializationMode(c);
        fmi.DoStep(c, 0.0, 0.125, fmi2True);
        record("GetRealStatus_LastSuccessfulTime", fmi.GetRealStatus(c, fmi2LastSuccessfulTime, &when));
        fprintf(out, "S %s last_successful_time %016llx\n", cur_case, (unsigned long long)bits(when));
        fmi2Status st;
        record("GetStatus_Pending", fmi.GetStatus(c, fmi2PendingStatus, &st));
        fmi.FreeInstance(c);
    }

    cur_case = "fmu_states";
    c = inst(main_uri);
    fmi2Component other = inst(main_uri);
    if (c && other) {
        fmi2FMUstate foreign = NULL, restored = NULL;
        record("GetFMUstate_other", fmi.GetFMUstate(other, &foreign));
        record("SetFMUstate_of_another_instance", fmi.SetFMUstate(c, foreign));
        fmi.Reset(c);
        static const fmi2Byte junk[40] = "not an FMU state, just forty bytes....";
        record("DeSerializeFMUstate_junk", fmi.DeSerializeFMUstate(c, junk, sizeof junk, &restored));
        record("restored_is_null", restored == NULL);
        fmi.FreeFMUstate(other, &foreign);
    }
    if (other)
        fmi.FreeInstance(other);
    if (c)
        fmi.FreeInstance(c);
}

/* The FMU's warnings (if any) at fmi2Instantiate for each resource URI of
 * the command line (case uriN for the N-th; uri0 is MAIN_URI). */
static void resource_uris(int n, char **given)
{
    char name[32];
    for (int i = 0; i < n; i++) {
        snprintf(name, sizeof name, "uri%d", i);
        cur_case = name;
        fmi2Component c = inst_logging(given[i]);
        record("instance_is_null", c == NULL);
        if (c)
            fmi.FreeInstance(c);
    }
}

int main(int argc, char **argv)
{
    if (argc < 4) {
        fprintf(stderr, "usage: %s FMU_DIR OUT_FILE MAIN_URI [URI ...]\n", argv[0]);
        return 2;
    }
    const char *dir = argv[1];
    main_uri = argv[3];
    for (int i = 3; i < argc && n_uris < 64; i++)
        uris[n_uris++] = argv[i];
    char path[4096], id[128];
    snprintf(path, sizeof path, "%s" DIRSEP "modelDescription.xml", dir);
    if (!(xml = read_file(path))) {
        fprintf(stderr, "cannot read %s\n", path);
        return 2;
    }
    const char *cs_tag = strstr(xml, "<CoSimulation ");
    const char *root = strstr(xml, "<fmiModelDescription ");
    if (!root || !attribute(root, "guid", guid, sizeof guid) || !cs_tag ||
        !attribute(cs_tag, "modelIdentifier", id, sizeof id)) {
        fprintf(stderr, "%s: no guid or CoSimulation modelIdentifier\n", path);
        return 2;
    }
    vr_wl = vr_of("omega_L");
    vr_wr = vr_of("omega_R");
    vr_solver = vr_of("solver");
    find_outputs();
    snprintf(path, sizeof path, "%s" DIRSEP "binaries" DIRSEP PLATFORM DIRSEP "%s" LIBEXT, dir, id);
    load(path);
    if (!(out = fopen(argv[2], "wb"))) { /* "\n" line ends on every platform */
        fprintf(stderr, "cannot write %s\n", argv[2]);
        return 2;
    }
    fprintf(out, "I platform %s\nI binary %s\n", PLATFORM, path);
    fprintf(out, "S - fmi2GetVersion %s\nS - fmi2GetTypesPlatform %s\n", fmi.GetVersion(),
            fmi.GetTypesPlatform());
    fprintf(out, "S - guid %s\nS - outputs", guid);
    for (int j = 0; j < n_outputs; j++)
        fprintf(out, " %s", outputs[j].name);
    fputc('\n', out);

    static const struct { const char *name; double l, r; } paper[] = {
        {"forward_4_4", 4, 4}, {"right_4_2", 4, 2}, {"left_2_4", 2, 4},
    };
    for (int solver = 0; solver <= 1; solver++) {
        for (int m = 0; m < 3; m++) {
            Case cs = {paper[m].name, const_inputs, step_10ms};
            in_l = paper[m].l;
            in_r = paper[m].r;
            run_case(&cs, solver);
        }
        Case sg = {"stop_and_go", stop_and_go, step_variable};
        run_case(&sg, solver);
    }
    misuse();
    resource_uris(argc - 3, argv + 3);
    cur_case = "-";
    fprintf(out, "I own_check_failures %d\n", failures);
    fclose(out);
    printf("%s: %d own check failure(s), records in %s\n", PLATFORM, failures, argv[2]);
    return failures ? 1 : 0;
}
