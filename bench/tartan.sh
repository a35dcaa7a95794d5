#!/usr/bin/env bash
# Tartan AUV pool run: train on files 0 to 6, evaluate on the held-out files 7 to 9 at horizons
# 2 s, 5 s and inf, beside the hold, training-mean and ARX baselines; once with position outputs
# (depth, heading) and once with rate outputs (depth_rate, heading_rate, derived by the
# synchronizer from the names). Training: `--horizon 5` and otherwise the documented defaults.
# Evaluation: simulation (free run) and, when the binary has it, prediction mode (online
# adaptation to the measured outputs, eval --mode prediction).
#
#   bench/tartan.sh OUT_DIR
#
# Uses the `anemone` named by $ANEMONE (default: build/cli/anemone in the repository) and the
# data in ../shared/data (relative to the repository root; $ANEMONE_DATA_DIR overrides).
# $TRAIN_ARGS (default: empty, i.e. the defaults) is appended to both `train` commands, for
# comparisons against the defaults (e.g. TRAIN_ARGS="--optimizer lbfgs"). Writes
# OUT_DIR/tartan.db, the models, one eval text report per case (eval_*.txt) and the table
# OUT_DIR/table.txt, which it also prints, with the same numbers as Markdown in OUT_DIR/table.md.
set -euo pipefail

if [[ $# -ne 1 ]]; then
  echo "usage: $0 OUT_DIR" >&2
  exit 2
fi
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
out="$1"
anemone="${ANEMONE:-$root/build/cli/anemone}"
data="${ANEMONE_DATA_DIR:-$root/../shared/data}/tartan_auv"
rate=10

if [[ ! -x "$anemone" ]]; then
  echo "$0: no anemone binary at $anemone (build it, or set ANEMONE)" >&2
  exit 1
fi
for k in 0 9; do
  if [[ ! -f "$data/wrench_$k.csv" || ! -f "$data/navigation_state_$k.csv" ]]; then
    echo "$0: the Tartan AUV data are missing: no $data/wrench_$k.csv or navigation_state_$k.csv" >&2
    exit 1
  fi
done

mkdir -p "$out"
db="$out/tartan.db"
rm -f "$db" "$db-wal" "$db-shm"
start=$SECONDS
"$anemone" --db "$db" -q import --mapping "$root/sample_missions/mappings/tartan_auv_train.toml" \
  --dir "$data" --mission tartan_train >/dev/null
"$anemone" --db "$db" -q import --mapping "$root/sample_missions/mappings/tartan_auv_test.toml" \
  --dir "$data" --mission tartan_test >/dev/null

modes=(simulation)
if "$anemone" eval --help | grep -q 'prediction'; then modes+=(prediction); fi

table="$out/table.txt"
printf '%-9s %-11s %-7s %-14s %-13s %10s %8s\n' outputs mode horizon model channel RMSE "fit %" \
  >"$table"
for kind in position rate; do
  if [[ $kind == position ]]; then outputs=depth,heading; else outputs=depth_rate,heading_rate; fi
  model="$out/$kind.model"
  "$anemone" --db "$db" -q train --mission tartan_train --rate "$rate" \
    --inputs tau_x,tau_z,tau_N --outputs "$outputs" --horizon 5 --out "$model" \
    ${TRAIN_ARGS:-} >"$out/train_$kind.txt"
  for mode in "${modes[@]}"; do
    for horizon in 2 5 inf; do
      report="$out/eval_${kind}_${mode}_$horizon.txt"
      "$anemone" --db "$db" -q eval --model "$model" --mission tartan_test --mode "$mode" \
        --horizon "$horizon" >"$report"
      # The eval table: model, output, RMSE, NRMSE, fit %, max |e|, unit. The baselines do not
      # depend on the mode; they are listed with the simulation rows only.
      awk -v kind="$kind" -v mode="$mode" -v h="$horizon" '
        NR > 2 && NF >= 7 && $1 != "FLAG:" {
          if (mode != "simulation" && $1 != "network") next
          printf "%-9s %-11s %-7s %-14s %-13s %10s %8s\n", kind, mode, h, $1, $2, $3 " " $7, $5
        }' "$report" >>"$table"
    done
  done
done
cat "$table"
# The issue's target in one line per channel: the network at 5 s against hold and ARX. A
# non-finite network RMSE (a diverged online run prints nan) never counts as a win.
echo "5 s horizon, network against hold and ARX (RMSE):"
awk '$3 == 5 && $1 == "position" {
  key = $2 " " $5; v[$4 " " key] = $6; if ($4 == "network") order[++n] = key
} END {
  for (i = 1; i <= n; ++i) {
    split(order[i], p, " "); k = order[i]
    net = v["network " k]; hold = v["hold simulation " p[2]]; arx = v["arx simulation " p[2]]
    wins = net ~ /^[0-9.]+$/ && net + 0 < hold + 0 && net + 0 < arx + 0
    printf "  %-10s %-8s network %s  hold %s  arx %s  -> %s\n", p[1], p[2], net, hold, arx,
      wins ? "beats both" : "does not beat both"
  }
}' "$table"
# The same numbers as the Markdown table of bench/RESULTS.md (RMSE / fit %, bold where the
# network beats both hold and ARX), in OUT_DIR/table.md.
awk '
  NR > 1 { key = $2 " " $3 " " $4 " " $5; rmse[key] = $6; fit[key] = $8; unit[$5] = $7 }
  function cell(key, bold,   s) {
    if (!(key in rmse)) return "-"
    s = rmse[key] " / " fit[key] " %"
    return bold ? "**" s "**" : s
  }
  function net(mode, h, c,   key, x) {
    key = mode " " h " network " c
    x = rmse[key]
    return cell(key, x ~ /^[0-9.]+$/ && x + 0 < rmse["simulation " h " hold " c] + 0 &&
                     x + 0 < rmse["simulation " h " arx " c] + 0)
  }
  END {
    print "| outputs | horizon | network (sim.) | network (prediction) | hold | training mean | ARX |"
    print "|---|---:|---:|---:|---:|---:|---:|"
    split("depth heading depth_rate heading_rate", channels, " ")
    split("2 5 inf", horizons, " ")
    for (i = 1; i <= 4; ++i) for (j = 1; j <= 3; ++j) {
      c = channels[i]; h = horizons[j]
      printf "| %s (%s) | %s | %s | %s | %s | %s | %s |\n", c, unit[c], h == "inf" ? "inf" : h " s",
        net("simulation", h, c), net("prediction", h, c), cell("simulation " h " hold " c, 0),
        cell("simulation " h " training_mean " c, 0), cell("simulation " h " arx " c, 0)
    }
  }' "$table" >"$out/table.md"
echo "Markdown table: $out/table.md"
echo "total $((SECONDS - start)) s"
