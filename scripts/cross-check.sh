#!/usr/bin/env bash
# The portable build on arm64 (docs/RELIABILITY.md, "Portability"): cross-compiles the libraries
# without Qt and MPI, their test suites and the anemone binary with Debian's
# g++-aarch64-linux-gnu (cmake/aarch64-linux-gnu.cmake), runs the suites under qemu-user
# (through CMAKE_CROSSCOMPILING_EMULATOR: no binfmt registration needed), then compares one
# training and its evaluation on arm64 with the same run of this machine's build on the generic
# kernels (ANEMONE_SIMD=generic), bit for bit, and by how much they differ when they do.
#   scripts/cross-check.sh            install what is missing, build, test, compare
#   scripts/cross-check.sh compare    the comparison alone (both builds already there)
#   ANEMONE_CROSS_FLAGS="-ffp-contract=off"   extra compiler flags for the analysis library's
#                                     files (the numerics) in the arm64 build, which then goes
#                                     into build-arm64-<flags>/ and builds only the binary: a
#                                     compiler launcher adds them, so every other object is the
#                                     default build's (ccache hits)
#   ANEMONE_CROSS_TESTS="-R analysis" ctest's selection (default: every suite but cli, whose
#                                     tests start processes and timers; its [build] cases run)
# Manual, like scripts/soak.sh: it installs 69 arm64 and cross packages (136 MB to download,
# 601 MB installed; apt also brings 24 host libraries to the arm64 ones' versions, as
# multi-arch requires) and takes far longer than CI's budget allows (the figures are in
# docs/RELIABILITY.md). Needs the native build (scripts/setup.sh) for the comparison.
set -euo pipefail
cd "$(dirname "$0")/.."
mode="${1:-all}"
export CCACHE_BASEDIR="${CCACHE_BASEDIR:-$PWD}" CCACHE_NOHASHDIR="${CCACHE_NOHASHDIR:-true}"
flags="${ANEMONE_CROSS_FLAGS:-}"
build_dir=build-arm64
[[ -z "$flags" ]] || build_dir="build-arm64-$(tr -c 'a-zA-Z0-9\n' '_' <<<"$flags" | sed 's/^_*//')"
native="${ANEMONE_BUILD_DIR:-build}/cli/anemone"
jobs="${ANEMONE_CROSS_JOBS:-$(nproc)}"

# Host tools, and the arm64 builds of the libraries the libraries link (headers-only packages,
# Eigen, nlohmann-json, CLI11, Catch2, are architecture-independent and already installed).
host_packages=(g++-aarch64-linux-gnu qemu-user)
arm64_packages=(libsqlite3-dev libssl-dev libtomlplusplus-dev libfmt-dev libsleef-dev
  libboost-serialization-dev)

