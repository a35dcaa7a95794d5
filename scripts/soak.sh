#!/usr/bin/env bash
# The reliability loops at chosen counts (docs/RELIABILITY.md): SIGKILLs at random moments of
# short recordings under UDP load, each followed by `check --recover` and PRAGMA
# integrity_check; SIGKILLs at random moments of a small sweep, resumed and compared with an
# uninterrupted run; simulated power cuts under an SQLite VFS shim; SIGKILLs of a random MPI
# rank (rank 0 or a worker) of a small sweep under real `mpirun -n 2` or `-n 3`, rerun and
# compared the same way. CTest (and so CI) runs the same tests with small counts (10, 3, 100
# and 3); the figures in docs/RELIABILITY.md come from
#   scripts/soak.sh [RECORDER_KILLS [SWEEP_KILLS [POWER_CUTS [MPI_KILLS]]]]
# (default: 50 20 2000 20; a count of 0 skips its loop).
# Every loop prints its seed; ANEMONE_SOAK_SEED=N replays a run. Needs a build (scripts/setup.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
build_dir="${ANEMONE_BUILD_DIR:-build}"
recorder_kills="${1:-50}"
sweep_kills="${2:-20}"
power_cuts="${3:-2000}"
mpi_kills="${4:-20}"
for n in "$recorder_kills" "$sweep_kills" "$power_cuts" "$mpi_kills"; do
  [[ "$n" =~ ^[0-9]+$ ]] || { echo "soak: counts are whole numbers, got '$n'" >&2; exit 2; }
done
for t in cli/anemone tests/anemone_cli_tests tests/anemone_logger_tests; do
  [[ -x "$build_dir/$t" ]] || { echo "soak: $build_dir/$t missing; run scripts/setup.sh" >&2; exit 2; }
done
if ((mpi_kills > 0)) && ! command -v mpirun >/dev/null; then
  echo "soak: mpirun missing (Open MPI, scripts/packages.txt)" >&2
  exit 2
fi
export ANEMONE_SOAK_RECORDER_KILLS="$recorder_kills" ANEMONE_SOAK_SWEEP_KILLS="$sweep_kills" \
  ANEMONE_SOAK_POWER_CUTS="$power_cuts" ANEMONE_SOAK_MPI_KILLS="$mpi_kills"

log="$(mktemp)"
trap 'rm -f "$log"' EXIT
summary=()
# run NAME BINARY TAG: runs the tagged tests, keeps their figure lines, fails on a failure.
run() {
  local name=$1 start=$SECONDS
  echo "soak: $name ..." >&2
  if ! "$build_dir/tests/$2" "$3" --durations no >"$log" 2>&1; then
    cat "$log" >&2
    echo "soak: $name FAILED (the seed is in the output above)" >&2
    exit 1
  fi
  while IFS= read -r line; do summary+=("$line ($((SECONDS - start)) s)"); done < <(
    grep -E '^(soak recorder|soak sweep|soak mpi|power cut):' "$log")
}
((recorder_kills == 0)) || run "recorder SIGKILLs" anemone_cli_tests "[record][soak]"
((sweep_kills == 0)) || run "sweep SIGKILLs" anemone_cli_tests "[sweep][soak]~[mpi]"
((power_cuts == 0)) || run "power cuts" anemone_logger_tests "[power]"
# The test sets OMPI_ALLOW_RUN_AS_ROOT (and _CONFIRM) itself: Open MPI refuses root otherwise.
((mpi_kills == 0)) || run "MPI rank SIGKILLs" anemone_cli_tests "[mpi][soak]"
echo "load average at the end: $(cut -d' ' -f1-3 /proc/loadavg) on $(nproc) cores"
printf '%s\n' "${summary[@]}"
