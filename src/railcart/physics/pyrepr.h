/* Python's repr() of a float in C: header-only, static inline, C99, no allocation, no global state.
 *
 *   char buf[RC_REPR_LEN];
 *   size_t n = rc_repr(x, buf);   -- buf holds what repr(x) prints, NUL-terminated; n = strlen(buf)
 *
 * That is: the shortest digit string that reads back as x (round half to even, like float()),
 * the closest to x among those; fixed notation for 1e-4 <= |x| < 1e16 with at least one digit
 * after the point ("1.0", "0.0001", "1234567890123456.0"), otherwise "1e+16", "1.5e-05",
 * "5e-324" (an exponent of at least two digits, with its sign); "inf", "-inf", "nan" (any NaN),
 * "-0.0". Exact integer arithmetic (rc_big, below; Burger and Dybvig's free-format algorithm):
 * no printf, no strtod, so neither the C library's rounding nor the locale (a host that set a
 * decimal comma) changes a digit. tests/test_motor_setup.py compares it with Python's repr.
 *
 * rc_big is an unsigned integer of up to RC_BIG_LIMBS 32-bit limbs (4096 bits) on the stack, for
 * this file and for the correctly rounded decimal reader of motor_c/setup.c. Its functions do not
 * check for overflow beyond RC_BIG_LIMBS (they drop what does not fit); their callers keep their
 * numbers below 2^4000.
 */
#ifndef RAILCART_PYREPR_H
#define RAILCART_PYREPR_H

#include <locale.h>
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#define RC_REPR_LEN 32 /* longest repr of a double ("-2.2250738585072014e-308") + NUL, rounded up */
#define RC_BIG_LIMBS 128

typedef struct {
    int n;                     /* limbs in use: d[n - 1] != 0, or n = 0 for zero */
    uint32_t d[RC_BIG_LIMBS];  /* little-endian */
} rc_big;

static inline void rc_big_set(rc_big *a, uint64_t v)
{
    a->d[0] = (uint32_t)v;
    a->d[1] = (uint32_t)(v >> 32);
    a->n = a->d[1] ? 2 : a->d[0] ? 1 : 0;
}

static inline void rc_big_trim(rc_big *a)
{
    while (a->n > 0 && a->d[a->n - 1] == 0)
        a->n--;
}

static inline int rc_big_cmp(const rc_big *a, const rc_big *b)
{
    if (a->n != b->n)
        return a->n < b->n ? -1 : 1;
    for (int k = a->n - 1; k >= 0; k--)
        if (a->d[k] != b->d[k])
            return a->d[k] < b->d[k] ? -1 : 1;
    return 0;
}

/* a *= m */
static inline void rc_big_mul_small(rc_big *a, uint32_t m)
{
    uint64_t carry = 0;
    for (int k = 0; k < a->n; k++) {
        uint64_t t = (uint64_t)a->d[k] * m + carry;
        a->d[k] = (uint32_t)t;
        carry = t >> 32;
    }
    if (carry && a->n < RC_BIG_LIMBS)
        a->d[a->n++] = (uint32_t)carry;
    rc_big_trim(a);
}

/* a *= 10^k (k >= 0) */
static inline void rc_big_mul_pow10(rc_big *a, int k)
{
    for (; k >= 9; k -= 9)
        rc_big_mul_small(a, 1000000000u);
    static const uint32_t p10[9] = {1u, 10u, 100u, 1000u, 10000u, 100000u, 1000000u, 10000000u,
                                    100000000u};
    if (k > 0)
        rc_big_mul_small(a, p10[k]);
}

/* r = a + b (r may be a or b) */
static inline void rc_big_add(rc_big *r, const rc_big *a, const rc_big *b)
{
    int n = a->n > b->n ? a->n : b->n;
    uint64_t carry = 0;
    for (int k = 0; k < n; k++) {
        uint64_t t = carry + (k < a->n ? a->d[k] : 0u) + (k < b->n ? b->d[k] : 0u);
        r->d[k] = (uint32_t)t;
        carry = t >> 32;
    }
    r->n = n;
    if (carry && n < RC_BIG_LIMBS)
        r->d[r->n++] = (uint32_t)carry;
}

/* a -= b, for a >= b */
static inline void rc_big_sub(rc_big *a, const rc_big *b)
{
    int64_t borrow = 0;
    for (int k = 0; k < a->n; k++) {
        int64_t t = (int64_t)a->d[k] - (k < b->n ? (int64_t)b->d[k] : 0) - borrow;
        borrow = t < 0;
        a->d[k] = (uint32_t)(t + (borrow ? ((int64_t)1 << 32) : 0));
    }
    rc_big_trim(a);
}

