/* The micro-DPD closure (LHMM_CLOSURE_MICRO_DPD) through the batch API, in both micro
 * boxes (LHMM_MICRO_BOX_FLOW, the default, and LHMM_MICRO_BOX_ABC):
 * lhmm_micro_dpd_params_default, create and caller-memory init, advance, save/restore,
 * failed point and error messages.
 * References: the returned stress is the deviatoric part of the mapped IK stress
 * (docs/design.md §6: trace zero); a sheared melt has σ_xy > 0 (positive viscosity, docs/design.md §3);
 * a run is a pure function of its inputs and seed (counter-based noise, docs/design.md §3), so the
 * same seed gives bitwise the same stresses whichever memory the boxes live in, and a
 * restored state continues bitwise. Tearing: a rigid rotation of rate 1 in the N = 8
 * melt of 10 × 10 × 3 (|L·s| ≈ 10 across the box) overstretches bonds across the faces
 * of the ABC box, whose images stay fixed, within 3 time units (1.5 for this melt and
 * seed; 1 for the melt of tests/flow_box.rs), while the
 * flow-following box, whose images move with the flow, keeps every bond (the gradient
 * and the numbers of tests/flow_box.rs, micro_dpd_flow_box_survives_gradients_that_tear_
 * the_abc_box). */
#include <stdlib.h>

#include "check.h"

enum { N = 2 };

static lhmm_closure_params micro(lhmm_micro_box_kind box) {
    lhmm_closure_params p;
    memset(&p, 0, sizeof p);
    p.kind = LHMM_CLOSURE_MICRO_DPD;
    CHECK_STATUS(lhmm_micro_dpd_params_default(&p.micro_dpd), LHMM_STATUS_OK);
    p.micro_dpd.micro_box = box;
    /* Smaller and shorter than the defaults, to keep the test (and valgrind) quick. */
    p.micro_dpd.melt.lengths[0] = p.micro_dpd.melt.lengths[1] = 7.0;
    p.micro_dpd.melt.equilibration_steps = 100;
    return p;
}

static void shear(double *g, double rate) {
    memset(g, 0, 9 * N * sizeof *g);
    for (int k = 0; k < N; k++) g[9 * k + 1] = rate;
}

/* The last error message starts with `prefix` and contains `part`. */
static int last_error_is(const char *prefix, const char *part) {
    char m[320];
    size_t size = 0;
    if (lhmm_last_error_message(m, sizeof m, &size) != LHMM_STATUS_OK) return 0;
    int ok = strncmp(m, prefix, strlen(prefix)) == 0 && strstr(m, part) != NULL;
    if (!ok) fprintf(stderr, "last error: \"%s\"\n", m);
    return ok;
}

/* The same boxes on the heap and in caller memory, sheared: bitwise equal, deviatoric,
 * σ_xy > 0; save, go on, restore, go on: bitwise. Writes the handle's saved state to
 * *state (malloc'ed) and its size to *state_size. */
