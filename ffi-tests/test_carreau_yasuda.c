/* lhmm_carreau_yasuda_validate, lhmm_carreau_yasuda_viscosity. Reference: eq. 1 of the paper
 * (Yasuda, Armstrong & Cohen 1981), evaluated here independently in C. */
#include "check.h"

static double cy_reference(const lhmm_carreau_yasuda *p, double g) {
    return p->eta_inf +
           (p->eta0 - p->eta_inf) * pow(1.0 + pow(p->lambda * g, p->a), (p->n - 1.0) / p->a);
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
    return finish("test_carreau_yasuda");
}
