/* A harness counting allocations of the motor's configuration and input checks (setup.c):
 * tests/test_motor_setup.py::test_no_allocation */
#include "motor.c"
#include "setup.c"
#include <stdio.h>
#include "count_alloc.h"
int main(void) {
    static const char *tables[] = {"0:44, 400:39, 800:42, 1165:50.1, 1500:0", "0:1, x:2", "", "0:nan, 1:2",
                                   "1_0:2, \xd9\xa3:3, 99:1e999", "0:0, 1:1234567890123456789e-10"};
    double params[RC_MP_LEN] = {0};
    params[RC_MP_P_n] = 3000, params[RC_MP_n_n] = 1430, params[RC_MP_n_s] = 1500;
    params[RC_MP_lambda_k] = 2.5;
    params[RC_MP_M_k] = 50, params[RC_MP_s_k] = 0.2, params[RC_MP_M_start] = 400, params[RC_MP_n_0] = 1500;
    params[RC_MP_i] = 75, params[RC_MP_ramp_time] = 2, params[RC_MP_K_p] = 4, params[RC_MP_T_i] = 0.2;
    params[RC_MP_M_max] = 30, params[RC_MP_shaper_omega] = 1.28;
    double cfg[64];
    char msg[512];
    size_t used;
    long ok = 0, bad = 0;
    counting = 1;
    for (int k = 0; k < 3000; k++) {
        params[RC_MP_characteristic] = 1 + k % 5;
        params[RC_MP_eta] = k % 7 ? 0.94 : 2.0;
        params[RC_MP_control] = k % 3; /* 2: refused */
        params[RC_MP_shaper] = k % 11 ? k % 4 : 7;
        params[RC_MP_jerk_time] = k % 13 ? 0.0 : 1.5;
        int rc = rc_motor_configure(params, tables[k % 6], cfg, 64, &used, msg, sizeof msg);
        ok += rc == 0;
        bad += rc > 0;
        bad += rc_motor_input_problem(k % 3 ? 1.0 : 1e308, k % 4 - 1, msg, sizeof msg);
    }
    counting = 0;
    printf("%ld %ld %ld\n", n_alloc, ok, bad);
    return 0;
}