static void shear_both_memories(lhmm_micro_box_kind box, unsigned char **state,
                                size_t *state_size) {
    const lhmm_closure_params p = micro(box);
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
    printf("micro-DPD (%s box): mean sigma_xy at rate 0.5 = %.3f\n",
           box == LHMM_MICRO_BOX_FLOW ? "flow-following" : "ABC", sxy / (3 * N));
    CHECK(sxy > 0.0);

    /* Save, go on, restore, go on: bitwise. */
    size_t size = 0;
    CHECK_STATUS(lhmm_closure_save(heap, NULL, 0, &size), LHMM_STATUS_OK);
    unsigned char *saved = malloc(size);
    CHECK_STATUS(lhmm_closure_save(heap, saved, size, &size), LHMM_STATUS_OK);
    double s1[6 * N], s2[6 * N];
    CHECK_STATUS(lhmm_closure_advance(heap, 0, N, g, LHMM_GRADIENT_ROW_MAJOR, 0.5, s1),
                 LHMM_STATUS_OK);
    CHECK_STATUS(lhmm_closure_restore(heap, saved, size), LHMM_STATUS_OK);
    CHECK_STATUS(lhmm_closure_advance(heap, 0, N, g, LHMM_GRADIENT_ROW_MAJOR, 0.5, s2),
                 LHMM_STATUS_OK);
    CHECK(memcmp(s1, s2, sizeof s1) == 0);
    /* The state of one handle restores into the other (same kind, count, capacity). */
    CHECK_STATUS(lhmm_closure_restore(arena_handle, saved, size), LHMM_STATUS_OK);
    CHECK_STATUS(lhmm_closure_advance(arena_handle, 0, N, g, LHMM_GRADIENT_ROW_MAJOR, 0.5, s2),
                 LHMM_STATUS_OK);
    CHECK(memcmp(s1, s2, sizeof s1) == 0);
    saved[size / 2] ^= 1;
    CHECK_STATUS(lhmm_closure_restore(heap, saved, size), LHMM_STATUS_INVALID_STATE);
    saved[size / 2] ^= 1;

    /* A gradient the box cannot impose (flow out of the x–y plane: L_xz): refused at
     * point 0 before anything moves, the point and the reason named. */
    int32_t failed = 7;
    size_t index = 9;
    CHECK_STATUS(lhmm_closure_failed_point(heap, &failed, &index), LHMM_STATUS_OK);
    CHECK(failed == 0 && index == 9);
    double bad[9 * N];
    memcpy(bad, g, sizeof bad);
    bad[2] = 0.3; /* L_xz */
    fill_sentinel(s, 6 * N);
    CHECK_STATUS(lhmm_closure_advance(heap, 0, N, bad, LHMM_GRADIENT_ROW_MAJOR, 0.5, s),
                 LHMM_STATUS_INVALID_ARGUMENT);
    CHECK(last_error_is("lhmm_closure_advance: point 0: invalid parameter `",
                        box == LHMM_MICRO_BOX_FLOW ? "x–y plane" : "unbuffered"));
    CHECK_STATUS(lhmm_closure_failed_point(heap, &failed, &index), LHMM_STATUS_OK);
    CHECK(failed == 1 && index == 0);
    CHECK(all_sentinel(s, 6 * N));
    bad[2] = NAN;
    CHECK_STATUS(lhmm_closure_advance(heap, 0, N, bad, LHMM_GRADIENT_ROW_MAJOR, 0.5, s),
                 LHMM_STATUS_NON_FINITE);
    CHECK(all_sentinel(s, 6 * N));
    /* The refusal left the boxes as they were: the saved state is still theirs. */
    size_t size_now = 0;
    CHECK_STATUS(lhmm_closure_restore(heap, saved, size), LHMM_STATUS_OK);
    unsigned char *now = malloc(size);
    CHECK_STATUS(lhmm_closure_save(heap, now, size, &size_now), LHMM_STATUS_OK);
    CHECK(size_now == size && memcmp(now, saved, size) == 0);
    free(now);

    lhmm_closure_destroy(arena_handle);
    lhmm_closure_destroy(heap);
    free(mem);
    *state = saved;
    *state_size = size;
}

/* Rigid rotation of rate 1 in a 10 × 10 × 3 box: the ABC box tears a bond
 * (BOND_OVERSTRETCHED at point 0, named with its beads), the flow-following box runs on. */
