#!/usr/bin/env bash
# Makes the README figures from the real meshes in ../shared/data (or $PSM_DATA_DIR):
#   docs/img/fandisk_strip.png   noisy | PSM | other method | reference, whole fandisk
#   docs/img/fandisk_crease.png  the same four, zoomed on the stepped creases (cf. the paper's
#                                Figure 5)
#   docs/img/fandisk_error.png   distance to the reference, one colour range for all panels
# The fandisk gets Gaussian noise of 0.3 mean edge lengths along the vertex normals (seed 1),
# then is smoothed by PSM (the paper's method, `--variant paper`, its defaults) and by
# $OTHER_METHOD (default: the uniform Laplacian) with the defaults of `psm smooth`. Every step is deterministic, so the PNGs are reproducible byte for
# byte with the same psm build.
#
# Usage: docs/make_figures.sh            (after building psm into build/)
#        PSM=build-rel/cli/psm OTHER_METHOD=bilateral docs/make_figures.sh
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
psm="${PSM:-$root/build/cli/psm}"
data="${PSM_DATA_DIR:-$root/../shared/data}"
other="${OTHER_METHOD:-laplacian}"
out="$root/docs/img"

[ -x "$psm" ] || { echo "make_figures: no psm program at $psm (build it, or set PSM)" >&2; exit 1; }
"$psm" --help 2>/dev/null | grep -q "^  render" ||
  { echo "make_figures: $psm has no render command (rebuild it)" >&2; exit 1; }
[ -f "$data/fandisk.ply" ] || { echo "make_figures: $data/fandisk.ply not found (set PSM_DATA_DIR)" >&2; exit 1; }
case "$other" in
  laplacian) other_label=Laplacian ;; taubin) other_label=Taubin ;; hc) other_label=HC ;;
  bilateral) other_label=bilateral ;; nim) other_label=NIM ;; mcf) other_label=MCF ;;
  *) echo "make_figures: OTHER_METHOD must be a psm smooth --method other than psm" >&2; exit 1 ;;
esac

tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
mkdir -p "$out"

ref="$data/fandisk.ply"
"$psm" noise "$ref" -o "$tmp/noisy.ply" --sigma 0.3 --direction normal --seed 1
"$psm" smooth "$tmp/noisy.ply" -o "$tmp/psm.ply" --variant paper --quiet
"$psm" smooth "$tmp/noisy.ply" -o "$tmp/other.ply" --method "$other" --quiet
for m in noisy psm other; do
  echo "make_figures: $m against the reference:"
  "$psm" eval "$ref" "$tmp/$m.ply" | grep -E "ev_rel|normal_error_deg"
done

meshes=("$tmp/noisy.ply" "$tmp/psm.ply" "$tmp/other.ply" "$ref")
labels="noisy,PSM,$other_label,reference"
# The view shows the fan, the vanishing ridge and the stepped cylinder; orthographic, flat
# shading (every facet visible, as the normal error sees it).
view=140,35

"$psm" render "${meshes[@]}" -o "$out/fandisk_strip.png" --labels "$labels" \
    --view "$view" --size 400x340
# The stepped creases around the cylinder and the corner where they meet the side, 3 model
# units wide (the fandisk is about 4.8 x 5.2 x 2.7).
"$psm" render "${meshes[@]}" -o "$out/fandisk_crease.png" --labels "$labels" \
    --view "$view" --size 300x300 --zoom 2.9,13.9,-1.3,3.0
"$psm" render "${meshes[@]}" -o "$out/fandisk_error.png" --labels "$labels" \
    --view "$view" --size 300x255 --error-against "$ref"

for f in fandisk_strip fandisk_crease fandisk_error; do
  bytes=$(stat -c %s "$out/$f.png")
  echo "make_figures: wrote docs/img/$f.png ($((bytes / 1024)) KB)"
  [ "$bytes" -le 300000 ] || echo "make_figures: warning: $f.png is over 300 KB" >&2
done
