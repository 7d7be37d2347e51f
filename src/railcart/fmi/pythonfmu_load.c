/* The pythonfmu envelope, part 1: loading pythonfmu's library and, in a host without Python, a
 * libpython (the user's runtime file, the trust rule, the exit-time finalization), and the pool of
 * idle pythonfmu components an FMU binary keeps. Included by
 * wrapper.c (one translation unit); the standalone FMUs have none of this. */

/* ------------------------------------------------------------------------- */
/* the inner (pythonfmu) library                                              */

typedef struct {
    fmi2InstantiateTYPE *Instantiate;
    fmi2FreeInstanceTYPE *FreeInstance;
    fmi2SetupExperimentTYPE *SetupExperiment;
    fmi2EnterInitializationModeTYPE *EnterInitializationMode;
    fmi2ExitInitializationModeTYPE *ExitInitializationMode;
    fmi2TerminateTYPE *Terminate;
    fmi2ResetTYPE *Reset;
    fmi2GetRealTYPE *GetReal;
    fmi2GetIntegerTYPE *GetInteger;
    fmi2GetBooleanTYPE *GetBoolean;
    fmi2GetStringTYPE *GetString;
    fmi2SetRealTYPE *SetReal;
    fmi2SetIntegerTYPE *SetInteger;
    fmi2SetBooleanTYPE *SetBoolean;
    fmi2SetStringTYPE *SetString;
    fmi2GetFMUstateTYPE *GetFMUstate;
    fmi2SetFMUstateTYPE *SetFMUstate;
    fmi2FreeFMUstateTYPE *FreeFMUstate;
    fmi2SerializedFMUstateSizeTYPE *SerializedFMUstateSize;
    fmi2SerializeFMUstateTYPE *SerializeFMUstate;
    fmi2DeSerializeFMUstateTYPE *DeSerializeFMUstate;
    fmi2DoStepTYPE *DoStep;
    fmi2GetStatusTYPE *GetStatus;
    fmi2GetRealStatusTYPE *GetRealStatus;
    fmi2GetIntegerStatusTYPE *GetIntegerStatus;
    fmi2GetBooleanStatusTYPE *GetBooleanStatus;
    fmi2GetStringStatusTYPE *GetStringStatus;
} rc_inner_api;


static rc_inner_api F;
static pthread_mutex_t rc_load_lock = PTHREAD_MUTEX_INITIALIZER;
static int rc_loaded;            /* 0 not tried, 1 ok, -1 failed */
static char rc_load_error[4096]; /* why loading failed (kept for later instances) */
static char rc_load_note[2048];  /* a warning to pass on to each instance */

static void rc_anchor(void) {} /* hidden: dladdr of it gives this library's path */
static void (*rc_inner_finalize)(void);

static volatile int rc_exiting; /* set once the interpreter is finalized at exit */

static void rc_at_exit(void)
{
    static int done;
    if (done++) return;
    rc_exiting = 1;
    if (rc_inner_finalize != NULL) rc_inner_finalize();
}

static int rc_count_adds(struct dl_phdr_info *info, size_t size, void *data)
{
    (void)size;
    *(unsigned long long *)data = info->dlpi_adds;
    return 1; /* the counter is the same for every object: stop after the first */
}

/* (Re-)register rc_at_exit when shared objects were loaded since the last time (atexit is LIFO:
   it must run before the exit-time destructors of extension modules that Python loaded, e.g.
   scipy's C++ statics, or pythonfmu's Py_Finalize afterwards crashes in them). */
static void rc_register_at_exit(void)
{
    static unsigned long long registered_adds;
    unsigned long long adds = 0;
    if (rc_inner_finalize == NULL) return;
    pthread_mutex_lock(&rc_load_lock);
    dl_iterate_phdr(rc_count_adds, &adds);
    if (adds != registered_adds) {
        registered_adds = adds;
        atexit(rc_at_exit);
    }
    pthread_mutex_unlock(&rc_load_lock);
}

/* ------------------------------------------------------------------------- */
/* trust: may code loaded from a path have been put there by another user?    */

/* 0 if path and every folder above it are owned by root or this user and not writable by group
   or others (a folder with the sticky bit may be); else 1 with the reason in why. */
