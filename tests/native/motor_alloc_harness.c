/* A harness counting malloc/calloc/realloc/free around the motor's calls (glibc lets a program
 * replace them): tests/test_motor_native.py::test_no_allocation_per_call_not_even_for_refusals */
#include "motor.c"
#include "count_alloc.h"
int main(int argc, char **argv) {
    double cfg[64], in[2], out[5];
    for (int k = 1; k < argc; k++) cfg[k - 1] = strtod(argv[k], NULL);
    counting = 1;
    rc_motor_t *m = rc_motor_new(cfg, in, out);
    long at_new = n_alloc;
    const double dirs[5] = {1.0, -1.0, 0.0, 2.0, 0.5};
    long ok = 0, refused = 0;
    for (int k = 0; k < 100000; k++) {
        in[0] = k % 7 == 0 ? NAN : (k - 50000) * 1e-4;
        in[1] = dirs[k % 5];
        ok += rc_motor_update(m) == 0;
        refused += rc_motor_step(m, 0.0, k % 11 ? 1e-3 : -1.0) != 0;
    }
    long calls = n_alloc - at_new;
    rc_motor_free(m);
    counting = 0;
    printf("%ld %ld %ld %ld\n", at_new, calls, ok, refused);
    return 0;
}
