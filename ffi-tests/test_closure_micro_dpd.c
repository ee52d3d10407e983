/* The micro-DPD closure (LHMM_CLOSURE_MICRO_DPD) through the batch API:
 * lhmm_micro_dpd_params_default, create and caller-memory init, advance, save/restore.
 * References: the returned stress is the deviatoric part of the mapped IK stress
 * (DESIGN §6: trace zero); a sheared melt has σ_xy > 0 (positive viscosity, DESIGN §3);
 * a run is a pure function of its inputs and seed (counter-based noise, DESIGN §3), so the
 * same seed gives bitwise the same stresses whichever memory the boxes live in, and a
 * restored state continues bitwise. */
#include <stdlib.h>

#include "check.h"

enum { N = 2 };

static lhmm_closure_params micro(void) {
    lhmm_closure_params p;
    memset(&p, 0, sizeof p);
    p.kind = LHMM_CLOSURE_MICRO_DPD;
    CHECK_STATUS(lhmm_micro_dpd_params_default(&p.micro_dpd), LHMM_STATUS_OK);
    /* Smaller and shorter than the defaults, to keep the test (and valgrind) quick. */
    p.micro_dpd.melt.lengths[0] = p.micro_dpd.melt.lengths[1] = 7.0;
    p.micro_dpd.melt.equilibration_steps = 100;
    return p;
}

static void shear(double *g, double rate) {
    memset(g, 0, 9 * N * sizeof *g);
    for (int k = 0; k < N; k++) g[9 * k + 1] = rate;
}

