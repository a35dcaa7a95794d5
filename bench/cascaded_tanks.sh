#!/usr/bin/env bash
# Cascaded Tanks benchmark (nonlinearbenchmark.org) from scratch: import the estimation and
# validation sequences, train on the estimation sequence only with train's defaults (which
# choose their recipe by cross-validation on the estimation data: docs/engine.md, "Recipes"),
# simulate in free run over the validation input and report the validation RMSE in volts (first
# 5 samples = 20 s excluded, the literature's state-initialisation window, eval's default).
#
#   bench/cascaded_tanks.sh OUT_DIR [TRAIN OPTIONS...]
#
# The options are appended to every `train` (bench/suite.sh passes its own through). SEEDS="1 2 3"
# and MEMBERS=16 (the networks per ensemble) override the defaults below, for cheaper runs.
#
# Per seed N (1, 2, 3): a single network (`train --seed N`) and an ensemble of K networks in one
# file (`train --seeds N01-N16` for K = 16: seeds N*100+1 .. N*100+K, so the three ensembles
# share no member; eval and predict use the mean of their outputs). Uses the `anemone` named by
# $ANEMONE (default: build/cli/anemone in the repository) and the data in ../shared/data
# (relative to the repository root; $ANEMONE_DATA_DIR overrides). Writes OUT_DIR/ct.db,
# OUT_DIR/single_seed<N>.model, OUT_DIR/ensemble_seed<N>.model, OUT_DIR/eval_seed<N>.json (the
# ensemble's), OUT_DIR/predictions_seed<N>.csv (the ensemble's, all 1024 validation rows,
# `warmup` = 1 on the first 5, `y_model` = the ensemble's mean output) and
# OUT_DIR/predictions_single_seed<N>.csv (the single network's).
#
# Nothing here is tuned: the defaults were chosen on training data only (bench/RESULTS.md,
# "Recipes"); the validation sequence is used only for the numbers printed here.
set -euo pipefail