static void rotation_tears_the_abc_box_only(void) {
    double g[9] = {0}, s[6];
    g[1] = -1.0, g[3] = 1.0; /* L = [[0, -1], [1, 0]]: v = (-y, x) */
    for (int kind = 0; kind < 2; kind++) {
        lhmm_micro_box_kind box = kind == 0 ? LHMM_MICRO_BOX_ABC : LHMM_MICRO_BOX_FLOW;
        lhmm_closure_params p = micro(box);
        p.micro_dpd.melt.lengths[0] = p.micro_dpd.melt.lengths[1] = 10.0;
        p.micro_dpd.melt.equilibration_steps = 200;
        lhmm_closure *c = NULL;
        CHECK_STATUS(lhmm_closure_create(&p, 1, 11, &c), LHMM_STATUS_OK);
        lhmm_status st = LHMM_STATUS_OK;
        int calls = 0;
        while (calls < 6 && st == LHMM_STATUS_OK) { /* up to 3 time units */
            st = lhmm_closure_advance(c, 0, 1, g, LHMM_GRADIENT_ROW_MAJOR, 0.5, s);
            calls++;
        }
        int32_t failed = 7;
        size_t index = 9;
        CHECK_STATUS(lhmm_closure_failed_point(c, &failed, &index), LHMM_STATUS_OK);
        printf("rotation, rate 1, %s box: %s after %.1f time units\n",
               box == LHMM_MICRO_BOX_FLOW ? "flow-following" : "ABC", lhmm_status_str(st),
               0.5 * calls);
        if (box == LHMM_MICRO_BOX_ABC) {
            CHECK(st == LHMM_STATUS_BOND_OVERSTRETCHED);
            CHECK(last_error_is("lhmm_closure_advance: point 0: FENE bond ", "overstretched"));
            char m[320];
            size_t size = 0;
            CHECK_STATUS(lhmm_last_error_message(m, sizeof m, &size), LHMM_STATUS_OK);
            printf("  %s\n", m);
            CHECK(failed == 1 && index == 0);
        } else {
            CHECK(st == LHMM_STATUS_OK);
            CHECK(isfinite(s[0]) && isfinite(s[1]) && isfinite(s[3]));
            CHECK(failed == 0 && index == 9);
        }
        lhmm_closure_destroy(c);
    }
}

