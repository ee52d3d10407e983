/* lhmm_sph_velocity_gradients. Reference: the Bonet–Lok corrected gradient is exact for
 * every linear velocity field v = L x + v0 on any non-degenerate neighbourhood (Bonet & Lok,
 * CMAME 180 (1999) 97), so a lattice under a known L must return L to round-off, including
 * particles at the edge of the set and across a periodic boundary. */
#include <stdlib.h>

#include "check.h"

enum { NX = 12, NY = 10, N = NX * NY, MAX_NB = N * 40 };

static double pos[2 * N], vel[2 * N], vol[N];
static uint32_t start[N + 1], nb[MAX_NB];

/* Brute-force neighbour lists within `support`, minimum image in x if `lx` > 0. */
static size_t build_lists(double support, double lx) {
    size_t m = 0;
    for (int i = 0; i < N; i++) {
        start[i] = (uint32_t)m;
        for (int j = 0; j < N; j++) {
            if (i == j) continue;
            double dx = pos[2 * j] - pos[2 * i], dy = pos[2 * j + 1] - pos[2 * i + 1];
            if (lx > 0.0) dx -= lx * floor(dx / lx + 0.5);
            if (dx * dx + dy * dy < support * support && m < MAX_NB) nb[m++] = (uint32_t)j;
        }
    }
    start[N] = (uint32_t)m;
    return m;
}

