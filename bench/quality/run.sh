#!/usr/bin/env bash
# Regenerates the quality experiment end to end: builds psm_quality (Release, build-quality/),
# runs PSM's calibration sweep and the comparison of every method, plots the error curves, renders
# each mesh's best results (noisy | PSM | best other method | reference, with the psm program)
# and writes docs/QUALITY.md. About 80 minutes on 2 shared cores (sweep 43, comparison 35;
# docs/QUALITY.md gives the last run's times).
#
# Usage: bench/quality/run.sh [--no-sweep] [--no-renders] [--meshes a,b,...] [--threads N]
#                             [--out DIR] [--report FILE] [--build DIR]
#   --no-sweep    keep the existing sweep.csv (the calibration part takes about half the time)
#   --no-renders  no meshes of the best results (psm_quality --save-best) and no strips
#                 (render.py); removes those of an earlier run from DIR
#   --meshes      meshes of the comparison (default: all nine of ../shared/data)
#   --report      where report.py writes (default docs/QUALITY.md; use another file for a
#                 partial run)
#   --build       the CMake build folder (default build-quality/; configured if new); DIR
#                 defaults to its quality/ subfolder
# Needs gnuplot for the plots (scripts/setup.sh installs it); the rest needs only the build.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
build=$root/build-quality
out=
threads=2
sweep=1
renders=1
report=$root/docs/QUALITY.md
meshes=fandisk,block,octa_flower,casting,trim_star,bunny,bunny_small,igea,venus
# The calibration set: every kind except the two large scans, which stay out as a check.
sweep_meshes=fandisk,block,octa_flower,casting,trim_star,bunny_small,venus
while (($#)); do
  case $1 in
    --no-sweep) sweep=0 ;;
    --no-renders) renders=0 ;;
    --report) report=$2; shift ;;
    --build) build=$2; shift ;;
    --meshes) meshes=$2; shift ;;
    --threads) threads=$2; shift ;;
    --out) out=$2; shift ;;
    *) echo "run.sh: unknown option $1" >&2; exit 1 ;;
  esac
  shift
done
out=${out:-$build/quality}
mkdir -p "$out"
info=$out/run_info.txt
now() { date +%s; }
t0=$(now)

[ -f "$build/CMakeCache.txt" ] || cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release
if ((renders)); then
  cmake --build "$build" --target psm_quality psm
  save=(--save-best)
else
  cmake --build "$build" --target psm_quality
  save=()
  rm -rf "$out/main_best.csv" "$out/meshes" "$out"/plots/*_best.png "$out"/plots/*_best_error.png
fi
bin=$build/bench/quality/psm_quality
t1=$(now)

if ((sweep)); then
  "$bin" --table sweep --meshes "$sweep_meshes" --iterations 30 --threads "$threads" \
    --out "$out" 2> "$out/sweep.log"
  tail -n 1 "$out/sweep.log"
fi
t2=$(now)
"$bin" --table main --meshes "$meshes" --threads "$threads" --out "$out" "${save[@]}" \
  2> "$out/main.log"
tail -n 1 "$out/main.log"
t3=$(now)

python3 "$root/bench/quality/plot.py" "$out"
# The README's error-curve figure is this run's fandisk plot at 0.3 e.
if [ -f "$out/plots/fandisk_0.3.png" ]; then
  cp "$out/plots/fandisk_0.3.png" "$root/docs/img/fandisk_error_curves_0.3.png"
fi
if ((renders)); then
  python3 "$root/bench/quality/render.py" "$out" --psm "$build/cli/psm" --threads "$threads"
fi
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
if ((!sweep)); then
  echo "note: The calibration sweep was reused from an earlier run (--no-sweep; its time is that run's); this run itself took $((t4 - t0)) s." >> "$info"
fi
python3 "$root/bench/quality/report.py" "$out" --out "$report"
echo "run.sh: results in $out, plots and renders in $out/plots, report $report ($((t4 - t0)) s)"
