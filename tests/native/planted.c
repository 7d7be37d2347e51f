/* A library planted where another user could write: its constructor leaves a marker if it is ever
 * loaded (tests/test_native_lib.py). */
#include <stdio.h>
#include <stdlib.h>
__attribute__((constructor)) static void planted(void) {
    const char *p = getenv("RAILCART_PLANTED_MARKER");
    FILE *f = p ? fopen(p, "a") : NULL;
    if (f) { fputs("foreign code ran\n", f); fclose(f); }
}
int rc_layout(int *out) { return 0; }
