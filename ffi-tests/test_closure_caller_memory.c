/* The caller-provided-memory variant: lhmm_closure_bytes, lhmm_closure_init (never
 * allocates), and lhmm_closure_destroy on such a handle. Reference: the heap-allocated
 * handle of the same parameters (bitwise equal results), and the Oldroyd-B start-up of
 * shear (Bird, Armstrong & Hassager vol. 1): τ_xy = η_p γ̇ (1 − e^(−t/λ)). */
#include <stdalign.h>
#include <stdlib.h>

#include "check.h"

static lhmm_closure_params oldroyd_b(void) {
    lhmm_closure_params p;
    memset(&p, 0, sizeof p);
    p.kind = LHMM_CLOSURE_OLDROYD_B;
    p.oldroyd_b.polymer_viscosity = 1.5;
    p.oldroyd_b.relaxation_time = 0.8;
    return p;
}

/* Static storage: no allocation anywhere on this path. */
static alignas(64) unsigned char arena[4096];

int main(void) {
    const lhmm_closure_params p = oldroyd_b();
    enum { N = 8 };
    size_t bytes = 0, align = 0;
    CHECK_STATUS(lhmm_closure_bytes(&p, N, &bytes, &align), LHMM_STATUS_OK);
    CHECK(bytes > 0 && bytes <= sizeof arena);
    CHECK(align > 0 && (align & (align - 1)) == 0 && align <= 64);
    /* Grows with n. */
    size_t bytes1 = 0, align1 = 0;
    CHECK_STATUS(lhmm_closure_bytes(&p, 1, &bytes1, &align1), LHMM_STATUS_OK);
    CHECK(bytes1 < bytes && align1 == align);

    /* Bad queries: outputs untouched. */
    size_t b = 77, a = 77;
    lhmm_closure_params bad = p;
    bad.oldroyd_b.relaxation_time = -1.0;
    CHECK_STATUS(lhmm_closure_bytes(&bad, N, &b, &a), LHMM_STATUS_INVALID_ARGUMENT);
    bad.oldroyd_b.relaxation_time = NAN;
    CHECK_STATUS(lhmm_closure_bytes(&bad, N, &b, &a), LHMM_STATUS_NON_FINITE);
    bad.kind = 1234;
    CHECK_STATUS(lhmm_closure_bytes(&bad, N, &b, &a), LHMM_STATUS_INVALID_ARGUMENT);
    CHECK_STATUS(lhmm_closure_bytes(&p, 0, &b, &a), LHMM_STATUS_INVALID_ARGUMENT);
    CHECK_STATUS(lhmm_closure_bytes(&p, SIZE_MAX, &b, &a), LHMM_STATUS_CAPACITY);
    CHECK_STATUS(lhmm_closure_bytes(&p, SIZE_MAX / 16, &b, &a), LHMM_STATUS_CAPACITY);
    CHECK_STATUS(lhmm_closure_bytes(NULL, N, &b, &a), LHMM_STATUS_NULL_ARGUMENT);
    CHECK_STATUS(lhmm_closure_bytes(&p, N, NULL, &a), LHMM_STATUS_NULL_ARGUMENT);
    CHECK_STATUS(lhmm_closure_bytes(&p, N, &b, NULL), LHMM_STATUS_NULL_ARGUMENT);
    CHECK(b == 77 && a == 77);

    /* Bad init: nothing written (the arena and *out untouched). */
    lhmm_closure *const sentinel = (lhmm_closure *)(uintptr_t)0x5678;
    lhmm_closure *c = sentinel;
    fill_bytes(arena, sizeof arena, 0xCD);
    CHECK_STATUS(lhmm_closure_init(arena + 1, sizeof arena - 1, &p, N, 0, &c),
                 LHMM_STATUS_INVALID_ARGUMENT); /* misaligned */
    CHECK_STATUS(lhmm_closure_init(arena, bytes - 1, &p, N, 0, &c),
                 LHMM_STATUS_BUFFER_TOO_SMALL);
    CHECK_STATUS(lhmm_closure_init(arena, 0, &p, N, 0, &c), LHMM_STATUS_BUFFER_TOO_SMALL);
    CHECK_STATUS(lhmm_closure_init(NULL, bytes, &p, N, 0, &c), LHMM_STATUS_NULL_ARGUMENT);
    CHECK_STATUS(lhmm_closure_init(arena, bytes, NULL, N, 0, &c), LHMM_STATUS_NULL_ARGUMENT);
    CHECK_STATUS(lhmm_closure_init(arena, bytes, &p, N, 0, NULL), LHMM_STATUS_NULL_ARGUMENT);
    CHECK_STATUS(lhmm_closure_init(arena, bytes, &p, 0, 0, &c), LHMM_STATUS_INVALID_ARGUMENT);
    CHECK_STATUS(lhmm_closure_init(arena, sizeof arena, &p, SIZE_MAX, 0, &c),
                 LHMM_STATUS_CAPACITY);
    CHECK_STATUS(lhmm_closure_init(arena, sizeof arena, &bad, N, 0, &c),
                 LHMM_STATUS_INVALID_ARGUMENT);
    CHECK(c == sentinel);
    CHECK(all_bytes(arena, sizeof arena, 0xCD));

    /* A good init: the handle lives at the arena's address, inside `bytes`. */
    CHECK_STATUS(lhmm_closure_init(arena, bytes, &p, N, 0, &c), LHMM_STATUS_OK);
    CHECK((void *)c == (void *)arena);
    CHECK(all_bytes(arena + bytes, sizeof arena - bytes, 0xCD));
    size_t n = 0;
    CHECK_STATUS(lhmm_closure_points(c, &n), LHMM_STATUS_OK);
    CHECK(n == N);

    /* Same results as a library-allocated handle, bitwise. */
    lhmm_closure *heap = NULL;
    CHECK_STATUS(lhmm_closure_create(&p, N, 0, &heap), LHMM_STATUS_OK);
    double g[9 * N], s[6 * N], s_heap[6 * N];
    for (int k = 0; k < N; k++) {
        memset(g + 9 * k, 0, 9 * sizeof(double));
        g[9 * k + 1] = 0.25 * (k + 1); /* L_xy = γ̇_k */
    }
    const double dt = 0.02;
    const int steps = 50;
    for (int step = 0; step < steps; step++) {
        CHECK_STATUS(lhmm_closure_advance(c, 0, N, g, LHMM_GRADIENT_ROW_MAJOR, dt, s),
                     LHMM_STATUS_OK);
        CHECK_STATUS(lhmm_closure_advance(heap, 0, N, g, LHMM_GRADIENT_ROW_MAJOR, dt, s_heap),
                     LHMM_STATUS_OK);
    }
    CHECK(memcmp(s, s_heap, sizeof s) == 0);
    const double t = steps * dt;
    for (int k = 0; k < N; k++)
        CHECK_CLOSE(s[6 * k + 1], 1.5 * 0.25 * (k + 1) * (1.0 - exp(-t / 0.8)), 1e-12);

    /* Save from one, restore into the other. */
    static unsigned char state[2048];
    size_t size = 0;
    CHECK_STATUS(lhmm_closure_save(c, NULL, 0, &size), LHMM_STATUS_OK);
    CHECK(size <= sizeof state);
    CHECK_STATUS(lhmm_closure_save(c, state, sizeof state, &size), LHMM_STATUS_OK);
    CHECK_STATUS(lhmm_closure_restore(heap, state, size), LHMM_STATUS_OK);

    /* Destroy ends the handle without freeing the arena; the dead handle is refused. */
    lhmm_closure_destroy(c);
    CHECK_STATUS(lhmm_closure_points(c, &n), LHMM_STATUS_INVALID_ARGUMENT);
    CHECK_STATUS(lhmm_closure_advance(c, 0, N, g, LHMM_GRADIENT_ROW_MAJOR, dt, s),
                 LHMM_STATUS_INVALID_ARGUMENT);
    lhmm_closure_destroy(c); /* destroying a dead caller-memory handle is harmless */
    /* The arena can be reused for another handle of another kind. */
    lhmm_closure_params q;
    memset(&q, 0, sizeof q);
    q.kind = LHMM_CLOSURE_NEWTONIAN;
    q.newtonian.viscosity = 1.0;
    CHECK_STATUS(lhmm_closure_bytes(&q, N, &bytes, &align), LHMM_STATUS_OK);
    CHECK_STATUS(lhmm_closure_init(arena, sizeof arena, &q, N, 0, &c), LHMM_STATUS_OK);
    CHECK_STATUS(lhmm_closure_advance(c, 0, N, g, LHMM_GRADIENT_ROW_MAJOR, dt, s),
                 LHMM_STATUS_OK);
    CHECK(s[1] == 0.25);
    lhmm_closure_destroy(c);
    lhmm_closure_destroy(heap);
    return finish("test_closure_caller_memory");
}
