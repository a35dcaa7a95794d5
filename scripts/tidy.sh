#!/usr/bin/env bash
# Runs clang-tidy with the committed .clang-tidy over the library and CLI sources (or the files
# given), with the compile commands of a build (scripts/setup.sh writes them), and prints the
# number of warnings per check. Exit 1 when there is any warning.
#   scripts/tidy.sh                  every .cpp of schema/ logger/ analysis/ sweeps/ reports/ cli/
#   scripts/tidy.sh FILE.cpp...      only these
set -euo pipefail
cd "$(dirname "$0")/.."
build_dir="${ANEMONE_BUILD_DIR:-build}"
tidy="$(command -v clang-tidy || command -v clang-tidy-14 || true)"
[[ -n "$tidy" ]] || { echo "tidy: clang-tidy not found (apt-get install clang-tidy)" >&2; exit 2; }
[[ -f "$build_dir/compile_commands.json" ]] ||
  { echo "tidy: no $build_dir/compile_commands.json; run scripts/setup.sh first" >&2; exit 2; }
if (($# > 0)); then
  files=("$@")
else
  mapfile -t files < <(git ls-files 'schema/*.cpp' 'logger/*.cpp' 'analysis/*.cpp' 'sweeps/*.cpp' \
    'reports/*.cpp' 'cli/*.cpp')
fi
log="$(mktemp)"
trap 'rm -f "$log"' EXIT
# One file per process, as many at once as there are cores; warnings only from our headers
# (HeaderFilterRegex in .clang-tidy).
printf '%s\0' "${files[@]}" |
  xargs -0 -n 1 -P "$(nproc)" "$tidy" -p "$build_dir" --quiet 2>/dev/null >"$log" || true
warnings="$(grep -E '^[^ ].*: warning: ' "$log" | sort -u || true)"
if [[ -z "$warnings" ]]; then
  echo "tidy: ${#files[@]} files, no warnings"
  exit 0
fi
cat "$log"
echo "tidy: ${#files[@]} files, $(wc -l <<<"$warnings") warnings:"
grep -oE '\[[a-zA-Z0-9.,-]+\]$' <<<"$warnings" | sort | uniq -c | sort -rn
exit 1
