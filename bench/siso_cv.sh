#!/usr/bin/env bash
# train's defaults on single-input single-output systems against the ARX baseline that `eval`
# prints (issue 12: "on every SISO benchmark, train with its defaults beats ARX in free-run
# simulation"). The systems are simulated by bench/siso_systems.py (known dynamics, 500 to 65,000
# training samples, periods 1 ms to 4 s) plus the two estimation-only folds of Cascaded Tanks
# (its validation sequence is never read), so defaults can be chosen here without a test set.
#
#   bench/siso_cv.sh OUT_DIR [TRAIN OPTIONS...]        # ANEMONE=... picks the binary
#
# Per system and seed (1, 2): `train --mission est --inputs u --outputs y --rate R` (R = 1 /
# period) plus the options given, `eval --mission val` in free run with its default warm-up;
# prints the RMSE, ARX's, their ratio (below 1: the network wins), the best epoch, the wall
# time and the loss that chose the epoch (validation tail), then the mean and largest ratio.
# Each eval JSON is kept as OUT_DIR/eval_<system>_seed<S>.json (bench/suite.sh reads them).
set -euo pipefail
if [[ $# -lt 1 ]]; then
  echo "usage: $0 OUT_DIR [TRAIN OPTIONS...]" >&2
  exit 2
fi
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
out="$1"
shift
anemone="${ANEMONE:-$root/build/cli/anemone}"
data="${ANEMONE_DATA_DIR:-$root/../shared/data}"
seeds="${SEEDS:-1 2}"
systems="${SYSTEMS:-}"  # a subset, e.g. SYSTEMS="ctA ctB tanks" (default: every system)
mkdir -p "$out"
ct=()
[[ -f "$data/cascaded_tanks/dataBenchmark.csv" ]] && ct=("$data/cascaded_tanks/dataBenchmark.csv")
[[ -d "$out/systems" ]] || python3 "$root/bench/siso_systems.py" "$out/systems" "${ct[@]}"
db="$out/siso.db"
if [[ ! -f "$db" ]]; then
  for dir in "$out"/systems/*/; do
    name=$(basename "$dir")
    for part in est val; do
      "$anemone" --db "$db" -q import --mapping "$dir/$part.toml" --dir "$dir" \
        --mission "${name}_$part" >/dev/null
    done
  done
fi

for dir in "$out"/systems/*/; do
  name=$(basename "$dir")
  [[ -z "$systems" || " $systems " == *" $name "* ]] || continue
  period=$(sed -n 's/^row_time = { period_s = \(.*\) }$/\1/p' "$dir/est.toml" | head -1)
  rate=$(python3 -c "print(repr(1 / $period))")
  for seed in $seeds; do
    start=$(date +%s.%N)
    "$anemone" --db "$db" -q train --mission "${name}_est" --inputs u --outputs y --rate "$rate" \
      --seed "$seed" "$@" --out "$out/m.model" --json >"$out/train.json"
    end=$(date +%s.%N)
    "$anemone" --db "$db" -q eval --model "$out/m.model" --mission "${name}_val" --json |
      tee "$out/eval_${name}_seed$seed.json" | python3 -c '
import json, sys
d, t = json.load(sys.stdin), json.load(open(sys.argv[3]))
n, a = d["outputs"]["y"]["rmse"], d["baselines"]["arx"]["y"]["rmse"]
print("%-8s %s %10.5g %10.5g %6.3f %5s %6.1f %10.4g" % (sys.argv[1], sys.argv[2], n, a, n / a,
      t.get("best_epoch", "?"), float(sys.argv[4]), t.get("best_loss", float("nan"))))' "$name" "$seed" "$out/train.json" \
      "$(echo "$end - $start" | bc)"
  done
done | tee "$out/results.txt"
awk '{ r = $5; s += r; n++; if (r > m) m = r; if (r >= 1) lost++ }
     END { printf "network / ARX: mean %.3f, largest %.3f, %d of %d runs not better than ARX\n",
                  s / n, m, lost, n }' "$out/results.txt"
