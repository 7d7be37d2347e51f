/* A C host stepping RailCart.fmu as a C++ simulator would: per step set M1, M2, M1st, M2st,
 * fmi2DoStep, get dq[1] and v_cart. M1 follows a linear motor characteristic of dq[1]
 * (M1 = Ms (1 - dq1 / w0)), M2 lifts with 1.02 times the holding torque: the same inputs as
 * stepper_host.c, so both do the same work.
 *
 * usage: fmu_host <unzipped FMU> <guid> <vr M1> <vr M2> <vr M1st> <vr M2st> <vr dq1> <vr v_cart>
 *                 <steps> <h> <Ms> <w0> <M2> [inputs.bin]
 * inputs.bin (optional): steps x 4 doubles, the inputs M1, M2, M1st, M2st of each step (recorded
 * inputs held over the step) instead of the characteristic; the first row also sets the start.
 * prints: "US_PER_STEP <x>", "CPU_US_PER_STEP <x>" and "FINAL <dq1> <v_cart>", and
 * "INIT_US <x>": fmi2Instantiate to the end of fmi2ExitInitializationMode of the first instance
 * (the first in the process: loading included, not dlopen). With RC_BENCH_INSTANCES=N in the
 * environment, afterwards N more initialized instances: "KB_PER_INSTANCE <x>" (resident memory
 * they add, /proc/self/statm) and "INIT_US_NEXT <x>" (their mean set-up time).
 */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    (void)env, (void)name, (void)category;
    printf("LOG %d %s\n", (int)status, message);
}

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

static double cpu(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

static long resident_kb(void)
{
    long pages = 0, resident = 0;
    FILE *f = fopen("/proc/self/statm", "r");
    if (f == NULL) return -1;
    if (fscanf(f, "%ld %ld", &pages, &resident) != 2) resident = -1;
    fclose(f);
    return resident * (sysconf(_SC_PAGESIZE) / 1024);
}

static double *load_inputs(const char *path, long n)
{
    FILE *f = fopen(path, "rb");
    double *a = malloc(sizeof(double) * 4 * (size_t)n);
    if (f == NULL || a == NULL || fread(a, sizeof(double), 4 * (size_t)n, f) != 4 * (size_t)n) return NULL;
    fclose(f);
    return a;
}

int main(int argc, char **argv)
{
    if (argc < 14) return 64;
    char lib[4096], uri[4200];
    snprintf(lib, sizeof lib, "%s/binaries/linux64/RailCart.so", argv[1]);
    snprintf(uri, sizeof uri, "file://%s/resources", argv[1]);
    void *h = dlopen(lib, RTLD_NOW | RTLD_LOCAL);
    if (h == NULL) {
        printf("DLOPEN_FAILED %s\n", dlerror());
        return 3;
    }
#define G(n) n##TYPE *n = (n##TYPE *)dlsym(h, #n)
    G(fmi2Instantiate); G(fmi2SetupExperiment); G(fmi2EnterInitializationMode);
    G(fmi2ExitInitializationMode); G(fmi2DoStep); G(fmi2GetReal); G(fmi2SetReal); G(fmi2Terminate);
    G(fmi2FreeInstance);
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    const double i0 = now();
    fmi2Component c = fmi2Instantiate("bench", fmi2CoSimulation, argv[2], uri, &cb, fmi2False, fmi2False);
    if (c == NULL) return 4;
    const fmi2ValueReference in[4] = {atoi(argv[3]), atoi(argv[4]), atoi(argv[5]), atoi(argv[6])};
    const fmi2ValueReference out[2] = {atoi(argv[7]), atoi(argv[8])};
    const long n = atol(argv[9]);
    const double dt = atof(argv[10]), Ms = atof(argv[11]), w0 = atof(argv[12]), M2 = atof(argv[13]);
    const double *rec = argc > 14 ? load_inputs(argv[14], n) : NULL;
    if (argc > 14 && rec == NULL) return 7;
    if (fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK) return 5;
    double u[4] = {Ms, M2, 0.0, 0.0}, y[2] = {0.0, 0.0};
    if (rec != NULL) memcpy(u, rec, sizeof u);
    if (fmi2SetReal(c, in, 4, u) != fmi2OK) return 5;  /* the inputs of the start state */
    if (fmi2EnterInitializationMode(c) != fmi2OK || fmi2ExitInitializationMode(c) != fmi2OK) return 5;
    printf("INIT_US %.4f\n", (now() - i0) * 1e6);
    const double t0 = now(), c0 = cpu();
    for (long k = 0; k < n; k++) {
        if (rec != NULL)
            memcpy(u, rec + 4 * k, sizeof u);
        else
            u[0] = Ms * (1.0 - y[0] / w0);
        if (fmi2SetReal(c, in, 4, u) != fmi2OK || fmi2DoStep(c, k * dt, dt, fmi2True) != fmi2OK
            || fmi2GetReal(c, out, 2, y) != fmi2OK) {
            printf("FAILED at step %ld\n", k);
            return 6;
        }
    }
    const double t1 = now(), c1 = cpu();
    printf("US_PER_STEP %.4f\nCPU_US_PER_STEP %.4f\nFINAL %.17g %.17g\n", (t1 - t0) / n * 1e6,
           (c1 - c0) / n * 1e6, y[0], y[1]);
    const char *more = getenv("RC_BENCH_INSTANCES");
    const long m = more ? atol(more) : 0;
    if (m > 0) {
        fmi2Component *all = calloc((size_t)m, sizeof *all);
        const long kb0 = resident_kb();
        const double s0 = now();
        for (long k = 0; k < m; k++) {
            all[k] = fmi2Instantiate("more", fmi2CoSimulation, argv[2], uri, &cb, fmi2False, fmi2False);
            if (all[k] == NULL || fmi2SetupExperiment(all[k], fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK
                || fmi2SetReal(all[k], in, 4, u) != fmi2OK || fmi2EnterInitializationMode(all[k]) != fmi2OK
                || fmi2ExitInitializationMode(all[k]) != fmi2OK)
                return 8;
        }
        printf("INIT_US_NEXT %.4f\nKB_PER_INSTANCE %.3f\n", (now() - s0) / m * 1e6,
               (double)(resident_kb() - kb0) / m);
        for (long k = 0; k < m; k++) fmi2FreeInstance(all[k]);
        free(all);
    }
    fmi2Terminate(c);
    fmi2FreeInstance(c);
    return 0;
}
