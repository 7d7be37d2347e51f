/* fmi_host: a small, portable FMI 2.0 co-simulation host driven by a script (tests/fmi_host.py).

   usage: fmi_host BINARY RESOURCE_URI GUID SCRIPT

   BINARY is the FMU's shared library (binaries/<platform>/<id>.so|.dll), RESOURCE_URI what
   fmi2Instantiate gets as fmuResourceLocation, GUID its fmuGUID. SCRIPT holds one command a line
   ('#' comments and blank lines are skipped); docs/hosts.md ("The portable FMI host") describes
   the commands and the output lines. Every result goes to stdout, one record a line, strings as
   JSON string literals, reals with %.17g: a call that fails, a missing function, a NULL instance
   or a bad script line is reported and the script goes on; a crash inside the FMU prints a CRASH
   line. One file for Linux (gcc, aarch64-linux-gnu-gcc: dlopen) and Windows
   (x86_64-w64-mingw32-gcc: LoadLibrary; link with -lpsapi). Needs fmi2FunctionTypes.h. */
#if defined(_WIN32)
#define __USE_MINGW_ANSI_STDIO 1 /* correct %.17g and strtod in msvcrt-based mingw programs */
#define WIN32_LEAN_AND_MEAN
#include <windows.h> /* before psapi.h */
#include <fcntl.h>
#include <io.h>
#include <psapi.h>
#include <signal.h>
#define HOST_PLATFORM "win64"
#else
#define _GNU_SOURCE
#include <dlfcn.h>
#include <signal.h>
#include <sys/resource.h>
#include <time.h>
#include <unistd.h>
#if defined(__aarch64__)
#define HOST_PLATFORM "aarch64-linux"
#elif defined(__x86_64__)
#define HOST_PLATFORM "linux64"
#else
#define HOST_PLATFORM "unknown-linux"
#endif
#endif
#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2FunctionTypes.h"

#define PROTOCOL 1
#define MAX_INSTANCES 8
#define MAX_SLOTS 16
#define MAX_TOKENS 4096

/* ---- status codes: 0..5 are fmi2Status; the host's own are negative ---------------------- */
enum { S_MISSING = -1, S_NOINSTANCE = -2, S_USAGE = -3, S_HOSTFAIL = -4, S_NULL = -5 };

static const char *status_word(int s)
{
    switch (s) {
    case fmi2OK: return "OK";
    case fmi2Warning: return "Warning";
    case fmi2Discard: return "Discard";
    case fmi2Error: return "Error";
    case fmi2Fatal: return "Fatal";
    case fmi2Pending: return "Pending";
    case S_MISSING: return "missing";
    case S_NOINSTANCE: return "noinstance";
    case S_USAGE: return "usage";
    case S_HOSTFAIL: return "hostfail";
    case S_NULL: return "null";
    default: return "unknown";
    }
}

/* ---- the FMU's functions ------------------------------------------------------------------ */
#define FMI_FUNCTIONS(X)                                                                               \
    X(GetTypesPlatform) X(GetVersion) X(SetDebugLogging) X(Instantiate) X(FreeInstance)                \
    X(SetupExperiment) X(EnterInitializationMode) X(ExitInitializationMode) X(Terminate) X(Reset)      \
    X(GetReal) X(GetInteger) X(GetBoolean) X(GetString) X(SetReal) X(SetInteger) X(SetBoolean)         \
    X(SetString) X(GetFMUstate) X(SetFMUstate) X(FreeFMUstate) X(SerializedFMUstateSize)               \
    X(SerializeFMUstate) X(DeSerializeFMUstate) X(GetDirectionalDerivative)                            \
    X(SetRealInputDerivatives) X(GetRealOutputDerivatives) X(DoStep) X(CancelStep) X(GetStatus)        \
    X(GetRealStatus) X(GetIntegerStatus) X(GetBooleanStatus) X(GetStringStatus)

static struct {
#define X(n) fmi2##n##TYPE *n;
    FMI_FUNCTIONS(X)
#undef X
} F;

/* ---- output ------------------------------------------------------------------------------- */
static void put_json(const char *s) /* a JSON string literal; NULL as null */
{
    if (s == NULL) {
        fputs("null", stdout);
        return;
    }
    putchar('"');
    for (const unsigned char *p = (const unsigned char *)s; *p; p++) {
        switch (*p) {
        case '"': fputs("\\\"", stdout); break;
        case '\\': fputs("\\\\", stdout); break;
        case '\n': fputs("\\n", stdout); break;
        case '\r': fputs("\\r", stdout); break;
        case '\t': fputs("\\t", stdout); break;
        default:
            if (*p < 0x20 || *p == 0x7f) printf("\\u%04x", *p);
            else putchar(*p); /* bytes >= 0x80 as they are (UTF-8) */
        }
    }
    putchar('"');
}

static void put_real(double v)
{
    if (isnan(v)) fputs("nan", stdout);
    else if (isinf(v)) fputs(v > 0 ? "inf" : "-inf", stdout);
    else printf("%.17g", v);
}

/* ---- state of the run --------------------------------------------------------------------- */
typedef struct {
    fmi2Component c;
    char name[256];
    double time;  /* the host's clock: the end of the last step, or the setup's start time */
    double start; /* the setup's start time: the origin of the steps' grid */
} Instance;

static Instance inst[MAX_INSTANCES];
static int n_inst = 0, cur = -1;
static fmi2FMUstate slots[MAX_SLOTS];
static double slot_time[MAX_SLOTS]; /* the host's clock when the state was got (NAN: unknown) */
static char *ser_bytes[MAX_SLOTS];
static size_t ser_size[MAX_SLOTS];
static double ser_time[MAX_SLOTS];
static const char *arg_uri, *arg_guid;
static volatile int cur_line = 0;
static char cur_cmd[64] = "";
static long n_alloc = 0, n_free = 0;

static void *cb_alloc(size_t n, size_t size)
{
    void *p = calloc(n, size);
    if (p != NULL) n_alloc++;
    return p;
}

static void cb_free(void *p)
{
    if (p != NULL) n_free++;
    free(p);
}

