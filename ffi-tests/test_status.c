/* lhmm_status_str, lhmm_version, lhmm_has_std. */
#include "check.h"

int main(void) {
    static const struct {
        lhmm_status code;
        const char *name;
    } codes[] = {
        {LHMM_STATUS_OK, "LHMM_STATUS_OK"},
        {LHMM_STATUS_NULL_ARGUMENT, "LHMM_STATUS_NULL_ARGUMENT"},
        {LHMM_STATUS_INVALID_ARGUMENT, "LHMM_STATUS_INVALID_ARGUMENT"},
        {LHMM_STATUS_NON_FINITE, "LHMM_STATUS_NON_FINITE"},
        {LHMM_STATUS_CAPACITY, "LHMM_STATUS_CAPACITY"},
        {LHMM_STATUS_BOND_OVERSTRETCHED, "LHMM_STATUS_BOND_OVERSTRETCHED"},
        {LHMM_STATUS_BUFFER_TOO_SMALL, "LHMM_STATUS_BUFFER_TOO_SMALL"},
        {LHMM_STATUS_INVALID_STATE, "LHMM_STATUS_INVALID_STATE"},
        {LHMM_STATUS_PARTICLE_INSIDE_WALL, "LHMM_STATUS_PARTICLE_INSIDE_WALL"},
        {LHMM_STATUS_FIT_FAILED, "LHMM_STATUS_FIT_FAILED"},
        {LHMM_STATUS_UNSTABLE, "LHMM_STATUS_UNSTABLE"},
        {LHMM_STATUS_UNSUPPORTED, "LHMM_STATUS_UNSUPPORTED"},
        {LHMM_STATUS_OTHER, "LHMM_STATUS_OTHER"},
        {LHMM_STATUS_PANIC, "LHMM_STATUS_PANIC"},
    };
    CHECK(LHMM_STATUS_OK == 0);
    for (size_t i = 0; i < sizeof codes / sizeof codes[0]; i++) {
        const char *s = lhmm_status_str(codes[i].code);
        CHECK(s != NULL && strcmp(s, codes[i].name) == 0);
        /* Codes are distinct. */
        for (size_t j = 0; j < i; j++) CHECK(codes[i].code != codes[j].code);
    }
    /* Unknown codes (including negative and huge ones) are named, never NULL. */
    CHECK(strcmp(lhmm_status_str(-1), "LHMM_STATUS_UNKNOWN") == 0);
    CHECK(strcmp(lhmm_status_str(INT32_MAX), "LHMM_STATUS_UNKNOWN") == 0);
    CHECK(strcmp(lhmm_status_str(INT32_MIN), "LHMM_STATUS_UNKNOWN") == 0);

    /* The version is "MAJOR.MINOR.PATCH". */
    const char *v = lhmm_version();
    unsigned major, minor, patch;
    CHECK(v != NULL && sscanf(v, "%u.%u.%u", &major, &minor, &patch) == 3);
    CHECK(lhmm_version() == v); /* static storage */

    /* The test suite links the default (std) build. */
    CHECK(lhmm_has_std() == 1);
    return finish("test_status");
}