install() {
  local missing=() p
  for p in "${host_packages[@]}" "${arm64_packages[@]/%/:arm64}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  ((${#missing[@]} == 0)) && return 0
  local sudo_cmd=()
  [[ $(id -u) -eq 0 ]] || sudo_cmd=(sudo)
  if ! dpkg --print-foreign-architectures | grep -qx arm64; then
    echo "cross-check: adding the arm64 architecture to dpkg" >&2
    "${sudo_cmd[@]}" dpkg --add-architecture arm64
  fi
  echo "cross-check: installing ${missing[*]}" >&2
  "${sudo_cmd[@]}" apt-get update -qq
  # Say which of them the package registry does not serve before apt-get fails on them.
  local unserved=()
  for p in "${missing[@]}"; do
    apt-cache policy "$p" 2>/dev/null | grep -q 'Candidate: [^(]' || unserved+=("$p")
  done
  if ((${#unserved[@]} > 0)); then
    echo "cross-check: the package registry does not serve: ${unserved[*]}" >&2
    exit 2
  fi
  DEBIAN_FRONTEND=noninteractive "${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends \
    "${missing[@]}" >/dev/null
}

build() {
  local launcher=()
  if [[ -n "$flags" ]]; then
    mkdir -p "$build_dir"
    # The flags go after the compiler's own arguments, for analysis/src files only.
    cat >"$build_dir/launcher.sh" <<EOF
#!/usr/bin/env bash
case "\$*" in
  *analysis/src/*) exec ccache "\$@" $flags ;;
  *) exec ccache "\$@" ;;
esac
EOF
    chmod +x "$build_dir/launcher.sh"
    # (The project's CMakeLists.txt sets the launcher to ANEMONE_CCACHE, ccache's path.)
    launcher=(-DANEMONE_CCACHE="$PWD/$build_dir/launcher.sh")
  fi
  cmake -S . -B "$build_dir" -G Ninja -DCMAKE_TOOLCHAIN_FILE=cmake/aarch64-linux-gnu.cmake \
    -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O2 -g1 -DNDEBUG" \
    -DANEMONE_WITH_QT=OFF -DANEMONE_WITH_MPI=OFF -DANEMONE_BUILD_BENCH=OFF "${launcher[@]}" \
    >/dev/null
  if [[ -n "$flags" ]]; then
    cmake --build "$build_dir" -j "$jobs" --target anemone
  else
    cmake --build "$build_dir" -j "$jobs"
  fi
  file "$build_dir/cli/anemone" | grep -q "ARM aarch64" ||
    { echo "cross-check: $build_dir/cli/anemone is not an arm64 binary" >&2; exit 1; }
}

run_tests() {
  local selection
  read -r -a selection <<<"${ANEMONE_CROSS_TESTS:--E ^cli$|^scripts_}"
  ctest --test-dir "$build_dir" --output-on-failure -j "$jobs" "${selection[@]}"
  # What a build without Qt and MPI says of report, plot and sweep run --mpi.
  qemu-aarch64 -L /usr/aarch64-linux-gnu "$build_dir/tests/anemone_cli_tests" "[build]" \
    --durations no
}

# compare: the same training and evaluation on both; prints whether they are identical and the
# largest relative difference of the predictions, the losses and the metrics.
compare() {
  [[ -x "$native" ]] || { echo "cross-check: $native missing; run scripts/setup.sh" >&2; exit 2; }
  local work arm=(qemu-aarch64 -L /usr/aarch64-linux-gnu "$PWD/$build_dir/cli/anemone")
  work="$(mktemp -d)"  # left behind when a step fails, to look into
  # The data, once, natively: both trainings read the same database.
  "$native" -q --db "$work/data.db" simulate --plan sysid --mission sysid --seed 3 \
    --duration 120 >/dev/null
  "$native" -q --db "$work/data.db" sync --mission sysid --rate 10 >/dev/null
  local side
  for side in x86 arm64; do
    local run=("$native")
    [[ "$side" == arm64 ]] && run=("${arm[@]}")
    mkdir -p "$work/$side"
    cp "$work/data.db" "$work/$side/anemone.db"
    local start=$SECONDS
    ANEMONE_SIMD=generic "${run[@]}" -q --db "$work/$side/anemone.db" train --mission sysid \
      --rate 10 --seed 5 --epochs 30 --out "$work/$side/m.model" --json >"$work/$side/train.json"
    ANEMONE_SIMD=generic "${run[@]}" -q --db "$work/$side/anemone.db" eval \
      --model "$work/$side/m.model" --mission sysid --horizon inf --json \
      --export-predictions "$work/$side/predictions.csv" >"$work/$side/eval.json"
    ANEMONE_SIMD=generic "${run[@]}" bench train --samples 4000 --epochs 3 --hidden 12 \
      --seed 7 --json >"$work/$side/bench.json"
    echo "cross-check: $side: train, eval and bench train in $((SECONDS - start)) s" >&2
  done
  python3 - "$work" <<'EOF'
import csv, json, math, sys
work = sys.argv[1]

def numbers(value, prefix=""):
    """Every number of a JSON document, by its path."""
    if isinstance(value, bool):
        return {}
    if isinstance(value, (int, float)):
        return {prefix: float(value)}
    out = {}
    items = value.items() if isinstance(value, dict) else enumerate(value) if isinstance(value, list) else []
    for k, v in items:
        out.update(numbers(v, f"{prefix}/{k}"))
    return out

def rel(a, b):
    if a == b or (math.isnan(a) and math.isnan(b)):
        return 0.0
    return abs(a - b) / max(abs(a), abs(b), 1e-300)

def report(name, x, a):
    keys = sorted(set(x) & set(a))
    diffs = [(rel(x[k], a[k]), k) for k in keys if not k.endswith("_s") and "seconds" not in k
             and "per_second" not in k and "gflops" not in k]
    differing = [d for d in diffs if d[0] > 0]
    worst = max(diffs, default=(0.0, "-"))
    absolute = max((abs(x[k] - a[k]) for _, k in diffs if x[k] == x[k]), default=0.0)
    print(f"{name}: {len(diffs)} numbers, {len(differing)} differ; largest relative difference "
          f"{worst[0]:.3g} ({worst[1]}: {x.get(worst[1], 0):.17g} and {a.get(worst[1], 0):.17g}), "
          f"largest absolute {absolute:.3g}")

for name in ("train.json", "eval.json", "bench.json"):
    x = numbers(json.load(open(f"{work}/x86/{name}")))
    a = numbers(json.load(open(f"{work}/arm64/{name}")))
    report(name, x, a)

def table(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    values = {}
    for i, row in enumerate(rows[1:]):
        for j, cell in enumerate(row):
            try:
                values[f"{i}/{rows[0][j]}"] = float(cell)
            except ValueError:
                pass
    return values

x, a = table(f"{work}/x86/predictions.csv"), table(f"{work}/arm64/predictions.csv")
same = open(f"{work}/x86/predictions.csv", "rb").read() == open(f"{work}/arm64/predictions.csv", "rb").read()
print(f"predictions.csv: {'identical' if same else 'not identical'}")
report("predictions.csv", x, a)
EOF
  rm -rf "$work"
}

case "$mode" in
  all)
    install
    build
    if [[ -z "$flags" ]]; then
      start=$SECONDS
      run_tests
      echo "cross-check: suites under qemu in $((SECONDS - start)) s" >&2
    fi
    compare
    ;;
  compare) compare ;;
  *)
    echo "usage: scripts/cross-check.sh [all|compare]" >&2
    exit 2
    ;;
esac
