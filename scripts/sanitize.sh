#!/usr/bin/env bash
# Sanitizer builds of the libraries without Qt (schema, logger, analysis, sweeps,
# sample_missions) with clang-14, assertions on (no NDEBUG; libstdc++'s _GLIBCXX_ASSERTIONS), and
# their Catch2 suites run under them (docs/RELIABILITY.md, "Sanitizers and static analysis").
#   scripts/sanitize.sh asan   build-asan/: AddressSanitizer + UndefinedBehaviorSanitizer (any
#                              report fails the run), also instrumented for libFuzzer, so the
#                              fuzz targets of fuzz/ share the build (scripts/fuzz.sh uses it);
#                              builds the suites and the fuzz targets, runs the suites (CTest)
#   scripts/sanitize.sh tsan   build-tsan/: ThreadSanitizer; builds and runs only
#                              anemone_thread_tests (the recorder's tests, the sweeps suite with
#                              the sweep runner's worker threads, the batch trainer's tests with
#                              its worker pool), suppressions in scripts/tsan.supp
#   scripts/sanitize.sh build-asan|test-asan|build-tsan|test-tsan   one half (.ci/run times
#                              each); build-fuzz: only the fuzz targets in build-asan/
# Tests that run the anemone binary as a child run the normal build's (build/cli/anemone, or
# $ANEMONE_TEST_BINARY): the test process is instrumented, the child is not.
set -euo pipefail
cd "$(dirname "$0")/.."
mode="${1:-asan}"
command -v clang++-14 >/dev/null ||
  { echo "sanitize: clang++-14 missing (packages clang-14 libclang-rt-14-dev)" >&2; exit 2; }
export CCACHE_BASEDIR="${CCACHE_BASEDIR:-$PWD}" CCACHE_NOHASHDIR="${CCACHE_NOHASHDIR:-true}"
binary="${ANEMONE_TEST_BINARY:-$PWD/build/cli/anemone}"
jobs="$(nproc)"

# configure DIR FLAGS...: a Debug build type whose own flags are ours (-O1: the tests' trainings
# stay fast enough; line tables are all a sanitizer report needs, and far cheaper than -g).
configure() {
  local dir=$1
  shift
  cmake -S . -B "$dir" -G Ninja -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_COMPILER=clang++-14 \
    -DCMAKE_CXX_FLAGS_DEBUG="-O1 -gline-tables-only -fno-omit-frame-pointer -D_GLIBCXX_ASSERTIONS" \
    -DCMAKE_CXX_FLAGS="$*" -DANEMONE_WITH_QT=OFF -DANEMONE_WITH_MPI=OFF -DANEMONE_BUILD_CLI=OFF \
    -DANEMONE_BUILD_BENCH=OFF \
    -DANEMONE_TEST_BINARY="$binary" "${extra[@]}" >/dev/null
}

asan_suites=(anemone_schema_tests anemone_logger_tests anemone_logger_data_tests
  anemone_analysis_tests anemone_analysis_data_tests anemone_sweeps_tests
  anemone_sample_missions_tests)
fuzzers=(fuzz_line_protocol fuzz_nmea fuzz_toml_configs fuzz_csv_import fuzz_model_file)
build_asan() {
  extra=(-DANEMONE_BUILD_FUZZERS=ON)
  configure build-asan -fsanitize=address,undefined,fuzzer-no-link -fno-sanitize-recover=undefined
  cmake --build build-asan -j "$jobs" $(printf -- '--target %s ' "${asan_suites[@]}" "${fuzzers[@]}")
}
build_asan_fuzzers() {
  extra=(-DANEMONE_BUILD_FUZZERS=ON)
  configure build-asan -fsanitize=address,undefined,fuzzer-no-link -fno-sanitize-recover=undefined
  cmake --build build-asan -j "$jobs" $(printf -- '--target %s ' "${fuzzers[@]}")
}
build_tsan() {
  extra=(-DANEMONE_BUILD_FUZZERS=OFF)
  configure build-tsan -fsanitize=thread
  cmake --build build-tsan -j "$jobs" --target anemone_thread_tests
}

test_asan() {
  [[ -x "$binary" ]] ||
    echo "sanitize: warning: $binary missing; tests that run anemone will fail" >&2
  # Leaks are failures too; UBSan stops at its first report (also -fno-sanitize-recover).
  export ASAN_OPTIONS="detect_leaks=1:strict_string_checks=1:detect_stack_use_after_return=1"
  export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
  ctest --test-dir build-asan --output-on-failure -j "$jobs"
}
test_tsan() {
  export TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1:suppressions=$PWD/scripts/tsan.supp"
  build-tsan/tests/anemone_thread_tests --durations no
}

case "$mode" in
  asan) build_asan && test_asan ;;
  tsan) build_tsan && test_tsan ;;
  build-asan) build_asan ;;
  build-fuzz) build_asan_fuzzers ;;
  test-asan) test_asan ;;
  build-tsan) build_tsan ;;
  test-tsan) test_tsan ;;
  *)
    echo "usage: scripts/sanitize.sh asan|tsan|build-asan|build-fuzz|test-asan|build-tsan|test-tsan" >&2
    exit 2
    ;;
esac
