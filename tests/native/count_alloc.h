/* Counting malloc/calloc/realloc/free while `counting` is 1 (glibc lets a program replace them):
 * what the allocation harnesses of tests/native include after the code they watch. */
#include <stddef.h>
extern void *__libc_malloc(size_t); extern void *__libc_calloc(size_t, size_t);
extern void *__libc_realloc(void *, size_t); extern void __libc_free(void *);
static long n_alloc; static int counting;
void *malloc(size_t n) { n_alloc += counting; return __libc_malloc(n); }
void *calloc(size_t a, size_t b) { n_alloc += counting; return __libc_calloc(a, b); }
void *realloc(void *p, size_t n) { n_alloc += counting; return __libc_realloc(p, n); }
void free(void *p) { n_alloc += counting; __libc_free(p); }
