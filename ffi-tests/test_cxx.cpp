// The header compiles as C++ (-std=c++11 -pedantic) and the library links from C++.
#include <cstdio>
#include <cstring>

#include "lhmm.h"

int main() {
    int failed = 0;
    if (std::strcmp(lhmm_status_str(LHMM_STATUS_OK), "LHMM_STATUS_OK") != 0) failed++;
    lhmm_carreau_yasuda p = {10.0, 1.0, 2.0, 2.0, 0.5};
    double g = 0.0, eta = -1.0;
    if (lhmm_carreau_yasuda_viscosity(&p, &g, 1, &eta) != LHMM_STATUS_OK || eta != 10.0) failed++;
    std::printf("test_cxx: %d passed, %d failed\n", 2 - failed, failed);
    return failed == 0 ? 0 : 1;
}
