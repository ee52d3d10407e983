/* The DPD box from C: lhmm_dpd_params_default, lhmm_dpd_box_bytes/_init/_create/_destroy,
 * _step, _stress, _temperature, _info, _save, _restore.
 * References: the standard DPD fluid (ρ = 3, a = 25, γ = 4.5, k_BT = 1) has pressure
 * p = 23.64 (Allen–Tildesley measurements quoted in docs/design.md §3; Δt = 0.01 within 1 %);
 * the thermostat holds k_BT = 1 (equipartition); in simple shear η = σ_xy/γ̇ > 0, near the
 * Groot–Warren estimate 0.957 (the precise viscosity is validated by the Rust DPD tests). */
#include <stdlib.h>

#include "check.h"

static double pressure(const double s[6]) { return -(s[0] + s[3] + s[5]) / 3.0; }

static void test_standard_fluid(void) {
    lhmm_dpd_params p;
    CHECK_STATUS(lhmm_dpd_params_default(&p), LHMM_STATUS_OK);
    CHECK(p.density == 3.0 && p.a == 25.0 && p.gamma == 4.5 && p.kbt == 1.0 && p.dt == 0.01);
    p.chain_length = 1;          /* a simple DPD fluid */
    p.equilibration_steps = 300; /* from random positions: k_BT relaxes within ~300 steps */
    lhmm_dpd_box *b = NULL;
    CHECK_STATUS(lhmm_dpd_box_create(&p, 7, &b), LHMM_STATUS_OK);
    size_t beads = 0, chains = 0;
    uint64_t steps = 99;
    double time = -1.0;
    CHECK_STATUS(lhmm_dpd_box_info(b, &beads, &chains, &steps, &time), LHMM_STATUS_OK);
    /* ⌊3 · 6³⌋ single beads (no chains); the equilibration steps are counted. */
    CHECK(beads == 648 && chains == 0 && steps == 300);
    CHECK_CLOSE(time, 3.0, 1e-12);
    CHECK_STATUS(lhmm_dpd_box_info(b, NULL, NULL, NULL, NULL), LHMM_STATUS_OK);
    double kbt = 0.0;
    CHECK_STATUS(lhmm_dpd_box_temperature(b, &kbt), LHMM_STATUS_OK);
    /* Instantaneous k_BT: relative fluctuation √(2/(3N)) ≈ 3 %; 5 standard deviations. */
    CHECK(fabs(kbt - 1.0) < 0.16);

    const double zero[9] = {0};
    double s[6], p_sum = 0.0, t_sum = 0.0;
    const int samples = 300;
    for (int k = 0; k < samples; k++) {
        CHECK_STATUS(lhmm_dpd_box_step(b, zero, LHMM_GRADIENT_ROW_MAJOR, 1), LHMM_STATUS_OK);
        CHECK_STATUS(lhmm_dpd_box_stress(b, s), LHMM_STATUS_OK);
        CHECK_STATUS(lhmm_dpd_box_temperature(b, &kbt), LHMM_STATUS_OK);
        p_sum += pressure(s);
        t_sum += kbt;
    }
    printf("standard fluid: p = %.3f (ref 23.64), k_BT = %.4f\n", p_sum / samples,
           t_sum / samples);
    CHECK(fabs(p_sum / samples / 23.64 - 1.0) < 0.03);
    CHECK(fabs(t_sum / samples - 1.0) < 0.03);
    CHECK_STATUS(lhmm_dpd_box_info(b, NULL, NULL, &steps, &time), LHMM_STATUS_OK);
    CHECK(steps == 600);
    CHECK_CLOSE(time, 6.0, 1e-12);

    /* Simple shear under Lees–Edwards: σ_xy/γ̇ > 0. Given in OpenFOAM's layout
     * (∂_y u_x at index 3) it is the same flow. */
    double shear[9] = {0};
    shear[3] = 1.0;
    CHECK_STATUS(lhmm_dpd_box_step(b, shear, LHMM_GRADIENT_OPENFOAM, 100), LHMM_STATUS_OK);
    double sxy = 0.0;
    for (int k = 0; k < 200; k++) {
        CHECK_STATUS(lhmm_dpd_box_step(b, shear, LHMM_GRADIENT_OPENFOAM, 1), LHMM_STATUS_OK);
        CHECK_STATUS(lhmm_dpd_box_stress(b, s), LHMM_STATUS_OK);
        sxy += s[1];
    }
    printf("standard fluid, shear rate 1: eta = sigma_xy / rate = %.3f (Groot-Warren 0.957)\n",
           sxy / 200);
    CHECK(sxy / 200 > 0.4 && sxy / 200 < 1.6);
    /* (No k_BT check here: right after the switch to shear the linear profile is still
     * developing, over the momentum-diffusion time L_y²/(π²ν) ≈ 12, so velocities relative
     * to the ideal streaming profile are not yet thermal.) */
    CHECK_STATUS(lhmm_dpd_box_temperature(b, &kbt), LHMM_STATUS_OK);
    CHECK(kbt > 0.5 && isfinite(kbt));
    lhmm_dpd_box_destroy(b);
}