static int rc_untrusted(const char *path, char *why, size_t n)
{
    char real[PATH_MAX];
    if (realpath(path, real) == NULL) {
        snprintf(why, n, "%s: %s", path, strerror(errno));
        return 1;
    }
    const uid_t uid = geteuid();
    size_t len = strlen(real);
    for (;;) {
        struct stat st;
        if (stat(real, &st) != 0) {
            snprintf(why, n, "%s: %s", real, strerror(errno));
            return 1;
        }
        if (st.st_uid != 0 && st.st_uid != uid) {
            snprintf(why, n, "%s is owned by another user (uid %u)", real, (unsigned)st.st_uid);
            return 1;
        }
        if ((st.st_mode & (S_IWGRP | S_IWOTH)) && !(S_ISDIR(st.st_mode) && (st.st_mode & S_ISVTX))) {
            snprintf(why, n, "%s is writable by group or others (mode %o)", real, (unsigned)(st.st_mode & 07777));
            return 1;
        }
        if (len <= 1) return 0;
        while (len > 1 && real[len - 1] != '/') len--; /* up one folder */
        if (len > 1) len--;
        real[len] = '\0';
    }
}

/* ------------------------------------------------------------------------- */
/* the user's runtime file (railcart.runtime.loader.runtime_file)            */

static void rc_runtime_file(char *out, size_t n)
{
    const char *xdg = getenv("XDG_CONFIG_HOME");
    if (xdg != NULL && xdg[0] == '/') {
        snprintf(out, n, "%s/railcart/python-" RC_PYTHON_VERSION ".conf", xdg);
        return;
    }
    struct passwd pw, *res = NULL;
    char buf[4096];
    if (getpwuid_r(geteuid(), &pw, buf, sizeof buf, &res) == 0 && res != NULL && pw.pw_dir != NULL)
        snprintf(out, n, "%s/.config/railcart/python-" RC_PYTHON_VERSION ".conf", pw.pw_dir);
    else
        snprintf(out, n, "(no home folder for uid %u)/.config/railcart/python-" RC_PYTHON_VERSION ".conf",
                 (unsigned)geteuid());
}

/* The value of `key` in the runtime file (first occurrence). 1 if found; else 0 and why says what. */
static int rc_runtime_value(const char *file, const char *key, char *out, size_t n, char *why, size_t wn)
{
    if (access(file, F_OK) != 0) {
        snprintf(why, wn, "there is no runtime file %s", file);
        return 0;
    }
    char reason[1024];
    if (rc_untrusted(file, reason, sizeof reason)) {
        snprintf(why, wn, "the runtime file %s is not trusted: %s", file, reason);
        return 0;
    }
    FILE *f = fopen(file, "r");
    if (f == NULL) {
        snprintf(why, wn, "cannot read %s: %s", file, strerror(errno));
        return 0;
    }
    char line[PATH_MAX + 64];
    int found = 0, first = 1;
    const size_t k = strlen(key);
    while (fgets(line, sizeof line, f) != NULL) {
        line[strcspn(line, "\r\n")] = '\0';
        if (first) {
            first = 0;
            if (strcmp(line, RC_RUNTIME_FORMAT) != 0) {
                snprintf(why, wn, "%s does not start with '" RC_RUNTIME_FORMAT "'", file);
                break;
            }
            continue;
        }
        if (strncmp(line, key, k) == 0 && line[k] == '=') {
            snprintf(out, n, "%s", line + k + 1);
            found = 1;
            break;
        }
    }
    fclose(f);
    if (!found && !first && why[0] == '\0') snprintf(why, wn, "%s names no %s", file, key);
    return found;
}

/* ------------------------------------------------------------------------- */
/* loading                                                                    */

