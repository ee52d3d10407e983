/* lhmm_carreau_yasuda_validate, _viscosity and _fit. Reference: eq. 1 of the paper
 * (Yasuda, Armstrong & Cohen 1981), evaluated here independently in C; the fit must recover
 * the parameters that generated exact synthetic data. */
#include "check.h"

static double cy_reference(const lhmm_carreau_yasuda *p, double g) {
    return p->eta_inf +
           (p->eta0 - p->eta_inf) * pow(1.0 + pow(p->lambda * g, p->a), (p->n - 1.0) / p->a);
}

static void test_fit(void) {
    /* Exact data from the paper's N = 8 parameters over Wi = λγ̇ ∈ [1e-2, 1e3]. */
    const lhmm_carreau_yasuda truth = {34.29, 3.15, 89.75, 0.95, 0.37};
    enum { M = 21 };
    double rates[M], eta[M], sigma[M];
    for (int k = 0; k < M; k++) {
        rates[k] = pow(10.0, -2.0 + 5.0 * k / (M - 1)) / truth.lambda;
        eta[k] = cy_reference(&truth, rates[k]);
        sigma[k] = 0.01 * eta[k];
    }
    lhmm_carreau_yasuda_fit_result f, untouched;
    memset(&untouched, 0x5A, sizeof untouched);
    f = untouched;
    CHECK_STATUS(lhmm_carreau_yasuda_fit(rates, eta, NULL, M, NULL, &f), LHMM_STATUS_OK);
    CHECK_CLOSE(f.params.eta0, truth.eta0, 1e-6);
    CHECK_CLOSE(f.params.eta_inf, truth.eta_inf, 1e-6);
    CHECK_CLOSE(f.params.lambda, truth.lambda, 1e-6);
    CHECK_CLOSE(f.params.a, truth.a, 1e-6);
    CHECK_CLOSE(f.params.n, truth.n, 1e-6);
    CHECK(f.points == M && f.iterations > 0);
    CHECK(f.chi2 < 1e-12 && f.r2 > 1.0 - 1e-12);
    CHECK_CLOSE(f.reduced_chi2, f.chi2 / (M - 5), 1e-12);
    /* Weighted, from a given start: the same optimum; σ_k reported on the parameters. */
    const lhmm_carreau_yasuda start = {30.0, 2.0, 50.0, 1.0, 0.5};
    CHECK_STATUS(lhmm_carreau_yasuda_fit(rates, eta, sigma, M, &start, &f), LHMM_STATUS_OK);
    CHECK_CLOSE(f.params.eta0, truth.eta0, 1e-6);
    CHECK_CLOSE(f.params.n, truth.n, 1e-6);
    for (int q = 0; q < 5; q++) {
        CHECK(f.std_err[q] > 0.0);
        CHECK_CLOSE(f.std_err[q] * f.std_err[q], f.covariance[q][q], 1e-9);
    }

    /* Bad input: statuses, and *out untouched. */
    f = untouched;
    CHECK_STATUS(lhmm_carreau_yasuda_fit(rates, eta, NULL, 4, NULL, &f), LHMM_STATUS_FIT_FAILED);
    CHECK_STATUS(lhmm_carreau_yasuda_fit(rates, eta, NULL, 0, NULL, &f), LHMM_STATUS_FIT_FAILED);
    CHECK_STATUS(lhmm_carreau_yasuda_fit(rates, eta, NULL, SIZE_MAX, NULL, &f),
                 LHMM_STATUS_CAPACITY);
    CHECK_STATUS(lhmm_carreau_yasuda_fit(NULL, eta, NULL, M, NULL, &f), LHMM_STATUS_NULL_ARGUMENT);
    CHECK_STATUS(lhmm_carreau_yasuda_fit(rates, NULL, NULL, M, NULL, &f),
                 LHMM_STATUS_NULL_ARGUMENT);
    CHECK_STATUS(lhmm_carreau_yasuda_fit(rates, eta, NULL, M, NULL, NULL),
                 LHMM_STATUS_NULL_ARGUMENT);
    double bad[M];
    memcpy(bad, eta, sizeof bad);
    bad[M - 1] = NAN;
    CHECK_STATUS(lhmm_carreau_yasuda_fit(rates, bad, NULL, M, NULL, &f), LHMM_STATUS_NON_FINITE);
    bad[M - 1] = INFINITY;
    CHECK_STATUS(lhmm_carreau_yasuda_fit(bad, eta, NULL, M, NULL, &f), LHMM_STATUS_NON_FINITE);
    bad[M - 1] = -1.0;
    CHECK_STATUS(lhmm_carreau_yasuda_fit(bad, eta, NULL, M, NULL, &f),
                 LHMM_STATUS_INVALID_ARGUMENT);
    memcpy(bad, sigma, sizeof bad);
    bad[3] = 0.0;
    CHECK_STATUS(lhmm_carreau_yasuda_fit(rates, eta, bad, M, NULL, &f),
                 LHMM_STATUS_INVALID_ARGUMENT);
    lhmm_carreau_yasuda bad_start = start;
    bad_start.n = -0.5;
    CHECK_STATUS(lhmm_carreau_yasuda_fit(rates, eta, NULL, M, &bad_start, &f),
                 LHMM_STATUS_INVALID_ARGUMENT);
    CHECK(memcmp(&f, &untouched, sizeof f) == 0);
}