int main(void) {
    lhmm_micro_dpd_params d;
    CHECK_STATUS(lhmm_micro_dpd_params_default(&d), LHMM_STATUS_OK);
    CHECK(d.melt.density == 3.0 && d.melt.chain_length == 8 && d.melt.lengths[0] == 8.0);
    CHECK(d.abc.buffered[0] && d.abc.buffered[1] && !d.abc.buffered[2]);
    CHECK(d.epsilon == 1.0 && d.lambda_micro == 1.0 && d.lambda_macro == 1.0);
    CHECK_STATUS(lhmm_micro_dpd_params_default(NULL), LHMM_STATUS_NULL_ARGUMENT);

    const lhmm_closure_params p = micro();
    lhmm_closure *heap = NULL, *arena_handle = NULL;
    CHECK_STATUS(lhmm_closure_create(&p, N, 5, &heap), LHMM_STATUS_OK);
    size_t bytes = 0, align = 0;
    CHECK_STATUS(lhmm_closure_bytes(&p, N, &bytes, &align), LHMM_STATUS_OK);
    CHECK(bytes > N * 441 * 120); /* the boxes' storage lives in the block */
    void *mem = aligned_alloc(align, (bytes + align - 1) / align * align);
    CHECK_STATUS(lhmm_closure_init(mem, bytes, &p, N, 5, &arena_handle), LHMM_STATUS_OK);

    double g[9 * N], s[6 * N], s_arena[6 * N];
    shear(g, 0.5);
    double sxy = 0.0;
    for (int call = 0; call < 4; call++) {
        /* dt = 0.5 in box units (identity mapping): 50 DPD steps per call. */
        CHECK_STATUS(lhmm_closure_advance(heap, 0, N, g, LHMM_GRADIENT_ROW_MAJOR, 0.5, s),
                     LHMM_STATUS_OK);
        CHECK_STATUS(
            lhmm_closure_advance(arena_handle, 0, N, g, LHMM_GRADIENT_ROW_MAJOR, 0.5, s_arena),
            LHMM_STATUS_OK);
        CHECK(memcmp(s, s_arena, sizeof s) == 0);
        for (int k = 0; k < N; k++) {
            const double *sk = s + 6 * k;
            double scale = fabs(sk[0]) + fabs(sk[1]) + fabs(sk[3]) + fabs(sk[5]);
            CHECK(isfinite(scale) && scale > 0.0);
            CHECK(fabs(sk[0] + sk[3] + sk[5]) <= 1e-12 * scale); /* deviatoric */
            if (call > 0) sxy += sk[1];
        }
    }
    CHECK(memcmp(s, s + 6, 6 * sizeof(double)) != 0); /* independent boxes per point */
    printf("micro-DPD: mean sigma_xy at rate 0.5 = %.3f\n", sxy / (3 * N));
    CHECK(sxy > 0.0);

    /* Save, go on, restore, go on: bitwise. */
    size_t size = 0;
    CHECK_STATUS(lhmm_closure_save(heap, NULL, 0, &size), LHMM_STATUS_OK);
    unsigned char *state = malloc(size);
    CHECK_STATUS(lhmm_closure_save(heap, state, size, &size), LHMM_STATUS_OK);
    double s1[6 * N], s2[6 * N];
    CHECK_STATUS(lhmm_closure_advance(heap, 0, N, g, LHMM_GRADIENT_ROW_MAJOR, 0.5, s1),
                 LHMM_STATUS_OK);
    CHECK_STATUS(lhmm_closure_restore(heap, state, size), LHMM_STATUS_OK);
    CHECK_STATUS(lhmm_closure_advance(heap, 0, N, g, LHMM_GRADIENT_ROW_MAJOR, 0.5, s2),
                 LHMM_STATUS_OK);
    CHECK(memcmp(s1, s2, sizeof s1) == 0);
    /* The state of one handle restores into the other (same kind, count, capacity). */
    CHECK_STATUS(lhmm_closure_restore(arena_handle, state, size), LHMM_STATUS_OK);
    CHECK_STATUS(lhmm_closure_advance(arena_handle, 0, N, g, LHMM_GRADIENT_ROW_MAJOR, 0.5, s2),
                 LHMM_STATUS_OK);
    CHECK(memcmp(s1, s2, sizeof s1) == 0);
    state[size / 2] ^= 1;
    CHECK_STATUS(lhmm_closure_restore(heap, state, size), LHMM_STATUS_INVALID_STATE);
    free(state);

    /* A gradient the box cannot impose (material carried across the unbuffered z faces):
     * rejected at point 0 before anything moves. */
    double bad[9 * N];
    memcpy(bad, g, sizeof bad);
    bad[2] = 0.3; /* L_xz */
    fill_sentinel(s, 6 * N);
    CHECK_STATUS(lhmm_closure_advance(heap, 0, N, bad, LHMM_GRADIENT_ROW_MAJOR, 0.5, s),
                 LHMM_STATUS_INVALID_ARGUMENT);
    size_t index = 9;
    CHECK_STATUS(lhmm_closure_failed_point(heap, &index), LHMM_STATUS_OK);
    CHECK(index == 0);
    CHECK(all_sentinel(s, 6 * N));
    bad[2] = NAN;
    CHECK_STATUS(lhmm_closure_advance(heap, 0, N, bad, LHMM_GRADIENT_ROW_MAJOR, 0.5, s),
                 LHMM_STATUS_NON_FINITE);
    CHECK(all_sentinel(s, 6 * N));

    /* Bad parameters, caught before any memory is touched. */
    lhmm_closure *c = NULL;
    lhmm_closure_params q = p;
    q.micro_dpd.melt.lengths[0] = 5.0; /* < 2(δ + margin) + r_c = 6 */
    CHECK_STATUS(lhmm_closure_bytes(&q, N, &bytes, &align), LHMM_STATUS_INVALID_ARGUMENT);
    q = p, q.micro_dpd.abc.buffer = 0.5; /* < r_c */
    CHECK_STATUS(lhmm_closure_create(&q, N, 1, &c), LHMM_STATUS_INVALID_ARGUMENT);
    q = p, q.micro_dpd.abc.friction = -1.0;
    CHECK_STATUS(lhmm_closure_create(&q, N, 1, &c), LHMM_STATUS_INVALID_ARGUMENT);
    q = p, q.micro_dpd.epsilon = 0.0;
    CHECK_STATUS(lhmm_closure_create(&q, N, 1, &c), LHMM_STATUS_INVALID_ARGUMENT);
    q = p, q.micro_dpd.lambda_micro = NAN;
    CHECK_STATUS(lhmm_closure_create(&q, N, 1, &c), LHMM_STATUS_NON_FINITE);
    q = p, q.micro_dpd.melt.gamma = -4.5;
    CHECK_STATUS(lhmm_closure_create(&q, N, 1, &c), LHMM_STATUS_INVALID_ARGUMENT);
    CHECK_STATUS(lhmm_closure_create(&p, SIZE_MAX / 2, 1, &c), LHMM_STATUS_CAPACITY);
    CHECK(c == NULL);

    lhmm_closure_destroy(arena_handle);
    lhmm_closure_destroy(heap);
    free(mem);
    return finish("test_closure_micro_dpd");
}
