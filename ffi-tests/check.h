/* Minimal test helpers for the C ABI tests (no framework: each program exits 0 when every
 * check passed). Included by every ffi-tests/test_*.c. */
#ifndef LHMM_FFI_CHECK_H
#define LHMM_FFI_CHECK_H

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "lhmm.h"

static int g_passed, g_failed;

#define CHECK(cond)                                                                    \
    do {                                                                               \
        if (cond) {                                                                    \
            g_passed++;                                                                \
        } else {                                                                       \
            g_failed++;                                                                \
            fprintf(stderr, "%s:%d: CHECK failed: %s\n", __FILE__, __LINE__, #cond);   \
        }                                                                              \
    } while (0)

/* The call must return exactly `expected`. */
#define CHECK_STATUS(call, expected)                                                   \
    do {                                                                               \
        lhmm_status s_ = (call);                                                       \
        lhmm_status e_ = (expected);                                                   \
        if (s_ == e_) {                                                                \
            g_passed++;                                                                \
        } else {                                                                       \
            g_failed++;                                                                \
            fprintf(stderr, "%s:%d: %s\n    returned %s, expected %s\n", __FILE__,      \
                    __LINE__, #call, lhmm_status_str(s_), lhmm_status_str(e_));        \
        }                                                                              \
    } while (0)

/* |a - b| <= tol * max(1, |b|) */
#define CHECK_CLOSE(a, b, tol)                                                         \
    do {                                                                               \
        double a_ = (a), b_ = (b), t_ = (tol);                                         \
        double m_ = fabs(b_) > 1.0 ? fabs(b_) : 1.0;                                   \
        if (fabs(a_ - b_) <= t_ * m_) {                                                \
            g_passed++;                                                                \
        } else {                                                                       \
            g_failed++;                                                                \
            fprintf(stderr, "%s:%d: %s = %.17g, expected %s = %.17g (tol %g)\n",       \
                    __FILE__, __LINE__, #a, a_, #b, b_, t_);                           \
        }                                                                              \
    } while (0)

/* A value no computation produces: outputs are pre-filled with it to prove that a failed
 * call left them untouched. */
#define SENTINEL (-1234567.0)

static inline void fill_sentinel(double *a, size_t n) {
    for (size_t i = 0; i < n; i++) a[i] = SENTINEL;
}

static inline int all_sentinel(const double *a, size_t n) {
    for (size_t i = 0; i < n; i++)
        if (a[i] != SENTINEL) return 0;
    return 1;
}

static inline void fill_bytes(unsigned char *a, size_t n, unsigned char v) { memset(a, v, n); }

static inline int all_bytes(const unsigned char *a, size_t n, unsigned char v) {
    for (size_t i = 0; i < n; i++)
        if (a[i] != v) return 0;
    return 1;
}

/* Prints the closing line and returns the exit code. */
static int finish(const char *name) {
    printf("%s: %d passed, %d failed\n", name, g_passed, g_failed);
    return g_failed == 0 && g_passed > 0 ? 0 : 1;
}

#endif