if [[ $# -lt 1 ]]; then
  echo "usage: $0 OUT_DIR [TRAIN OPTIONS...]" >&2
  exit 2
fi
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
out="$1"
shift
anemone="${ANEMONE:-$root/build/cli/anemone}"
data="${ANEMONE_DATA_DIR:-$root/../shared/data}/cascaded_tanks"

if [[ ! -x "$anemone" ]]; then
  echo "$0: no anemone binary at $anemone (build it, or set ANEMONE)" >&2
  exit 1
fi
if [[ ! -f "$data/dataBenchmark.csv" ]]; then
  echo "$0: the Cascaded Tanks data are missing: no $data/dataBenchmark.csv" >&2
  exit 1
fi

mkdir -p "$out"
db="$out/ct.db"
rm -f "$db" "$db-wal" "$db-shm"

# Chosen settings (bench/RESULTS.md: seed-ensemble CV on two estimation-only folds): two layers
# of 16 tanh dynamic neurons, then one tanh dynamic neuron and a static linear output neuron (a
# saturating output, like the level sensor's 10 V clip), P = Q = 2 in the dynamic layers, no
# input layer; windows of 400 samples with a 50-sample warm-up, one window per Adam step; early
# stopping on the last 20 % of the estimation sequence. Each reported "seed" is the mean of
# `members` networks (K = 16: the smallest K within 0.01 V of the best fold CV of K up to 48).
# `--init random`: the recipe was chosen by that CV with random starts (before the linear start
# existed), and is kept as chosen.
settings=(--inputs u --outputs y --rate 0.25 "$@")
members="${MEMBERS:-16}"
read -r -a seeds <<<"${SEEDS:-1 2 3}"

start=$SECONDS
"$anemone" --db "$db" -q import --mapping "$root/sample_missions/mappings/cascaded_tanks_est.toml" \
  --dir "$data" --mission est >/dev/null
"$anemone" --db "$db" -q import --mapping "$root/sample_missions/mappings/cascaded_tanks_val.toml" \
  --dir "$data" --mission val >/dev/null

# RMSE over the rows a predictions CSV marks as evaluated (warmup = 0), recomputed from the file.
csv_rmse() {
  awk -F, 'NR == 1 { for (i = 1; i <= NF; ++i) col[$i] = i; next }
           $col["warmup"] == 0 { e = $col["y_model"] - $col["y"]; s += e * e; n++ }
           END { if (n == 0) exit 1; printf "%.4f %d\n", sqrt(s / n), n }' "$1"
}
# One number from the eval's text table: the RMSE column of the row named $2.
table_rmse() { awk -v name="$2" '$1 == name && $2 == "y" { print $3 }' "$1"; }

# Evaluates $1 (a model file) on the validation sequence into $2 (predictions CSV) and $3 (eval
# JSON); prints the RMSE recomputed from the CSV and the evaluated rows.
evaluate() {
  "$anemone" --db "$db" -q eval --model "$1" --mission val --json --export-predictions "$2" >"$3"
  local rows=$(($(wc -l <"$2") - 1))
  if [[ $rows -ne 1024 ]]; then
    echo "$0: $2 has $rows rows, expected 1024" >&2
    exit 1
  fi
  csv_rmse "$2"
}
recipe() { python3 -c 'import json, sys; print(json.load(open(sys.argv[1])).get("recipe", {}).get("chosen", "-"))' "$1"; }

printf '%-5s %-8s %-12s %10s %8s %8s\n' seed model "seeds" "RMSE (V)" recipe seconds
single_sum=0
ensemble_sum=0
for seed in "${seeds[@]}"; do
  t0=$SECONDS
  model="$out/single_seed$seed.model"
  "$anemone" --db "$db" -q train --mission est "${settings[@]}" --seed "$seed" --json \
    --out "$model" >"$out/train_single_seed$seed.json"
  rm -f "$model.checkpoint"
  read -r rmse _ < <(evaluate "$model" "$out/predictions_single_seed$seed.csv" \
    "$out/eval_single_seed$seed.json")
  printf '%-5s %-8s %-12s %10s %8s %8s\n' "$seed" single "$seed" "$rmse" \
    "$(recipe "$out/train_single_seed$seed.json")" "$((SECONDS - t0))"
  single_sum=$(awk -v a="$single_sum" -v b="$rmse" 'BEGIN { printf "%.6f", a + b }')

  t0=$SECONDS
  first=$((seed * 100 + 1))
  last=$((seed * 100 + members))
  model="$out/ensemble_seed$seed.model"
  "$anemone" --db "$db" -q train --mission est "${settings[@]}" --seeds "$first-$last" --json \
    --out "$model" >"$out/train_ensemble_seed$seed.json"
  read -r rmse n < <(evaluate "$model" "$out/predictions_seed$seed.csv" "$out/eval_seed$seed.json")
  printf '%-5s %-8s %-12s %10s %8s %8s\n' "$seed" ensemble "$first..$last" "$rmse" \
    "$(recipe "$out/train_ensemble_seed$seed.json")" "$((SECONDS - t0))"
  ensemble_sum=$(awk -v a="$ensemble_sum" -v b="$rmse" 'BEGIN { printf "%.6f", a + b }')
done
"$anemone" --db "$db" -q eval --model "$out/single_seed${seeds[0]}.model" --mission val \
  >"$out/eval_seed${seeds[0]}.txt"
single=$(awk -v s="$single_sum" -v n="${#seeds[@]}" 'BEGIN { printf "%.4f", s / n }')
ensemble=$(awk -v s="$ensemble_sum" -v n="${#seeds[@]}" 'BEGIN { printf "%.4f", s / n }')
arx=$(table_rmse "$out/eval_seed${seeds[0]}.txt" arx)
echo "mean RMSE over seeds ${seeds[*]} ($n validation samples each): single network $single V, ensembles of $members $ensemble V"
echo "ARX (anemone, orders by AIC, same protocol): $arx V"
echo "published: GRU 0.396, NARX 0.413, NLSS2 0.343, ARX 0.685 V; dynoNet WH here 0.405/0.292/0.302 V"
echo "total $((SECONDS - start)) s"