static void cb_logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                      fmi2String message, ...)
{
    char small[1024], *buf = small;
    va_list ap, ap2;
    (void)env;
    if (message == NULL) {
        buf = NULL;
    } else {
        va_start(ap, message);
        va_copy(ap2, ap);
        int n = vsnprintf(small, sizeof small, message, ap);
        if (n >= (int)sizeof small && (buf = malloc((size_t)n + 1)) != NULL) vsnprintf(buf, (size_t)n + 1, message, ap2);
        else if (n < 0 || buf == NULL) buf = small;
        va_end(ap2);
        va_end(ap);
    }
    printf("LOG %d ", (int)status);
    put_json(category);
    putchar(' ');
    put_json(name);
    putchar(' ');
    put_json(buf);
    putchar('\n');
    if (buf != small && buf != NULL) free(buf);
}

static fmi2CallbackFunctions callbacks = {cb_logger, cb_alloc, cb_free, NULL, NULL};

static double now_seconds(void)
{
#if defined(_WIN32)
    LARGE_INTEGER f, c;
    QueryPerformanceFrequency(&f);
    QueryPerformanceCounter(&c);
    return (double)c.QuadPart / (double)f.QuadPart;
#else
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
#endif
}

static double t_start;

/* ---- what is in the process: Python, memory ----------------------------------------------- */
static void report_python(void)
{
    char found[1024] = "";
#if defined(_WIN32)
    HMODULE mods[1024];
    DWORD need = 0;
    if (EnumProcessModules(GetCurrentProcess(), mods, sizeof mods, &need)) {
        for (DWORD i = 0; i < need / sizeof(HMODULE) && i < 1024 && !found[0]; i++) {
            char path[MAX_PATH], low[MAX_PATH];
            if (GetModuleFileNameA(mods[i], path, sizeof path) == 0) continue;
            const char *base = strrchr(path, '\\');
            base = base ? base + 1 : path;
            size_t k = 0;
            for (; base[k] && k + 1 < sizeof low; k++) low[k] = (char)tolower((unsigned char)base[k]);
            low[k] = 0;
            if (strncmp(low, "python", 6) == 0 && k > 4 && strcmp(low + k - 4, ".dll") == 0)
                snprintf(found, sizeof found, "%s", path);
        }
    }
#else
    FILE *f = fopen("/proc/self/maps", "r");
    char line[4096];
    while (f != NULL && !found[0] && fgets(line, sizeof line, f) != NULL) {
        if (strstr(line, "libpython") != NULL) {
            char *p = strchr(line, '/');
            char *nl = strchr(line, '\n');
            if (nl) *nl = 0;
            const char *src = p ? p : line;
            size_t k = strlen(src) < sizeof found - 1 ? strlen(src) : sizeof found - 1;
            memcpy(found, src, k);
            found[k] = 0;
        }
    }
    if (f != NULL) fclose(f);
#endif
    printf("PYTHON %d ", found[0] ? 1 : 0);
    put_json(found[0] ? found : NULL);
    putchar('\n');
}

static long peak_rss_kb(void)
{
#if defined(_WIN32)
    PROCESS_MEMORY_COUNTERS pmc;
    if (GetProcessMemoryInfo(GetCurrentProcess(), &pmc, sizeof pmc)) return (long)(pmc.PeakWorkingSetSize / 1024);
    return -1;
#else
    /* VmHWM, not getrusage: ru_maxrss keeps the high-water mark of the process before its exec
       (a Python parent's, when started by subprocess) */
    FILE *f = fopen("/proc/self/status", "r");
    char line[256];
    long kb = -1;
    while (f != NULL && fgets(line, sizeof line, f) != NULL)
        if (strncmp(line, "VmHWM:", 6) == 0) kb = strtol(line + 6, NULL, 10);
    if (f != NULL) fclose(f);
    if (kb < 0) {
        struct rusage ru;
        if (getrusage(RUSAGE_SELF, &ru) == 0) kb = (long)ru.ru_maxrss;
    }
    return kb;
#endif
}

/* ---- crashes inside the FMU --------------------------------------------------------------- */
static void crash_report(const char *what)
{
    printf("CRASH %s %d ", what, cur_line);
    put_json(cur_cmd);
    putchar('\n');
    fflush(stdout);
}

#if defined(_WIN32)
static LONG WINAPI on_exception(EXCEPTION_POINTERS *e)
{
    char what[32];
    snprintf(what, sizeof what, "0x%08lx", (unsigned long)e->ExceptionRecord->ExceptionCode);
    crash_report(what);
    TerminateProcess(GetCurrentProcess(), 70);
    return EXCEPTION_EXECUTE_HANDLER;
}
#endif

static void on_signal(int sig)
{
    char what[32];
    snprintf(what, sizeof what, "signal-%d", sig);
    crash_report(what);
    _exit(70);
}

static void install_crash_handlers(void)
{
#if defined(_WIN32)
    SetUnhandledExceptionFilter(on_exception);
    signal(SIGABRT, on_signal);
#else
    int sigs[] = {SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGABRT};
    for (size_t i = 0; i < sizeof sigs / sizeof sigs[0]; i++) {
        struct sigaction sa;
        memset(&sa, 0, sizeof sa);
        sa.sa_handler = on_signal;
        sa.sa_flags = SA_RESETHAND;
        sigaction(sigs[i], &sa, NULL);
    }
#endif
}