int main(void) {
    lhmm_micro_dpd_params d;
    CHECK_STATUS(lhmm_micro_dpd_params_default(&d), LHMM_STATUS_OK);
    CHECK(d.melt.density == 3.0 && d.melt.chain_length == 8 && d.melt.lengths[0] == 8.0);
    CHECK(d.micro_box == LHMM_MICRO_BOX_FLOW && d.flow_box.min_width == 3.5);
    CHECK(d.flow_box.sample_stride == 1 && d.flow_box.random_virial != 0);
    CHECK(d.abc.buffered[0] && d.abc.buffered[1] && !d.abc.buffered[2]);
    CHECK(d.epsilon == 1.0 && d.lambda_micro == 1.0 && d.lambda_macro == 1.0);
    CHECK_STATUS(lhmm_micro_dpd_params_default(NULL), LHMM_STATUS_NULL_ARGUMENT);

    unsigned char *flow_state = NULL, *abc_state = NULL;
    size_t flow_size = 0, abc_size = 0;
    shear_both_memories(LHMM_MICRO_BOX_FLOW, &flow_state, &flow_size);
    shear_both_memories(LHMM_MICRO_BOX_ABC, &abc_state, &abc_size);

    /* The saved state carries the micro box: one kind's state is refused by the other's
     * handle (same closure kind, count and capacity), which stays as it was. */
    const lhmm_closure_params pa = micro(LHMM_MICRO_BOX_ABC);
    lhmm_closure *abc = NULL;
    CHECK_STATUS(lhmm_closure_create(&pa, N, 5, &abc), LHMM_STATUS_OK);
    CHECK_STATUS(lhmm_closure_restore(abc, abc_state, abc_size), LHMM_STATUS_OK);
    CHECK_STATUS(lhmm_closure_restore(abc, flow_state, flow_size), LHMM_STATUS_INVALID_STATE);
    CHECK(last_error_is("lhmm_closure_restore: invalid saved state: ", "micro box kind"));
    unsigned char *after = malloc(abc_size);
    size_t after_size = 0;
    CHECK_STATUS(lhmm_closure_save(abc, after, abc_size, &after_size), LHMM_STATUS_OK);
    CHECK(after_size == abc_size && memcmp(after, abc_state, abc_size) == 0);
    free(after);
    lhmm_closure_destroy(abc);
    free(flow_state);
    free(abc_state);

    rotation_tears_the_abc_box_only();

    /* Bad parameters, caught before any memory is touched. */
    const lhmm_closure_params pf = micro(LHMM_MICRO_BOX_FLOW);
    lhmm_closure *c = NULL;
    lhmm_closure_params q = pa;
    size_t bytes = 0, align = 0;
    /* 5 × 7 leaves no ABC core (L < 2(δ + margin) + r_c = 6) but is a valid flow box
     * (edges ≥ min_width = 3.5, area 35 ≥ 2 · 3.5²). */
    q.micro_dpd.melt.lengths[0] = 5.0;
    CHECK_STATUS(lhmm_closure_bytes(&q, N, &bytes, &align), LHMM_STATUS_INVALID_ARGUMENT);
    q.micro_dpd.micro_box = LHMM_MICRO_BOX_FLOW;
    CHECK_STATUS(lhmm_closure_bytes(&q, N, &bytes, &align), LHMM_STATUS_OK);
    q = pf, q.micro_dpd.melt.lengths[0] = 3.0; /* an edge below min_width */
    CHECK_STATUS(lhmm_closure_create(&q, N, 1, &c), LHMM_STATUS_INVALID_ARGUMENT);
    CHECK(last_error_is("lhmm_closure_create: params->micro_dpd: invalid parameter `box length`",
                        "min_width"));
    q = pf, q.micro_dpd.flow_box.min_width = 2.9; /* ≤ 3 r_c */
    CHECK_STATUS(lhmm_closure_create(&q, N, 1, &c), LHMM_STATUS_INVALID_ARGUMENT);
    CHECK(last_error_is("lhmm_closure_create: params->micro_dpd: invalid parameter `min_width`",
                        "3 r_c"));
    q = pf, q.micro_dpd.flow_box.min_width = NAN;
    CHECK_STATUS(lhmm_closure_create(&q, N, 1, &c), LHMM_STATUS_NON_FINITE);
    q = pf, q.micro_dpd.flow_box.sample_stride = 0; /* a sample every step is 1 */
    CHECK_STATUS(lhmm_closure_create(&q, N, 1, &c), LHMM_STATUS_INVALID_ARGUMENT);
    CHECK(last_error_is("lhmm_closure_create: params->micro_dpd: invalid parameter `sample_stride`",
                        "at least 1"));
    q = pf, q.micro_dpd.micro_box = 0;
    CHECK_STATUS(lhmm_closure_create(&q, N, 1, &c), LHMM_STATUS_INVALID_ARGUMENT);
    CHECK(last_error_is("lhmm_closure_create: argument `params->micro_dpd.micro_box`: ",
                        "LHMM_MICRO_BOX_FLOW"));
    q.micro_dpd.micro_box = 3;
    CHECK_STATUS(lhmm_closure_create(&q, N, 1, &c), LHMM_STATUS_INVALID_ARGUMENT);
    /* The ABC parameters are read for the ABC box only. */
    q = pa, q.micro_dpd.abc.buffer = 0.5; /* < r_c */
    CHECK_STATUS(lhmm_closure_create(&q, N, 1, &c), LHMM_STATUS_INVALID_ARGUMENT);
    q.micro_dpd.micro_box = LHMM_MICRO_BOX_FLOW;
    CHECK_STATUS(lhmm_closure_bytes(&q, N, &bytes, &align), LHMM_STATUS_OK);
    q = pa, q.micro_dpd.abc.friction = -1.0;
    CHECK_STATUS(lhmm_closure_create(&q, N, 1, &c), LHMM_STATUS_INVALID_ARGUMENT);
    q = pf, q.micro_dpd.epsilon = 0.0;
    CHECK_STATUS(lhmm_closure_create(&q, N, 1, &c), LHMM_STATUS_INVALID_ARGUMENT);
    q = pf, q.micro_dpd.lambda_micro = NAN;
    CHECK_STATUS(lhmm_closure_create(&q, N, 1, &c), LHMM_STATUS_NON_FINITE);
    q = pf, q.micro_dpd.melt.gamma = -4.5;
    CHECK_STATUS(lhmm_closure_create(&q, N, 1, &c), LHMM_STATUS_INVALID_ARGUMENT);
    CHECK(last_error_is("lhmm_closure_create: params->micro_dpd.melt: invalid parameter `gamma`",
                        "> 0"));
    CHECK_STATUS(lhmm_closure_create(&pf, SIZE_MAX / 2, 1, &c), LHMM_STATUS_CAPACITY);
    CHECK(c == NULL);
    return finish("test_closure_micro_dpd");
}
