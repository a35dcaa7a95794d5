#!/usr/bin/env bash
# Cascaded Tanks benchmark (nonlinearbenchmark.org) from scratch: import the estimation and
# validation sequences, train seed ensembles of the dynamic network on the estimation sequence
# only, simulate each ensemble in free run over the validation input (the mean of its members'
# outputs, `eval --model ... --model ...`) and report the validation RMSE in volts (first 5
# samples = 20 s excluded, the literature's state-initialisation window).
#
#   bench/cascaded_tanks.sh OUT_DIR
#
# "Seed N" (N = 1, 2, 3) is an ensemble of K networks trained with the seeds N*100+1 ..
# N*100+K (seed 1: 101..10K; seed 2: 201..20K; ...), so the three ensembles share no member.
# Uses the `anemone` named by $ANEMONE (default: build/cli/anemone in the repository) and the
# data in ../shared/data (relative to the repository root; $ANEMONE_DATA_DIR overrides). Writes
# OUT_DIR/ct.db, OUT_DIR/model_seed<N>_<j>.model (member j = 1..K of ensemble N),
# OUT_DIR/eval_seed<N>.json and OUT_DIR/predictions_seed<N>.csv (all 1024 validation rows,
# `warmup` = 1 on the first 5, `y_model` = the ensemble's mean output).
#
# The settings below were chosen on the estimation sequence alone (bench/RESULTS.md, section
# Cascaded Tanks, says how): the validation sequence is used only for the numbers printed here.
set -euo pipefail

if [[ $# -ne 1 ]]; then
  echo "usage: $0 OUT_DIR" >&2
  exit 2
fi
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
out="$1"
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
settings=(--inputs u --outputs y --rate 0.25 --init random
  --layers 16:2:2:tanh,16:2:2:tanh,1:2:2:tanh,1:0:0:identity
  --optimizer adam --lr 0.005 --epochs 3000 --patience 500
  --window 400 --train-warmup 50 --batch-windows 1 --val-fraction 0.2 --clip 10)
members=16
seeds=(1 2 3)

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

printf '%-6s %-14s %12s %10s %14s %9s\n' seed "member seeds" "RMSE (V)" samples "mean best ep" seconds
sum=0
for seed in "${seeds[@]}"; do
  t0=$SECONDS
  models=()
  epochs_sum=0
  for ((j = 1; j <= members; ++j)); do
    member_seed=$((seed * 100 + j))
    model="$out/model_seed${seed}_$j.model"
    "$anemone" --db "$db" -q train --mission est "${settings[@]}" --seed "$member_seed" --json \
      --out "$model" >"$out/train_seed${seed}_$j.json"
    rm -f "$model.checkpoint"
    epochs=$(grep -o '"best_epoch": *[0-9]*' "$out/train_seed${seed}_$j.json" | grep -o '[0-9]*$')
    epochs_sum=$((epochs_sum + epochs))
    models+=(--model "$model")
  done
  "$anemone" --db "$db" -q eval "${models[@]}" --mission val --json \
    --export-predictions "$out/predictions_seed$seed.csv" >"$out/eval_seed$seed.json"
  "$anemone" --db "$db" -q eval "${models[@]}" --mission val >"$out/eval_seed$seed.txt"
  rows=$(($(wc -l <"$out/predictions_seed$seed.csv") - 1))
  if [[ $rows -ne 1024 ]]; then
    echo "$0: predictions_seed$seed.csv has $rows rows, expected 1024" >&2
    exit 1
  fi
  read -r rmse n < <(csv_rmse "$out/predictions_seed$seed.csv")
  printf '%-6s %-14s %12s %10s %14s %9s\n' "$seed" "$((seed * 100 + 1))..$((seed * 100 + members))" \
    "$rmse" "$n" "$((epochs_sum / members))" "$((SECONDS - t0))"
  sum=$(awk -v a="$sum" -v b="$rmse" 'BEGIN { printf "%.6f", a + b }')
done
mean=$(awk -v s="$sum" -v n="${#seeds[@]}" 'BEGIN { printf "%.4f", s / n }')
arx=$(table_rmse "$out/eval_seed${seeds[0]}.txt" arx)
echo "mean RMSE over the ensembles (seeds) ${seeds[*]}, $members networks each: $mean V"
echo "ARX (anemone, orders by AIC, same protocol): $arx V"
echo "published: GRU 0.396, NARX 0.413, NLSS2 0.343, ARX 0.685 V; dynoNet WH here 0.405/0.292/0.302 V"
echo "total $((SECONDS - start)) s"
