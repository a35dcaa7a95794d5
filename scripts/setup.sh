#!/usr/bin/env bash
# Sets up a Debian machine: installs the missing packages of scripts/packages.txt
# (scripts/install-packages.sh: no apt-get at all when nothing is missing), then builds.
#   scripts/setup.sh              install, then build everything
#   scripts/setup.sh TARGET...    install, then build only these targets (demo.sh: anemone)
#   ANEMONE_BUILD_DIR=dir         build folder (default: build)
#   ANEMONE_SKIP_INSTALL=1        skip the package step
set -euo pipefail
cd "$(dirname "$0")/.."

[[ "${ANEMONE_SKIP_INSTALL:-0}" == 1 ]] || scripts/install-packages.sh

# reports and logger tests: a locale with decimal commas, what Qt's setlocale(LC_ALL, "") gives a
# Polish user; the tests fail without it rather than run under "C".
if [[ "${ANEMONE_SKIP_INSTALL:-0}" != 1 && $(id -u) -eq 0 ]] &&
  ! locale -a 2>/dev/null | grep -qi '^pl_PL\.utf-\?8$'; then
  localedef -i pl_PL -f UTF-8 pl_PL.UTF-8
fi

# ccache (when installed): paths relative to the checkout, so that another clone or worktree of
# the same sources gets cache hits (the compile commands name absolute paths otherwise).
export CCACHE_BASEDIR="${CCACHE_BASEDIR:-$PWD}" CCACHE_NOHASHDIR="${CCACHE_NOHASHDIR:-true}"

build_dir="${ANEMONE_BUILD_DIR:-build}"
# -O2 with line tables only (-g1): stack traces and profiles keep their file:line, and the
# build is about 30 % faster than with full debug info (-g: 7.8 s against 5.6 s for
# analysis/src/batch_trainer.cpp here), which is most of a fresh CI run.
cmake -S . -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O2 -g1 -DNDEBUG" >/dev/null
targets=()
for t in "$@"; do targets+=(--target "$t"); done
cmake --build "$build_dir" -j "$(nproc)" "${targets[@]}"
