/* Minimal native FMI 2.0 co-simulation host (no Python in it).
   usage: host <unzipped FMU> <model identifier> <guid> <steps> <step size> [vr | Rvr=x | Ivr=n ...]
   vr: a Real printed after the steps; Rvr=x, Ivr=n: a Real or Integer set in initialization mode. */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    char buf[16384];
    va_list ap;
    (void)env, (void)name;
    va_start(ap, message);
    vsnprintf(buf, sizeof buf, message, ap); /* like real hosts: the message is a format */
    va_end(ap);
    printf("LOG %d %s %s\n", (int)status, category ? category : "-", buf);
    fflush(stdout);
}

int main(int argc, char **argv)
{
    if (argc < 6) return 64;
    char path[4096], uri[4200];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", argv[1], argv[2]);
    snprintf(uri, sizeof uri, "file://%s/resources", argv[1]);
    void *h = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (h == NULL) {
        printf("DLOPEN_FAILED %s\n", dlerror());
        return 3;
    }
#define G(n) n##TYPE *n = (n##TYPE *)dlsym(h, #n)
    G(fmi2Instantiate); G(fmi2SetupExperiment); G(fmi2EnterInitializationMode);
    G(fmi2ExitInitializationMode); G(fmi2DoStep); G(fmi2GetReal); G(fmi2Terminate); G(fmi2FreeInstance);
    G(fmi2SetReal); G(fmi2SetInteger);
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("host", fmi2CoSimulation, argv[3], uri, &cb, fmi2False, fmi2False);
    if (c == NULL) {
        printf("INSTANTIATE_FAILED\n");
        return 0;
    }
    int n = atoi(argv[4]);
    double dt = atof(argv[5]), t = 0.0;
    printf("STATUS setup %d\n", (int)fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    printf("STATUS enter %d\n", (int)fmi2EnterInitializationMode(c));
    for (int i = 6; i < argc; i++) {
        if (argv[i][0] != 'R' && argv[i][0] != 'I') continue;
        fmi2ValueReference vr = (fmi2ValueReference)atol(argv[i] + 1);
        const char *eq = strchr(argv[i], '=');
        if (eq == NULL) return 64;
        fmi2Real x = atof(eq + 1);
        fmi2Integer k = atoi(eq + 1);
        fmi2Status s = argv[i][0] == 'R' ? fmi2SetReal(c, &vr, 1, &x) : fmi2SetInteger(c, &vr, 1, &k);
        printf("STATUS set %s %d\n", argv[i], (int)s);
    }
    printf("STATUS exit %d\n", (int)fmi2ExitInitializationMode(c));
    for (int i = 0; i < n; i++, t += dt) {
        fmi2Status s = fmi2DoStep(c, t, dt, fmi2True);
        if (s != fmi2OK) {
            printf("STATUS doStep %d\n", (int)s);
            break;
        }
    }
    for (int i = 6; i < argc; i++) {
        if (argv[i][0] == 'R' || argv[i][0] == 'I') continue;
        fmi2ValueReference vr = (fmi2ValueReference)atol(argv[i]);
        double v = 0.0;
        fmi2Status s = fmi2GetReal(c, &vr, 1, &v);
        printf("VALUE %u %.17g %d\n", vr, v, (int)s);
    }
    printf("STATUS terminate %d\n", (int)fmi2Terminate(c));
    fmi2FreeInstance(c);
    printf("DONE\n");
    fflush(stdout);
    return 0;
}
