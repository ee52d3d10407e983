# The C channel-flow example (channel.c) and its checks. Part of the repository's CMake
# project (`cmake -S . -B target/cmake`, which builds lhmm in-tree and runs these checks
# with ctest), or on its own against an installed lhmm:
#
#   cmake -S examples-c -B build -DCMAKE_PREFIX_PATH=<lhmm prefix> && cmake --build build
#
# The checks: `channel oldroyd-b` follows the Waters–King (1970) start-up series,
# `channel carreau-yasuda` the semi-analytic shear-thinned profile, each within 2 % (the
# program exits 1 outside its tolerance); a short `channel micro-dpd` run gives finite
# viscosities; the same program linked against liblhmm.so runs too.
cmake_minimum_required(VERSION 3.16)
project(lhmm_channel LANGUAGES C)

if(NOT TARGET lhmm::lhmm)
    find_package(lhmm 0.1 REQUIRED)
endif()
include(CTest)

add_executable(channel channel.c)
target_link_libraries(channel PRIVATE lhmm::lhmm m)
add_executable(channel_shared channel.c)
target_link_libraries(channel_shared PRIVATE lhmm::lhmm_shared m)
set_target_properties(channel channel_shared PROPERTIES C_STANDARD 11 C_STANDARD_REQUIRED ON)

if(BUILD_TESTING)
    add_test(NAME channel_oldroyd_b COMMAND channel oldroyd-b)
    add_test(NAME channel_carreau_yasuda COMMAND channel carreau-yasuda)
    add_test(NAME channel_micro_dpd_short COMMAND channel micro-dpd 4 0.01 1)
    add_test(NAME channel_shared_oldroyd_b COMMAND channel_shared oldroyd-b 50 2e-3 1)
endif()

# The MPI host example (channel_mpi.c), where MPI is found: each rank holds the closure
# handle of its own cells; the checks run it on 2 and 3 ranks and exit 1 unless the
# profile equals the single-process one bitwise. (OpenMPI: as root it needs
# OMPI_ALLOW_RUN_AS_ROOT, and 3 ranks on fewer cores need oversubscription.)
find_package(MPI COMPONENTS C QUIET)
if(MPI_C_FOUND)
    add_executable(channel_mpi channel_mpi.c)
    target_link_libraries(channel_mpi PRIVATE lhmm::lhmm MPI::MPI_C m)
    set_target_properties(channel_mpi PROPERTIES C_STANDARD 11 C_STANDARD_REQUIRED ON)
    if(BUILD_TESTING)
        foreach(np 2 3)
            foreach(mode oldroyd-b micro-dpd)
                add_test(NAME channel_mpi_${mode}_np${np}
                         COMMAND ${MPIEXEC_EXECUTABLE} ${MPIEXEC_NUMPROC_FLAG} ${np}
                                 ${MPIEXEC_PREFLAGS} $<TARGET_FILE:channel_mpi>
                                 ${MPIEXEC_POSTFLAGS} ${mode})
                set_tests_properties(channel_mpi_${mode}_np${np} PROPERTIES
                    ENVIRONMENT "OMPI_ALLOW_RUN_AS_ROOT=1;OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1;OMPI_MCA_rmaps_base_oversubscribe=1"
                    TIMEOUT 300)
            endforeach()
        endforeach()
    endif()
endif()
