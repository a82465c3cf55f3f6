#!/usr/bin/env bash
# Runs the speed suite and writes docs/PERFORMANCE.md:
#   - makes (once; cached in <build>/bench-cache) the scan-scale inputs: igea split to about 1M,
#     4M and 16M vertices, in scanner order (bench/scan_meshes.hpp);
#   - runs the Google Benchmarks (JSON into <build>/bench-results): STREAM triad (the roofline),
#     CSR build, each PSM pass, a whole iteration and smooth(), binary PLY read/write, the
#     baselines, and the peers (OpenMesh, VTK) when built with -DPSM_BENCH_PEERS=ON;
#   - measures the peak memory of a whole smooth per vertex (library and `psm smooth`), each in
#     a process of its own;
#   - writes docs/PERFORMANCE.md with bench/perf_report.py.
# About 25 minutes on 2 cores. Medians of --repetitions runs (default 3), measured side by side
# in one run: the machine may be shared, ratios are the robust figures.
#
# Usage: bench/run.sh [--build DIR] [--repetitions N] [--quick] [--peers]
#   --quick   1M inputs only, 1 repetition (a smoke run of the script; the report says so)
#   --peers   configure the build with PSM_BENCH_PEERS=ON (needs scripts/setup.sh --peers)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=$root/build
reps=3
quick=0
peers=0
while (($#)); do
  case $1 in
    --build) build=$2; shift ;;
    --repetitions) reps=$2; shift ;;
    --quick) quick=1 ;;
    --peers) peers=1 ;;
    *) echo "run.sh: unknown option $1" >&2; exit 1 ;;
  esac
  shift
