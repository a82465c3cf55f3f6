#!/usr/bin/env bash
# Regenerates the quality experiment end to end: builds psm_quality (Release, build-quality/),
# runs PSM's calibration sweep and the comparison of every method, plots the error curves and
# writes docs/QUALITY.md. About 80 minutes on 2 shared cores (sweep 43, comparison 35;
# docs/QUALITY.md gives the last run's times).
#
# Usage: bench/quality/run.sh [--no-sweep] [--meshes a,b,...] [--threads N] [--out DIR]
#   --no-sweep  keep the existing sweep.csv (the calibration part takes about half the time)
#   --meshes    meshes of the comparison (default: all nine of ../shared/data)
# Needs gnuplot for the plots (scripts/setup.sh installs it); the rest needs only the build.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
build=$root/build-quality
out=$build/quality
threads=2
sweep=1
meshes=fandisk,block,octa_flower,casting,trim_star,bunny,bunny_small,igea,venus
# The calibration set: every kind except the two large scans, which stay out as a check.
sweep_meshes=fandisk,block,octa_flower,casting,trim_star,bunny_small,venus
while (($#)); do
  case $1 in
    --no-sweep) sweep=0 ;;
    --meshes) meshes=$2; shift ;;
    --threads) threads=$2; shift ;;
    --out) out=$2; shift ;;
    *) echo "run.sh: unknown option $1" >&2; exit 1 ;;
  esac
  shift
done
mkdir -p "$out"
info=$out/run_info.txt
now() { date +%s; }
t0=$(now)

[ -f "$build/CMakeCache.txt" ] || cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build "$build" --target psm_quality
bin=$build/bench/quality/psm_quality
t1=$(now)

if ((sweep)); then
  "$bin" --table sweep --meshes "$sweep_meshes" --iterations 30 --threads "$threads" \
    --out "$out" 2> "$out/sweep.log"
  tail -n 1 "$out/sweep.log"
fi
t2=$(now)
"$bin" --table main --meshes "$meshes" --threads "$threads" --out "$out" 2> "$out/main.log"
tail -n 1 "$out/main.log"
t3=$(now)

python3 "$root/bench/quality/plot.py" "$out"
t4=$(now)
# The sweep's own time, from its log (also when this run reused it).
sweep_s=$(sed -n 's/^psm_quality: .*, \([0-9]*\) s; results.*/\1/p' "$out/sweep.log" 2>/dev/null \
  || true)
cat > "$info" <<INFO
date: $(date -u +%Y-%m-%d)
cpu: $(nproc) cores, $(sed -n 's/^model name\s*: //p' /proc/cpuinfo | head -n 1)
threads: $threads
build_seconds: $((t1 - t0))
sweep_seconds: ${sweep_s:-?}
main_seconds: $((t3 - t2))
plot_seconds: $((t4 - t3))
total_seconds: $((t4 - t0 + (sweep ? 0 : ${sweep_s:-0})))
INFO
python3 "$root/bench/quality/report.py" "$out" --out "$root/docs/QUALITY.md"
echo "run.sh: results in $out, plots in $out/plots, report docs/QUALITY.md ($((t4 - t0)) s)"