/* ---- loading ------------------------------------------------------------------------------ */
static int load(const char *path)
{
    int missing = 0;
#if defined(_WIN32)
    wchar_t wpath[4096];
    HMODULE h = NULL;
    if (MultiByteToWideChar(CP_UTF8, 0, path, -1, wpath, 4096) > 0)
        h = LoadLibraryExW(wpath, NULL, LOAD_WITH_ALTERED_SEARCH_PATH); /* its folder for its own DLLs */
    if (h == NULL) {
        char msg[512];
        DWORD err = GetLastError();
        DWORD n = FormatMessageA(FORMAT_MESSAGE_FROM_SYSTEM | FORMAT_MESSAGE_IGNORE_INSERTS, NULL, err, 0, msg,
                                 sizeof msg, NULL);
        while (n > 0 && (msg[n - 1] == '\n' || msg[n - 1] == '\r' || msg[n - 1] == ' ')) msg[--n] = 0;
        char text[700];
        snprintf(text, sizeof text, "LoadLibrary error %lu: %s", (unsigned long)err, n ? msg : "");
        fputs("LOAD failed ", stdout);
        put_json(text);
        putchar('\n');
        return 0;
    }
#define X(n)                                                                                           \
    {                                                                                                  \
        FARPROC p = GetProcAddress(h, "fmi2" #n);                                                      \
        memcpy(&F.n, &p, sizeof F.n);                                                                  \
    }
    FMI_FUNCTIONS(X)
#undef X
#else
    void *h = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (h == NULL) {
        const char *e = dlerror();
        fputs("LOAD failed ", stdout);
        put_json(e ? e : "dlopen failed");
        putchar('\n');
        return 0;
    }
#define X(n)                                                                                           \
    {                                                                                                  \
        void *p = dlsym(h, "fmi2" #n);                                                                 \
        memcpy(&F.n, &p, sizeof F.n);                                                                  \
    }
    FMI_FUNCTIONS(X)
#undef X
#endif
    fputs("LOAD ok ", stdout);
    put_json(path);
    putchar('\n');
#define X(n)                                                                                           \
    if (F.n == NULL) {                                                                                 \
        printf("MISSING fmi2%s\n", #n);                                                                \
        missing++;                                                                                     \
    }
    FMI_FUNCTIONS(X)
#undef X
    fputs("VERSION ", stdout);
    put_json(F.GetVersion ? F.GetVersion() : NULL);
    putchar(' ');
    put_json(F.GetTypesPlatform ? F.GetTypesPlatform() : NULL);
    putchar('\n');
    return 1;
}

/* ---- script lines: tokens (bare words, or "JSON strings") --------------------------------- */
typedef struct {
    char *s;
    int quoted;
} Token;

static int hexval(int ch)
{
    if (ch >= '0' && ch <= '9') return ch - '0';
    if (ch >= 'a' && ch <= 'f') return ch - 'a' + 10;
    if (ch >= 'A' && ch <= 'F') return ch - 'A' + 10;
    return -1;
}

/* Splits line in place; returns the number of tokens, -1 on a malformed quoted string. */
static int tokenize(char *line, Token *tok, int max)
{
    int n = 0;
    char *p = line;
    while (*p) {
        while (*p == ' ' || *p == '\t') p++;
        if (!*p) break;
        if (n == max) return -1;
        if (*p == '"') {
            char *out = ++p, *start = p;
            for (;;) {
                if (*p == 0) return -1;
                if (*p == '"') break;
                if (*p == '\\') {
                    p++;
                    switch (*p) {
                    case 'n': *out++ = '\n'; break;
                    case 't': *out++ = '\t'; break;
                    case 'r': *out++ = '\r'; break;
                    case '/': *out++ = '/'; break;
                    case '"': *out++ = '"'; break;
                    case '\\': *out++ = '\\'; break;
                    case 'u': { /* \u00XX only (bytes); other text is written as UTF-8 bytes */
                        int a = hexval(p[1]), b = hexval(p[2]), c = hexval(p[3]), d = hexval(p[4]);
                        if (a != 0 || b != 0 || c < 0 || d < 0) return -1;
                        *out++ = (char)(c * 16 + d);
                        p += 4;
                        break;
                    }
                    default: return -1;
                    }
                    p++;
                } else {
                    *out++ = *p++;
                }
            }
            *out = 0;
            p++;
            tok[n].s = start;
            tok[n].quoted = 1;
            n++;
            if (*p && *p != ' ' && *p != '\t') return -1;
        } else {
            tok[n].s = p;
            tok[n].quoted = 0;
            n++;
            while (*p && *p != ' ' && *p != '\t') p++;
            if (*p) *p++ = 0;
        }
    }
    return n;
}

static int parse_real(const char *s, double *v)
{
    char *end;
    errno = 0;
    *v = strtod(s, &end);
    return end != s && *end == 0;
}

static int parse_long(const char *s, long long *v)
{
    char *end;
    errno = 0;
    *v = strtoll(s, &end, 0);
    return end != s && *end == 0 && errno == 0;
}

static int parse_vr(const char *s, fmi2ValueReference *vr)
{
    long long v;
    if (!parse_long(s, &v) || v < 0 || v > 0xffffffffLL) return 0;
    *vr = (fmi2ValueReference)v;
    return 1;
}

static int parse_bool(const char *s, fmi2Boolean *b)
{
    if (!strcmp(s, "1") || !strcmp(s, "true")) *b = fmi2True;
    else if (!strcmp(s, "0") || !strcmp(s, "false")) *b = fmi2False;
    else return 0;
    return 1;
}

/* A typed variable: "VR" or "r:VR" Real, "i:VR" Integer, "b:VR" Boolean, "s:VR" String. */
typedef struct {
    char type;
    fmi2ValueReference vr;
} Spec;

static int parse_spec(const char *s, Spec *sp)
{
    sp->type = 'r';
    if (s[0] && s[1] == ':') {
        if (!strchr("ribs", s[0])) return 0;
        sp->type = s[0];
        s += 2;
    }
    return parse_vr(s, &sp->vr);
}

/* ---- the input table (inputs FILE SPEC...): fmpy's rules for applying it ------------------- */
static struct {
    int n_rows, n_cols;
    double *t;    /* n_rows */
    double *v;    /* n_rows x n_cols, row major */
    Spec *spec;   /* n_cols */
    double *buf;  /* n_cols */
} table;

static void table_clear(void)
{
    free(table.t);
    free(table.v);
    free(table.spec);
    free(table.buf);
    memset(&table, 0, sizeof table);
}

static int isclose(double a, double b) /* Python's math.isclose with its defaults */
{
    if (a == b) return 1;
    if (isinf(a) || isinf(b)) return 0;
    double d = fabs(a - b);
    return d <= 1e-9 * fabs(b) || d <= 1e-9 * fabs(a);
}

static int searchsorted_left(const double *t, int n, double x) /* first i with t[i] >= x */
{
    int lo = 0, hi = n;
    while (lo < hi) {
        int mid = (lo + hi) / 2;
        if (t[mid] < x) lo = mid + 1;
        else hi = mid;
    }
    return lo;
}

/* The value of column j at time x, as fmpy.simulation.Input.interpolate(after_event=True). */
static double table_value(int j, double x)
{
    const int n = table.n_rows, m = table.n_cols;
    const double *t = table.t;
#define V(i) table.v[(size_t)(i) * (size_t)m + (size_t)j]
    if (n < 2) return V(0);
    int i0 = searchsorted_left(t, n, x);
    if (i0 == 0) return V(0);
    if (i0 == n) return V(n - 1);
    if (table.spec[j].type != 'r') { /* discrete: the value from the last row at or before x */
        int i = i0 - 1;
        while (i + 1 < n && (t[i + 1] < x || isclose(x, t[i + 1]))) i++;
        return V(i);
    }
    if (isclose(x, t[i0]) && i0 < n - 1 && isclose(t[i0], t[i0 + 1])) { /* a time event */
        while (i0 < n - 1 && isclose(t[i0], t[i0 + 1])) i0++;
        return V(i0);
    }
    i0 -= 1;
    double t0 = t[i0], t1 = t[i0 + 1];
    double w0 = (t1 - x) / (t1 - t0);
    double w1 = 1 - w0;
    return w0 * V(i0) + w1 * V(i0 + 1);
#undef V
}

/* Sets every column of the table at time x; the worst status. */
static int table_apply(fmi2Component c, double x)
{
    int worst = fmi2OK;
    for (int j = 0; j < table.n_cols; j++) {
        double v = table_value(j, x);
        const Spec *sp = &table.spec[j];
        int s;
        if (sp->type == 'r') {
            if (!F.SetReal) return S_MISSING;
            s = F.SetReal(c, &sp->vr, 1, &v);
        } else if (sp->type == 'i') {
            if (!F.SetInteger) return S_MISSING;
            fmi2Integer iv = (fmi2Integer)v;
            s = F.SetInteger(c, &sp->vr, 1, &iv);
        } else {
            if (!F.SetBoolean) return S_MISSING;
            fmi2Boolean bv = v != 0.0 ? fmi2True : fmi2False;
            s = F.SetBoolean(c, &sp->vr, 1, &bv);
        }
        if (s > worst) worst = s;
    }
    return worst;
}

static int table_load(const char *path, Token *tok, int n_spec, char *err, size_t errlen)
{
    table_clear();
    FILE *f = fopen(path, "rb");
    if (f == NULL) {
        snprintf(err, errlen, "cannot open %s: %s", path, strerror(errno));
        return 0;
    }
    table.n_cols = n_spec;
    table.spec = calloc((size_t)n_spec, sizeof(Spec));
    table.buf = calloc((size_t)n_spec, sizeof(double));
    for (int j = 0; j < n_spec; j++) {
        if (!parse_spec(tok[j].s, &table.spec[j]) || table.spec[j].type == 's') {
            snprintf(err, errlen, "bad variable %s (VR, r:VR, i:VR or b:VR)", tok[j].s);
            fclose(f);
            table_clear();
            return 0;
        }
    }
    size_t cap = 0;
    char line[65536];
    int lineno = 0;
    while (fgets(line, sizeof line, f) != NULL) {
        lineno++;
        char *p = line;
        size_t len = strlen(p);
        while (len > 0 && (p[len - 1] == '\n' || p[len - 1] == '\r' || p[len - 1] == ' ')) p[--len] = 0;
        if (len == 0) continue;
        double row[1 + 4096];
        int k = 0, ok = 1;
        char *save = p;
        while (save != NULL && k <= n_spec) {
            char *comma = strchr(save, ',');
            if (comma) *comma = 0;
            while (*save == ' ') save++;
            if (!parse_real(save, &row[k])) ok = 0;
            k++;
            save = comma ? comma + 1 : NULL;
        }
        if (!ok || k < 1 + n_spec) {
            if (lineno == 1 && table.n_rows == 0) continue; /* the header */
            snprintf(err, errlen, "%s line %d: expected time and %d numbers", path, lineno, n_spec);
            fclose(f);
            table_clear();
            return 0;
        }
        if ((size_t)table.n_rows == cap) {
            cap = cap ? 2 * cap : 1024;
            table.t = realloc(table.t, cap * sizeof(double));
            table.v = realloc(table.v, cap * (size_t)n_spec * sizeof(double) + 1);
            if (table.t == NULL || table.v == NULL) {
                snprintf(err, errlen, "out of memory");
                fclose(f);
                table_clear();
                return 0;
            }
        }
        table.t[table.n_rows] = row[0];
        for (int j = 0; j < n_spec; j++) table.v[(size_t)table.n_rows * (size_t)n_spec + (size_t)j] = row[1 + j];
        table.n_rows++;
    }
    fclose(f);
    if (table.n_rows == 0) {
        snprintf(err, errlen, "%s has no rows", path);
        table_clear();
        return 0;
    }
    return 1;
}

/* ---- commands ----------------------------------------------------------------------------- */
static void status_line(int line, const char *cmd, int s, const char *detail)
{
    for (const char *c = cmd; *c; c++) /* a word, or '-' (the line's text is in its CMD line) */
        if (!isalnum((unsigned char)*c) && *c != '_') cmd = "-";
    if (!*cmd) cmd = "-";
    printf("STATUS %d %s %d %s", line, cmd, s, status_word(s));
    if (detail != NULL) {
        putchar(' ');
        put_json(detail);
    }
    putchar('\n');
}

#define NEED(fn)                                                                                       \
    if (F.fn == NULL) return S_MISSING
#define NEED_INSTANCE()                                                                                \
    if (cur < 0 || inst[cur].c == NULL) return S_NOINSTANCE
#define USAGE(text)                                                                                    \
    do {                                                                                               \
        snprintf(detail, detail_len, "%s", text);                                                      \
        return S_USAGE;                                                                                \
    } while (0)

static fmi2ValueReference vrs[MAX_TOKENS];
static fmi2Real reals[MAX_TOKENS];
static fmi2Integer ints[MAX_TOKENS];
static fmi2Boolean bools[MAX_TOKENS];
static fmi2String strs[MAX_TOKENS];

static int get_values(char type, const fmi2ValueReference *vr, size_t n)
{
    fmi2Component c = inst[cur].c;
    switch (type) {
    case 'r': NEED(GetReal); return F.GetReal(c, vr, n, reals);
    case 'i': NEED(GetInteger); return F.GetInteger(c, vr, n, ints);
    case 'b': NEED(GetBoolean); return F.GetBoolean(c, vr, n, bools);
    default: NEED(GetString); return F.GetString(c, vr, n, strs);
    }
}

static void put_value(char type, size_t k)
{
    switch (type) {
    case 'r': put_real(reals[k]); break;
    case 'i': printf("%d", (int)ints[k]); break;
    case 'b': printf("%d", (int)bools[k]); break;
    default: put_json(strs[k]);
    }
}

static int slot_of(Token *tok, int ntok, int i, int *slot)
{
    long long v = 0;
    if (ntok <= i) {
        *slot = 0;
        return 1;
    }
    if (!parse_long(tok[i].s, &v) || v < 0 || v >= MAX_SLOTS) return 0;
    *slot = (int)v;
    return 1;
}

/* One get per type for the variables spec[0..m-1]; their values, in that order, as text after a
   space each (strings as JSON), into the output stream after the worst status of the gets. */
typedef struct {
    int status;
    double r;
    fmi2Integer i;
    fmi2Boolean b;
    char *s;
} Value;

static int get_specs(const Spec *spec, int m, Value *val)
{
    static const char types[] = "ribs";
    static size_t col[MAX_TOKENS];
    int worst = fmi2OK;
    if (cur < 0 || inst[cur].c == NULL) return S_NOINSTANCE;
    for (int ti = 0; ti < 4; ti++) {
        size_t n = 0;
        for (int j = 0; j < m; j++)
            if (spec[j].type == types[ti]) {
                vrs[n] = spec[j].vr;
                col[n++] = (size_t)j;
            }
        if (n == 0) continue;
        int s = get_values(types[ti], vrs, n);
        if (s < 0) worst = worst < 0 ? worst : s;
        else if (worst >= 0 && s > worst) worst = s;
        for (size_t k = 0; k < n; k++) {
            Value *v = &val[col[k]];
            v->status = s;
            v->r = reals[k], v->i = ints[k], v->b = bools[k];
            free(v->s);
            v->s = NULL;
            if (types[ti] == 's' && s >= 0 && s <= fmi2Discard && strs[k] != NULL) {
                v->s = malloc(strlen(strs[k]) + 1);
                if (v->s) strcpy(v->s, strs[k]);
            }
        }
    }
    return worst;
}

static void put_spec_value(const Spec *sp, const Value *v)
{
    if (v->status < 0 || v->status > fmi2Discard) {
        fputs(sp->type == 's' ? "null" : "nan", stdout); /* no value: the row's get status says why */
        return;
    }
    switch (sp->type) {
    case 'r': put_real(v->r); break;
    case 'i': printf("%d", (int)v->i); break;
    case 'b': printf("%d", (int)v->b); break;
    default: put_json(v->s);
    }
}

/* steps N H [SPEC...]: N steps on fmpy's grid t_j = t_s + j H (t_s the setup's start time; j goes
   on from the clock when the clock is on that grid, else the grid starts at the clock), each after
   the inputs of the table at its start; after each: ROW k t_end step_status get_status values... */
static int cmd_steps(Token *tok, int ntok, char *detail, size_t detail_len)
{
    long long n;
    double h;
    static Spec spec[MAX_TOKENS];
    static Value val[MAX_TOKENS];
    if (ntok < 3 || !parse_long(tok[1].s, &n) || n < 0 || !parse_real(tok[2].s, &h))
        USAGE("steps N H [VR|r:VR|i:VR|b:VR|s:VR ...]");
    int m = ntok - 3;
    for (int j = 0; j < m; j++)
        if (!parse_spec(tok[3 + j].s, &spec[j])) USAGE("bad variable (VR, r:VR, i:VR, b:VR or s:VR)");
    NEED_INSTANCE();
    NEED(DoStep);
    fmi2Component c = inst[cur].c;
    const double tc = inst[cur].time;
    double ts = inst[cur].start, jd = nearbyint((tc - ts) / h);
    long long j0 = 0;
    if (h > 0 && isfinite(jd) && jd >= 0 && jd < 9e15 && isclose(ts + jd * h, tc)) j0 = (long long)jd;
    else ts = tc;
    int worst = fmi2OK;
    long long done = 0;
    for (long long k = 0; k < n; k++) {
        double t = k == 0 ? tc : ts + (double)(j0 + k) * h;
        double t_next = ts + (double)(j0 + k + 1) * h;
        if (table.n_cols > 0) {
            int s = table_apply(c, t);
            if (s < 0 || s > fmi2Warning) {
                snprintf(detail, detail_len, "done=%lld: setting the inputs before step %lld failed", done, k + 1);
                return s;
            }
            if (s > worst) worst = s;
        }
        int s = F.DoStep(c, t, t_next - t, fmi2True);
        done++;
        if (s > worst) worst = s;
        if (s <= fmi2Warning) inst[cur].time = t_next;
        int gs = get_specs(spec, m, val);
        printf("ROW %lld ", k + 1);
        put_real(t_next);
        printf(" %d %d", s, gs);
        for (int j = 0; j < m; j++) {
            putchar(' ');
            put_spec_value(&spec[j], &val[j]);
        }
        putchar('\n');
        if (s > fmi2Warning) break;
        if (gs < 0 || gs > fmi2Warning) {
            snprintf(detail, detail_len, "done=%lld: getting the outputs failed", done);
            return gs;
        }
    }
    snprintf(detail, detail_len, "done=%lld", done);
    return worst;
}

static uint64_t fnv1a64(const char *p, size_t n)
{
    uint64_t h = 1469598103934665603ULL;
    for (size_t i = 0; i < n; i++) h = (h ^ (unsigned char)p[i]) * 1099511628211ULL;
    return h;
}

static int set_typed(char type, Token *tok, int ntok, char *detail, size_t detail_len)
{
    if (ntok < 3 || (ntok - 1) % 2 != 0) USAGE("expected VR VALUE pairs");
    size_t n = (size_t)(ntok - 1) / 2;
    for (size_t k = 0; k < n; k++) {
        const char *vs = tok[2 + 2 * k].s;
        if (!parse_vr(tok[1 + 2 * k].s, &vrs[k])) USAGE("bad value reference");
        long long iv;
        switch (type) {
        case 'r': if (!parse_real(vs, &reals[k])) USAGE("bad Real value"); break;
        case 'i':
            if (!parse_long(vs, &iv) || iv < INT32_MIN || iv > INT32_MAX) USAGE("bad Integer value");
            ints[k] = (fmi2Integer)iv;
            break;
        case 'b': if (!parse_bool(vs, &bools[k])) USAGE("bad Boolean value (0, 1, false, true)"); break;
        default: /* a bare null is NULL; any other token is the string */
            strs[k] = !tok[2 + 2 * k].quoted && strcmp(vs, "null") == 0 ? NULL : vs;
        }
    }
    NEED_INSTANCE();
    fmi2Component c = inst[cur].c;
    switch (type) {
    case 'r': NEED(SetReal); return F.SetReal(c, vrs, n, reals);
    case 'i': NEED(SetInteger); return F.SetInteger(c, vrs, n, ints);
    case 'b': NEED(SetBoolean); return F.SetBoolean(c, vrs, n, bools);
    default: NEED(SetString); return F.SetString(c, vrs, n, strs);
    }
}

static int get_typed(char type, Token *tok, int ntok, char *detail, size_t detail_len)
{
    static const char *const label[] = {"REAL", "INTEGER", "BOOLEAN", "STRING"};
    const char *lab = label[strchr("ribs", type) - "ribs"];
    if (ntok < 2) USAGE("expected VR...");
    size_t n = (size_t)(ntok - 1);
    for (size_t k = 0; k < n; k++)
        if (!parse_vr(tok[1 + k].s, &vrs[k])) USAGE("bad value reference");
    NEED_INSTANCE();
    int s = get_values(type, vrs, n);
    if (s >= 0 && s <= fmi2Discard)
        for (size_t k = 0; k < n; k++) {
            printf("%s %u ", lab, (unsigned)vrs[k]);
            put_value(type, k);
            putchar('\n');
        }
    return s;
}

static int read_file_bytes(const char *path, char **data, size_t *size)
{
    FILE *f = fopen(path, "rb");
    if (f == NULL) return 0;
    size_t cap = 4096, n = 0;
    char *buf = malloc(cap);
    size_t got;
    while (buf != NULL && (got = fread(buf + n, 1, cap - n, f)) > 0) {
        n += got;
        if (n == cap) buf = realloc(buf, cap *= 2);
    }
    fclose(f);
    if (buf == NULL) return 0;
    *data = buf;
    *size = n;
    return 1;
}

static int run_command(int line, Token *tok, int ntok, char *detail, size_t detail_len)
{
    const char *cmd = tok[0].s;
    int slot;
    detail[0] = 0;
#define IS(name) (strcmp(cmd, name) == 0)
    if (IS("instantiate")) {
        if (n_inst == MAX_INSTANCES) USAGE("too many instances");
        fmi2Boolean logging = fmi2False, visible = fmi2False;
        const char *name = ntok > 1 ? tok[1].s : "fmi_host";
        if ((ntok > 2 && !parse_bool(tok[2].s, &logging)) || (ntok > 3 && !parse_bool(tok[3].s, &visible)) ||
            ntok > 4)
            USAGE("instantiate [NAME [LOGGING [VISIBLE]]]");
        NEED(Instantiate);
        Instance *in = &inst[n_inst];
        snprintf(in->name, sizeof in->name, "%s", name);
        in->time = in->start = 0.0;
        cur = n_inst++;
        in->c = F.Instantiate(in->name, fmi2CoSimulation, arg_guid, arg_uri, &callbacks, visible, logging);
        snprintf(detail, detail_len, "instance=%d", cur);
        return in->c != NULL ? fmi2OK : S_NULL;
    }
    if (IS("select")) {
        long long k;
        if (ntok != 2 || !parse_long(tok[1].s, &k) || k < 0 || k >= n_inst) USAGE("select INDEX (of an instantiate)");
        cur = (int)k;
        return fmi2OK;
    }
    if (IS("set_debug_logging")) {
        fmi2Boolean on;
        if (ntok < 2 || !parse_bool(tok[1].s, &on)) USAGE("set_debug_logging 0|1 [CATEGORY...]");
        for (int k = 2; k < ntok; k++) strs[k - 2] = tok[k].s;
        NEED_INSTANCE();
        NEED(SetDebugLogging);
        return F.SetDebugLogging(inst[cur].c, on, (size_t)(ntok - 2), ntok > 2 ? strs : NULL);
    }
    if (IS("setup")) {
        double tol = 0.0, start = 0.0, stop = 0.0;
        int has_tol = ntok > 1 && strcmp(tok[1].s, "-") != 0, has_stop = ntok > 3 && strcmp(tok[3].s, "-") != 0;
        if (ntok < 3 || ntok > 4 || (has_tol && !parse_real(tok[1].s, &tol)) || !parse_real(tok[2].s, &start) ||
            (has_stop && !parse_real(tok[3].s, &stop)))
            USAGE("setup TOL|- START [STOP|-]");
        NEED_INSTANCE();
        NEED(SetupExperiment);
        inst[cur].time = inst[cur].start = start;
        return F.SetupExperiment(inst[cur].c, has_tol, tol, start, has_stop, stop);
    }
#define SIMPLE(name, fn)                                                                               \
    if (IS(name)) {                                                                                    \
        if (ntok != 1) USAGE(name " takes no arguments");                                              \
        NEED_INSTANCE();                                                                               \
        NEED(fn);                                                                                      \
        return F.fn(inst[cur].c);                                                                      \
    }
    SIMPLE("enter_init", EnterInitializationMode)
    SIMPLE("exit_init", ExitInitializationMode)
    SIMPLE("terminate", Terminate)
    SIMPLE("reset", Reset)
    SIMPLE("cancel_step", CancelStep)
    if (IS("free")) {
        if (ntok != 1) USAGE("free takes no arguments");
        NEED_INSTANCE();
        NEED(FreeInstance);
        F.FreeInstance(inst[cur].c);
        inst[cur].c = NULL;
        return fmi2OK;
    }
    if (IS("set_real")) return set_typed('r', tok, ntok, detail, detail_len);
    if (IS("set_integer")) return set_typed('i', tok, ntok, detail, detail_len);
    if (IS("set_boolean")) return set_typed('b', tok, ntok, detail, detail_len);
    if (IS("set_string")) return set_typed('s', tok, ntok, detail, detail_len);
    if (IS("get_real")) return get_typed('r', tok, ntok, detail, detail_len);
    if (IS("get_integer")) return get_typed('i', tok, ntok, detail, detail_len);
    if (IS("get_boolean")) return get_typed('b', tok, ntok, detail, detail_len);
    if (IS("get_string")) return get_typed('s', tok, ntok, detail, detail_len);
    if (IS("step")) {
        double t, h;
        fmi2Boolean noset = fmi2True;
        if (ntok < 3 || ntok > 4 || !parse_real(tok[2].s, &h) || (ntok == 4 && !parse_bool(tok[3].s, &noset)))
            USAGE("step T|- H [NOSET]");
        NEED_INSTANCE();
        NEED(DoStep);
        if (strcmp(tok[1].s, "-") == 0) t = inst[cur].time;
        else if (!parse_real(tok[1].s, &t)) USAGE("step T|- H [NOSET]");
        if (table.n_cols > 0) {
            int s = table_apply(inst[cur].c, t);
            if (s < 0 || s > fmi2Warning) {
                snprintf(detail, detail_len, "setting the inputs failed");
                return s;
            }
        }
        int s = F.DoStep(inst[cur].c, t, h, noset);
        if (s <= fmi2Warning) inst[cur].time = t + h;
        return s;
    }
    if (IS("steps")) return cmd_steps(tok, ntok, detail, detail_len);
    if (IS("inputs")) {
        if (ntok == 1) {
            table_clear();
            return fmi2OK;
        }
        if (ntok < 3 || ntok - 2 > 4096) USAGE("inputs FILE VR|r:VR|i:VR|b:VR ... (or inputs alone: none)");
        if (!table_load(tok[1].s, tok + 2, ntok - 2, detail, detail_len)) return S_HOSTFAIL;
        snprintf(detail, detail_len, "rows=%d", table.n_rows);
        return fmi2OK;
    }
    if (IS("apply_inputs")) {
        double t;
        if (ntok > 2 || (ntok == 2 && !parse_real(tok[1].s, &t))) USAGE("apply_inputs [T]");
        NEED_INSTANCE();
        if (ntok == 1) t = inst[cur].time;
        if (table.n_cols == 0) USAGE("no inputs loaded");
        return table_apply(inst[cur].c, t);
    }
    if (IS("get_fmu_state")) {
        if (ntok > 2 || !slot_of(tok, ntok, 1, &slot)) USAGE("get_fmu_state [SLOT 0-15]");
        NEED_INSTANCE();
        NEED(GetFMUstate);
        slot_time[slot] = inst[cur].time;
        return F.GetFMUstate(inst[cur].c, &slots[slot]);
    }
    if (IS("set_fmu_state")) {
        if (ntok > 2 || !slot_of(tok, ntok, 1, &slot)) USAGE("set_fmu_state [SLOT 0-15]");
        NEED_INSTANCE();
        NEED(SetFMUstate);
        int s = F.SetFMUstate(inst[cur].c, slots[slot]);
        if (s <= fmi2Warning && !isnan(slot_time[slot])) inst[cur].time = slot_time[slot]; /* the clock too */
        return s;
    }
    if (IS("free_fmu_state")) {
        if (ntok > 2 || !slot_of(tok, ntok, 1, &slot)) USAGE("free_fmu_state [SLOT 0-15]");
        NEED_INSTANCE();
        NEED(FreeFMUstate);
        return F.FreeFMUstate(inst[cur].c, &slots[slot]);
    }
    if (IS("serialize")) {
        size_t size = 0;
        if (ntok > 3 || !slot_of(tok, ntok, 1, &slot)) USAGE("serialize [SLOT [FILE]]");
        NEED_INSTANCE();
        NEED(SerializedFMUstateSize);
        NEED(SerializeFMUstate);
        int s = F.SerializedFMUstateSize(inst[cur].c, slots[slot], &size);
        if (s > fmi2Warning) {
            snprintf(detail, detail_len, "fmi2SerializedFMUstateSize failed");
            return s;
        }
        free(ser_bytes[slot]);
        ser_bytes[slot] = malloc(size ? size : 1);
        ser_size[slot] = size;
        if (ser_bytes[slot] == NULL) USAGE("out of memory");
        int s2 = F.SerializeFMUstate(inst[cur].c, slots[slot], (fmi2Byte *)ser_bytes[slot], size);
        if (s2 > s) s = s2;
        if (s2 <= fmi2Warning) {
            ser_time[slot] = slot_time[slot];
            printf("SERIALIZED %d %lu %016llx\n", slot, (unsigned long)size,
                   (unsigned long long)fnv1a64(ser_bytes[slot], size));
            if (ntok == 3) {
                FILE *f = fopen(tok[2].s, "wb");
                if (f == NULL || fwrite(ser_bytes[slot], 1, size, f) != size) {
                    if (f) fclose(f);
                    snprintf(detail, detail_len, "cannot write %s", tok[2].s);
                    return S_HOSTFAIL;
                }
                fclose(f);
            }
        }
        return s;
    }
    if (IS("deserialize")) {
        if (ntok > 3 || !slot_of(tok, ntok, 1, &slot)) USAGE("deserialize [SLOT [FILE]]");
        if (ntok == 3) {
            char *data;
            size_t size;
            if (!read_file_bytes(tok[2].s, &data, &size)) {
                snprintf(detail, detail_len, "cannot read %s", tok[2].s);
                return S_HOSTFAIL;
            }
            free(ser_bytes[slot]);
            ser_bytes[slot] = data;
            ser_size[slot] = size;
            ser_time[slot] = NAN;
        }
        if (ser_bytes[slot] == NULL) USAGE("nothing serialized in that slot");
        NEED_INSTANCE();
        NEED(DeSerializeFMUstate);
        slot_time[slot] = ser_time[slot];
        return F.DeSerializeFMUstate(inst[cur].c, (const fmi2Byte *)ser_bytes[slot], ser_size[slot], &slots[slot]);
    }
    if (IS("get_status")) {
        const char *kinds = "do_step pending last_successful_time terminated";
        if (ntok != 2) USAGE(kinds);
        NEED_INSTANCE();
        fmi2Component c = inst[cur].c;
        const char *k = tok[1].s;
        int s;
        if (!strcmp(k, "do_step")) {
            fmi2Status v = fmi2OK;
            NEED(GetStatus);
            if ((s = F.GetStatus(c, fmi2DoStepStatus, &v)) <= fmi2Warning) printf("INFO do_step %d\n", (int)v);
        } else if (!strcmp(k, "pending")) {
            fmi2String v = NULL;
            NEED(GetStringStatus);
            if ((s = F.GetStringStatus(c, fmi2PendingStatus, &v)) <= fmi2Warning) {
                fputs("INFO pending ", stdout);
                put_json(v);
                putchar('\n');
            }
        } else if (!strcmp(k, "last_successful_time")) {
            fmi2Real v = 0.0;
            NEED(GetRealStatus);
            if ((s = F.GetRealStatus(c, fmi2LastSuccessfulTime, &v)) <= fmi2Warning) {
                fputs("INFO last_successful_time ", stdout);
                put_real(v);
                putchar('\n');
            }
        } else if (!strcmp(k, "terminated")) {
            fmi2Boolean v = fmi2False;
            NEED(GetBooleanStatus);
            if ((s = F.GetBooleanStatus(c, fmi2Terminated, &v)) <= fmi2Warning) printf("INFO terminated %d\n", (int)v);
        } else {
            USAGE(kinds);
        }
        return s;
    }
    if (IS("clock")) {
        double t;
        if (ntok != 2 || !parse_real(tok[1].s, &t)) USAGE("clock T");
        NEED_INSTANCE();
        inst[cur].time = t;
        return fmi2OK;
    }
    if (IS("python")) {
        report_python();
        return fmi2OK;
    }
    if (IS("memory")) {
        printf("MEMORY %ld %ld %ld\n", peak_rss_kb(), n_alloc, n_free);
        return fmi2OK;
    }
    if (IS("time")) {
        printf("TIME %.6f\n", now_seconds() - t_start);
        return fmi2OK;
    }
    if (IS("echo")) {
        for (int k = 1; k < ntok; k++) {
            fputs(k == 1 ? "ECHO " : " ", stdout);
            put_json(tok[k].s);
        }
        if (ntok == 1) fputs("ECHO", stdout);
        putchar('\n');
        return fmi2OK;
    }
    (void)line;
    USAGE("unknown command");
#undef IS
#undef SIMPLE
}

static char script_line[1 << 20];
static Token tokens[MAX_TOKENS];

int main(int argc, char **argv)
{
    t_start = now_seconds();
#if defined(_WIN32)
    _setmode(_fileno(stdout), _O_BINARY); /* "\n", not "\r\n" */
    SetErrorMode(SEM_FAILCRITICALERRORS | SEM_NOGPFAULTERRORBOX | SEM_NOOPENFILEERRORBOX);
#endif
    setvbuf(stdout, NULL, _IOFBF, 1 << 16);
    if (argc != 5) {
        fprintf(stderr, "usage: fmi_host BINARY RESOURCE_URI GUID SCRIPT\n");
        return 64;
    }
    arg_uri = argv[2];
    arg_guid = argv[3];
    install_crash_handlers();
    for (int k = 0; k < MAX_SLOTS; k++) slot_time[k] = ser_time[k] = NAN;
    printf("HOST %d %s %d\n", PROTOCOL, HOST_PLATFORM, (int)(8 * sizeof(void *)));
    fputs("ARGS ", stdout);
    for (int k = 1; k < 5; k++) {
        put_json(argv[k]);
        putchar(k < 4 ? ' ' : '\n');
    }
    FILE *script = fopen(argv[4], "rb");
    if (script == NULL) {
        printf("SCRIPT failed ");
        put_json(strerror(errno));
        putchar('\n');
        fflush(stdout);
        return 66;
    }
    fflush(stdout);
    if (!load(argv[1])) {
        printf("END %.6f\n", now_seconds() - t_start);
        fflush(stdout);
        return 0;
    }
    fflush(stdout);
    char detail[1024];
    int line = 0;
    while (fgets(script_line, sizeof script_line, script) != NULL) {
        line++;
        size_t len = strlen(script_line);
        while (len > 0 && (script_line[len - 1] == '\n' || script_line[len - 1] == '\r')) script_line[--len] = 0;
        char *p = script_line;
        while (*p == ' ' || *p == '\t') p++;
        if (*p == 0 || *p == '#') continue;
        printf("CMD %d ", line);
        put_json(p);
        putchar('\n');
        cur_line = line;
        int ntok = tokenize(p, tokens, MAX_TOKENS);
        if (ntok <= 0) {
            status_line(line, "-", S_USAGE, "malformed line (a quoted string, or too many tokens)");
            fflush(stdout);
            continue;
        }
        snprintf(cur_cmd, sizeof cur_cmd, "%s", tokens[0].s);
        fflush(stdout); /* everything before a call is out if the FMU crashes in it */
        int s = run_command(line, tokens, ntok, detail, sizeof detail);
        status_line(line, tokens[0].s, s, detail[0] ? detail : NULL);
        fflush(stdout);
    }
    fclose(script);
    cur_line = 0;
    snprintf(cur_cmd, sizeof cur_cmd, "(end)");
    report_python();
    printf("MEMORY %ld %ld %ld\n", peak_rss_kb(), n_alloc, n_free);
    printf("END %.6f\n", now_seconds() - t_start);
    fflush(stdout);
    return 0;
}
