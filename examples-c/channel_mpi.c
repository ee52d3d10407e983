/*
 * channel_mpi — the C channel example (channel.c) on MPI ranks: a host that splits its
 * cells over processes, each rank holding an lhmm closure handle for its own cells only.
 *
 * Start-up of plane Poiseuille flow between walls at y = ±h (h = 1, −dp/dx = G = 3):
 * ρ ∂u/∂t = G + η_s ∂²u/∂y² + ∂τ_xy/∂y on velocity nodes y_i = −h + iΔy, one material
 * point per cell. The nodes (the "macro solver") are replicated on every rank; cell c is
 * owned by one rank (contiguous, balanced: the first cells mod K ranks own one more),
 * whose handle — lhmm_closure_create_at(params, first, n, seed): its point k is cell
 * first + k of one batch seeded with `seed` — advances it; MPI_Allgatherv brings every
 * cell's stress to every rank. Rank 0 then runs the same flow with one handle of all
 * cells, without MPI, and compares: the profiles must be bitwise equal (the boxes are
 * seeded per cell, not per rank; docs/design.md §6).
 *
 * Usage: mpirun -np K channel_mpi [oldroyd-b|micro-dpd] [cells] [steps]
 *   oldroyd-b  β = 1/9, E = 1 (channel.c's case), dt = 2e-3;
 *   micro-dpd  one small flow-following DPD box per cell (7 × 7 × 3, N = 8), dt = 0.05,
 *              ρ = 100 and η_s = 0.2 (channel.c's micro-dpd case).
 * Exit status (every rank): 0 bitwise equal, 1 not, 2 an lhmm or MPI error.
 */
#include <math.h>
#include <mpi.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "lhmm.h"

