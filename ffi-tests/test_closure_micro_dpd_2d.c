/* The micro-DPD closure (LHMM_CLOSURE_MICRO_DPD) on the paper's 2D micro melt
 * (docs/design.md §9: dimension 2, density 4, a = 25, γ = 4.5, Δt = 0.005, FENE K = 50,
 * R₀ = 1.5, chains of 8 beads) in the flow-following box: a batch created, sheared, saved
 * and restored.
 * References: a 2D box's stress lies in the x–y plane (z = v_z = 0 for every bead,
 * docs/design.md §3), so σ_xz = σ_yz = σ_zz = 0 exactly, and the returned stress is the
 * in-plane deviator σ − ½(σ_xx + σ_yy) I₂ (σ_xx + σ_yy = 0); a sheared melt has σ_xy > 0
 * (positive viscosity, docs/design.md §3); OpenFOAM's layout is the transpose of the
 * row-major one, so the transposed gradient in it gives bitwise the same run; a run is a
 * pure function of its inputs and seed (counter-based noise), so a restored state
 * continues bitwise. The ABC box is 3D only: a 2D melt in it is an invalid argument
 * naming `micro_box`. */
#include <stdlib.h>

#include "check.h"

enum { N = 2 };

static lhmm_closure_params micro_2d(void) {
    lhmm_closure_params p;
    memset(&p, 0, sizeof p);
    p.kind = LHMM_CLOSURE_MICRO_DPD;
    CHECK_STATUS(lhmm_micro_dpd_params_default(&p.micro_dpd), LHMM_STATUS_OK);
    lhmm_dpd_params *m = &p.micro_dpd.melt;
    m->dimension = 2;
    m->density = 4.0, m->a = 25.0, m->gamma = 4.5, m->dt = 0.005;
    m->fene_k = 50.0, m->fene_r0 = 1.5;
    m->lengths[0] = m->lengths[1] = 8.0; /* ≥ 2 R_ee of the N = 8 chains */
    m->chain_length = 8;
    /* Shorter than a real equilibration, to keep the test (and valgrind) quick. */
    m->equilibration_steps = 100;
    return p;
}