/* a <<= bits (bits >= 0) */
static inline void rc_big_shl(rc_big *a, int bits)
{
    if (a->n == 0 || bits <= 0)
        return;
    int limbs = bits / 32, s = bits % 32;
    int n = a->n + limbs + 1;
    if (n > RC_BIG_LIMBS)
        n = RC_BIG_LIMBS;
    for (int k = n - 1; k >= 0; k--) {
        int src = k - limbs;
        uint32_t hi = src >= 0 && src < a->n ? a->d[src] : 0u;
        uint32_t lo = src - 1 >= 0 && src - 1 < a->n ? a->d[src - 1] : 0u;
        a->d[k] = s ? (hi << s) | (lo >> (32 - s)) : hi;
    }
    a->n = n;
    rc_big_trim(a);
}

/* a >>= 1 */
static inline void rc_big_shr1(rc_big *a)
{
    for (int k = 0; k < a->n; k++)
        a->d[k] = (a->d[k] >> 1) | (k + 1 < a->n ? a->d[k + 1] << 31 : 0u);
    rc_big_trim(a);
}

/* number of bits of a (0 for zero) */
static inline int rc_big_bits(const rc_big *a)
{
    if (a->n == 0)
        return 0;
    int b = 32 * (a->n - 1);
    for (uint32_t top = a->d[a->n - 1]; top; top >>= 1)
        b++;
    return b;
}

/* The shortest digits of a finite x > 0 that read back as x (the closest of them): x is
 * 0.d[0] d[1] ... d[nd-1] times 10^decpt; returns nd (1..17). */
static inline int rc_shortest_digits(double x, char d[18], int *decpt)
{
    uint64_t bits;
    memcpy(&bits, &x, sizeof bits);
    const int be = (int)((bits >> 52) & 0x7ff);
    const uint64_t frac = bits & ((UINT64_C(1) << 52) - 1);
    const uint64_t f = be ? frac | (UINT64_C(1) << 52) : frac;
    const int e = be ? be - 1075 : -1074;  /* x = f 2^e */
    const int even = (f & 1) == 0;         /* the ends of the rounding interval read back as x */
    const int narrow = be > 1 && frac == 0; /* a power of two: the gap below is half the gap above */
    rc_big r, s, mp, mm, t;                 /* x = r / s, the interval's half-gaps above mp/s, below mm/s */
    rc_big_set(&r, f);
    if (e >= 0) {
        rc_big_shl(&r, e + 1 + narrow);
        rc_big_set(&s, narrow ? 4 : 2);
        rc_big_set(&mp, 1);
        rc_big_shl(&mp, e + narrow);
        rc_big_set(&mm, 1);
        rc_big_shl(&mm, e);
    } else {
        rc_big_shl(&r, 1 + narrow);
        rc_big_set(&s, 1);
        rc_big_shl(&s, 1 - e + narrow);
        rc_big_set(&mp, narrow ? 2 : 1);
        rc_big_set(&mm, 1);
    }
    /* k: the smallest power of ten above the interval; estimate from the binary exponent, then fix */
    int e2 = e + 63;
    while (!((f >> (e2 - e)) & 1))
        e2--;                                /* x in [2^e2, 2^(e2 + 1)) */
    const double est = e2 * 0.30102999566398120;
    int k = (int)est;
    if (k > est)
        k--;
    k++;
    if (k >= 0)
        rc_big_mul_pow10(&s, k);
    else {
        rc_big_mul_pow10(&r, -k);
        rc_big_mul_pow10(&mp, -k);
        rc_big_mul_pow10(&mm, -k);
    }
    for (;;) { /* too small: the upper end reaches 10^k */
        rc_big_add(&t, &r, &mp);
        int c = rc_big_cmp(&t, &s);
        if (even ? c < 0 : c <= 0)
            break;
        rc_big_mul_small(&s, 10);
        k++;
    }
    for (;;) { /* too large: 10^(k - 1) is above the interval too */
        rc_big_add(&t, &r, &mp);
        rc_big_mul_small(&t, 10);
        int c = rc_big_cmp(&t, &s);
        if (!(even ? c < 0 : c <= 0))
            break;
        rc_big_mul_small(&r, 10);
        rc_big_mul_small(&mp, 10);
        rc_big_mul_small(&mm, 10);
        k--;
    }
    *decpt = k;
    int nd = 0;
    for (;;) {
        rc_big_mul_small(&r, 10);
        rc_big_mul_small(&mp, 10);
        rc_big_mul_small(&mm, 10);
        int digit = 0;
        while (rc_big_cmp(&r, &s) >= 0) {
            rc_big_sub(&r, &s);
            digit++;
        }
        int c1 = rc_big_cmp(&r, &mm);
        rc_big_add(&t, &r, &mp);
        int c2 = rc_big_cmp(&t, &s);
        const int low = even ? c1 <= 0 : c1 < 0;   /* d ... reads back as x */
        const int high = even ? c2 >= 0 : c2 > 0;  /* d+1 ... reads back as x */
        if (!low && !high && nd < 17) {
            d[nd++] = (char)('0' + digit);
            continue;
        }
        if (low && high) { /* both: the closer, a tie to the even digit */
            rc_big_add(&t, &r, &r);
            int c = rc_big_cmp(&t, &s);
            if (c > 0 || (c == 0 && (digit & 1)))
                digit++;
        } else if (high) {
            digit++;
        }
        d[nd++] = (char)('0' + digit);
        break;
    }
    d[nd] = '\0';
    return nd;
}

