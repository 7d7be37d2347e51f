/* sin and cos that give the same doubles on every platform railcart ships (glibc, mingw's
 * msvcrt, ARM64): the only transcendental functions of the cart's equations (of the swing angle
 * q6). Each C runtime's libm rounds differently in the last bit; through the stepper's error
 * control one bit becomes a different step sequence and a difference of the order of the
 * tolerance. These use + - * / only (built with -ffp-contract=off: no fused multiply-add), so
 * the standalone FMU gives the same numbers on linux64, win64 and aarch64-linux, and the pythonfmu
 * build's solver 0 the same as the standalone FMU.
 *
 * The algorithm is fdlibm's (Sun Microsystems, 1993: k_sin.c, k_cos.c, e_rem_pio2.c, "Permission to
 * use, copy, modify, and distribute this software is freely granted, provided that this notice is
 * preserved"): Cody-Waite reduction by pi/2 in up to three steps, then the minimax polynomials on
 * [-pi/4, pi/4]; error below 1 ulp. |x| beyond 2^19 pi/2 (8.2e5 rad, far outside any swing) goes
 * to the C runtime's sin and cos.
 */
#ifndef RAILCART_RC_MATH_H
#define RAILCART_RC_MATH_H

#include <math.h>
#include <stdint.h>
#include <string.h>

static inline int32_t rc_high_word(double x)
{
    uint64_t u;
    memcpy(&u, &x, sizeof u);
    return (int32_t)(u >> 32);
}

static inline double rc_with_high_word(int32_t hi)
{
    const uint64_t u = (uint64_t)(uint32_t)hi << 32;
    double x;
    memcpy(&x, &u, sizeof x);
    return x;
}

/* sin(x + y) on [-pi/4, pi/4], y the tail of x; iy = 0: y is 0 */
static inline double rc_kernel_sin(double x, double y, int iy)
{
    const double S1 = -1.66666666666666324348e-01, S2 = 8.33333333332248946124e-03,
                 S3 = -1.98412698298579493134e-04, S4 = 2.75573137070700676789e-06,
                 S5 = -2.50507602534068634195e-08, S6 = 1.58969099521155010221e-10;
    if ((rc_high_word(x) & 0x7fffffff) < 0x3e400000 && (int)x == 0) return x; /* |x| < 2^-27 */
    const double z = x * x, v = z * x;
    const double r = S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)));
    if (iy == 0) return x + v * (S1 + z * r);
    return x - ((z * (0.5 * y - v * r) - y) - v * S1);
}

/* cos(x + y) on [-pi/4, pi/4] */
static inline double rc_kernel_cos(double x, double y)
{
    const double C1 = 4.16666666666666019037e-02, C2 = -1.38888888888741095749e-03,
                 C3 = 2.48015872894767294178e-05, C4 = -2.75573143513906633035e-07,
                 C5 = 2.08757232129817482790e-09, C6 = -1.13596475577881948265e-11;
    const int32_t ix = rc_high_word(x) & 0x7fffffff;
    if (ix < 0x3e400000 && (int)x == 0) return 1.0; /* |x| < 2^-27 */
    const double z = x * x;
    const double r = z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6)))));
    if (ix < 0x3fd33333) return 1.0 - (0.5 * z - (z * r - x * y)); /* |x| < 0.3 */
    const double qx = ix > 0x3fe90000 ? 0.28125 : rc_with_high_word(ix - 0x00200000);
    const double hz = 0.5 * z - qx, a = 1.0 - qx;
    return a - (hz - (z * r - x * y));
}

/* x = n pi/2 + y[0] + y[1], |y| <= pi/4, for pi/4 < |x| <= 2^19 pi/2; returns n */
static inline int rc_rem_pio2(double x, double *y)
{
    const double invpio2 = 6.36619772367581382433e-01, pio2_1 = 1.57079632673412561417e+00,
                 pio2_1t = 6.07710050650619224932e-11, pio2_2 = 6.07710050630396597660e-11,
                 pio2_2t = 2.02226624879595063154e-21, pio2_3 = 2.02226624871116645580e-21,
                 pio2_3t = 8.47842766036889956997e-32;
    const int32_t hx = rc_high_word(x), ix = hx & 0x7fffffff;
    double t = fabs(x);
    const int n = (int)(t * invpio2 + 0.5);
    const double fn = (double)n;
    double r = t - fn * pio2_1, w = fn * pio2_1t; /* first round: good to 85 bits */
    const int j = ix >> 20;
    y[0] = r - w;
    int i = j - ((rc_high_word(y[0]) >> 20) & 0x7ff);
    if (i > 16) { /* second round: good to 118 bits */
        t = r;
        w = fn * pio2_2;
        r = t - w;
        w = fn * pio2_2t - ((t - r) - w);
        y[0] = r - w;
        i = j - ((rc_high_word(y[0]) >> 20) & 0x7ff);
        if (i > 49) { /* third round: 151 bits */
            t = r;
            w = fn * pio2_3;
            r = t - w;
            w = fn * pio2_3t - ((t - r) - w);
            y[0] = r - w;
        }
    }
    y[1] = (r - y[0]) - w;
    if (hx < 0) {
        y[0] = -y[0];
        y[1] = -y[1];
        return -n;
    }
    return n;
}

static inline double rc_sin(double x)
{
    const int32_t ix = rc_high_word(x) & 0x7fffffff;
    if (ix <= 0x3fe921fb) return rc_kernel_sin(x, 0.0, 0); /* |x| <= pi/4 */
    if (ix > 0x413921fb) return sin(x);                   /* |x| > 2^19 pi/2, inf, nan */
    double y[2];
    switch (rc_rem_pio2(x, y) & 3) {
    case 0: return rc_kernel_sin(y[0], y[1], 1);
    case 1: return rc_kernel_cos(y[0], y[1]);
    case 2: return -rc_kernel_sin(y[0], y[1], 1);
    default: return -rc_kernel_cos(y[0], y[1]);
    }
}

static inline double rc_cos(double x)
{
    const int32_t ix = rc_high_word(x) & 0x7fffffff;
    if (ix <= 0x3fe921fb) return rc_kernel_cos(x, 0.0);
    if (ix > 0x413921fb) return cos(x);
    double y[2];
    switch (rc_rem_pio2(x, y) & 3) {
    case 0: return rc_kernel_cos(y[0], y[1]);
    case 1: return -rc_kernel_sin(y[0], y[1], 1);
    case 2: return -rc_kernel_cos(y[0], y[1]);
    default: return rc_kernel_sin(y[0], y[1], 1);
    }
}

#endif
