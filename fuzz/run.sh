#!/usr/bin/env bash
# fuzz/run.sh SECONDS [TARGET...]: builds the libFuzzer targets (clang, ASan + UBSan, coverage
# on psm_engine and psm_io) and runs each for SECONDS of wall time; TARGET is any of
# ply obj off stl smooth (default: all). Exits non-zero if any target found a crash, a leak,
# a timeout (> 10 s for one input) or an allocation over 512 MB (for inputs of at most 8 kB).
#
# Seeds are made fresh on every run: psm_fuzz_seeds (small generated shapes in every format),
# the committed regressions (fuzz/regressions/<target>/) and, for the readers, the files of
# ../shared/data/invalid (or $PSM_DATA_DIR/invalid) with the matching extension, copied at run
# time (nothing from shared/ is committed). The corpus grows in $PSM_FUZZ_WORK/corpus/<target>
# (default <build>/fuzz-work) and is kept between local runs.
#
# Environment: PSM_FUZZ_BUILD build folder (default build-fuzz; CI reuses build-asan, configured
# with -DPSM_BUILD_FUZZERS=ON), PSM_FUZZ_WORK, PSM_DATA_DIR, PSM_FUZZ_JOBS (targets run at once,
# default the number of CPUs).
# A crash leaves its input in <work>/artifacts/<target>/; reproduce with
#   <build>/fuzz/fuzz_<target> <artifact>
# and, once fixed, copy it into fuzz/regressions/<target>/ (it then runs in ctest as
# fuzz_regressions_<target> and in tests/fuzz_regression_test.cpp).
set -euo pipefail

secs=${1:?usage: fuzz/run.sh SECONDS [ply|obj|off|stl|smooth ...]}
shift
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(ply obj off stl smooth)

root=$(cd "$(dirname "$0")/.." && pwd)
build=${PSM_FUZZ_BUILD:-$root/build-fuzz}
work=${PSM_FUZZ_WORK:-$build/fuzz-work}
data=${PSM_DATA_DIR:-$root/../shared/data}

if [ ! -f "$build/CMakeCache.txt" ]; then
  CC=clang CXX=clang++ cmake -S "$root" -B "$build" -G Ninja \
    -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 \
    -DCMAKE_CXX_FLAGS=-fno-sanitize-recover=all -DPSM_SANITIZE=address,undefined \
    -DPSM_BUILD_FUZZERS=ON -DPSM_BUILD_TESTS=OFF -DPSM_BUILD_BENCH=OFF -DPSM_BUILD_CLI=OFF
fi
cmake --build "$build" --target psm_fuzz_seeds $(printf 'fuzz_%s ' "${targets[@]}")

rm -rf "$work/seeds"
"$build/fuzz/psm_fuzz_seeds" "$work/seeds" > /dev/null
for t in "${targets[@]}"; do
  mkdir -p "$work/seeds/$t" "$work/corpus/$t" "$work/artifacts/$t"
  if [ -d "$root/fuzz/regressions/$t" ]; then
    find "$root/fuzz/regressions/$t" -maxdepth 1 -type f ! -name '.*' -exec cp {} "$work/seeds/$t/" \;
  fi
  case $t in ply|obj|off|stl)
    if [ -d "$data/invalid" ]; then
      find "$data/invalid" -maxdepth 1 -type f -iname "*.$t" -exec cp {} "$work/seeds/$t/" \;
    else
      echo "fuzz: $data/invalid not found; seeding $t without the invalid files"
    fi
  esac
done

export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:allocator_may_return_null=0}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-halt_on_error=1:print_stacktrace=1}
# One libFuzzer process per target, single-threaded, so PSM_FUZZ_JOBS of them (default: the
# number of CPUs) run side by side; each still gets SECONDS of wall time and a core of its own.
jobs=${PSM_FUZZ_JOBS:-$(nproc)}
[[ $jobs =~ ^[1-9][0-9]*$ ]] || { echo "fuzz: PSM_FUZZ_JOBS must be a whole number >= 1, got '$jobs'" >&2; exit 2; }
fuzz_one() {
  local t=$1 log="$work/fuzz_$1.log" start rc=0
  start=$(date +%s)
  "$build/fuzz/fuzz_$t" -max_total_time="$secs" -timeout=10 -malloc_limit_mb=512 \
    -rss_limit_mb=2048 -max_len=8192 -print_final_stats=1 \
    -artifact_prefix="$work/artifacts/$t/" "$work/corpus/$t" "$work/seeds/$t" > "$log" 2>&1 || rc=$?
  echo "$rc $(( $(date +%s) - start ))" > "$work/fuzz_$t.rc"
}
for t in "${targets[@]}"; do
  rm -f "$work/fuzz_$t.rc"
  while [ "$(jobs -rp | wc -l)" -ge "$jobs" ]; do wait -n || true; done
  fuzz_one "$t" &
done
wait
failed=()
for t in "${targets[@]}"; do
  log="$work/fuzz_$t.log"
  read -r rc took < "$work/fuzz_$t.rc" || { rc=1; took=?; }
  runs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' || true)
  cov=$(grep -o 'cov: [0-9]*' "$log" | tail -1 || true)
  echo "fuzz_$t: $took s, ${runs:-?} inputs, ${cov:-cov: ?}, corpus $(ls "$work/corpus/$t" | wc -l) files, exit $rc"
  if [ "$rc" -ne 0 ]; then
    failed+=("$t")
    grep -E 'ERROR|SUMMARY|psm fuzz|Test unit written|deadly|exceeds' "$log" | head -20 || true
    echo "fuzz_$t: full log $log; artifacts in $work/artifacts/$t/"
  fi
done
if [ ${#failed[@]} -gt 0 ]; then
  echo "fuzz: FAILED: ${failed[*]}"
  exit 1
fi
echo "fuzz: ${#targets[@]} target(s), no findings in ${secs} s each"
