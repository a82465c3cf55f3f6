#!/usr/bin/env bash
# Side-by-side timing of two or more builds of bench_psm (or any Google Benchmark binary): runs
# each binary in turn, ROUNDS times, alternating, and prints per benchmark and binary the median
# and minimum real time over the rounds. Alternating rounds spread the load of a shared machine
# over all binaries, so the ratio of medians is the robust figure; one run of each is not.
#
# Usage: bench/ab.sh FILTER ROUNDS BIN1 BIN2 [BIN...]
#   e.g. cp build/bench/bench_psm /tmp/before; (change, rebuild)
#        bench/ab.sh 'BM_Pass/update/V:1000000/threads:[12]/order:0' 5 /tmp/before build/bench/bench_psm
# The scan-scale inputs come from PSM_BENCH_CACHE (default build/bench-cache, made by bench/run.sh).
set -euo pipefail
if (($# < 3)); then
  sed -n '2,10p' "$0" >&2
  exit 2
fi
filter=$1
rounds=$2
shift 2
root=$(cd "$(dirname "$0")/.." && pwd)
export PSM_BENCH_CACHE=${PSM_BENCH_CACHE:-$root/build/bench-cache}
# JSON, not CSV: Google Benchmark's CSV reporter aborts when benchmarks of one run have
# different counters (e.g. BM_NormalStage and BM_SmoothRobust in one filter).
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
n=0
for ((r = 0; r < rounds; ++r)); do
  for b in "$@"; do
    if ! "$b" --benchmark_filter="$filter" --benchmark_min_time=0.3 --benchmark_format=json \
      >"$tmp/$n.json" 2>"$tmp/err"; then
      echo "ab.sh: $b failed:" >&2
      tail -n 5 "$tmp/err" >&2
      exit 1
    fi
    printf '%s\n' "$b" >"$tmp/$n.bin"
    n=$((n + 1))
  done
done
python3 - "$tmp" "$n" <<'EOF'
import json, statistics, sys
d, n = sys.argv[1], int(sys.argv[2])
runs = {}
for k in range(n):
    b = open(f"{d}/{k}.bin").read().strip()
    text = open(f"{d}/{k}.json").read()
    for bm in json.loads(text)["benchmarks"] if text.strip() else []:
        if bm.get("run_type", "iteration") != "iteration" or bm.get("error_occurred"):
            continue
        runs.setdefault((bm["name"], b), []).append(float(bm["real_time"]))
if not runs:
    sys.exit("ab.sh: no benchmark of these binaries matched the filter")
for (name, b), v in sorted(runs.items()):
    print(f"{name:64s} {b:32s} median {statistics.median(v):9.2f}  min {min(v):9.2f}  n={len(v)}")
EOF
