/* lhmm_closure_create_at (and lhmm_closure_init_at, the same in caller memory): a host
 * that splits its cells over processes creates, on each, a handle for its own range of
 * cells. Reference: a run is a pure function of its inputs
 * and the per-point seeds split_seed(seed, point) (docs/design.md §3, §6), so handles of
 * points 0..2 and 2..4 give bitwise the stresses and the saved point states of one
 * handle of points 0..4 under the same gradients — independent boxes, not copies. */
#include <stdlib.h>

#include "check.h"

enum { N = 4, HALF = 2 };

static lhmm_closure_params micro(void) {
    lhmm_closure_params p;
    memset(&p, 0, sizeof p);
    p.kind = LHMM_CLOSURE_MICRO_DPD;
    CHECK_STATUS(lhmm_micro_dpd_params_default(&p.micro_dpd), LHMM_STATUS_OK);
    /* Smaller and shorter than the defaults, to keep the test (and valgrind) quick. */
    p.micro_dpd.melt.lengths[0] = p.micro_dpd.melt.lengths[1] = 7.0;
    p.micro_dpd.melt.equilibration_steps = 50;
    return p;
}

int main(void) {
    const lhmm_closure_params p = micro();
    lhmm_closure *all = NULL, *lo = NULL, *hi = NULL, *hi_mem = NULL;
    CHECK_STATUS(lhmm_closure_create(&p, N, 11, &all), LHMM_STATUS_OK);
    CHECK_STATUS(lhmm_closure_create_at(&p, 0, HALF, 11, &lo), LHMM_STATUS_OK);
    CHECK_STATUS(lhmm_closure_create_at(&p, HALF, N - HALF, 11, &hi), LHMM_STATUS_OK);
    /* The upper half once more, in caller memory (lhmm_closure_init_at). */
    size_t bytes = 0, align = 0;
    CHECK_STATUS(lhmm_closure_bytes(&p, N - HALF, &bytes, &align), LHMM_STATUS_OK);
    void *mem = aligned_alloc(align, (bytes + align - 1) / align * align);
    CHECK(mem != NULL);
    CHECK_STATUS(lhmm_closure_init_at(mem, bytes - 1, &p, HALF, N - HALF, 11, &hi_mem),
                 LHMM_STATUS_BUFFER_TOO_SMALL);
    CHECK(hi_mem == NULL);
    CHECK_STATUS(lhmm_closure_init_at(mem, bytes, &p, SIZE_MAX, 2, 11, &hi_mem),
                 LHMM_STATUS_CAPACITY);
    CHECK(hi_mem == NULL);
    CHECK_STATUS(lhmm_closure_init_at(mem, bytes, &p, HALF, N - HALF, 11, &hi_mem),
                 LHMM_STATUS_OK);
    CHECK((void *)hi_mem == mem);
    double g[9 * N], s[6 * N], s_split[6 * N], s_mem[6 * N];
    memset(g, 0, sizeof g);
    for (int k = 0; k < N; k++) g[9 * k + 1] = 0.1 * (k + 1); /* point k: L_xy = 0.1 (k+1) */
    for (int call = 0; call < 3; call++) {
        CHECK_STATUS(lhmm_closure_advance(all, 0, N, g, LHMM_GRADIENT_ROW_MAJOR, 0.2, s),
                     LHMM_STATUS_OK);
        CHECK_STATUS(
            lhmm_closure_advance(lo, 0, HALF, g, LHMM_GRADIENT_ROW_MAJOR, 0.2, s_split),
            LHMM_STATUS_OK);
        CHECK_STATUS(lhmm_closure_advance(hi, 0, N - HALF, g + 9 * HALF,
                                          LHMM_GRADIENT_ROW_MAJOR, 0.2, s_split + 6 * HALF),
                     LHMM_STATUS_OK);
        CHECK(memcmp(s, s_split, sizeof s) == 0);
        CHECK_STATUS(lhmm_closure_advance(hi_mem, 0, N - HALF, g + 9 * HALF,
                                          LHMM_GRADIENT_ROW_MAJOR, 0.2, s_mem + 6 * HALF),
                     LHMM_STATUS_OK);
        CHECK(memcmp(s + 6 * HALF, s_mem + 6 * HALF, 6 * (N - HALF) * sizeof(double)) == 0);
    }
    /* Independent boxes: points 0 and 2 differ at the same gradient... */
    memset(g, 0, sizeof g);
    CHECK_STATUS(lhmm_closure_advance(all, 0, N, g, LHMM_GRADIENT_ROW_MAJOR, 0.2, s),
                 LHMM_STATUS_OK);
    CHECK(memcmp(s, s + 6 * HALF, 6 * sizeof(double)) != 0);
    /* ... and the halves' saved states are those of the whole, point by point: the last
     * point's state closes both the whole's and the upper half's saved batch. */
    size_t size_all = 0, size_hi = 0;
    CHECK_STATUS(lhmm_closure_save(all, NULL, 0, &size_all), LHMM_STATUS_OK);
    CHECK_STATUS(lhmm_closure_save(hi, NULL, 0, &size_hi), LHMM_STATUS_OK);
    CHECK_STATUS(lhmm_closure_advance(hi, 0, N - HALF, g + 9 * HALF, LHMM_GRADIENT_ROW_MAJOR,
                                      0.2, s_split + 6 * HALF),
                 LHMM_STATUS_OK);
    CHECK(memcmp(s + 6 * HALF, s_split + 6 * HALF, 6 * (N - HALF) * sizeof(double)) == 0);
    unsigned char *a = malloc(size_all), *h = malloc(size_hi);
    CHECK_STATUS(lhmm_closure_save(all, a, size_all, &size_all), LHMM_STATUS_OK);
    CHECK_STATUS(lhmm_closure_save(hi, h, size_hi, &size_hi), LHMM_STATUS_OK);
    const size_t header = 48, one = (size_hi - header) / (N - HALF);
    CHECK(memcmp(a + size_all - one, h + size_hi - one, one) == 0);
    free(a);
    free(h);
    /* first + n past SIZE_MAX: refused, nothing written. */
    lhmm_closure *c = NULL;
    CHECK_STATUS(lhmm_closure_create_at(&p, SIZE_MAX, 2, 11, &c), LHMM_STATUS_CAPACITY);
    CHECK(c == NULL);
    CHECK_STATUS(lhmm_closure_create_at(NULL, 0, 2, 11, &c), LHMM_STATUS_NULL_ARGUMENT);
    lhmm_closure_destroy(all);
    lhmm_closure_destroy(lo);
    lhmm_closure_destroy(hi);
    lhmm_closure_destroy(hi_mem);
    free(mem);
    return finish("test_closure_create_at");
}
