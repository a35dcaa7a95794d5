#!/usr/bin/env bash
# The Tartan AUV sweep (sample_missions/sweeps/tartan.toml, 480 trials) with N worker threads
# against N MPI ranks on this machine (`mpirun -n N ... --mpi`), in ROUNDS interleaved pairs
# (threads, mpi, threads, mpi, ...: a machine whose load drifts hits both alike): wall time,
# trials per hour, the MPI overhead per pair and over all pairs, the trainers' CPU seconds (equal
# work in both modes: a gap in wall time with equal CPU time is CPU the ranks did not get), and
# the messages and bytes per trial that rank 0 counted.
#
#   bench/sweep_mpi.sh OUT_DIR [N] [MPIRUN_OPTIONS...]     (default N: 2)
#   ROUNDS=3 SPEC=other.toml bench/sweep_mpi.sh ...        (defaults: 2 rounds, tartan.toml)
#
# Every run starts from a copy of one database that already holds the imported and synchronized
# missions, so that they time the same thing (the sweep, from `sweep run` to its summary). Uses
# $ANEMONE (default build/cli/anemone) and ../shared/data/tartan_auv. The load average is printed
# beside each run: measure on an idle machine (no cc1plus / clang processes).
set -euo pipefail
if [[ $# -lt 1 ]]; then
  echo "usage: $0 OUT_DIR [N] [MPIRUN_OPTIONS...]" >&2
  exit 2
fi
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
out="$1"
n="${2:-2}"
shift $(($# >= 2 ? 2 : 1))
anemone="${ANEMONE:-$root/build/cli/anemone}"
spec="${SPEC:-$root/sample_missions/sweeps/tartan.toml}"
rounds="${ROUNDS:-2}"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
mkdir -p "$out"
base="$out/base.db"
rm -f "$base" "$base-wal" "$base-shm"
"$anemone" --db "$base" --quiet sweep plan "$spec" --calibration-epochs 1 >/dev/null  # import, sync
echo "$(nproc) cores; mpirun options: ${*:-(none)}"

run() {  # label db command...
  local label="$1" db="$2"
  shift 2
  rm -f "$db" "$db-wal" "$db-shm"
  "$anemone" --db "$base" backup --out "$db" >/dev/null 2>&1
  local load0 start end from
  load0=$(cut -d' ' -f1-3 /proc/loadavg)
  from=$(date -u +%T)
  start=$(date +%s.%N)
  "$@" >"$out/$label.json"
  end=$(date +%s.%N)
  sqlite3 "$db" "SELECT count(*), total(seconds), total(json_extract(result, '$.train_seconds')),
                        total(json_extract(result, '$.phases.cpu_s'))
                 FROM trials WHERE state IN ('done', 'failed')" |
    awk -F'|' -v wall="$(echo "$end - $start" | bc)" -v n="$n" -v label="$label" \
      -v at="$from-$(date -u +%T)" -v load0="$load0" -v load1="$(cut -d' ' -f1-3 /proc/loadavg)" '{
      printf "%-10s %s %3d trials in %6.1f s: %6.0f trials/h; in trials %6.1f s, epochs %6.1f s, CPU %6.1f s of %6.1f s; load %s -> %s\n",
             label, at, $1, wall, $1 / wall * 3600, $2, $3, $4, wall * n, load0, load1
      print wall > "'"$out"'/" label ".wall" }'
}

for ((i = 1; i <= rounds; i++)); do
  run "threads_$i" "$out/threads_$i.db" \
    "$anemone" --db "$out/threads_$i.db" --quiet sweep run "$spec" --workers "$n" --json
  run "mpi_$i" "$out/mpi_$i.db" \
    mpirun -n "$n" "$@" "$anemone" --db "$out/mpi_$i.db" --quiet sweep run "$spec" --mpi --json
done

python3 - "$out" "$rounds" <<'PY'
import json, sys
out, rounds = sys.argv[1], int(sys.argv[2])
wall = lambda label: float(open(f"{out}/{label}.wall").read())
ts, ms = 0.0, 0.0
for i in range(1, rounds + 1):
    t, m = wall(f"threads_{i}"), wall(f"mpi_{i}")
    ts, ms = ts + t, ms + m
    print(f"pair {i}: MPI overhead {100 * (m - t) / t:+.2f} % ({m:.1f} s against {t:.1f} s)")
j = json.load(open(f"{out}/mpi_{rounds}.json"))["mpi"]
print(f"all pairs: MPI overhead {100 * (ms - ts) / ts:+.2f} % of the threads' wall time "
      f"({3600 * j['trials'] * rounds / ms:.0f} vs {3600 * j['trials'] * rounds / ts:.0f} trials/h)")
print(f"last MPI run: trials by rank {j['trials_by_rank']}; per trial "
      f"{j['messages_per_trial']:.2f} messages, {j['bytes_per_trial']:.0f} bytes "
      f"(sent {j['bytes_sent']} B in {j['messages_sent']} messages, received "
      f"{j['bytes_received']} B in {j['messages_received']}); workers without a trial "
      f"{j['worker_wait_s']:.2f} s; rank 0 writing their results {j['root_store_s']:.2f} s, "
      f"receiving {j['root_receive_s']:.2f} s, idle {j['root_idle_s']:.2f} s")
PY
