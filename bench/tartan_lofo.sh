#!/usr/bin/env bash
# Leave-one-file-out cross-validation on the Tartan AUV training files 0-6 (issue 12): seven
# folds, each trained on six files and tested on the seventh, at 10 Hz with --horizon 5 and
# scored at 5 s. The held-out test files 7-9 are never read. A second design beside the
# three file pairs of bench/accuracy_cv.sh: every training file is tested once, file 0 (the
# vehicle holding its heading against a steady yaw torque) included.
#
#   bench/tartan_lofo.sh OUT_DIR [TRAIN OPTIONS...]     # ANEMONE=... picks the binary; SEEDS="1 2"
#
# RATE=HZ trains and evaluates on a grid of HZ instead of 10 (bench/suite.sh runs 10 and 20).
# Each fold's eval JSON is kept as OUT_DIR/eval_seed<S>_file<K>.json.
#
# Prints per fold and output the network's RMSE over hold's and over ARX's, then per output the
# mean (largest) ratio and the pooled ratio sqrt(sum of squared network RMSEs / sum of hold's)
# over the folds (below 1: the network wins).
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
if [[ ! -d "$data/tartan_auv" ]]; then
  echo "$0: no $data/tartan_auv" >&2
  exit 1
fi
mkdir -p "$out"
db="$out/lofo.db"
rm -f "$db" "$db-wal" "$db-shm"
A() { "$anemone" --db "$db" -q "$@"; }
for k in 0 1 2 3 4 5 6; do
  rest=$(echo 0123456 | tr -d "$k")
  for pair in "a $rest" "b $k"; do
    read -r side files <<<"$pair"
    sed "s/\[0-6\]/[$files]/g" "$root/sample_missions/mappings/tartan_auv_train.toml" \
      >"$out/tartan_$k$side.toml"
    A import --mapping "$out/tartan_$k$side.toml" --dir "$data/tartan_auv" \
      --mission "tartan_$k$side" >/dev/null
  done
done
rate="${RATE:-10}"
for seed in ${SEEDS:-1 2}; do
  for k in 0 1 2 3 4 5 6; do
    A train --mission "tartan_${k}a" --rate "$rate" --horizon 5 --seed "$seed" "$@" \
      --out "$out/m.model" >/dev/null
    # shellcheck disable=SC2086  # EVAL_OPTS: options, split on spaces
    A eval --model "$out/m.model" --mission "tartan_${k}b" --horizon 5 ${EVAL_OPTS:-} --json |
      tee "$out/eval_seed${seed}_file$k.json" | python3 -c '
import json, sys
d = json.load(sys.stdin)
parts = []
for ch, m in d["outputs"].items():
    n, h, a = m["rmse"], d["baselines"]["hold"][ch]["rmse"], d["baselines"]["arx"][ch]["rmse"]
    parts.append("%s %.3f %.3f %.6g %.6g %.6g" % (ch, n / h, n / a, n, h, a))
print(sys.argv[1], " ".join(parts))' "seed $seed file $k"
  done
done | tee "$out/folds.txt"
echo "output: mean (max) of network/hold, network/arx; pooled over the folds"
python3 - "$out/folds.txt" <<'PY'
import collections, sys
acc = collections.defaultdict(list)
for line in open(sys.argv[1]):
    p = line.split()[4:]
    for i in range(0, len(p), 6):
        acc[p[i]].append([float(x) for x in p[i + 1:i + 6]])
for ch, v in sorted(acc.items()):
    h = [x[0] for x in v]; a = [x[1] for x in v]
    sq = lambda j: sum(x[j] ** 2 for x in v)
    print("%-8s hold %.3f (%.3f)  arx %.3f (%.3f)  pooled: hold %.3f  arx %.3f" % (
        ch, sum(h) / len(h), max(h), sum(a) / len(a), max(a),
        (sq(2) / sq(3)) ** 0.5, (sq(2) / sq(4)) ** 0.5))
PY
