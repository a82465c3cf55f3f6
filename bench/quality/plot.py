#!/usr/bin/env python3
"""Plots the quality experiment's error curves (the paper's Figure 6) with gnuplot.

Usage: plot.py RESULTS_DIR [--table main] [--out DIR]

Reads RESULTS_DIR/<table>.csv and <table>_methods.csv (written by psm_quality) and writes one PNG
per mesh and noise level, <mesh>_<level>.png: Ev/e (left) and mean normal error in degrees
(right) against the iteration, one curve per variant, the noisy input at iteration 0. The y axes
stop at the input's error so that the minima stay readable. Needs gnuplot (Debian gnuplot-nox).
"""
import argparse
import csv
import os
import subprocess
from collections import defaultdict

# One colour per method (the same in every plot); further variants of a method are dashed.
COLOURS = {"psm": "#08306b", "laplacian": "#6baed6", "taubin": "#e41a1c", "hc": "#4daf4a",
           "bilateral": "#984ea3", "nim": "#ff7f00", "mcf": "#a65628"}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results")
    ap.add_argument("--table", default="main")
    ap.add_argument("--out", help="PNG folder (default RESULTS_DIR/plots)")
    a = ap.parse_args()
    out = a.out or os.path.join(a.results, "plots")
    os.makedirs(out, exist_ok=True)

    with open(os.path.join(a.results, a.table + "_methods.csv")) as f:
        info = {(r["method"], r["variant"]): r for r in csv.DictReader(f)}
    per_method = defaultdict(int)
    for m, _ in info:
        per_method[m] += 1

    curves = defaultdict(lambda: defaultdict(list))  # (mesh, level) -> (method, variant) -> rows
    with open(os.path.join(a.results, a.table + ".csv")) as f:
        for r in csv.DictReader(f):
            curves[(r["mesh"], r["level"])][(r["method"], r["variant"])].append(
                (int(r["iteration"]), float(r["ev_rel"]), float(r["normal_error_deg"])))

    psm_n = next((int(r["default_iterations"]) for (m, v), r in info.items()
                  if m == "psm" and v == "default"), None)
    for (mesh, level), by_variant in sorted(curves.items()):
        lines, plots, seen = [], [], defaultdict(int)
        for i, (key, rows) in enumerate(sorted(by_variant.items())):
            rows.sort()
            lines.append(f"$d{i} << EOD")
            lines += [f"{k} {ev} {ne}" for k, ev, ne in rows]
            lines.append("EOD")
            method, variant = key
            title = method if per_method[method] == 1 else f"{method} {variant}"
            axis = info.get(key, {}).get("axis")
            if axis:
                title += f" (x = i: {axis})"
            style = (f"lw {3 if method == 'psm' else 1.5} dt {1 + seen[method]} "
                     f"lc rgb '{COLOURS.get(method, 'black')}'")
            seen[method] += 1
            plots.append((i, title.replace("_", "\\_"), style))
        any_rows = next(iter(by_variant.values()))
        ev0, ne0 = any_rows[0][1], any_rows[0][2]
        png = os.path.join(out, f"{mesh}_{level}.png")
        marker = (f"set arrow from {psm_n}, graph 0 to {psm_n}, graph 1 nohead dt 2 lc rgb 'gray'"
                  if psm_n else "")
        script = lines + [
            "set terminal pngcairo size 1400,560 font ',10'",
            f"set output '{png}'",
            "set multiplot layout 1,2 title "
            f"'{mesh.replace('_', ' ')}: normal noise {level} e (seed fixed)"
            f"{'; grey line: PSM default n' if psm_n else ''}'",
            "set grid", "set xlabel 'iteration'", "set key top right font ',9'", marker,
            f"set yrange [0:{ev0 * 1.02}]", "set ylabel 'Ev / e'",
            "plot " + ", ".join(f"$d{i} using 1:2 with lines {w} title '{t}'"
                                for i, t, w in plots),
            f"set yrange [0:{ne0 * 1.02}]", "set ylabel 'mean normal error (deg)'",
            "plot " + ", ".join(f"$d{i} using 1:3 with lines {w} title '{t}'"
                                for i, t, w in plots),
            "unset multiplot",
        ]
        subprocess.run(["gnuplot"], input="\n".join(script), text=True, check=True)
    print(f"plot.py: {len(curves)} PNGs in {out}")


if __name__ == "__main__":
    main()