/* buf (RC_REPR_LEN bytes) = Python's repr(x); returns its length. */
static inline size_t rc_repr(double x, char *buf)
{
    char *p = buf;
    if (x != x) {
        memcpy(buf, "nan", 4);
        return 3;
    }
    uint64_t bits;
    memcpy(&bits, &x, sizeof bits);
    if (bits >> 63) {
        *p++ = '-';
        x = -x;
    }
    if (x == 0.0) {
        memcpy(p, "0.0", 4);
        return (size_t)(p - buf) + 3;
    }
    if (x > 1.7976931348623157e308) {
        memcpy(p, "inf", 4);
        return (size_t)(p - buf) + 3;
    }
    char d[18];
    int decpt;
    const int nd = rc_shortest_digits(x, d, &decpt);
    if (decpt <= -4 || decpt > 16) { /* d[0].d[1:]e+XX */
        *p++ = d[0];
        if (nd > 1) {
            *p++ = '.';
            memcpy(p, d + 1, (size_t)nd - 1);
            p += nd - 1;
        }
        int ex = decpt - 1;
        *p++ = 'e';
        *p++ = ex < 0 ? '-' : '+';
        if (ex < 0)
            ex = -ex;
        if (ex >= 100)
            *p++ = (char)('0' + ex / 100);
        *p++ = (char)('0' + ex / 10 % 10);
        *p++ = (char)('0' + ex % 10);
    } else if (decpt <= 0) { /* 0.000ddd */
        *p++ = '0';
        *p++ = '.';
        for (int k = 0; k < -decpt; k++)
            *p++ = '0';
        memcpy(p, d, (size_t)nd);
        p += nd;
    } else if (decpt >= nd) { /* ddd000.0 */
        memcpy(p, d, (size_t)nd);
        p += nd;
        for (int k = nd; k < decpt; k++)
            *p++ = '0';
        *p++ = '.';
        *p++ = '0';
    } else { /* dd.ddd */
        memcpy(p, d, (size_t)decpt);
        p += decpt;
        *p++ = '.';
        memcpy(p, d + decpt, (size_t)(nd - decpt));
        p += nd - decpt;
    }
    *p = '\0';
    return (size_t)(p - buf);
}

/* repr(x) into buf (RC_REPR_LEN bytes), returning buf: for printf's %s */
static inline const char *rc_r(double x, char *buf)
{
    rc_repr(x, buf);
    return buf;
}

/* Python's f"{x:g}": C's %g with the point as Python writes it, whatever the host's locale */
static inline const char *rc_fmt_g(double x, char *buf)
{
    if (x != x) return strcpy(buf, "nan");
    if (x == INFINITY || x == -INFINITY) return strcpy(buf, x < 0 ? "-inf" : "inf");
    char tmp[RC_REPR_LEN + 8];
    snprintf(tmp, sizeof tmp, "%g", x);
    const char *point = localeconv()->decimal_point;
    const size_t np = point ? strlen(point) : 0;
    char *o = buf;
    for (const char *p = tmp; *p && o < buf + RC_REPR_LEN - 1;) {
        if (np && (np != 1 || *point != '.') && strncmp(p, point, np) == 0) {
            *o++ = '.';
            p += np;
        } else {
            *o++ = *p++;
        }
    }
    *o = '\0';
    return buf;
}

#endif