int main(void) {
    /* Paper Table I, N = 16. */
    const lhmm_carreau_yasuda p = {173.18, 4.45, 353.48, 0.55, 0.18};
    CHECK_STATUS(lhmm_carreau_yasuda_validate(&p), LHMM_STATUS_OK);
    CHECK_STATUS(lhmm_carreau_yasuda_validate(NULL), LHMM_STATUS_NULL_ARGUMENT);

    lhmm_carreau_yasuda bad = p;
    bad.eta0 = NAN;
    CHECK_STATUS(lhmm_carreau_yasuda_validate(&bad), LHMM_STATUS_NON_FINITE);
    bad = p;
    bad.lambda = INFINITY;
    CHECK_STATUS(lhmm_carreau_yasuda_validate(&bad), LHMM_STATUS_NON_FINITE);
    bad = p;
    bad.eta_inf = 200.0; /* η∞ ≥ η₀ */
    CHECK_STATUS(lhmm_carreau_yasuda_validate(&bad), LHMM_STATUS_INVALID_ARGUMENT);
    bad = p;
    bad.n = 1.5;
    CHECK_STATUS(lhmm_carreau_yasuda_validate(&bad), LHMM_STATUS_INVALID_ARGUMENT);
    bad = p;
    bad.a = 0.0;
    CHECK_STATUS(lhmm_carreau_yasuda_validate(&bad), LHMM_STATUS_INVALID_ARGUMENT);
    bad = p;
    bad.lambda = -1.0;
    CHECK_STATUS(lhmm_carreau_yasuda_validate(&bad), LHMM_STATUS_INVALID_ARGUMENT);

    /* Viscosity over five decades of Wi = λγ̇, against the C evaluation of eq. 1. */
    enum { N = 7 };
    const double rates[N] = {0.0, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1, 1.0};
    double eta[N];
    fill_sentinel(eta, N);
    CHECK_STATUS(lhmm_carreau_yasuda_viscosity(&p, rates, N, eta), LHMM_STATUS_OK);
    CHECK(eta[0] == p.eta0);
    for (int k = 0; k < N; k++) CHECK_CLOSE(eta[k], cy_reference(&p, rates[k]), 1e-13);
    for (int k = 1; k < N; k++) CHECK(eta[k] < eta[k - 1]); /* shear thinning */

    /* n = 0: a no-op, OK. */
    fill_sentinel(eta, N);
    CHECK_STATUS(lhmm_carreau_yasuda_viscosity(&p, rates, 0, eta), LHMM_STATUS_OK);
    CHECK(all_sentinel(eta, N));

    /* Bad input: status, and eta untouched. */
    double bad_rates[N];
    memcpy(bad_rates, rates, sizeof rates);
    bad_rates[N - 1] = NAN; /* only the last one: nothing may be written before the check */
    CHECK_STATUS(lhmm_carreau_yasuda_viscosity(&p, bad_rates, N, eta), LHMM_STATUS_NON_FINITE);
    CHECK(all_sentinel(eta, N));
    bad_rates[N - 1] = INFINITY;
    CHECK_STATUS(lhmm_carreau_yasuda_viscosity(&p, bad_rates, N, eta), LHMM_STATUS_NON_FINITE);
    CHECK(all_sentinel(eta, N));
    bad_rates[N - 1] = -1.0;
    CHECK_STATUS(lhmm_carreau_yasuda_viscosity(&p, bad_rates, N, eta),
                 LHMM_STATUS_INVALID_ARGUMENT);
    CHECK(all_sentinel(eta, N));
    CHECK_STATUS(lhmm_carreau_yasuda_viscosity(NULL, rates, N, eta), LHMM_STATUS_NULL_ARGUMENT);
    CHECK_STATUS(lhmm_carreau_yasuda_viscosity(&p, NULL, N, eta), LHMM_STATUS_NULL_ARGUMENT);
    CHECK_STATUS(lhmm_carreau_yasuda_viscosity(&p, rates, N, NULL), LHMM_STATUS_NULL_ARGUMENT);
    CHECK_STATUS(lhmm_carreau_yasuda_viscosity(&bad, rates, N, eta),
                 LHMM_STATUS_INVALID_ARGUMENT);
    CHECK(all_sentinel(eta, N));
    /* Absurd n: no memory of SIZE_MAX doubles can exist. */
    CHECK_STATUS(lhmm_carreau_yasuda_viscosity(&p, rates, SIZE_MAX, eta), LHMM_STATUS_CAPACITY);
    CHECK_STATUS(lhmm_carreau_yasuda_viscosity(&p, rates, SIZE_MAX / 8 + 1, eta),
                 LHMM_STATUS_CAPACITY);
    CHECK(all_sentinel(eta, N));
    test_fit();
    return finish("test_carreau_yasuda");
}