#define CHECK_LHMM(call)                                                                  \
    do {                                                                                  \
        lhmm_status s_ = (call);                                                          \
        if (s_ != LHMM_STATUS_OK) lhmm_failed(__FILE__, __LINE__, #call, s_);             \
    } while (0)

static void lhmm_failed(const char *file, int line, const char *call, lhmm_status s) {
    char message[320] = "";
    size_t size = 0;
    lhmm_last_error_message(message, sizeof message, &size);
    fprintf(stderr, "%s:%d: %s failed: %s: %s\n", file, line, call, lhmm_status_str(s),
            message);
    MPI_Abort(MPI_COMM_WORLD, 2);
}

/* The first cell of rank r when `cells` are split over `ranks` (the split of
 * lhmm::coupling::distributed::Ownership). */
static int first_cell(int cells, int ranks, int r) {
    int q = cells / ranks, m = cells % ranks;
    return r * q + (r < m ? r : m);
}

static lhmm_closure_params params_of(const char *mode) {
    lhmm_closure_params p;
    memset(&p, 0, sizeof p);
    if (strcmp(mode, "micro-dpd") == 0) {
        p.kind = LHMM_CLOSURE_MICRO_DPD;
        CHECK_LHMM(lhmm_micro_dpd_params_default(&p.micro_dpd));
        p.micro_dpd.melt.lengths[0] = p.micro_dpd.melt.lengths[1] = 7.0;
        p.micro_dpd.melt.equilibration_steps = 50;
    } else {
        p.kind = LHMM_CLOSURE_OLDROYD_B;
        p.oldroyd_b.polymer_viscosity = 8.0 / 9.0; /* μ₀ = 1, β = 1/9 */
        p.oldroyd_b.relaxation_time = 1.0;         /* E = λμ₀/(ρh²) = 1 */
    }
    return p;
}

/* Runs `steps` steps of the channel with cells lo..hi on this process (all cells when
 * comm is MPI_COMM_NULL) and writes the final node velocities to u[0..cells]. */
static void channel(const char *mode, int cells, int steps, MPI_Comm comm, double *u) {
    const int micro = strcmp(mode, "micro-dpd") == 0;
    /* micro-dpd: channel.c's heavy macro fluid (ρ = 100, η_s = 0.2, G = 3), which keeps
     * the explicit coupling of the noisy box stress stable. */
    const double rho = micro ? 100.0 : 1.0, eta_s = micro ? 0.2 : 1.0 / 9.0, G = 3.0;
    const double dt = micro ? 0.05 : 2e-3, dy = 2.0 / cells;
    int rank = 0, ranks = 1;
    if (comm != MPI_COMM_NULL) {
        MPI_Comm_rank(comm, &rank);
        MPI_Comm_size(comm, &ranks);
    }
    const int lo = first_cell(cells, ranks, rank), hi = first_cell(cells, ranks, rank + 1);
    const int own = hi - lo;
    const lhmm_closure_params p = params_of(mode);
    lhmm_closure *c = NULL;
    CHECK_LHMM(lhmm_closure_create_at(&p, (size_t)lo, (size_t)own, 16, &c));
    double *g = calloc(9 * (size_t)own, sizeof *g), *s = malloc(6 * (size_t)own * sizeof *s);
    double *tau = malloc(6 * (size_t)cells * sizeof *tau);
    int *counts = malloc((size_t)ranks * sizeof *counts), *displs = malloc((size_t)ranks * sizeof *displs);
    for (int r = 0; r < ranks; r++) {
        displs[r] = 6 * first_cell(cells, ranks, r);
        counts[r] = 6 * first_cell(cells, ranks, r + 1) - displs[r];
    }
    memset(u, 0, (size_t)(cells + 1) * sizeof *u);
    for (int step = 0; step < steps; step++) {
        for (int k = 0; k < own; k++) g[9 * k + 1] = (u[lo + k + 1] - u[lo + k]) / dy; /* L_xy */
        CHECK_LHMM(lhmm_closure_advance(c, 0, (size_t)own, g, LHMM_GRADIENT_ROW_MAJOR, dt, s));
        if (comm != MPI_COMM_NULL)
            MPI_Allgatherv(s, 6 * own, MPI_DOUBLE, tau, counts, displs, MPI_DOUBLE, comm);
        else
            memcpy(tau, s, 6 * (size_t)cells * sizeof *tau);
        /* Interior nodes: cell i − 1 below node i, cell i above; τ_xy is entry 1 of 6. */
        double prev = u[0];
        for (int i = 1; i < cells; i++) {
            const double here = u[i];
            const double visc = eta_s * (u[i + 1] - 2.0 * here + prev) / (dy * dy);
            const double poly = (tau[6 * i + 1] - tau[6 * (i - 1) + 1]) / dy;
            u[i] = here + dt * (G + visc + poly) / rho;
            prev = here;
        }
    }
    lhmm_closure_destroy(c);
    free(g), free(s), free(tau), free(counts), free(displs);
}

int main(int argc, char **argv) {
    MPI_Init(&argc, &argv);
    int rank = 0, ranks = 1;
    MPI_Comm_rank(MPI_COMM_WORLD, &rank);
    MPI_Comm_size(MPI_COMM_WORLD, &ranks);
    const char *mode = argc > 1 ? argv[1] : "oldroyd-b";
    const int micro = strcmp(mode, "micro-dpd") == 0;
    const int cells = argc > 2 ? atoi(argv[2]) : (micro ? 8 : 50);
    const int steps = argc > 3 ? atoi(argv[3]) : (micro ? 10 : 250);
    if ((!micro && strcmp(mode, "oldroyd-b") != 0) || cells < ranks || steps < 1) {
        if (rank == 0)
            fprintf(stderr, "usage: mpirun -np K %s [oldroyd-b|micro-dpd] [cells >= K] [steps >= 1]\n",
                    argv[0]);
        MPI_Finalize();
        return 2;
    }
    double *u = malloc((size_t)(cells + 1) * sizeof *u);
    channel(mode, cells, steps, MPI_COMM_WORLD, u);
    int equal = 1;
    if (rank == 0) {
        double *u1 = malloc((size_t)(cells + 1) * sizeof *u1);
        channel(mode, cells, steps, MPI_COMM_NULL, u1);
        equal = memcmp(u, u1, (size_t)(cells + 1) * sizeof *u) == 0;
        double dmax = 0.0;
        for (int i = 0; i <= cells; i++) dmax = fmax(dmax, fabs(u[i] - u1[i]));
        printf("channel_mpi %s: %d cells, %d steps on %d rank(s): u(0) = %.12f, "
               "max |u_K - u_1| = %.3g (%s)\n",
               mode, cells, steps, ranks, u[cells / 2], dmax,
               equal ? "bitwise equal to one process" : "DIFFERS from one process");
        free(u1);
    }
    MPI_Bcast(&equal, 1, MPI_INT, 0, MPI_COMM_WORLD);
    free(u);
    MPI_Finalize();
    return equal ? 0 : 1;
}
