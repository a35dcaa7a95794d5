#!/usr/bin/env bash
# Repeated `anemone bench train` runs (100,000 samples, P = Q = 2, 20 epochs) at hidden 32 and 8
# with 1 and 2 threads, interleaved so that a burst of load from elsewhere hits every case alike.
# Prints, per case, the best and the median over the rounds of the mean seconds per epoch, and the
# fastest single epoch; then the one-to-two-thread ratios of the best and median.
#
#   bench/train_speed.sh [ROUNDS]        # default 7; ANEMONE=... picks the binary
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
anemone="${ANEMONE:-$root/build/cli/anemone}"
rounds="${1:-7}"
if [[ ! -x "$anemone" ]]; then
  echo "$0: no anemone binary at $anemone (build it, or set ANEMONE)" >&2
  exit 1
fi
results="$(mktemp)"
trap 'rm -f "$results" "$results.json"' EXIT
echo "load before: $(cut -d' ' -f1-3 /proc/loadavg)" >&2
for ((r = 1; r <= rounds; ++r)); do
  for hidden in 32 8; do
    for threads in 1 2; do
      # The JSON goes to a file and is read afterwards: a reader started in a pipe would run on
      # the second core while the two-thread case needs it.
      "$anemone" bench train --hidden "$hidden" --P 2 --Q 2 --samples 100000 --epochs 20 \
        --threads "$threads" --json >"$results.json" 2>/dev/null
      python3 -c 'import json, sys; d = json.load(open(sys.argv[1])); print(d["hidden"], d["threads"], d["seconds_per_epoch"], d["min_epoch_s"], d["kernels"])' \
        "$results.json" >>"$results"
    done
  done
done
echo "load after: $(cut -d' ' -f1-3 /proc/loadavg)" >&2
python3 - "$results" <<'PY'
import statistics, sys
rows = [line.split() for line in open(sys.argv[1])]
cases = {}
for hidden, threads, mean, fastest, kernels in rows:
    cases.setdefault((int(hidden), int(threads)), []).append((float(mean), float(fastest)))
print(f"kernels: {rows[0][4]}, {len(rows) // 4} rounds")
print("hidden threads  best s/epoch  median s/epoch  fastest epoch")
for (hidden, threads), v in sorted(cases.items(), key=lambda kv: (-kv[0][0], kv[0][1])):
    means = [m for m, _ in v]
    print(f"{hidden:6d} {threads:7d}  {min(means):12.4f}  {statistics.median(means):14.4f}"
          f"  {min(f for _, f in v):13.4f}")
for hidden in (32, 8):
    one = [m for m, _ in cases[(hidden, 1)]]
    two = [m for m, _ in cases[(hidden, 2)]]
    print(f"hidden {hidden}: 1 -> 2 threads {min(one) / min(two):.2f}x (best), "
          f"{statistics.median(one) / statistics.median(two):.2f}x (median)")
PY