/* Chains of 8 beads in caller memory: deterministic (bitwise equal to a library-allocated
 * box of the same seed), and bad input leaves everything untouched. */
static void test_caller_memory_and_bad_input(void) {
    lhmm_dpd_params p;
    CHECK_STATUS(lhmm_dpd_params_default(&p), LHMM_STATUS_OK);
    p.lengths[0] = p.lengths[1] = p.lengths[2] = 4.0;
    size_t bytes = 0, align = 0;
    CHECK_STATUS(lhmm_dpd_box_bytes(&p, &bytes, &align), LHMM_STATUS_OK);
    CHECK(bytes > 120 * 192 && align >= 8 && (align & (align - 1)) == 0);
    unsigned char *mem = aligned_alloc(align, (bytes + align - 1) / align * align);
    lhmm_dpd_box *b = NULL, *h = NULL;
    lhmm_dpd_box *const sentinel = (lhmm_dpd_box *)(uintptr_t)0x4321;
    lhmm_dpd_box *o = sentinel;
    CHECK_STATUS(lhmm_dpd_box_init(mem + 1, bytes, &p, 3, &o), LHMM_STATUS_INVALID_ARGUMENT);
    CHECK_STATUS(lhmm_dpd_box_init(mem, bytes - 1, &p, 3, &o), LHMM_STATUS_BUFFER_TOO_SMALL);
    CHECK_STATUS(lhmm_dpd_box_init(NULL, bytes, &p, 3, &o), LHMM_STATUS_NULL_ARGUMENT);
    CHECK_STATUS(lhmm_dpd_box_init(mem, bytes, NULL, 3, &o), LHMM_STATUS_NULL_ARGUMENT);
    CHECK_STATUS(lhmm_dpd_box_init(mem, bytes, &p, 3, NULL), LHMM_STATUS_NULL_ARGUMENT);
    CHECK(o == sentinel);
    CHECK_STATUS(lhmm_dpd_box_init(mem, bytes, &p, 3, &b), LHMM_STATUS_OK);
    CHECK((void *)b == (void *)mem);
    CHECK_STATUS(lhmm_dpd_box_create(&p, 3, &h), LHMM_STATUS_OK);
    size_t beads = 0, chains = 0;
    CHECK_STATUS(lhmm_dpd_box_info(b, &beads, &chains, NULL, NULL), LHMM_STATUS_OK);
    CHECK(beads == 192 && chains == 24); /* ⌊3 · 64 / 8⌋ · 8 */
    double shear[9] = {0}, s1[6], s2[6];
    shear[1] = 0.3;
    CHECK_STATUS(lhmm_dpd_box_step(b, shear, LHMM_GRADIENT_ROW_MAJOR, 50), LHMM_STATUS_OK);
    CHECK_STATUS(lhmm_dpd_box_step(h, shear, LHMM_GRADIENT_ROW_MAJOR, 50), LHMM_STATUS_OK);
    CHECK_STATUS(lhmm_dpd_box_stress(b, s1), LHMM_STATUS_OK);
    CHECK_STATUS(lhmm_dpd_box_stress(h, s2), LHMM_STATUS_OK);
    CHECK(memcmp(s1, s2, sizeof s1) == 0);

    /* Save, go on, restore, go on again: bitwise the same (the DPD noise is keyed on the
     * step, so the continuation is reproducible). */
    size_t size = 0, reported = 0;
    CHECK_STATUS(lhmm_dpd_box_save(b, NULL, 0, &size), LHMM_STATUS_OK);
    CHECK(size > 192 * 13 * 8);
    unsigned char *state = malloc(size + 8);
    fill_bytes(state, size + 8, 0xEE);
    CHECK_STATUS(lhmm_dpd_box_save(b, state, size - 1, &reported), LHMM_STATUS_BUFFER_TOO_SMALL);
    CHECK(reported == size && all_bytes(state, size + 8, 0xEE));
    CHECK_STATUS(lhmm_dpd_box_save(NULL, state, size, &reported), LHMM_STATUS_NULL_ARGUMENT);
    CHECK_STATUS(lhmm_dpd_box_save(b, state, size, NULL), LHMM_STATUS_NULL_ARGUMENT);
    CHECK(all_bytes(state, size + 8, 0xEE));
    CHECK_STATUS(lhmm_dpd_box_save(b, state, size + 8, &reported), LHMM_STATUS_OK);
    CHECK(reported == size && all_bytes(state + size, 8, 0xEE));
    double sa[6], sb[6];
    CHECK_STATUS(lhmm_dpd_box_step(b, shear, LHMM_GRADIENT_ROW_MAJOR, 30), LHMM_STATUS_OK);
    CHECK_STATUS(lhmm_dpd_box_stress(b, sa), LHMM_STATUS_OK);
    CHECK_STATUS(lhmm_dpd_box_restore(b, state, size), LHMM_STATUS_OK);
    CHECK_STATUS(lhmm_dpd_box_step(b, shear, LHMM_GRADIENT_ROW_MAJOR, 30), LHMM_STATUS_OK);
    CHECK_STATUS(lhmm_dpd_box_stress(b, sb), LHMM_STATUS_OK);
    CHECK(memcmp(sa, sb, sizeof sa) == 0);
    CHECK_STATUS(lhmm_dpd_box_restore(b, state, size), LHMM_STATUS_OK);
    /* Rejected states leave the box untouched. */
    CHECK_STATUS(lhmm_dpd_box_restore(b, state, size / 2), LHMM_STATUS_INVALID_STATE);
    CHECK_STATUS(lhmm_dpd_box_restore(b, state, 0), LHMM_STATUS_INVALID_STATE);
    CHECK_STATUS(lhmm_dpd_box_restore(b, state, SIZE_MAX), LHMM_STATUS_CAPACITY);
    CHECK_STATUS(lhmm_dpd_box_restore(b, NULL, size), LHMM_STATUS_NULL_ARGUMENT);
    CHECK_STATUS(lhmm_dpd_box_restore(NULL, state, size), LHMM_STATUS_NULL_ARGUMENT);
    state[0] ^= 0xFF; /* not a DPD box state */
    CHECK_STATUS(lhmm_dpd_box_restore(b, state, size), LHMM_STATUS_INVALID_STATE);
    state[0] ^= 0xFF;
    CHECK_STATUS(lhmm_dpd_box_step(b, shear, LHMM_GRADIENT_ROW_MAJOR, 30), LHMM_STATUS_OK);
    CHECK_STATUS(lhmm_dpd_box_stress(b, sb), LHMM_STATUS_OK);
    CHECK(memcmp(sa, sb, sizeof sa) == 0);
    CHECK_STATUS(lhmm_dpd_box_restore(b, state, size), LHMM_STATUS_OK);
    /* The state of a box with more beads does not fit this one. */
    lhmm_dpd_params big;
    CHECK_STATUS(lhmm_dpd_params_default(&big), LHMM_STATUS_OK);
    lhmm_dpd_box *large = NULL;
    CHECK_STATUS(lhmm_dpd_box_create(&big, 1, &large), LHMM_STATUS_OK);
    size_t big_size = 0;
    CHECK_STATUS(lhmm_dpd_box_save(large, NULL, 0, &big_size), LHMM_STATUS_OK);
    unsigned char *big_state = malloc(big_size);
    CHECK_STATUS(lhmm_dpd_box_save(large, big_state, big_size, &big_size), LHMM_STATUS_OK);
    CHECK_STATUS(lhmm_dpd_box_restore(b, big_state, big_size), LHMM_STATUS_INVALID_STATE);
    free(big_state);
    free(state);
    lhmm_dpd_box_destroy(large);

    /* Bad step arguments: statuses, and the box does not move. */
    uint64_t steps = 0;
    double bad[9] = {0};
    bad[8] = NAN;
    CHECK_STATUS(lhmm_dpd_box_step(b, bad, LHMM_GRADIENT_ROW_MAJOR, 5), LHMM_STATUS_NON_FINITE);
    bad[8] = INFINITY;
    CHECK_STATUS(lhmm_dpd_box_step(b, bad, LHMM_GRADIENT_ROW_MAJOR, 5), LHMM_STATUS_NON_FINITE);
    double ext[9] = {0};
    ext[0] = 0.1, ext[4] = -0.1; /* planar extension: needs the ABC box */
    CHECK_STATUS(lhmm_dpd_box_step(b, ext, LHMM_GRADIENT_ROW_MAJOR, 5), LHMM_STATUS_UNSUPPORTED);
    CHECK_STATUS(lhmm_dpd_box_step(b, shear, 9, 5), LHMM_STATUS_INVALID_ARGUMENT);
    CHECK_STATUS(lhmm_dpd_box_step(b, NULL, LHMM_GRADIENT_ROW_MAJOR, 5),
                 LHMM_STATUS_NULL_ARGUMENT);
    CHECK_STATUS(lhmm_dpd_box_step(NULL, shear, LHMM_GRADIENT_ROW_MAJOR, 5),
                 LHMM_STATUS_NULL_ARGUMENT);
    CHECK_STATUS(lhmm_dpd_box_step(b, shear, LHMM_GRADIENT_ROW_MAJOR, 0), LHMM_STATUS_OK);
    CHECK_STATUS(lhmm_dpd_box_info(b, NULL, NULL, &steps, NULL), LHMM_STATUS_OK);
    CHECK(steps == 50);
    double s3[6];
    CHECK_STATUS(lhmm_dpd_box_stress(b, s3), LHMM_STATUS_OK);
    CHECK(memcmp(s1, s3, sizeof s1) == 0);
    double untouched[6];
    fill_sentinel(untouched, 6);
    double kbt = SENTINEL;
    CHECK_STATUS(lhmm_dpd_box_stress(NULL, untouched), LHMM_STATUS_NULL_ARGUMENT);
    CHECK_STATUS(lhmm_dpd_box_stress(b, NULL), LHMM_STATUS_NULL_ARGUMENT);
    CHECK_STATUS(lhmm_dpd_box_temperature(NULL, &kbt), LHMM_STATUS_NULL_ARGUMENT);
    CHECK_STATUS(lhmm_dpd_box_temperature(b, NULL), LHMM_STATUS_NULL_ARGUMENT);
    CHECK_STATUS(lhmm_dpd_box_info(NULL, &beads, NULL, NULL, NULL), LHMM_STATUS_NULL_ARGUMENT);
    CHECK(all_sentinel(untouched, 6) && kbt == SENTINEL);

    /* The caller-memory box ends without freeing; the dead handle is refused. */
    lhmm_dpd_box_destroy(b);
    CHECK_STATUS(lhmm_dpd_box_stress(b, untouched), LHMM_STATUS_INVALID_ARGUMENT);
    CHECK_STATUS(lhmm_dpd_box_step(b, shear, LHMM_GRADIENT_ROW_MAJOR, 1),
                 LHMM_STATUS_INVALID_ARGUMENT);
    CHECK(all_sentinel(untouched, 6));
    lhmm_dpd_box_destroy(b);
    lhmm_dpd_box_destroy(h);
    lhmm_dpd_box_destroy(NULL);
    free(mem);

    /* Bad parameters. */
    size_t by = 5, al = 5;
    o = sentinel;
    lhmm_dpd_params q = p;
    q.density = NAN;
    CHECK_STATUS(lhmm_dpd_box_bytes(&q, &by, &al), LHMM_STATUS_NON_FINITE);
    CHECK_STATUS(lhmm_dpd_box_create(&q, 1, &o), LHMM_STATUS_NON_FINITE);
    q = p, q.dt = 0.0;
    CHECK_STATUS(lhmm_dpd_box_create(&q, 1, &o), LHMM_STATUS_INVALID_ARGUMENT);
    q = p, q.lambda = 2.0;
    CHECK_STATUS(lhmm_dpd_box_create(&q, 1, &o), LHMM_STATUS_INVALID_ARGUMENT);
    q = p, q.lengths[2] = 2.0; /* below 3 r_c */
    CHECK_STATUS(lhmm_dpd_box_create(&q, 1, &o), LHMM_STATUS_INVALID_ARGUMENT);
    q = p, q.lengths[1] = -4.0;
    CHECK_STATUS(lhmm_dpd_box_bytes(&q, &by, &al), LHMM_STATUS_INVALID_ARGUMENT);
    q = p, q.chain_length = 0;
    CHECK_STATUS(lhmm_dpd_box_create(&q, 1, &o), LHMM_STATUS_INVALID_ARGUMENT);
    q = p, q.bond_length = 1.6; /* ≥ R₀ = 1.5 */
    CHECK_STATUS(lhmm_dpd_box_create(&q, 1, &o), LHMM_STATUS_BOND_OVERSTRETCHED);
    q = p, q.lengths[0] = q.lengths[1] = q.lengths[2] = 1e7; /* 3e21 beads */
    CHECK_STATUS(lhmm_dpd_box_bytes(&q, &by, &al), LHMM_STATUS_CAPACITY);
    CHECK_STATUS(lhmm_dpd_box_create(&q, 1, &o), LHMM_STATUS_CAPACITY);
    CHECK_STATUS(lhmm_dpd_box_bytes(NULL, &by, &al), LHMM_STATUS_NULL_ARGUMENT);
    CHECK_STATUS(lhmm_dpd_box_bytes(&p, NULL, &al), LHMM_STATUS_NULL_ARGUMENT);
    CHECK_STATUS(lhmm_dpd_box_bytes(&p, &by, NULL), LHMM_STATUS_NULL_ARGUMENT);
    CHECK_STATUS(lhmm_dpd_box_create(NULL, 1, &o), LHMM_STATUS_NULL_ARGUMENT);
    CHECK_STATUS(lhmm_dpd_box_create(&p, 1, NULL), LHMM_STATUS_NULL_ARGUMENT);
    CHECK_STATUS(lhmm_dpd_params_default(NULL), LHMM_STATUS_NULL_ARGUMENT);
    CHECK(by == 5 && al == 5 && o == sentinel);
}

