#!/usr/bin/env bash
# The accuracy suite (issue 24, item 6): every accuracy case the project holds, each with its
# own protocol, seeds 1-3, in ONE table beside hold and ARX; with --compare, the ratio of each
# case to a previous table, and REGRESSION where a case got more than 5 % worse or stopped
# beating hold or ARX. A change of defaults lands with this table before and after in
# bench/RESULTS.md; one that the comparison flags is not adopted.
#
#   bench/suite.sh OUT_DIR [--compare PREVIOUS.tsv] [TRAIN OPTIONS...]
#
# ANEMONE=... picks the binary (default build/cli/anemone), ANEMONE_DATA_DIR the data (default
# ../shared/data from the repository root). SEEDS="1 2 3" overrides the seeds. SUITE_CASES
# restricts the cases to a list of these names (default: all):
#   tanks       Cascaded Tanks, train on the estimation sequence, free run on the validation
#               sequence (RMSE in V): a single network (`--seed S`) and an ensemble of 16
#               (`--seeds S01-S16`), by bench/cascaded_tanks.sh (MEMBERS=K for K networks);
#   siso        the simulated single-input systems and the two Cascaded Tanks estimation folds
#               of bench/siso_cv.sh (bench/siso_systems.py), free run on each validation part;
#   tartan10    Tartan AUV, leave one file out on files 0-6 (bench/tartan_lofo.sh; files 7-9
#   tartan20    are never read), 10 or 20 Hz, --horizon 5, scored at 5 s; each seed's figure is
#               the RMS over the 7 folds (hold's and ARX's the same way); `tartan` = both;
#   sample5s    sample missions: sysid -> approach, sysid -> transit, transit -> approach,
#               `--rate 10 --horizon 5 --inputs tau_x,tau_z,tau_N --outputs depth,heading`,
#               eval --horizon 5;
#   samplerates the same pairs, `--rate 10 --outputs depth_rate,heading_rate` (rates derived by
#               the synchronizer, docs/sync.md), eval in free run; `sample` = both.
# The sysid pairs run when sample_missions/sysid/ holds control.csv and state.csv (imported
# with sample_rov.toml: the same data for any binary, also one older than the plan), else when
# `anemone simulate --help` lists a sysid plan (simulated, seed 1); otherwise they are skipped
# and say so. TRAIN OPTIONS are appended to every `train` of every case; EVAL_OPTS="..." to
# every `eval` of the cases scored at 5 s (tartan10, tartan20, sample5s), e.g.
# EVAL_OPTS="--predictor input-disturbance".
#
# Writes OUT_DIR/suite.tsv (the table, full precision: the file --compare reads), suite.md (the
# same as Markdown, with the command, binary, wall time per case and load), raw.tsv (every
# eval: case, seed, fold, output, network, hold, ARX), timing.tsv, and per case a directory
# and a log. Progress and timings go to standard error, the table to standard output.
# Exit status: 0, or 3 when --compare flagged a REGRESSION (the table is written either way).
# shellcheck disable=SC2317  # the case functions are called through run_case
set -euo pipefail
usage() {
  echo "usage: $0 OUT_DIR [--compare PREVIOUS.tsv] [TRAIN OPTIONS...]" >&2
  exit 2
}
[[ $# -ge 1 ]] || usage
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
out="$1"
shift
previous=""
if [[ ${1:-} == --compare ]]; then
  [[ $# -ge 2 ]] || usage
  previous="$(cd "$(dirname "$2")" && pwd)/$(basename "$2")"
  [[ -f $previous ]] || { echo "$0: no table $previous" >&2; exit 2; }
  shift 2
fi
train_opts=("$@")
anemone="${ANEMONE:-$root/build/cli/anemone}"
data="${ANEMONE_DATA_DIR:-$root/../shared/data}"
seeds="${SEEDS:-1 2 3}"
members="${MEMBERS:-16}"
all_cases="tanks siso tartan10 tartan20 sample5s samplerates"
cases=""
for c in ${SUITE_CASES:-all}; do
  case $c in
    all) cases+=" $all_cases" ;;
    tartan) cases+=" tartan10 tartan20" ;;
    sample) cases+=" sample5s samplerates" ;;
    tanks | siso | tartan10 | tartan20 | sample5s | samplerates) cases+=" $c" ;;
    *) echo "$0: unknown case '$c' in SUITE_CASES (expected: all tartan sample $all_cases)" >&2; exit 2 ;;
  esac
done
cases+=" "
table="$root/bench/suite_table.py"
py=/usr/bin/python3
[[ -x $py ]] || py=python3
if [[ ! -x "$anemone" ]]; then
  echo "$0: no anemone binary at $anemone (build it, or set ANEMONE)" >&2
  exit 1
fi
anemone="$(cd "$(dirname "$anemone")" && pwd)/$(basename "$anemone")"
export ANEMONE="$anemone" ANEMONE_DATA_DIR="$data"
mkdir -p "$out"
out="$(cd "$out" && pwd)"
raw="$out/raw.tsv"
timing="$out/timing.tsv"
: >"$raw"
printf 'case\tseconds\tnote\n' >"$timing"

