cmake_minimum_required(VERSION 3.25)
project(anemone VERSION 0.1.0 LANGUAGES CXX)

option(ANEMONE_BUILD_TESTS "Build the Catch2 test suites" ON)
option(ANEMONE_BUILD_BENCH "Build the benchmarks in bench/" ON)
option(ANEMONE_BUILD_FUZZERS "Build the libFuzzer targets in fuzz/ (clang; scripts/fuzz.sh)" OFF)
# OFF: only the libraries without Qt (schema, logger, analysis, sweeps, sample_missions), their
# tests and the fuzz targets; no reports/, no anemone CLI, no bench/. The sanitizer builds
# (scripts/sanitize.sh) use it: Qt is not instrumented, and they need not build what they skip.
option(ANEMONE_WITH_QT "Build the Qt parts: reports/, the anemone CLI and bench/" ON)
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

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(SQLite3 REQUIRED)
find_package(OpenSSL REQUIRED)
find_package(Threads REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(fmt REQUIRED)
find_package(CLI11 REQUIRED)
# Distributed sweeps (sweeps/src/mpi_*.cpp only): Boost.MPI over Open MPI.
find_package(MPI REQUIRED COMPONENTS CXX)
find_package(Boost 1.74 REQUIRED COMPONENTS serialization mpi)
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
  add_subdirectory(cli)
endif()

if(ANEMONE_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(ANEMONE_BUILD_BENCH AND ANEMONE_WITH_QT)
  add_subdirectory(bench)
endif()
if(ANEMONE_BUILD_FUZZERS)
  add_subdirectory(fuzz)
endif()