/* A 2D box (dimension = 2): the paper's micro fluid (n = 4, a = 25, γ = 4.5, Δt = 0.005)
 * in a 12 × 12 square. References: LAMMPS's 2D pressure p = −(σ_xx + σ_yy)/2 = 52.79 and
 * k_BT = 1.00 for it (tests/dpd_2d_lammps.rs, benches/peers/dpd2d.sh); out-of-plane
 * stresses exactly zero; a 3D box refuses a 2D state; dimension 4 is invalid. */
static void test_2d_box(void) {
    lhmm_dpd_params p;
    CHECK_STATUS(lhmm_dpd_params_default(&p), LHMM_STATUS_OK);
    CHECK(p.dimension == 3);
    p.dimension = 2;
    p.density = 4.0, p.dt = 0.005, p.fene_k = 50.0;
    p.lengths[0] = p.lengths[1] = 12.0;
    p.lengths[2] = 0.5; /* unused in 2D */
    p.chain_length = 1;
    p.equilibration_steps = 1000;
    lhmm_dpd_box *b = NULL;
    CHECK_STATUS(lhmm_dpd_box_create(&p, 11, &b), LHMM_STATUS_OK);
    size_t beads = 0;
    CHECK_STATUS(lhmm_dpd_box_info(b, &beads, NULL, NULL, NULL), LHMM_STATUS_OK);
    CHECK(beads == 576); /* ⌊4 · 12²⌋ */
    const double zero[9] = {0};
    double s[6], p_sum = 0.0, t_sum = 0.0, kbt = 0.0;
    const int samples = 200;
    for (int k = 0; k < samples; k++) {
        CHECK_STATUS(lhmm_dpd_box_step(b, zero, LHMM_GRADIENT_ROW_MAJOR, 5), LHMM_STATUS_OK);
        CHECK_STATUS(lhmm_dpd_box_stress(b, s), LHMM_STATUS_OK);
        CHECK(s[2] == 0.0 && s[4] == 0.0 && s[5] == 0.0);
        CHECK_STATUS(lhmm_dpd_box_temperature(b, &kbt), LHMM_STATUS_OK);
        p_sum += -(s[0] + s[3]) / 2.0;
        t_sum += kbt;
    }
    printf("2D fluid: p = %.3f (LAMMPS 52.79), k_BT = %.4f\n", p_sum / samples, t_sum / samples);
    CHECK(fabs(p_sum / samples / 52.79 - 1.0) < 0.01);
    CHECK(fabs(t_sum / samples - 1.0) < 0.03);
    /* Shear in the plane runs; an out-of-plane gradient is not simple shear. */
    double shear[9] = {0};
    shear[1] = 0.5;
    CHECK_STATUS(lhmm_dpd_box_step(b, shear, LHMM_GRADIENT_ROW_MAJOR, 10), LHMM_STATUS_OK);

    /* A 2D state is refused by a 3D box (and the 3D box is left as it was). */
    size_t size = 0;
    CHECK_STATUS(lhmm_dpd_box_save(b, NULL, 0, &size), LHMM_STATUS_OK);
    void *state = malloc(size);
    CHECK(state != NULL);
    CHECK_STATUS(lhmm_dpd_box_save(b, state, size, &size), LHMM_STATUS_OK);
    lhmm_dpd_params q;
    CHECK_STATUS(lhmm_dpd_params_default(&q), LHMM_STATUS_OK);
    q.lengths[0] = q.lengths[1] = q.lengths[2] = 9.0; /* room for 576 beads */
    lhmm_dpd_box *b3 = NULL;
    CHECK_STATUS(lhmm_dpd_box_create(&q, 3, &b3), LHMM_STATUS_OK);
    CHECK_STATUS(lhmm_dpd_box_restore(b3, state, size), LHMM_STATUS_INVALID_STATE);
    CHECK_STATUS(lhmm_dpd_box_restore(b, state, size), LHMM_STATUS_OK);
    free(state);
    lhmm_dpd_box_destroy(b3);
    lhmm_dpd_box_destroy(b);

    lhmm_dpd_box *o = NULL;
    p.dimension = 4;
    CHECK_STATUS(lhmm_dpd_box_create(&p, 1, &o), LHMM_STATUS_INVALID_ARGUMENT);
    p.dimension = 2, p.lengths[1] = 2.0; /* below 3 r_c */
    CHECK_STATUS(lhmm_dpd_box_create(&p, 1, &o), LHMM_STATUS_INVALID_ARGUMENT);
    CHECK(o == NULL);
}

int main(void) {
    test_standard_fluid();
    test_2d_box();
    test_caller_memory_and_bad_input();
    return finish("test_dpd");
}
