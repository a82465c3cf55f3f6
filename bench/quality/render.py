#!/usr/bin/env python3
"""Renders the quality experiment's best results: two strips per mesh and noise level.

Usage: render.py RESULTS_DIR --psm PATH/TO/psm [--table main] [--out DIR]

Reads RESULTS_DIR/<table>_best.csv and <table>_methods.csv (psm_quality --save-best) and writes,
with `psm render`, in <out> (default RESULTS_DIR/plots, next to plot.py's curves):
  <mesh>_<level>_best.png        noisy | PSM default at its default n | the best other method at
                                 its best iteration by mean normal error | the clean reference;
                                 one camera, flat shading (every facet visible, as the normal
                                 error sees it); labels give the mean normal error in degrees
  <mesh>_<level>_best_error.png  PSM | the other method, coloured by each vertex's distance to
                                 the clean mesh (one range for both: 0 to their 99th
                                 percentile); labels give Ev/e
An error map of all four panels would spend its range on the noisy input (and show the reference
as a flat zero), so the shaded strip carries the comparison and the error strip only the two
results.
"""
import argparse
import csv
import os
import subprocess
from collections import defaultdict

# Camera and panel size per mesh (psm render --view, --size): a view showing the features, a
# panel of about the mesh's aspect; others get iso at --size.
VIEWS = {"fandisk": ("140,35", "420x360"), "block": ("iso", "400x340"),
         "octa_flower": ("iso", "400x340"), "casting": ("iso", "440x340"),
         "trim_star": ("iso", "400x340"), "bunny": ("iso", "400x340"),
         "bunny_small": ("iso", "400x340"), "igea": ("front", "400x400"),
         "venus": ("front", "360x420")}
ROLES = ("noisy", "psm", "other", "reference")


def label(row, axis, error=False):
    """The panel label: what the mesh is and its mean normal error (error: its Ev/e). Labels of
    psm render are comma-separated, so none has a comma."""
    role = row["role"]
    if role == "reference":
        return "reference"
    value = (f"Ev/e {float(row['ev_rel']):.3f}" if error
             else f"{float(row['normal_error_deg']):.2f} deg")
    if role == "noisy":
        return f"noisy {value}"
    name = "PSM" if row["method"] == "psm" else row["method"]
    if row["variant"] != "default":
        name += " " + row["variant"].replace(",", " ")
    # NIM's axis is a parameter index, not an iteration count.
    it = ("i=" if axis else "n=") + row["iteration"]
    # "best": the pick is the other method's best iteration by normal error (the error strip
    # shows the same meshes, so its Ev/e need not be that method's best Ev/e: no "best" there).
    return f"{name} {it} {value}" if role == "psm" or error else f"{name} best {it} {value}"


def render(psm, files, labels, png, view, size, threads, extra=()):
    r = subprocess.run([psm, "render", *files, "-o", png, "--labels", ",".join(labels),
                        f"--view={view}", "--size", size, "--threads", threads, *extra],
                       capture_output=True, text=True)
    if r.returncode:
        raise SystemExit(f"render.py: psm render failed for {png}:\n{r.stderr}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results")
    ap.add_argument("--psm", required=True, help="the psm program")
    ap.add_argument("--table", default="main")
    ap.add_argument("--out", help="PNG folder (default RESULTS_DIR/plots)")
    ap.add_argument("--size", default="400x340", help="panel size WxH of meshes not in VIEWS")
    ap.add_argument("--threads", default="2")
    a = ap.parse_args()
    out = a.out or os.path.join(a.results, "plots")
    os.makedirs(out, exist_ok=True)

    with open(os.path.join(a.results, a.table + "_methods.csv")) as f:
        axis = {(r["method"], r["variant"]): r["axis"] for r in csv.DictReader(f)}
    cells = defaultdict(dict)  # (mesh, level) -> role -> row
    with open(os.path.join(a.results, a.table + "_best.csv")) as f:
        for r in csv.DictReader(f):
            cells[(r["mesh"], r["level"])][r["role"]] = r
    made = 0
    for (mesh, level), rows in sorted(cells.items()):
        present = [rows[r] for r in ROLES if r in rows]
        file = {p["role"]: p["file"] if os.path.isabs(p["file"])
                else os.path.join(a.results, p["file"]) for p in present}
        view, size = VIEWS.get(mesh, ("iso", a.size))
        stem = os.path.join(out, f"{mesh}_{level}_best")
        render(a.psm, [file[p["role"]] for p in present],
               [label(p, axis.get((p["method"], p["variant"]))) for p in present],
               stem + ".png", view, size, a.threads)
        made += 1
        results = [p for p in present if p["role"] in ("psm", "other")]
        if results and "reference" in file:
            render(a.psm, [file[p["role"]] for p in results],
                   [label(p, axis.get((p["method"], p["variant"])), error=True) for p in results],
                   stem + "_error.png", view, size, a.threads,
                   ("--error-against", file["reference"]))
            made += 1
    print(f"render.py: {made} strips in {out}")


if __name__ == "__main__":
    main()