int main(void) {
    const double dx = 0.1;
    /* A slightly perturbed lattice (deterministic jitter), unit-less volumes dx². */
    for (int j = 0; j < NY; j++)
        for (int i = 0; i < NX; i++) {
            int k = j * NX + i;
            double jx = 0.1 * dx * sin(1.7 * k), jy = 0.1 * dx * cos(2.3 * k);
            pos[2 * k] = (i + 0.5) * dx + jx;
            pos[2 * k + 1] = (j + 0.5) * dx + jy;
            vol[k] = dx * dx;
        }
    const lhmm_sph_kernel kernel = {LHMM_SPH_WENDLAND_C2, 1.3 * dx};
    /* A general linear field: L = [[0.3, 1.2], [-0.7, -0.3]], v0 = (0.5, -0.2). */
    const double L[2][2] = {{0.3, 1.2}, {-0.7, -0.3}};
    for (int k = 0; k < N; k++) {
        vel[2 * k] = L[0][0] * pos[2 * k] + L[0][1] * pos[2 * k + 1] + 0.5;
        vel[2 * k + 1] = L[1][0] * pos[2 * k] + L[1][1] * pos[2 * k + 1] - 0.2;
    }
    size_t m = build_lists(2.0 * kernel.h, 0.0);
    static double g[9 * N], g_foam[9 * N];
    fill_sentinel(g, 9 * N);
    CHECK_STATUS(lhmm_sph_velocity_gradients(&kernel, NULL, pos, vel, vol, N, start, nb, m, N,
                                             LHMM_GRADIENT_ROW_MAJOR, g),
                 LHMM_STATUS_OK);
    double worst = 0.0;
    for (int k = 0; k < N; k++) {
        const double *gk = g + 9 * k;
        double e[9] = {gk[0] - L[0][0], gk[1] - L[0][1], gk[2], gk[3] - L[1][0],
                       gk[4] - L[1][1], gk[5], gk[6], gk[7], gk[8]};
        for (int q = 0; q < 9; q++) worst = fmax(worst, fabs(e[q]));
    }
    CHECK(worst < 1e-11);
    /* OpenFOAM layout: the transpose. Other kernels: exact too. */
    CHECK_STATUS(lhmm_sph_velocity_gradients(&kernel, NULL, pos, vel, vol, N, start, nb, m, N,
                                             LHMM_GRADIENT_OPENFOAM, g_foam),
                 LHMM_STATUS_OK);
    for (int k = 0; k < N; k++)
        for (int a = 0; a < 3; a++)
            for (int b = 0; b < 3; b++) CHECK(g_foam[9 * k + 3 * a + b] == g[9 * k + 3 * b + a]);
    const lhmm_sph_kernel c4 = {LHMM_SPH_WENDLAND_C4, 1.3 * dx};
    CHECK_STATUS(lhmm_sph_velocity_gradients(&c4, NULL, pos, vel, vol, N, start, nb, m, N,
                                             LHMM_GRADIENT_ROW_MAJOR, g),
                 LHMM_STATUS_OK);
    CHECK_CLOSE(g[9 * 37 + 1], L[0][1], 1e-11);
    const lhmm_sph_kernel quintic = {LHMM_SPH_QUINTIC_SPLINE, 0.9 * dx};
    size_t m3 = build_lists(3.0 * quintic.h, 0.0);
    CHECK_STATUS(lhmm_sph_velocity_gradients(&quintic, NULL, pos, vel, vol, N, start, nb, m3, N,
                                             LHMM_GRADIENT_ROW_MAJOR, g),
                 LHMM_STATUS_OK);
    CHECK_CLOSE(g[9 * 37 + 3], L[1][0], 1e-11);

    /* Periodic in x: simple shear v_x = γ̇ y is periodic in x; particles at x = 0 see
     * neighbours at x = NX·dx through the minimum image. */
    const lhmm_sph_domain dom = {{0.0, 0.0}, {NX * dx, NY * dx}, 1, 0};
    for (int k = 0; k < N; k++) {
        pos[2 * k] = fmod(pos[2 * k] + NX * dx, NX * dx);
        vel[2 * k] = 2.0 * pos[2 * k + 1];
        vel[2 * k + 1] = 0.0;
    }
    m = build_lists(2.0 * kernel.h, NX * dx);
    CHECK_STATUS(lhmm_sph_velocity_gradients(&kernel, &dom, pos, vel, vol, N, start, nb, m, N,
                                             LHMM_GRADIENT_ROW_MAJOR, g),
                 LHMM_STATUS_OK);
    worst = 0.0;
    for (int k = 0; k < N; k++) {
        worst = fmax(worst, fabs(g[9 * k + 1] - 2.0));
        worst = fmax(worst, fabs(g[9 * k]) + fabs(g[9 * k + 3]) + fabs(g[9 * k + 4]));
    }
    CHECK(worst < 1e-11);
    /* n_out < n: only the first particles are written. */
    fill_sentinel(g, 9 * N);
    CHECK_STATUS(lhmm_sph_velocity_gradients(&kernel, &dom, pos, vel, vol, N, start, nb, m, 5,
                                             LHMM_GRADIENT_ROW_MAJOR, g),
                 LHMM_STATUS_OK);
    CHECK_CLOSE(g[9 * 4 + 1], 2.0, 1e-11);
    CHECK(all_sentinel(g + 9 * 5, 9 * (N - 5)));
    fill_sentinel(g, 9 * N);
    CHECK_STATUS(lhmm_sph_velocity_gradients(&kernel, &dom, pos, vel, vol, N, start, nb, m, 0,
                                             LHMM_GRADIENT_ROW_MAJOR, g),
                 LHMM_STATUS_OK);
    CHECK(all_sentinel(g, 9 * N));

    /* Bad input: statuses, and g untouched. */
    const lhmm_gradient_layout row = LHMM_GRADIENT_ROW_MAJOR;
#define GRAD(kp, dp, x, v, w, n, s, nbl, mm, nout, lay, out)                                    \
    lhmm_sph_velocity_gradients(kp, dp, x, v, w, n, s, nbl, mm, nout, lay, out)
    CHECK_STATUS(GRAD(NULL, &dom, pos, vel, vol, N, start, nb, m, N, row, g),
                 LHMM_STATUS_NULL_ARGUMENT);
    CHECK_STATUS(GRAD(&kernel, &dom, NULL, vel, vol, N, start, nb, m, N, row, g),
                 LHMM_STATUS_NULL_ARGUMENT);
    CHECK_STATUS(GRAD(&kernel, &dom, pos, NULL, vol, N, start, nb, m, N, row, g),
                 LHMM_STATUS_NULL_ARGUMENT);
    CHECK_STATUS(GRAD(&kernel, &dom, pos, vel, NULL, N, start, nb, m, N, row, g),
                 LHMM_STATUS_NULL_ARGUMENT);
    CHECK_STATUS(GRAD(&kernel, &dom, pos, vel, vol, N, NULL, nb, m, N, row, g),
                 LHMM_STATUS_NULL_ARGUMENT);
    CHECK_STATUS(GRAD(&kernel, &dom, pos, vel, vol, N, start, NULL, m, N, row, g),
                 LHMM_STATUS_NULL_ARGUMENT);
    CHECK_STATUS(GRAD(&kernel, &dom, pos, vel, vol, N, start, nb, m, N, row, NULL),
                 LHMM_STATUS_NULL_ARGUMENT);
    lhmm_sph_kernel bad_kernel = {0, 0.1};
    CHECK_STATUS(GRAD(&bad_kernel, &dom, pos, vel, vol, N, start, nb, m, N, row, g),
                 LHMM_STATUS_INVALID_ARGUMENT);
    bad_kernel.kind = LHMM_SPH_WENDLAND_C2;
    bad_kernel.h = -0.1;
    CHECK_STATUS(GRAD(&bad_kernel, &dom, pos, vel, vol, N, start, nb, m, N, row, g),
                 LHMM_STATUS_INVALID_ARGUMENT);
    bad_kernel.h = NAN;
    CHECK_STATUS(GRAD(&bad_kernel, &dom, pos, vel, vol, N, start, nb, m, N, row, g),
                 LHMM_STATUS_NON_FINITE);
    lhmm_sph_domain bad_dom = dom;
    bad_dom.hi[1] = -1.0;
    CHECK_STATUS(GRAD(&kernel, &bad_dom, pos, vel, vol, N, start, nb, m, N, row, g),
                 LHMM_STATUS_INVALID_ARGUMENT);
    CHECK_STATUS(GRAD(&kernel, &dom, pos, vel, vol, N, start, nb, m, N, 7, g),
                 LHMM_STATUS_INVALID_ARGUMENT);
    CHECK_STATUS(GRAD(&kernel, &dom, pos, vel, vol, N, start, nb, m, N + 1, row, g),
                 LHMM_STATUS_INVALID_ARGUMENT);
    CHECK_STATUS(GRAD(&kernel, &dom, pos, vel, vol, SIZE_MAX, start, nb, m, N, row, g),
                 LHMM_STATUS_CAPACITY);
    CHECK_STATUS(GRAD(&kernel, &dom, pos, vel, vol, N, start, nb, SIZE_MAX, N, row, g),
                 LHMM_STATUS_CAPACITY);
    CHECK_STATUS(GRAD(&kernel, &dom, pos, vel, vol, N, start, nb, m, SIZE_MAX, row, g),
                 LHMM_STATUS_CAPACITY);
    /* Offsets beyond the list, decreasing offsets, an out-of-range neighbour index. */
    CHECK_STATUS(GRAD(&kernel, &dom, pos, vel, vol, N, start, nb, m - 1, N, row, g),
                 LHMM_STATUS_INVALID_ARGUMENT);
    uint32_t saved = start[N - 1];
    start[N - 1] = start[N] + 1;
    CHECK_STATUS(GRAD(&kernel, &dom, pos, vel, vol, N, start, nb, m, N, row, g),
                 LHMM_STATUS_INVALID_ARGUMENT);
    start[N - 1] = saved;
    uint32_t saved_nb = nb[m - 1];
    nb[m - 1] = N;
    CHECK_STATUS(GRAD(&kernel, &dom, pos, vel, vol, N, start, nb, m, N, row, g),
                 LHMM_STATUS_INVALID_ARGUMENT);
    nb[m - 1] = saved_nb;
    /* NaN/Inf in the last particle's data, a zero volume. */
    double keep = pos[2 * N - 1];
    pos[2 * N - 1] = NAN;
    CHECK_STATUS(GRAD(&kernel, &dom, pos, vel, vol, N, start, nb, m, N, row, g),
                 LHMM_STATUS_NON_FINITE);
    pos[2 * N - 1] = keep;
    keep = vel[2 * N - 1];
    vel[2 * N - 1] = INFINITY;
    CHECK_STATUS(GRAD(&kernel, &dom, pos, vel, vol, N, start, nb, m, N, row, g),
                 LHMM_STATUS_NON_FINITE);
    vel[2 * N - 1] = keep;
    vol[N - 1] = 0.0;
    CHECK_STATUS(GRAD(&kernel, &dom, pos, vel, vol, N, start, nb, m, N, row, g),
                 LHMM_STATUS_INVALID_ARGUMENT);
    vol[N - 1] = NAN;
    CHECK_STATUS(GRAD(&kernel, &dom, pos, vel, vol, N, start, nb, m, N, row, g),
                 LHMM_STATUS_NON_FINITE);
    vol[N - 1] = dx * dx;
    /* Misaligned arrays. */
    unsigned char *raw = malloc(2 * N * sizeof(double) + 8);
    double *misaligned = (double *)(void *)(raw + 4);
    CHECK_STATUS(GRAD(&kernel, &dom, misaligned, vel, vol, N, start, nb, m, N, row, g),
                 LHMM_STATUS_INVALID_ARGUMENT);
    free(raw);
    CHECK(all_sentinel(g, 9 * N));
    /* After all that, a good call still works. */
    CHECK_STATUS(GRAD(&kernel, &dom, pos, vel, vol, N, start, nb, m, N, row, g), LHMM_STATUS_OK);
    CHECK_CLOSE(g[1], 2.0, 1e-11);
    return finish("test_sph");
}
