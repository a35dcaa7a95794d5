#!/usr/bin/env bash
# Builds the libFuzzer targets of fuzz/ with clang-14 in the sanitizer build build-asan/ (every
# library with -fsanitize=address,undefined,fuzzer-no-link, assertions on: scripts/sanitize.sh,
# whose test suites share these objects), then runs each for SECONDS (default 10; .ci/run runs
# 10) from a seed corpus of the real files' first lines. A crash stops the script with
# libFuzzer's report and the input in build-asan/crash-*; docs/RELIABILITY.md lists the runs.
#   scripts/fuzz.sh [SECONDS [TARGET...]]     targets: line_protocol nmea toml_configs
#                                             csv_import model_file (default: all)
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-10}"
shift || true
targets=("$@")
((${#targets[@]})) || targets=(line_protocol nmea toml_configs csv_import model_file)
dir=build-asan
scripts/sanitize.sh build-fuzz

# Seeds: the first lines of the real inputs each target reads.
seeds="$dir/seeds"
rm -rf "$seeds"
mkdir -p "$seeds"/{line_protocol,nmea,toml_configs,csv_import,model_file}
head -c 2000 sample_missions/transit/control.csv >"$seeds/csv_import/control.csv"
printf 'seq,t_ms,recv_us,tau_x,tau_z,tau_N\n0,1,2,"3",,inf\n' >"$seeds/csv_import/quoted.csv"
printf '%s\n' '{"stream":"control","t":1000000000.001,"seq":1,"tau_x":1,"tau_z":7.89,"tau_N":-0.19}' \
  '{"stream":"state","t":1e9,"seq":0,"heading":12.5,"depth":null}' >"$seeds/line_protocol/lines"
printf '$YXXDR,D,12.3,M,DEPTH*3B\r\n' >"$seeds/nmea/xdr"
printf '$HEHDT,90.5,T*2A\r\n' >"$seeds/nmea/hdt"
cp sample_missions/vehicles/rov.toml sample_missions/mappings/sample_rov.toml \
  sample_missions/sweeps/small.toml "$seeds/toml_configs/"
if [[ -x build/cli/anemone ]]; then
  tmp="$(mktemp -d)"
  build/cli/anemone --db "$tmp/a.db" --quiet simulate --plan transit --mission t --duration 20 &&
    build/cli/anemone --db "$tmp/a.db" --quiet train --mission t --rate 10 --hidden 2 --epochs 1 \
      --out "$seeds/model_file/small.model" >/dev/null || true
  rm -rf "$tmp"
fi

for t in "${targets[@]}"; do
  mkdir -p "$dir/corpus/$t"
  echo "fuzz: $t for $seconds s" >&2
  (cd "$dir" && "./fuzz/fuzz_$t" -max_total_time="$seconds" -rss_limit_mb=2048 -max_len=65536 \
    -print_final_stats=1 "corpus/$t" "seeds/$t" 2>"fuzz-$t.log") ||
    { tail -40 "$dir/fuzz-$t.log" >&2; echo "fuzz: $t FAILED (input in $dir/crash-*)" >&2; exit 1; }
  grep -E '^stat::number_of_executed_units' "$dir/fuzz-$t.log" | sed "s/^/$t: /"
done
