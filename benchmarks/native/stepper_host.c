/* The compiled cart stepper alone, from C: what RailCart.fmu's hot path costs without any FMI
 * layer. Same inputs as fmu_host.c (M1 = Ms (1 - dq1 / w0) from the previous step, M2 held).
 *
 * usage: stepper_host <railcart_cart_*.so> <cfg.bin> <state.bin> <steps> <h> <Ms> <w0> <M2> [inputs.bin]
 * cfg.bin / state.bin: the doubles of railcart.physics.compiled.config_array and of the start
 * state (CompiledStepper.state), written by the benchmark driver; inputs.bin (optional): steps x 4
 * doubles, the inputs of each step (as fmu_host.c).
 * prints: "US_PER_STEP <x>", "CPU_US_PER_STEP <x>" and "FINAL <dq1> <v_cart>"
 */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "layout.h"

typedef void *(*new_fn)(const double *, double *, const double *, double *);
typedef int (*step_fn)(void *, double, double);
typedef int (*layout_fn)(int *);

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

static double *load(const char *path, long *count)
{
    FILE *f = fopen(path, "rb");
    if (f == NULL) return NULL;
    fseek(f, 0, SEEK_END);
    long bytes = ftell(f);
    fseek(f, 0, SEEK_SET);
    double *a = malloc(bytes);
    if (a == NULL || fread(a, 1, bytes, f) != (size_t)bytes) return NULL;
    fclose(f);
    *count = bytes / (long)sizeof(double);
    return a;
}

int main(int argc, char **argv)
{
    if (argc < 9) return 64;
    void *h = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (h == NULL) {
        printf("DLOPEN_FAILED %s\n", dlerror());
        return 3;
    }
    new_fn rc_new = (new_fn)dlsym(h, "rc_new");
    step_fn rc_step = (step_fn)dlsym(h, "rc_step");
    layout_fn rc_layout = (layout_fn)dlsym(h, "rc_layout");
    int lay[8];
    rc_layout(lay);
    long nc = 0, ns = 0;
    double *cfg = load(argv[2], &nc), *state = load(argv[3], &ns);
    if (cfg == NULL || state == NULL || nc != lay[0] || ns != lay[1]) return 4;
    double u[4], *out = calloc(lay[3], sizeof(double));
    const long n = atol(argv[4]);
    const double dt = atof(argv[5]), Ms = atof(argv[6]), w0 = atof(argv[7]), M2 = atof(argv[8]);
    long ni = 0;
    const double *rec = argc > 9 ? load(argv[9], &ni) : NULL;
    if (argc > 9 && (rec == NULL || ni < 4 * n)) return 7;
    u[0] = Ms, u[1] = M2, u[2] = 0.0, u[3] = 0.0;
    if (rec != NULL) memcpy(u, rec, sizeof u);
    void *m = rc_new(cfg, state, u, out);
    if (m == NULL) return 5;
    double dq1 = 0.0;
    const double t0 = now(), c0 = cpu();
    for (long k = 0; k < n; k++) {
        if (rec != NULL)
            memcpy(u, rec + 4 * k, sizeof u);
        else
            u[0] = Ms * (1.0 - dq1 / w0);
        if (rc_step(m, k * dt, dt) > 1) {
            printf("FAILED at step %ld\n", k);
            return 6;
        }
        dq1 = out[O_dq1];
    }
    const double t1 = now(), c1 = cpu();
    printf("US_PER_STEP %.4f\nCPU_US_PER_STEP %.4f\nFINAL %.17g %.17g\n", (t1 - t0) / n * 1e6,
           (c1 - c0) / n * 1e6, out[O_dq1], out[O_v_cart]);
    return 0;
}
