#!/usr/bin/env bash
# The anemone binary without Qt and without MPI (-DANEMONE_WITH_QT=OFF -DANEMONE_WITH_MPI=OFF:
# what a companion computer without a desktop or a cluster builds) into build-minimal/, and the
# cli suite's [build] tests on it: report, plot and `sweep run --mpi` say that they are not in
# this build. CI runs it after the main build: every object but the few files that ask which
# parts are built (cli/CMakeLists.txt) is the main build's, so ccache serves them.
#   ANEMONE_MINIMAL_DIR=dir   build folder (default: build-minimal)
set -euo pipefail
cd "$(dirname "$0")/.."
export CCACHE_BASEDIR="${CCACHE_BASEDIR:-$PWD}" CCACHE_NOHASHDIR="${CCACHE_NOHASHDIR:-true}"
dir="${ANEMONE_MINIMAL_DIR:-build-minimal}"
# The main build's flags (scripts/setup.sh), so that its objects are ccache hits.
cmake -S . -B "$dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O2 -g1 -DNDEBUG" -DANEMONE_WITH_QT=OFF \
  -DANEMONE_WITH_MPI=OFF -DANEMONE_BUILD_BENCH=OFF >/dev/null
cmake --build "$dir" -j "${ANEMONE_MINIMAL_JOBS:-$(nproc)}" --target anemone anemone_cli_tests
"$dir/tests/anemone_cli_tests" "[build]" --durations no