/* A libpython for a process without Python: the runtime file's (trusted), else the soname. */
static void *rc_load_libpython(const char **home_out)
{
    static char home[PATH_MAX];
    char file[PATH_MAX], lib[PATH_MAX], why_file[2048] = "", why_lib[2048] = "", reason[1024];
    rc_runtime_file(file, sizeof file);
    *home_out = NULL;
    void *py = NULL;
    if (rc_runtime_value(file, "libpython", lib, sizeof lib, why_file, sizeof why_file)) {
        if (rc_untrusted(lib, reason, sizeof reason)) {
            snprintf(why_file, sizeof why_file, "its libpython %s is not trusted: %s", lib, reason);
        } else {
            py = dlopen(lib, RTLD_NOW | RTLD_GLOBAL);
            if (py == NULL) {
                const char *e = dlerror();
                snprintf(why_file, sizeof why_file, "its libpython %s: %s", lib, e ? e : "cannot be loaded");
            } else {
                char why_home[1024] = "";
                if (rc_runtime_value(file, "home", home, sizeof home, why_home, sizeof why_home)
                    && !rc_untrusted(home, reason, sizeof reason))
                    *home_out = home;
                return py;
            }
        }
    }
    py = dlopen(RC_LIBPYTHON_SONAME, RTLD_NOW | RTLD_GLOBAL);
    if (py != NULL) {
        if (access(file, F_OK) == 0)
            snprintf(rc_load_note, sizeof rc_load_note,
                     RC_MODEL_IDENTIFIER ": %s; using " RC_LIBPYTHON_SONAME " from the library search path", why_file);
        return py;
    }
    const char *e = dlerror();
    snprintf(why_lib, sizeof why_lib, "%s", e ? e : "not found");
    snprintf(rc_load_error, sizeof rc_load_error,
             RC_MODEL_IDENTIFIER ": this process has no Python runtime and libpython could not be loaded: %s; "
             RC_LIBPYTHON_SONAME " on the library search path: %s. The FMU runs Python code on "
             RC_PYTHON_SUPPORTED "; it was built for Python " RC_PYTHON_VERSION " (" RC_BUILD_PYTHON "). Either "
             "register an environment of such a Python with a shared libpython and the packages of "
             "resources/requirements.txt: <env>/bin/python <extracted FMU>/resources/register_python.py "
             "(writes %s); or install a Python " RC_PYTHON_VERSION
             " that provides " RC_LIBPYTHON_SONAME " (e.g. Debian's libpython" RC_PYTHON_VERSION ") or make it "
             "findable with LD_LIBRARY_PATH; or run the FMU from a Python process (e.g. fmpy).",
             why_file, why_lib, file);
    return NULL;
}

static int rc_load(void)
{
    pthread_mutex_lock(&rc_load_lock);
    if (rc_loaded != 0) {
        int ok = rc_loaded > 0;
        pthread_mutex_unlock(&rc_load_lock);
        return ok;
    }
    rc_loaded = -1;
    rc_load_note[0] = '\0';

    /* 1. a Python runtime: present in Python processes, loaded here in native hosts */
    void *probe = dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    void *py = NULL;
    const char *home = NULL;
    if (probe == NULL) {
        py = rc_load_libpython(&home);
        if (py == NULL) {
            pthread_mutex_unlock(&rc_load_lock);
            return 0;
        }
        probe = dlsym(py, "Py_IsInitialized");
        /* the handle is kept for the life of the process: one interpreter, never finalized twice */
    }
    /* A Python process of another minor version is fine: the FMU's loader refuses a Python its code
       cannot run on, and its slave warns of one newer than tested (railcart.runtime.loader). */
    /* Not yet initialized (a native host; pythonfmu will call Py_Initialize): without a home the
       interpreter derives its prefix from "python3" on PATH, which may be another installation whose
       standard library does not match this libpython. Pin it to the registered environment's. */
    int (*is_initialized)(void) = (int (*)(void))probe;
    if (py != NULL && home != NULL && getenv("PYTHONHOME") == NULL && is_initialized != NULL
        && !is_initialized()) {
        void (*set_home)(const wchar_t *) = (void (*)(const wchar_t *))dlsym(py, "Py_SetPythonHome");
        wchar_t *(*decode)(const char *, size_t *) =
            (wchar_t * (*)(const char *, size_t *)) dlsym(py, "Py_DecodeLocale");
        wchar_t *h = decode ? decode(home, NULL) : NULL; /* kept: Python keeps the pointer */
        if (set_home != NULL && h != NULL) set_home(h);
    }

    /* 2. pythonfmu's binary, next to this library */
    Dl_info info;
    char path[PATH_MAX];
    if (dladdr((void *)&rc_anchor, &info) == 0 || info.dli_fname == NULL) {
        snprintf(rc_load_error, sizeof rc_load_error, RC_MODEL_IDENTIFIER ": cannot locate the wrapper library "
                 "(dladdr failed), so the inner library " RC_INNER_LIBRARY " cannot be found");
        pthread_mutex_unlock(&rc_load_lock);
        return 0;
    }
    const char *slash = strrchr(info.dli_fname, '/');
    int dirlen = slash ? (int)(slash - info.dli_fname) : 1;
    snprintf(path, sizeof path, "%.*s/%s", dirlen, slash ? info.dli_fname : ".", RC_INNER_LIBRARY);
    void *h = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (h == NULL) {
        const char *e = dlerror();
        snprintf(rc_load_error, sizeof rc_load_error,
                 RC_MODEL_IDENTIFIER ": cannot load pythonfmu's library '%s': %s", path, e ? e : "unknown error");
        pthread_mutex_unlock(&rc_load_lock);
        return 0;
    }
    struct { const char *name; void **slot; } table[] = {
#define S(n) {"fmi2" #n, (void **)&F.n}
        S(Instantiate), S(FreeInstance), S(SetupExperiment), S(EnterInitializationMode),
        S(ExitInitializationMode), S(Terminate), S(Reset), S(GetReal), S(GetInteger), S(GetBoolean),
        S(GetString), S(SetReal), S(SetInteger), S(SetBoolean), S(SetString), S(GetFMUstate),
        S(SetFMUstate), S(FreeFMUstate), S(SerializedFMUstateSize), S(SerializeFMUstate),
        S(DeSerializeFMUstate), S(DoStep), S(GetStatus), S(GetRealStatus), S(GetIntegerStatus),
        S(GetBooleanStatus), S(GetStringStatus),
#undef S
    };
    for (size_t i = 0; i < sizeof table / sizeof table[0]; i++) {
        *table[i].slot = dlsym(h, table[i].name);
        if (*table[i].slot == NULL) {
            snprintf(rc_load_error, sizeof rc_load_error,
                     RC_MODEL_IDENTIFIER ": pythonfmu's library '%s' lacks the function %s", path, table[i].name);
            pthread_mutex_unlock(&rc_load_lock);
            return 0;
        }
    }
    /* The inner library stays loaded: unloading it would finalize the interpreter. At exit,
       pythonfmu (1) runs Py_Finalize from the destructor of its static shared_ptr<PyState>, i.e.
       after the exit-time destructors of extension modules loaded later (crash in native hosts,
       e.g. ecos with scipy), and (2) assigns to that destroyed shared_ptr in its library
       destructor: a use after free that corrupts the heap. Releasing the PyState earlier through
       pythonfmu's own finalizePythonInterpreter() (rc_register_at_exit) fixes both: the later
       steps then work on a null pointer. This library is linked with -z nodelete so the handler
       stays valid until exit. */
    rc_inner_finalize = (void (*)(void))dlsym(h, "finalizePythonInterpreter");
    rc_loaded = 1;
    pthread_mutex_unlock(&rc_load_lock);
    rc_register_at_exit();
    return 1;
}