done
out=$build/bench-results
mkdir -p "$out"
rm -f "$out"/*.json "$out"/*.txt

# The peers' setting is passed either way: a run without --peers turns an earlier run's off again
# (the README's build folder would otherwise keep building them).
flags=(-DCMAKE_BUILD_TYPE=Release -DPSM_BUILD_BENCH=ON)
if ((peers)); then flags+=(-DPSM_BENCH_PEERS=ON); else flags+=(-DPSM_BENCH_PEERS=OFF); fi
cmake -S "$root" -B "$build" -G Ninja "${flags[@]}" > /dev/null
targets=(psm psm_scan_meshes bench_stream bench_mesh bench_psm bench_io bench_baselines)
grep -q "^PSM_BENCH_PEERS:BOOL=ON" "$build/CMakeCache.txt" && targets+=(psm_bench_peers)
cmake --build "$build" --target "${targets[@]}"
b=$build/bench

t0=$(date +%s)
if ((quick)); then
  sizes=(1000000); reps=1
  size_filter='V:1000000/'
else
  sizes=(1000000 4000000 16000000)
  size_filter=''
fi
"$build/bench/psm_scan_meshes" "${sizes[@]}" | tee "$out/inputs.txt"

# Repetitions interleaved at random across the binary's benchmarks: the load of a shared machine
# then falls on the 1- and 2-thread runs alike instead of on whichever ran during a busy spell
# (the 2/1 ratios of one pass moved from 1.74 to 1.95 between runs without it).
run() {  # run NAME BINARY [ARGS...]: one benchmark binary, JSON to $out/NAME.json
  local name=$1 bin=$2; shift 2
  echo "== $name" >&2
  "$bin" --benchmark_repetitions="$reps" --benchmark_report_aggregates_only=true \
    --benchmark_enable_random_interleaving=true \
    --benchmark_out="$out/$name.json" --benchmark_out_format=json "$@" > /dev/null
}
filter() { [ -n "$size_filter" ] && echo "--benchmark_filter=$1.*$size_filter" || echo "--benchmark_filter=$1"; }

run stream "$b/bench_stream"
run mesh "$b/bench_mesh" "$(filter 'BM_BuildMesh|BM_MeshStats')"
run psm "$b/bench_psm" "$(filter 'BM_(Pass|Curvature|Iteration|Smooth|SmoothRobust|NoiseSigma|NormalFilterPass|NormalStage)')"
# Thread scaling at 1M again, the passes alone with more repetitions (9): on this class of shared
# VM one pass's 1-thread time moves by a third between repetitions, more than the 1.8-versus-2
# the 2/1 target asks to tell apart with 3. The report's 2/1 column at 1M and the target use it.
((quick)) && sreps=1 || sreps=9
run scaling "$b/bench_psm" --benchmark_repetitions="$sreps" \
  --benchmark_filter='BM_(Pass|Curvature|Iteration)/.*V:1000000/threads:[12]/order:0/'
run io "$b/bench_io" "$(filter 'Scan')"
run baselines "$b/bench_baselines" --benchmark_filter='BM_(Laplacian|Taubin|Hc|Bilateral|Nim|McfCg)/'
[ -x "$b/psm_bench_peers" ] && run peers "$b/psm_bench_peers"
run stream_after "$b/bench_stream"  # the triad again: how much the machine's load moved

# Peak memory, each size in a process of its own (ru_maxrss is a process high-water mark).
for n in "${sizes[@]}"; do
  echo "== peak memory $n" >&2
  "$b/bench_psm" --benchmark_filter="BM_PeakMemory/$n/" --benchmark_out="$out/peak_$n.json" \
    --benchmark_out_format=json > /dev/null
done
python3 - "$build/cli/psm" "$out" "$build/bench-cache" "${sizes[@]}" <<'PY'
import json, os, resource, subprocess, sys, time
psm, out, cache, sizes = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4:]
lines = open(os.path.join(out, "inputs.txt")).read().splitlines()
rows = []
for line in lines:
    if ":" not in line or not line.split(":")[0].isdigit():
        continue
    n, rest = line.split(":", 1)
    path = rest.split(",")[0].strip()
    target = os.path.join(out, "cli_out.ply")
    t = time.time()
    # A fresh child per size: RUSAGE_CHILDREN is the largest of the waited-for children so far,
    # so each runs in its own python.
    code = ("import resource,subprocess,sys;"
            "subprocess.run(sys.argv[1:],check=True,stdout=subprocess.DEVNULL);"
            "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)")
    kb = int(subprocess.run([sys.executable, "-c", code, psm, "smooth", path, "-o", target, "-q"],
                            check=True, capture_output=True, text=True).stdout)
    rows.append({"nominal": int(n), "file": path, "file_bytes": os.path.getsize(path),
                 "maxrss_kb": kb, "seconds": time.time() - t})
    os.remove(target)
json.dump(rows, open(os.path.join(out, "cli_memory.json"), "w"), indent=1)
PY
t1=$(date +%s)
cat > "$out/run_info.txt" <<INFO
date: $(date -u +%Y-%m-%d)
cpu: $(nproc) cores, $(sed -n 's/^model name\s*: //p' /proc/cpuinfo | head -n 1)
memory: $(free -g | awk '/^Mem:/ {print $2}') GiB
compiler: $(sed -n 's/^CMAKE_CXX_COMPILER:[A-Z]*=//p' "$build/CMakeCache.txt") ($("$(sed -n 's/^CMAKE_CXX_COMPILER:[A-Z]*=//p' "$build/CMakeCache.txt")" --version | head -n 1))
native: $(sed -n 's/^PSM_NATIVE:BOOL=//p' "$build/CMakeCache.txt")
load_before: $(cut -d' ' -f1-3 /proc/loadavg)
repetitions: $reps
scaling_repetitions: $sreps
quick: $quick
seconds: $((t1 - t0))
commit: $(git -C "$root" rev-parse --short HEAD 2>/dev/null || echo unknown)$(git -C "$root" diff --quiet 2>/dev/null || echo " (with uncommitted changes)")
INFO
python3 "$root/bench/perf_report.py" "$out" "$root/docs/PERFORMANCE.md"
echo "bench/run.sh: $((t1 - t0)) s; wrote docs/PERFORMANCE.md"
