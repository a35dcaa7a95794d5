#!/usr/bin/env bash
# The accuracy targets of issue 12 with train's defaults, on the held-out data (nothing is chosen
# here: bench/accuracy_cv.sh is where settings are compared, on training data only).
#
#   bench/accuracy.sh OUT_DIR [TRAIN OPTIONS...]
#
# 1. Sample missions (the README's example): train on `transit`, evaluate on `approach`,
#    10 Hz, --horizon 5, seeds 1-3.
# 2. Tartan AUV: files 0-6 train, 7-9 test, 10 Hz, --horizon 5, seeds 1-3.
# 3. Cascaded Tanks: train --inputs u --outputs y --rate 0.25 with the defaults, seeds 1-3,
#    free-run simulation on the validation sequence (eval's default warm-up: 5 samples).
# Prints one line per run: the network's RMSE beside hold's and ARX's, per output.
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
maps="$root/sample_missions/mappings"
mkdir -p "$out"
db="$out/accuracy.db"
rm -f "$db" "$db-wal" "$db-shm"
A() { "$anemone" --db "$db" -q "$@"; }

A simulate --plan transit --mission transit >/dev/null
A simulate --plan approach --mission approach >/dev/null
have_data=0
if [[ -d "$data/tartan_auv" && -d "$data/cascaded_tanks" ]]; then
  have_data=1
  A import --mapping "$maps/tartan_auv_train.toml" --dir "$data/tartan_auv" --mission tartan_train >/dev/null
  A import --mapping "$maps/tartan_auv_test.toml" --dir "$data/tartan_auv" --mission tartan_test >/dev/null
  A import --mapping "$maps/cascaded_tanks_est.toml" --dir "$data/cascaded_tanks" --mission est >/dev/null
  A import --mapping "$maps/cascaded_tanks_val.toml" --dir "$data/cascaded_tanks" --mission val >/dev/null
else
  echo "$0: no $data/tartan_auv or cascaded_tanks: only the sample missions" >&2
fi

# eval --json -> "output: network (hold, arx)" per output channel, RMSE in the channel's unit.
summary() {
  python3 -c '
import json, sys
d = json.load(sys.stdin)
parts = []
for ch, m in d["outputs"].items():
    h = d["baselines"]["hold"][ch]["rmse"]; a = d["baselines"]["arx"][ch]["rmse"]; n = m["rmse"]
    mark = "beats both" if n < h and n < a else ("beats hold" if n < h else ("beats arx" if n < a else "loses"))
    parts.append("%s %.4f (hold %.4f, arx %.4f: %s)" % (ch, n, h, a, mark))
print("; ".join(parts))'
}

run() {  # name train_mission test_mission "train args" "eval args"
  local name=$1 train=$2 test=$3 targs=$4 eargs=$5 seed
  shift 5
  for seed in 1 2 3; do
    local model="$out/${name}_seed$seed.model"
    # shellcheck disable=SC2086
    A train --mission "$train" $targs --seed "$seed" "$@" --out "$model" >/dev/null
    rm -f "$model.checkpoint"
    printf '%-8s seed %s: ' "$name" "$seed"
    # shellcheck disable=SC2086
    A eval --model "$model" --mission "$test" $eargs --json | summary
  done
}

start=$SECONDS
run sample transit approach "--rate 10 --horizon 5" "--horizon 5" "$@"
if [[ $have_data == 1 ]]; then
  run tartan tartan_train tartan_test "--rate 10 --horizon 5" "--horizon 5" "$@"
  run tanks est val "--inputs u --outputs y --rate 0.25" "" "$@"
fi
echo "total $((SECONDS - start)) s"