/* ------------------------------------------------------------------------- */
/* the pool of pythonfmu components                                           */

/* a pythonfmu component and what must live as long as it */
typedef struct {
    fmi2Component c;
    fmi2CallbackFunctions cb; /* given to pythonfmu; componentEnvironment: the rc_inst using it */
    char *resources;          /* the folder it was created for */
} rc_inner;

static rc_inner *rc_pool[RC_POOL];
static pthread_mutex_t rc_pool_lock = PTHREAD_MUTEX_INITIALIZER;

static rc_inner *rc_pool_take(const char *resources)
{
    rc_inner *found = NULL;
    pthread_mutex_lock(&rc_pool_lock);
    for (int i = 0; i < RC_POOL; i++) {
        if (rc_pool[i] != NULL && strcmp(rc_pool[i]->resources, resources) == 0) {
            found = rc_pool[i];
            rc_pool[i] = NULL;
            break;
        }
    }
    pthread_mutex_unlock(&rc_pool_lock);
    return found;
}

static void rc_inner_free(rc_inner *in)
{
    if (in == NULL) return;
    if (in->c != NULL) F.FreeInstance(in->c);
    free(in->resources);
    free(in);
}

/* A component that served an instance: reset (a fresh Python object) and keep it, or free it. */
static void rc_pool_give(rc_inner *in)
{
    in->cb.componentEnvironment = NULL;
    if (F.Reset(in->c) != fmi2OK) {
        /* pythonfmu's component may hold dangling pointers after a failed reset: leak it */
        free(in->resources);
        free(in);
        return;
    }
    pthread_mutex_lock(&rc_pool_lock);
    for (int i = 0; i < RC_POOL; i++) {
        if (rc_pool[i] == NULL) {
            rc_pool[i] = in;
            in = NULL;
            break;
        }
    }
    pthread_mutex_unlock(&rc_pool_lock);
    rc_inner_free(in); /* pool full */
}
