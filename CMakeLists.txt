cmake_minimum_required(VERSION 3.25)
project(anemone VERSION 0.1.0 LANGUAGES CXX)

option(ANEMONE_BUILD_TESTS "Build the Catch2 test suites" ON)
option(ANEMONE_BUILD_BENCH "Build the benchmarks in bench/" ON)
option(ANEMONE_BUILD_FUZZERS "Build the libFuzzer targets in fuzz/ (clang; scripts/fuzz.sh)" OFF)
# Optional parts. Every library below reports/ builds without Qt and without MPI, so a recorder
# for the vehicle's companion computer (arm64: scripts/cross-check.sh) needs neither:
# - ANEMONE_WITH_QT=OFF: no reports/ and no report benchmark; the anemone CLI is still built, and
#   its `report` and `plot` commands say that they are not in this build.
# - ANEMONE_WITH_MPI=OFF: sweeps/ without src/mpi_runner.cpp (no Open MPI, no Boost.MPI, which
#   Debian does not ship for two architectures at once); `sweep run --mpi` says it is not in
#   this build, and the MPI tests are not registered.
# - ANEMONE_BUILD_CLI=OFF: no anemone binary; tests that run it use ANEMONE_TEST_BINARY. The
#   sanitizer builds (scripts/sanitize.sh) set all three OFF: Qt and MPI are not instrumented,
#   and they need not compile what they do not test.
option(ANEMONE_WITH_QT "Build reports/ and the report and plot commands (Qt 6)" ON)
option(ANEMONE_WITH_MPI "Build sweep run --mpi (Boost.MPI over Open MPI)" ON)
option(ANEMONE_BUILD_CLI "Build the anemone command-line binary" ON)
set(ANEMONE_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data"
    CACHE PATH "Folder with the real data (tartan_auv/, cascaded_tanks/); tests skip when absent")

set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "" FORCE)
endif()
find_program(ANEMONE_CCACHE ccache)
if(ANEMONE_CCACHE)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${ANEMONE_CCACHE}")
endif()

list(APPEND CMAKE_MODULE_PATH "${PROJECT_SOURCE_DIR}/cmake")
include(AnemoneTargets)

# The AVX-512 build of the layer kernels (analysis/) and the FMA peak of bench/train_bench.cpp
# exist only for x86-64; elsewhere (arm64) the generic kernels alone are built.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
  set(ANEMONE_X86_64 ON)
else()
  set(ANEMONE_X86_64 OFF)
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(SQLite3 REQUIRED)
find_package(OpenSSL REQUIRED)
find_package(Threads REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(fmt REQUIRED)
find_package(Boost 1.74 REQUIRED COMPONENTS serialization)
if(ANEMONE_BUILD_CLI)
  find_package(CLI11 REQUIRED)
endif()
if(ANEMONE_WITH_MPI)
  # Distributed sweeps (sweeps/src/mpi_runner.cpp only): Boost.MPI over Open MPI.
  find_package(MPI REQUIRED COMPONENTS CXX)
  find_package(Boost 1.74 REQUIRED COMPONENTS mpi)
endif()
if(ANEMONE_WITH_QT)
  # Figures and paginated reports (reports/ only): QPainter on QImage, QSvgGenerator, QPdfWriter.
  find_package(Qt6 6.2 REQUIRED COMPONENTS Gui Svg)
endif()

add_subdirectory(schema)
add_subdirectory(logger)
add_subdirectory(analysis)
add_subdirectory(sweeps)
add_subdirectory(sample_missions)
if(ANEMONE_WITH_QT)
  add_subdirectory(reports)
endif()
if(ANEMONE_BUILD_CLI)
  add_subdirectory(cli)
endif()

if(ANEMONE_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(ANEMONE_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(ANEMONE_BUILD_FUZZERS)
  add_subdirectory(fuzz)
endif()