log() { echo "suite: $*" >&2; }
want() { [[ $cases == *" $1 "* ]]; }
add() { "$py" "$table" add "$raw" "$@"; }  # CASE METRIC SEED FOLD EVAL_JSON
skip() {  # case reason
  log "$1 skipped: $2"
  printf '%s\t-\tskipped: %s\n' "$1" "$2" >>"$timing"
}
# Runs a sub-script with its output in LOG and, prefixed, on standard error (progress).
logged() {  # name log command...
  local name=$1 file=$2
  shift 2
  "$@" 2>&1 | tee "$file" | sed -u "s/^/  $name: /" >&2
}
# Runs one case (a function that returns non-zero on failure), timed; a failed case is noted
# in timing.tsv and the suite goes on (its exit status is then 1).
failed=0
run_case() {  # name function args...
  local name=$1 t0 s rc=0
  shift
  t0=$(date +%s.%N)
  log "$name: started"
  "$@" || rc=$?
  s=$(awk -v a="$t0" -v b="$(date +%s.%N)" 'BEGIN { printf "%.1f", b - a }')
  if [[ $rc -eq 0 ]]; then
    printf '%s\t%s\t\n' "$name" "$s" >>"$timing"
    log "$name: done in $s s"
  else
    printf '%s\t%s\tFAILED (exit %s, see its log)\n' "$name" "$s" "$rc" >>"$timing"
    log "$name: FAILED (exit $rc) after $s s"
    failed=1
  fi
}