/* n points of simple shear at `rate`, row-major (L_xy) or OpenFOAM (its transpose). */
static void shear(double *g, double rate, lhmm_gradient_layout layout) {
    memset(g, 0, 9 * N * sizeof *g);
    for (int k = 0; k < N; k++) g[9 * k + (layout == LHMM_GRADIENT_ROW_MAJOR ? 1 : 3)] = rate;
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

int main(void) {
    const lhmm_closure_params p = micro_2d();
    lhmm_closure *c = NULL, *t = NULL;
    CHECK_STATUS(lhmm_closure_create(&p, N, 3, &c), LHMM_STATUS_OK);
    CHECK_STATUS(lhmm_closure_create(&p, N, 3, &t), LHMM_STATUS_OK);

    double g[9 * N], gt[9 * N], s[6 * N], st[6 * N];
    shear(g, 0.3, LHMM_GRADIENT_ROW_MAJOR);
    shear(gt, 0.3, LHMM_GRADIENT_OPENFOAM);
    double sxy = 0.0;
    for (int call = 0; call < 4; call++) {
        /* dt = 0.25 in box units (identity mapping): 50 DPD steps per call. */
        CHECK_STATUS(lhmm_closure_advance(c, 0, N, g, LHMM_GRADIENT_ROW_MAJOR, 0.25, s),
                     LHMM_STATUS_OK);
        CHECK_STATUS(lhmm_closure_advance(t, 0, N, gt, LHMM_GRADIENT_OPENFOAM, 0.25, st),
                     LHMM_STATUS_OK);
        CHECK(memcmp(s, st, sizeof s) == 0);
        for (int k = 0; k < N; k++) {
            const double *sk = s + 6 * k; /* XX XY XZ YY YZ ZZ */
            double scale = fabs(sk[0]) + fabs(sk[1]) + fabs(sk[3]);
            CHECK(isfinite(scale) && scale > 0.0);
            CHECK(sk[2] == 0.0 && sk[4] == 0.0 && sk[5] == 0.0); /* out of the plane */
            CHECK(fabs(sk[0] + sk[3]) <= 1e-12 * scale);       /* in-plane deviator */
            if (call > 0) sxy += sk[1];
        }
    }
    CHECK(memcmp(s, s + 6, 6 * sizeof(double)) != 0); /* independent boxes per point */
    printf("micro-DPD, 2D N = 8 melt, flow-following box: mean sigma_xy at rate 0.3 = %.3f\n",
           sxy / (3 * N));
    CHECK(sxy > 0.0);

    /* Save, go on, restore, go on: bitwise; the state restores into the other handle. */
    size_t size = 0;
    CHECK_STATUS(lhmm_closure_save(c, NULL, 0, &size), LHMM_STATUS_OK);
    unsigned char *saved = malloc(size);
    CHECK_STATUS(lhmm_closure_save(c, saved, size, &size), LHMM_STATUS_OK);
    double s1[6 * N], s2[6 * N];
    CHECK_STATUS(lhmm_closure_advance(c, 0, N, g, LHMM_GRADIENT_ROW_MAJOR, 0.25, s1),
                 LHMM_STATUS_OK);
    CHECK_STATUS(lhmm_closure_restore(c, saved, size), LHMM_STATUS_OK);
    CHECK_STATUS(lhmm_closure_advance(c, 0, N, g, LHMM_GRADIENT_ROW_MAJOR, 0.25, s2),
                 LHMM_STATUS_OK);
    CHECK(memcmp(s1, s2, sizeof s1) == 0);
    CHECK_STATUS(lhmm_closure_restore(t, saved, size), LHMM_STATUS_OK);
    CHECK_STATUS(lhmm_closure_advance(t, 0, N, g, LHMM_GRADIENT_ROW_MAJOR, 0.25, s2),
                 LHMM_STATUS_OK);
    CHECK(memcmp(s1, s2, sizeof s1) == 0);

    /* A gradient out of the x–y plane (L_xz) is refused at point 0, outputs untouched. */
    double bad[9 * N];
    memcpy(bad, g, sizeof bad);
    bad[2] = 0.3;
    fill_sentinel(s, 6 * N);
    CHECK_STATUS(lhmm_closure_advance(c, 0, N, bad, LHMM_GRADIENT_ROW_MAJOR, 0.25, s),
                 LHMM_STATUS_INVALID_ARGUMENT);
    CHECK(last_error_is("lhmm_closure_advance: point 0: invalid parameter `", "x–y plane"));
    CHECK(all_sentinel(s, 6 * N));

    /* A 3D batch refuses the 2D state and keeps its own. */
    lhmm_closure_params p3;
    memset(&p3, 0, sizeof p3);
    p3.kind = LHMM_CLOSURE_MICRO_DPD;
    CHECK_STATUS(lhmm_micro_dpd_params_default(&p3.micro_dpd), LHMM_STATUS_OK);
    p3.micro_dpd.melt.lengths[0] = p3.micro_dpd.melt.lengths[1] = 5.0;
    p3.micro_dpd.melt.equilibration_steps = 0;
    lhmm_closure *c3 = NULL;
    CHECK_STATUS(lhmm_closure_create(&p3, N, 3, &c3), LHMM_STATUS_OK);
    CHECK_STATUS(lhmm_closure_restore(c3, saved, size), LHMM_STATUS_INVALID_STATE);
    lhmm_closure_destroy(c3);
    free(saved);
    lhmm_closure_destroy(t);
    lhmm_closure_destroy(c);

    /* The ABC box is 3D only; a 2D box below the flow box's min_width is refused. */
    lhmm_closure_params q = p;
    size_t bytes = 0, align = 0;
    q.micro_dpd.micro_box = LHMM_MICRO_BOX_ABC;
    CHECK_STATUS(lhmm_closure_bytes(&q, N, &bytes, &align), LHMM_STATUS_INVALID_ARGUMENT);
    CHECK(last_error_is("lhmm_closure_bytes: argument `params->micro_dpd.micro_box`: ",
                        "3D melt"));
    q = p, q.micro_dpd.melt.lengths[0] = 3.0;
    CHECK_STATUS(lhmm_closure_create(&q, N, 1, &c), LHMM_STATUS_INVALID_ARGUMENT);
    CHECK(last_error_is("lhmm_closure_create: params->micro_dpd: invalid parameter `box length`",
                        "min_width"));
    q = p, q.micro_dpd.melt.dimension = 1;
    CHECK_STATUS(lhmm_closure_create(&q, N, 1, &c), LHMM_STATUS_INVALID_ARGUMENT);
    CHECK(last_error_is("lhmm_closure_create: params->micro_dpd.melt: ", "dimension"));
    return finish("test_closure_micro_dpd_2d");
}
