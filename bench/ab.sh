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
for ((r = 0; r < rounds; ++r)); do
  for b in "$@"; do
    "$b" --benchmark_filter="$filter" --benchmark_min_time=0.3 --benchmark_format=csv 2>/dev/null |
      awk -F, -v b="$b" '/^"/ {print b "\t" $1 "\t" $3}'
  done
done | python3 -c '
import statistics, sys
runs = {}
for line in sys.stdin:
    b, name, t = line.rstrip("\n").split("\t")
    runs.setdefault((name.strip("\""), b), []).append(float(t))
for (name, b), v in sorted(runs.items()):
    print(f"{name:64s} {b:32s} median {statistics.median(v):9.2f}  min {min(v):9.2f}  n={len(v)}")
'