suite_start=$(date +%s)
load_start=$(uptime)
log "binary $anemone, seeds $seeds, cases:$cases"
[[ ${#train_opts[@]} -eq 0 ]] || log "train options: ${train_opts[*]}"
[[ -z ${EVAL_OPTS:-} ]] || log "eval options (5 s cases): $EVAL_OPTS"

# --- Cascaded Tanks: single network and ensemble, free run on the validation sequence ---------
case_tanks() {
  local s
  rm -rf "$out/tanks"
  SEEDS="$seeds" MEMBERS="$members" logged tanks "$out/tanks.log" \
    "$root/bench/cascaded_tanks.sh" "$out/tanks" "${train_opts[@]}" || return 1
  for s in $seeds; do
    add tanks_single "RMSE free run" "$s" 0 "$out/tanks/eval_single_seed$s.json" || return 1
    add "tanks_ensemble$members" "RMSE free run" "$s" 0 "$out/tanks/eval_seed$s.json" || return 1
  done
}
if want tanks; then
  if [[ -f $data/cascaded_tanks/dataBenchmark.csv ]]; then
    run_case tanks case_tanks
  else
    skip tanks "no $data/cascaded_tanks/dataBenchmark.csv"
  fi
fi

# --- Simulated SISO systems (bench/siso_cv.sh), free run, one call per system for its time ----
# SYSTEMS="wh tanks" restricts them (the names of bench/siso_systems.py).
case_siso() {  # dir system
  local s
  SYSTEMS="$2" SEEDS="$seeds" logged "siso_$2" "$out/siso_$2.log" \
    "$root/bench/siso_cv.sh" "$1" "${train_opts[@]}" || return 1
  for s in $seeds; do
    add "siso_$2" "RMSE free run" "$s" 0 "$1/eval_$2_seed$s.json" || return 1
  done
}
if want siso; then
  dir="$out/siso"
  rm -rf "$dir"
  ct=()
  [[ -f $data/cascaded_tanks/dataBenchmark.csv ]] && ct=("$data/cascaded_tanks/dataBenchmark.csv")
  "$py" "$root/bench/siso_systems.py" "$dir/systems" "${ct[@]}"
  for sys_dir in "$dir"/systems/*/; do
    name=$(basename "$sys_dir")
    [[ -z ${SYSTEMS:-} || " $SYSTEMS " == *" $name "* ]] || continue
    run_case "siso_$name" case_siso "$dir" "$name"
  done
fi

# --- Tartan AUV, leave one file out on files 0-6, at 10 and 20 Hz, 5 s ------------------------
case_tartan() {  # rate
  local s k
  rm -rf "$out/tartan$1"
  RATE=$1 SEEDS="$seeds" logged "tartan$1" "$out/tartan$1.log" \
    "$root/bench/tartan_lofo.sh" "$out/tartan$1" "${train_opts[@]}" || return 1
  for s in $seeds; do
    for k in 0 1 2 3 4 5 6; do
      add "tartan_lofo_${1}hz" "RMSE at 5 s" "$s" "$k" "$out/tartan$1/eval_seed${s}_file$k.json" ||
        return 1
    done
  done
}
for rate in 10 20; do
  want "tartan$rate" || continue
  if [[ ! -d $data/tartan_auv ]]; then
    skip "tartan$rate" "no $data/tartan_auv"
    continue
  fi
  run_case "tartan$rate" case_tartan "$rate"
done

# --- Sample missions: sysid -> approach, sysid -> transit, transit -> approach -----------------
if want sample5s || want samplerates; then
  dir="$out/sample"
  rm -rf "$dir"
  mkdir -p "$dir"
  db="$dir/sample.db"
  A() { "$anemone" --db "$db" -q "$@"; }
  # Globals: targs (train), eargs (eval), metric.
  case_sample() {  # name train_mission test_mission
    local name=$1 s model json
    for s in $seeds; do
      model="$dir/${name}_seed$s.model" json="$dir/eval_${name}_seed$s.json"
      A train --mission "$2" "${targs[@]}" --seed "$s" "${train_opts[@]}" --out "$model" \
        >"$dir/train_${name}_seed$s.txt" 2>&1 || { cat "$dir/train_${name}_seed$s.txt" >&2; return 1; }
      rm -f "$model.checkpoint"
      A eval --model "$model" --mission "$3" "${eargs[@]}" --json >"$json" || return 1
      add "$name" "$metric" "$s" 0 "$json" || return 1
      log "$name seed $s: $("$py" -c '
import json, sys
d = json.load(open(sys.argv[1]))
print(", ".join("%s %.4g (hold %.4g, ARX %.4g)" % (c, m["rmse"], d["baselines"]["hold"][c]["rmse"],
      d["baselines"]["arx"][c]["rmse"]) for c, m in d["outputs"].items()))' "$json")"
    done
  }
  A simulate --plan transit --mission transit >/dev/null
  A simulate --plan approach --mission approach >/dev/null
  pairs=()
  # The committed sysid files first: the same data for every binary, so that a binary from
  # before the plan existed gives the sysid cases their "before" figures.
  if [[ -f $root/sample_missions/sysid/control.csv && -f $root/sample_missions/sysid/state.csv ]]; then
    log "sysid: imported from sample_missions/sysid/"
    A import --mapping "$root/sample_missions/mappings/sample_rov.toml" \
      --dir "$root/sample_missions/sysid" --mission sysid >/dev/null
    pairs+=("sysid approach" "sysid transit")
  elif "$anemone" simulate --help | grep -qw sysid; then
    log "sysid: simulate --plan sysid"
    A simulate --plan sysid --mission sysid >/dev/null
    pairs+=("sysid approach" "sysid transit")
  else
    for p in sysid_approach sysid_transit; do
      want sample5s && skip "sample_$p" "no sysid plan in this binary"
      want samplerates && skip "sample_${p}_rates" "no sysid plan in this binary"
    done
  fi
  pairs+=("transit approach")
  for protocol in sample5s samplerates; do
    want $protocol || continue
    # shellcheck disable=SC2054  # the commas are the channel lists
    if [[ $protocol == sample5s ]]; then
      targs=(--rate 10 --horizon 5 --inputs tau_x,tau_z,tau_N --outputs depth,heading)
      # shellcheck disable=SC2206  # EVAL_OPTS: options, split on spaces
      eargs=(--horizon 5 ${EVAL_OPTS:-}) suffix="" metric="RMSE at 5 s"
    else
      targs=(--rate 10 --inputs tau_x,tau_z,tau_N --outputs depth_rate,heading_rate)
      eargs=(--horizon inf) suffix="_rates" metric="RMSE free run"
    fi
    for pair in "${pairs[@]}"; do
      read -r train test <<<"$pair"
      run_case "sample_${train}_$test$suffix" case_sample "sample_${train}_$test$suffix" \
        "$train" "$test"
    done
  done
fi

# --- The table -------------------------------------------------------------------------------
wall=$(($(date +%s) - suite_start))
load_end=$(uptime)
"$py" "$table" table "$raw" "$seeds" "$out/suite_table"
mv "$out/suite_table.tsv" "$out/suite.tsv"
{
  echo "# bench/suite.sh"
  echo
  echo "- command: \`ANEMONE=$anemone SEEDS=\"$seeds\"${EVAL_OPTS:+ EVAL_OPTS=\"$EVAL_OPTS\"} SUITE_CASES=\"${SUITE_CASES:-all}\" bench/suite.sh $out${previous:+ --compare $previous}${train_opts[*]:+ ${train_opts[*]}}\`"
  echo "- binary: \`$("$anemone" --version 2>/dev/null | head -1 || echo "?")\`, sha256 $(sha256sum "$anemone" | cut -c1-16)"
  echo "- wall time: $wall s; load average (1, 5, 15 min) at the start ${load_start##*average: }, at the end ${load_end##*average: }"
  echo "- RMSE in each output's unit; mean over the seeds; bold: the mean beats hold and ARX"
  echo
  cat "$out/suite_table.md"
  echo
  echo "| case | seconds | |"
  echo "|---|---:|---|"
  tail -n +2 "$timing" | awk -F'\t' '{ printf "| %s | %s | %s |\n", $1, $2, $3 }'
} >"$out/suite.md"
rm -f "$out/suite_table.md"
log "total $wall s; table: $out/suite.tsv, $out/suite.md"
cat "$out/suite.md"
if [[ -n $previous ]]; then
  echo
  echo "## Against $previous (new mean / previous mean)"
  echo
  status=0
  "$py" "$table" compare "$out/suite.tsv" "$previous" | tee "$out/compare.txt" || status=$?
  [[ $status -eq 0 ]] || exit "$status"
fi
exit "$failed"
