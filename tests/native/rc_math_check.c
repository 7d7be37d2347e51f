/* rc_sin and rc_cos of the cart's C core (src/railcart/physics/cart_c/rc_math.h) for every value
 * read from stdin (one %la hex float a line), printed as hex floats: "x sin cos". Built for each
 * platform by tests/test_standalone.py, which compares the platforms bit for bit and each value
 * with Python's math.sin/math.cos (glibc) to 1 ulp. */
#include <stdio.h>

#include "rc_math.h"

int main(void)
{
    double x;
    while (scanf("%la", &x) == 1) printf("%a %a %a\n", x, rc_sin(x), rc_cos(x));
    return 0;
}
