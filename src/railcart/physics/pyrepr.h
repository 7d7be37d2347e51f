/* Python's repr() of a float, in C: the messages of the C core name values exactly as the
 * Python slave does (f"{x!r}").
 *
 * repr(float) prints the shortest digit string that reads back to the same double, in fixed
 * notation when the decimal exponent e (x = d.ddd 10^e) satisfies -4 <= e < 16 (with at least
 * one digit after the point: 1.0), else as d.ddde+XX (at least two exponent digits: 1e+16,
 * 1.5e-05); inf, -inf, nan, -0.0. Header-only (static functions), C99, no allocation.
 */
#ifndef RAILCART_PYREPR_H
#define RAILCART_PYREPR_H

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define RC_REPR_LEN 32 /* enough for any double: "-1.2345678901234567e-308" */

/* repr(x) into buf (RC_REPR_LEN bytes); returns buf */
static char *rc_repr(double x, char *buf)
{
    if (isnan(x)) {
        strcpy(buf, "nan");
        return buf;
    }
    if (isinf(x)) {
        strcpy(buf, x < 0 ? "-inf" : "inf");
        return buf;
    }
    if (x == 0.0) {
        strcpy(buf, signbit(x) ? "-0.0" : "0.0");
        return buf;
    }
    char sci[40];
    int prec = 1;
    for (; prec <= 17; prec++) {
        snprintf(sci, sizeof sci, "%.*e", prec - 1, x);
        if (strtod(sci, NULL) == x) break;
    }
    /* sci: [-]d[.ddd]e[+-]XX -> sign, digits, exponent */
    const char *p = sci;
    int neg = 0;
    if (*p == '-') {
        neg = 1;
        p++;
    }
    char digits[24];
    int nd = 0;
    for (; *p && *p != 'e'; p++)
        if (*p >= '0' && *p <= '9') digits[nd++] = *p;
    while (nd > 1 && digits[nd - 1] == '0') nd--; /* %.*e may pad with zeros */
    digits[nd] = '\0';
    const int e = atoi(p + 1);
    char *o = buf;
    if (neg) *o++ = '-';
    if (e < -4 || e >= 16) {
        *o++ = digits[0];
        if (nd > 1) {
            *o++ = '.';
            memcpy(o, digits + 1, (size_t)(nd - 1));
            o += nd - 1;
        }
        sprintf(o, "e%c%02d", e < 0 ? '-' : '+', e < 0 ? -e : e);
        return buf;
    }
    if (e < 0) {
        *o++ = '0';
        *o++ = '.';
        for (int k = 0; k < -e - 1; k++) *o++ = '0';
        memcpy(o, digits, (size_t)nd);
        o += nd;
    } else {
        for (int k = 0; k <= e; k++) *o++ = k < nd ? digits[k] : '0';
        *o++ = '.';
        if (nd > e + 1) {
            memcpy(o, digits + e + 1, (size_t)(nd - e - 1));
            o += nd - e - 1;
        } else {
            *o++ = '0';
        }
    }
    *o = '\0';
    return buf;
}

/* Python's f"{x:g}" (the same as C's %g for finite values; inf, -inf, nan as Python spells them) */
static char *rc_fmt_g(double x, char *buf)
{
    if (isnan(x)) strcpy(buf, "nan");
    else if (isinf(x)) strcpy(buf, x < 0 ? "-inf" : "inf");
    else snprintf(buf, RC_REPR_LEN, "%g", x);
    return buf;
}

#endif
