#!/usr/bin/env bash
# The Tartan AUV sweep (sample_missions/sweeps/tartan.toml, 480 trials) with N worker threads
# against N MPI ranks on this machine (`mpirun -n N ... --mpi`): wall time, trials per hour, the
# MPI overhead, and the messages and bytes per trial that rank 0 counted.
#
#   bench/sweep_mpi.sh OUT_DIR [N] [MPIRUN_OPTIONS...]     (default N: 2)
#
# Both runs start from a copy of one database that already holds the imported and synchronized
# missions, so that they time the same thing (the sweep, from `sweep run` to its summary). Uses
# $ANEMONE (default build/cli/anemone) and ../shared/data/tartan_auv. Measure on an idle machine:
# the load average is printed beside each run.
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
spec="$root/sample_missions/sweeps/tartan.toml"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
mkdir -p "$out"
base="$out/base.db"
rm -f "$base" "$base-wal" "$base-shm"
"$anemone" --db "$base" --quiet sweep plan "$spec" --calibration-epochs 1 >/dev/null  # import, sync

run() {  # label db command...
  local label="$1" db="$2"
  shift 2
  rm -f "$db" "$db-wal" "$db-shm"
  "$anemone" --db "$base" backup --out "$db" >/dev/null
  echo "== $label, start $(date -u +%FT%TZ), load $(cut -d' ' -f1-3 /proc/loadavg)"
  local start end
  start=$(date +%s.%N)
  "$@" >"$out/$label.json"
  end=$(date +%s.%N)
  echo "   end $(date -u +%FT%TZ), load $(cut -d' ' -f1-3 /proc/loadavg)"
  sqlite3 "$db" "SELECT count(*), total(seconds), total(json_extract(result, '$.train_seconds'))
                 FROM trials WHERE state IN ('done', 'failed')" |
    awk -F'|' -v wall="$(echo "$end - $start" | bc)" -v n="$n" -v label="$label" '{
      printf "   %s: %d trials in %.1f s wall: %.0f trials/h; training %.1f s of %.1f s (%.2f %% not training)\n",
             label, $1, wall, $1 / wall * 3600, $3, wall * n, 100 * (wall * n - $3) / (wall * n)
      print wall > "'"$out"'/" label ".wall" }'
}

run "threads_$n" "$out/threads.db" \
  "$anemone" --db "$out/threads.db" --quiet sweep run "$spec" --workers "$n" --json
run "mpi_$n" "$out/mpi.db" \
  mpirun -n "$n" "$@" "$anemone" --db "$out/mpi.db" --quiet sweep run "$spec" --mpi --json

python3 - "$out" "$n" <<'EOF'
import json, sys
out, n = sys.argv[1], sys.argv[2]
t = float(open(f"{out}/threads_{n}.wall").read())
m = float(open(f"{out}/mpi_{n}.wall").read())
j = json.load(open(f"{out}/mpi_{n}.json"))["mpi"]
print(f"   MPI overhead: {100 * (m - t) / t:.2f} % of the threads' wall time "
      f"({3600 * j['trials'] / m:.0f} vs {3600 * j['trials'] / t:.0f} trials/h)")
print(f"   rank 0 trained {j['trials_rank0']} of {j['trials']} trials; per trial "
      f"{j['messages_per_trial']:.2f} messages, {j['bytes_per_trial']:.0f} bytes "
      f"(sent {j['bytes_sent']} B in {j['messages_sent']} messages, received "
      f"{j['bytes_received']} B in {j['messages_received']})")
EOF
