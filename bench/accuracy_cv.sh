#!/usr/bin/env bash
# Cross-validation of train settings on training data only (issue 12: defaults are chosen here,
# never on a test set). Held-out test data (Tartan files 7-9, the `approach` mission, the
# Cascaded Tanks validation sequence) are never read.
#
#   bench/accuracy_cv.sh OUT_DIR [TRAIN OPTIONS...]
#
# Folds, each trained at 10 Hz with --horizon 5 and evaluated at 5 s, seeds 1 and 2:
# - Tartan training files 0-6 as three pairs: train on five files, test on the other two
#   ([01234] -> [56], [01256] -> [34], [03456] -> [12]; the mappings are tartan_auv_train.toml
#   with its globs changed);
# - the simulator: transit (seed 1) -> transit seed 2, transit -> transit seed 3, transit seed 2
#   -> transit seed 3 (new realizations of the training plan, not the approach).
# Prints each fold's network RMSE over hold's and over ARX's per output, then the mean and the
# largest ratio per group (below 1: the network wins).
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
mkdir -p "$out"
db="$out/cv.db"
rm -f "$db" "$db-wal" "$db-shm"
A() { "$anemone" --db "$db" -q "$@"; }

A simulate --plan transit --mission transit >/dev/null
for s in 2 3; do A simulate --plan transit --mission "transit$s" --seed "$s" >/dev/null; done
folds=("transit transit2" "transit transit3" "transit2 transit3")
if [[ -d "$data/tartan_auv" ]]; then
  for pair in "f1 01234 56" "f2 01256 34" "f3 03456 12"; do
    read -r f a b <<<"$pair"
    for side in a b; do
      files=$([[ $side == a ]] && echo "$a" || echo "$b")
      sed "s/\[0-6\]/[$files]/g" "$root/sample_missions/mappings/tartan_auv_train.toml" \
        >"$out/tartan_$f$side.toml"
      A import --mapping "$out/tartan_$f$side.toml" --dir "$data/tartan_auv" \
        --mission "tartan_$f$side" >/dev/null
    done
    folds+=("tartan_${f}a tartan_${f}b")
  done
else
  echo "$0: no $data/tartan_auv: simulator folds only" >&2
fi

for seed in 1 2; do
  for fold in "${folds[@]}"; do
    read -r train test <<<"$fold"
    A train --mission "$train" --rate 10 --horizon 5 --seed "$seed" "$@" --out "$out/m.model" \
      >/dev/null
    A eval --model "$out/m.model" --mission "$test" --horizon 5 --json | python3 -c '
import json, sys
d = json.load(sys.stdin)
parts = []
for ch, m in d["outputs"].items():
    n = m["rmse"]
    parts.append("%s %.3f %.3f" % (ch, n / d["baselines"]["hold"][ch]["rmse"],
                                   n / d["baselines"]["arx"][ch]["rmse"]))
print(sys.argv[1], " ".join(parts))' "$train->$test"
  done
done | tee "$out/folds.txt"
echo "group output: mean (max) of network/hold, network/arx"
python3 - "$out/folds.txt" <<'PY'
import collections, sys
acc = collections.defaultdict(list)
for line in open(sys.argv[1]):
    p = line.split()
    group = "tartan" if p[0].startswith("tartan") else "simulator"
    for i in range(1, len(p), 3):
        acc[(group, p[i])].append((float(p[i + 1]), float(p[i + 2])))
for (group, ch), v in sorted(acc.items()):
    h = [x[0] for x in v]; a = [x[1] for x in v]
    print("%-9s %-8s hold %.3f (%.3f)  arx %.3f (%.3f)" % (group, ch, sum(h) / len(h), max(h),
                                                          sum(a) / len(a), max(a)))
PY
