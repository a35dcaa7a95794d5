#!/usr/bin/env bash
# Session 10's L-BFGS polish prototype (bench/RESULTS.md, "Session 10"), as a stand-in for the
# anemone binary of the bench scripts: `train` runs as given, then once more as a warm start of
# its own model with `--optimizer lbfgs --epochs ${POLISH:-100}` (every parameter trained, the
# best epoch kept on the validation tail, the start counted as epoch 0), written to the same
# --out; every other command passes through.
#
#   ANEMONE="$PWD/bench/lbfgs_polish.sh" bench/siso_cv.sh OUT_DIR
#   ANEMONE="$PWD/bench/lbfgs_polish.sh" bench/accuracy_cv.sh OUT_DIR
set -u
real="${ANEMONE_REAL:-$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)/build/cli/anemone}"
args=("$@")
is_train=0 out="" skip=0
for ((i = 0; i < ${#args[@]}; i++)); do
  [[ ${args[i]} == train ]] && is_train=1
  [[ ${args[i]} == --out ]] && out=${args[i + 1]}
  [[ ${args[i]} == --warm-start || ${args[i]} == --seeds ]] && skip=1
done
if [[ $is_train == 0 || $skip == 1 || -z $out ]]; then exec "$real" "$@"; fi
"$real" "$@" || exit $?
mv "$out" "$out.base"
# A warm start without architecture options trains the model's own network (docs/cli.md).
"$real" "$@" --warm-start "$out.base" --optimizer lbfgs --epochs "${POLISH:-100}" >/dev/null
