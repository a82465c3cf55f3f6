#!/usr/bin/env python3
"""Writes docs/QUALITY.md from the quality experiment's CSV files (python3 stdlib only).

Usage: report.py RESULTS_DIR [--out docs/QUALITY.md]

Reads, in RESULTS_DIR (written by psm_quality and run.sh):
  main.csv, main_methods.csv, main_meshes.csv, main_timing.csv   the comparison (required)
  sweep.csv, sweep_meshes.csv                                    PSM's calibration grid (optional)
  run_info.txt                                                   "key: value" lines (optional)
  plots/<mesh>_<level>[_best|_best_error].png   plot.py, render.py: linked when present
"""
import argparse
import csv
import os
from collections import defaultdict

# What each mesh of ../shared/data is (data/README.md); other meshes print without a kind.
KINDS = {
    "fandisk": "CAD", "block": "CAD", "octa_flower": "CAD", "trim_star": "CAD",
    "casting": "CAD, uneven sampling", "bunny": "scan, open", "bunny_small": "scan",
    "igea": "scan, large", "venus": "scan, low-poly",
}
MESH_ORDER = list(KINDS)
DEFAULT_PSM = "tau=0.5,lambda=0.2,kernel=heat,cond=printed"  # engine/psm.hpp, as a sweep name


def read_csv(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def read_curves(path):
    """(mesh, level, method, variant) -> {iteration: (ev_rel, normal_deg)}."""
    curves = defaultdict(dict)
    for r in read_csv(path):
        curves[(r["mesh"], r["level"], r["method"], r["variant"])][int(r["iteration"])] = (
            float(r["ev_rel"]), float(r["normal_error_deg"]))
    return curves


def best(curve, m):
    """(value, iteration) of the lowest metric m (0: Ev/e, 1: normal) over iterations >= 1;
    the earliest on ties."""
    return min((v[m], k) for k, v in curve.items() if k >= 1)


def mesh_key(name):
    return (MESH_ORDER.index(name) if name in MESH_ORDER else len(MESH_ORDER), name)


def ev(v):
    return f"{v:.4f}"


def deg(v):
    return f"{v:.2f}"


def table(header, rows):
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return out + [""]


class Results:
    def __init__(self, d):
        self.curves = read_curves(os.path.join(d, "main.csv"))
        self.methods = read_csv(os.path.join(d, "main_methods.csv"))
        self.meshes = {r["mesh"]: r for r in read_csv(os.path.join(d, "main_meshes.csv"))}
        self.timing = read_csv(os.path.join(d, "main_timing.csv"))
        sweep = os.path.join(d, "sweep.csv")
        self.sweep = read_curves(sweep) if os.path.exists(sweep) else {}
        info = os.path.join(d, "run_info.txt")
        self.info = {}
        if os.path.exists(info):
            for line in open(info):
                k, _, v = line.partition(":")
                self.info[k.strip()] = v.strip()
        self.cells = sorted({(m, l) for m, l, _, _ in self.curves},
                            key=lambda c: (mesh_key(c[0]), float(c[1])))
        self.levels = sorted({l for _, l in self.cells}, key=float)
        self.n = max(max(c) for c in self.curves.values())
        self.default_n = {(r["method"], r["variant"]): int(r["default_iterations"])
                          for r in self.methods}

    def variants(self):
        return [(r["method"], r["variant"]) for r in self.methods]

    def label(self, method, variant):
        return method if variant == "default" else f"{method} {variant}"


def protocol(R):
    out = ["## Protocol", ""]
    out += [
        f"- **Meshes**: the real meshes of `../shared/data` (binary PLY; `data/README.md`), clean"
        " meshes as the reference:", ""]
    out += table(["mesh", "kind", "vertices", "faces", "mean edge e", "boundary edges"],
                 [(m, KINDS.get(m, ""), r["vertices"], r["faces"], r["mean_edge"],
                   r["boundary_edges"]) for m, r in sorted(R.meshes.items(),
                                                           key=lambda x: mesh_key(x[0]))])
    out += [
        "- **Noise** (SPEC 3, `psm::add_noise`): Gaussian, sigma = level x e (e: mean edge length"
        " of the clean mesh), along the area-weighted unit vertex normal, seed 1. The draw at"
        " vertex i is a pure function of (seed, i), so every level uses the same pattern scaled,"
        f" and any thread count gives the same input. Levels: {', '.join(R.levels)} e"
        " (0.1 is the paper's).",
        "- **Metrics** (SPEC 3, `psm::Evaluator`, one per clean mesh; one-sided, since Hausdorff"
        " is not reported): **Ev/e**, Belyaev and Ohtake's Ev (area-weighted RMS of the exact"
        " distance from each smoothed vertex to the closest point of the clean triangles) divided"
        " by e; **normal error**, the mean over faces (matched by index) of the angle between the"
        " smoothed and the clean face normal, in degrees.",
        f"- **Curves**: every variant runs iterations 1..{R.n} on the same noisy input and is"
        " measured after each iteration (iteration 0 is the noisy input). Iterative methods are"
        " stepped incrementally (n iterations cost n steps): PSM through `psm_step`, the"
        " stateless baselines by chaining one-iteration calls, HC (which keeps its input) by"
        " reading its output at each progress callback; `tests/quality_test.cpp` checks that each"
        " reproduces a direct n-iteration call bitwise. NIM is not iterative: its axis is a"
        " parameter sweep (below).",
        "- **Best iteration**: for each metric separately, the iteration in 1..n with the lowest"
        " value (the earliest on ties); the two metrics may peak at different iterations. It is an"
        " oracle: choosing it needs the clean mesh. **At default n** is what a user gets without"
        " tuning: the method's engine default iteration count (PSM: `kDefaultIterations`).",
        "",
    ]
    out += ["Methods and variants (the table in `bench/quality/methods.cpp`; SPEC 4 defaults):",
            ""]
    out += table(["method", "variant", "parameters", "default n", "iteration axis"],
                 [(r["method"], r["variant"], r["description"],
                   r["default_iterations"] if r["default_iterations"] != "0" else "-",
                   r["axis"] or "iterations") for r in R.methods])
    return out


def summary(R):
    out = ["## Summary: PSM against the best baseline", "",
           "Per mesh and level: the noisy input; PSM with its defaults at its default iteration"
           " count and at its best iteration; the best baseline (lowest error of any non-PSM"
           " variant at its best iteration) for each metric. Cells read Ev/e / normal error"
           " (deg); *iteration* in italics.", ""]
    psm_n = R.default_n.get(("psm", "default"), 0)
    for level in R.levels:
        rows = []
        for mesh, l in R.cells:
            if l != level:
                continue
            psm = R.curves.get((mesh, level, "psm", "default"))
            if not psm:
                continue
            base = [(R.label(m, v), R.curves[(mesh, level, m, v)]) for m, v in R.variants()
                    if m not in NOT_VERTEX_BASED and (mesh, level, m, v) in R.curves]
            be = min((best(c, 0) + (n,) for n, c in base))
            bn = min((best(c, 1) + (n,) for n, c in base))
            pe, pn = best(psm, 0), best(psm, 1)
            d = psm.get(psm_n, (float("nan"),) * 2)
            rows.append((mesh, f"{ev(psm[0][0])} / {deg(psm[0][1])}",
                         f"{ev(d[0])} / {deg(d[1])}",
                         f"{ev(pe[0])} *{pe[1]}* / {deg(pn[0])} *{pn[1]}*",
                         f"{ev(be[0])} ({be[2]} *{be[1]}*)", f"{deg(bn[0])} ({bn[2]} *{bn[1]}*)",
                         f"{be[0] / d[0]:.2f} / {bn[0] / d[1]:.2f}"))
        out += [f"### Noise {level} e", ""]
        out += table(["mesh", "input", f"PSM default, n = {psm_n}", "PSM best",
                      "best baseline Ev/e", "best baseline normal", "baseline / PSM(n) ratio"],
                     rows)
    out += ["A ratio above 1: PSM at its default count beats the best baseline even with the"
            " baseline's iteration chosen by the oracle.", ""]
    return out


# Methods that are not baselines of the vertex-based comparison (issue 8's target is the best
# vertex-based method; normal filtering is the higher reference, compared on its own).
NOT_VERTEX_BASED = ("psm", "normal-filter")


def stop_iteration(curve, n):
    """The iteration an automatically stopped variant ended at: its curve is flat from there
    (the runner repeats the stopped positions); n if it never stopped."""
    k = n
    while k > 1 and curve[k - 1] == curve[n]:
        k -= 1
    return k


def robust_section(R):
    """Variant::robust (issue 8) against the paper's method and the best baseline, then what
    each part buys (the ablations, each at its own default / automatic stop)."""
    rob = [v for m, v in R.variants() if m == "psm" and v.startswith("robust")]
    if "robust" not in rob:
        return []
    desc = {(r["method"], r["variant"]): r["description"] for r in R.methods}
    psm_n = R.default_n.get(("psm", "default"), 0)
    out = ["## Beyond the paper: variant robust and its ablations", "",
           "`Variant::robust` (engine/psm.hpp, `psm smooth --variant robust`) is the paper's"
           " iteration plus a data-driven lambda (re-estimated every iteration from the median"
           " |k| of the current mesh), a Taubin-style back step with the iteration's own"
           " anisotropic weights, optionally curvature on a mollified copy, an automatic stop"
           " at the minimum of Stein's unbiased risk estimate of the error along the normals"
           " (engine/risk.hpp; the noise level estimated from the input, engine/noise_level.hpp;"
           " the iterate before the first rise is returned), then a normal-filtering stage"
           " (engine/normal_filter.hpp: bilateral filtering of the face normals, the vertices"
           " fitted to them) whose count of normal iterations the same risk estimate chooses,"
           " 0 when filtering would raise it (most scans). Its default n is a maximum; the"
           " curve is flat after the stop; each point of the curve is smooth() with that"
           " maximum, stage included. `robust,stop=ratio` is the stop rule before it (the"
           " back step's ratio, StopRule::back_ratio). It is the default of `psm smooth`;"
           " `psm default` in the sections above and below is the paper's method"
           " (`--variant paper`, `SmoothParams{}`). Variants:", ""]
    out += table(["variant", "parameters"], [(v, desc[("psm", v)]) for v in rob])
    wins_all = [0, 0]
    nf_cells = [0, 0]
    losses = []
    for level in R.levels:
        rows = []
        wins = [0, 0]
        for mesh, l in R.cells:
            c = R.curves.get((mesh, level, "psm", "robust"))
            p = R.curves.get((mesh, level, "psm", "default"))
            if l != level or not c or not p:
                continue
            base = [(R.label(m, v), R.curves[(mesh, level, m, v)]) for m, v in R.variants()
                    if m not in NOT_VERTEX_BASED and (mesh, level, m, v) in R.curves]
            n = R.default_n[("psm", "robust")]
            k = stop_iteration(c, n)
            pe, pn = best(c, 0), best(c, 1)
            row = [mesh, f"{ev(p[psm_n][0])} / {deg(p[psm_n][1])}",
                   f"{ev(c[n][0])} / {deg(c[n][1])} *{k}*",
                   f"{ev(pe[0])} *{pe[1]}* / {deg(pn[0])} *{pn[1]}*"]
            nf = R.curves.get((mesh, level, "normal-filter", "default"))
            if nf:
                fe, fn = best(nf, 0), best(nf, 1)
                nf_cells[1] += 2
                nf_cells[0] += (c[n][0] <= fe[0]) + (c[n][1] <= fn[0])
                row.append(f"{ev(fe[0])} *{fe[1]}* / {deg(fn[0])} *{fn[1]}*")
            else:
                row.append("-")
            if base:
                be = min((best(b, 0) + (nm,) for nm, b in base))
                bn = min((best(b, 1) + (nm,) for nm, b in base))
                row += [f"{ev(be[0])} ({be[2]}) / {deg(bn[0])} ({bn[2]})",
                        f"{be[0] / c[n][0]:.2f} / {bn[0] / c[n][1]:.2f}"]
                wins[0] += c[n][0] <= be[0]
                wins[1] += c[n][1] <= bn[0]
                wins_all[1] += 2
                if c[n][0] > be[0]:
                    losses.append(f"{mesh} {level} e Ev {be[0] / c[n][0]:.2f}")
                if c[n][1] > bn[0]:
                    losses.append(f"{mesh} {level} e normal {bn[0] / c[n][1]:.2f}")
            else:
                row += ["-", "-"]
            rows.append(row)
        out += [f"### Noise {level} e", ""]
        out += table(["mesh", f"paper default, n = {psm_n}", "robust, automatic stop *at n*",
                      "robust best (oracle)", "normal filter alone (oracle)",
                      "best vertex-based baseline (oracle)", "baseline / robust ratio"], rows)
        wins_all[0] += wins[0] + wins[1]
        out += [f"At {level} e robust at its automatic stop is at least as good as the best"
                f" baseline at the baseline's best iteration in {wins[0]} of {len(rows)} meshes"
                f" by Ev and {wins[1]} of {len(rows)} by normal error.", ""]
        abl = [v for v in rob if v != "robust"]
        rows = []
        for mesh, l in R.cells:
            if l != level or (mesh, level, "psm", "robust") not in R.curves:
                continue
            row = [mesh]
            for v in ["robust"] + abl:
                c = R.curves.get((mesh, level, "psm", v))
                n = R.default_n[("psm", v)]
                row.append(f"{ev(c[n][0])} / {deg(c[n][1])} *{stop_iteration(c, n)}*"
                           f" ({ev(best(c, 0)[0])} / {deg(best(c, 1)[0])})"
                           if c and n in c else "-")
            rows.append(row)
        out += [f"Ablations at noise {level} e: each variant at its automatic stop (*the"
                " iteration it stopped at*; 40 if it never did) and, in brackets, at its best"
                " iteration (oracle). Ev/e / normal deg:", ""]
        out += table(["mesh", "robust"] + abl, rows)
    out += ["A ratio above 1: robust at its automatic stop beats the best baseline even with the"
            " baseline's iteration chosen by the oracle.", ""]
    if wins_all[1]:
        out += [f"**In all**: robust at its automatic stop (no per-mesh tuning, no clean"
                f" reference) is at least as good as the best baseline at that baseline's oracle"
                f" iteration in {wins_all[0]} of {wins_all[1]} (mesh, level, metric) cells."
                + (" Where it is not (best baseline / robust): " + "; ".join(losses) + "."
                   if losses else ""), ""]
    if nf_cells[1]:
        out += [f"Against normal filtering alone (`normal-filter`: the stage of robust run on the"
                f" noisy input, no PSM, at its oracle count of normal iterations), robust at its"
                f" automatic stop is at least as good in {nf_cells[0]} of {nf_cells[1]} cells.",
                ""]
    return out


def full(R):
    out = ["## All results", "",
           "Per mesh: each variant's best Ev/e and best normal error with the iteration where it"
           " is reached, and both errors at the variant's default iteration count. **Bold**: the"
           " lowest best value at that level.", ""]
    for mesh in sorted({m for m, _ in R.cells}, key=mesh_key):
        out += [f"### {mesh}", ""]
        rows = []
        for level in R.levels:
            present = [(m, v) for m, v in R.variants() if (mesh, level, m, v) in R.curves]
            if not present:
                continue
            c0 = R.curves[(mesh, level) + present[0]][0]
            rows.append((level, "input", ev(c0[0]), deg(c0[1]), ""))
            bests = {k: (best(R.curves[(mesh, level) + k], 0), best(R.curves[(mesh, level) + k], 1))
                     for k in present}
            lo_e = min(b[0][0] for b in bests.values())
            lo_n = min(b[1][0] for b in bests.values())
            for k in present:
                (e, ie), (n, iN) = bests[k]
                dn = R.default_n[k]
                c = R.curves[(mesh, level) + k]
                at = f"{ev(c[dn][0])} / {deg(c[dn][1])} (n = {dn})" if dn and dn in c else "-"
                rows.append((level, R.label(*k),
                             (f"**{ev(e)}**" if e == lo_e else ev(e)) + f" ({ie})",
                             (f"**{deg(n)}**" if n == lo_n else deg(n)) + f" ({iN})", at))
        out += table(["level", "variant", "best Ev/e (it)", "best normal deg (it)",
                      "at default n: Ev/e / normal"], rows)
    return out


def parse_name(name):
    return dict(p.split("=", 1) for p in name.split(","))


def calibration(R):
    if not R.sweep:
        return ["## Calibration", "", "No sweep.csv: run `bench/quality/run.sh` without"
                " `--no-sweep`.", ""]
    S = R.sweep
    cells = sorted({(m, l) for m, l, _, _ in S}, key=lambda c: (mesh_key(c[0]), float(c[1])))
    # Settings with a curve on every (mesh, level) (a partial sweep file is tolerated).
    names = sorted(v for v in {v for _, _, _, v in S}
                   if all(c + ("psm", v) in S for c in cells))
    ns = sorted({k for c in S.values() for k in c if k >= 1})
    # Reference per (mesh, level, metric): the lowest value any variant of either table reached
    # (variant robust excluded: this calibrates the paper's method against the same references).
    ref = {}
    for cell in cells:
        cs = [c for k, c in S.items() if k[:2] == cell]
        cs += [c for k, c in R.curves.items() if k[:2] == cell and not k[3].startswith("robust")]
        ref[cell] = tuple(min(best(c, m)[0] for c in cs) for m in (0, 1))

    def ratios(name, n):
        return [(S[cell + ("psm", name)][n][0] / ref[cell][0],
                 S[cell + ("psm", name)][n][1] / ref[cell][1]) for cell in cells]

    score = {}
    for name in names:
        for n in ns:
            r = ratios(name, n)
            score[(name, n)] = (sum(a + b for a, b in r) / (2 * len(r)),
                                sum(a for a, _ in r) / len(r), sum(b for _, b in r) / len(r),
                                max(max(a, b) for a, b in r))
    ranked = sorted(score, key=lambda k: score[k][0])
    psm_n = R.default_n.get(("psm", "default"), 8)
    cur = (DEFAULT_PSM, psm_n)
    # The choice: the best setting, unless one keeping the current kernel and conductance is
    # within 1% of it (then that one: fewer changes for no measurable loss).
    best_all = ranked[0]
    same = [k for k in ranked if parse_name(k[0])["kernel"] == parse_name(DEFAULT_PSM)["kernel"]
            and parse_name(k[0])["cond"] == parse_name(DEFAULT_PSM)["cond"]]
    top = same[0] if same and score[same[0]][0] <= 1.01 * score[best_all][0] else best_all
    only_n = min((k for k in score if k[0] == DEFAULT_PSM), key=lambda k: score[k][0],
                 default=None)
    meshes = sorted({m for m, _ in cells}, key=mesh_key)
    levels = sorted({l for _, l in cells}, key=float)
    out = ["## Calibration of PSM's defaults", "",
           f"**Sweep**: kernel x conductance x tau_rel x lambda_rel as in the grids below,"
           f" {len(names)} settings, each run for"
           f" iterations 1..{max(ns)} on {', '.join(meshes)} at noise {', '.join(levels)} e"
           " (the protocol above; the larger bunny and igea are kept out as a check).",
           "",
           "**Objective**: for a setting and an iteration count n, the score is the mean over"
           " meshes and levels of (Ev/e / Ev*  +  normal / normal*) / 2, where Ev* and normal* are"
           " the lowest values reached on that mesh and level by anything in the experiment (any"
           " baseline, any sweep setting, any iteration). 1.00 would be the oracle on every mesh;"
           " *worst* is the largest single ratio. One setting and one n for every mesh and level:"
           " no per-mesh tuning.", ""]
    # The full grid: best score over n for each setting.
    for kernel in ("heat", "paper"):
        for cond in ("printed", "continuous"):
            grid = defaultdict(dict)
            for name in names:
                p = parse_name(name)
                if p["kernel"] != kernel or p["cond"] != cond:
                    continue
                b = min((score[(name, n)][0], n) for n in ns)
                grid[float(p["tau"])][float(p["lambda"])] = b
            if not grid:
                continue
            lambdas = sorted({l for row in grid.values() for l in row})
            out += [f"Kernel {kernel}, conductance {cond}: best score over n (its n), rows"
                    " tau_rel, columns lambda_rel:", ""]
            out += table(["tau \\ lambda"] + [f"{l:g}" for l in lambdas],
                         [[f"{t:g}"] + [f"{grid[t][l][0]:.3f} ({grid[t][l][1]})"
                                        if l in grid[t] else "-" for l in lambdas]
                          for t in sorted(grid)])
    # Conductance: continuous against printed for the same (kernel, tau, lambda).
    diffs = []
    for name in names:
        p = parse_name(name)
        if p["cond"] == "continuous":
            twin = name.replace("cond=continuous", "cond=printed")
            if twin in names:
                a, b = (min(score[(x, n)][0] for n in ns) for x in (name, twin))
                diffs.append(abs(a - b) / b)
    if diffs:
        out += [f"Conductance continuous against printed (same kernel, tau, lambda; best over n):"
                f" the score differs by {100 * sum(diffs) / len(diffs):.1f}% on average, at most"
                f" {100 * max(diffs):.1f}%.", ""]
    tl = [float(parse_name(k[0])["tau"]) * float(parse_name(k[0])["lambda"]) ** 2
          for k in ranked[:10] if parse_name(k[0])["kernel"] == "heat"]
    out += [f"With the heat kernel the good settings lie along a valley: tau_rel x lambda_rel^2"
            f" is {min(tl):.3g} to {max(tl):.3g} for those among the best 10 below (a larger"
            " lambda lets more"
            " curvature through as non-feature, a larger tau smooths more per step), with the"
            " iteration count taking up the rest.", "",
            "Best 10 (setting, n), and the current engine defaults:", ""]
    rows = []
    for k in ranked[:10] + ([cur] if cur not in ranked[:10] and cur in score else []):
        s = score[k]
        rows.append((ranked.index(k) + 1, k[0].replace(",", ", "), k[1], f"{s[0]:.3f}",
                     f"{s[1]:.3f}", f"{s[2]:.3f}", f"{s[3]:.2f}"))
    out += table(["rank", "setting", "n", "score", "Ev part", "normal part", "worst"], rows)
    # Default against the best, mesh by mesh.
    out += [f"Current defaults ({DEFAULT_PSM.replace(',', ', ')}, n = {psm_n}) against the chosen"
            f" setting ({top[0].replace(',', ', ')}, n = {top[1]}; the choice is explained below),"
            " Ev/e / normal deg; a gain above 1: the chosen setting is better:", ""]
    rows = []
    for cell in cells:
        a = S.get(cell + ("psm", DEFAULT_PSM), {}).get(psm_n)
        b = S[cell + ("psm", top[0])][top[1]]
        if a:
            rows.append((cell[0], cell[1], f"{ev(a[0])} / {deg(a[1])}", f"{ev(b[0])} / {deg(b[1])}",
                         f"{a[0] / b[0]:.2f} / {a[1] / b[1]:.2f}"))
    out += table(["mesh", "level", "current defaults", "chosen setting", "gain (current / chosen)"],
                 rows)
    if cur in score:
        c, t = score[cur], score[top]
        out += [f"Score {c[0]:.3f} -> {t[0]:.3f} (Ev part {c[1]:.3f} -> {t[1]:.3f}, normal part"
                f" {c[2]:.3f} -> {t[2]:.3f}, worst {c[3]:.2f} -> {t[3]:.2f}); the current defaults"
                f" rank {ranked.index(cur) + 1} of {len(ranked)}.", ""]
    # The verdict, and the check on every mesh of the comparison (bunny and igea included).
    def say(k):
        return f"{k[0].replace(',', ', ')}, n = {k[1]} (score {score[k][0]:.3f})"
    out += [f"Best of the whole sweep: {say(best_all)}. Best with the current kernel and"
            f" conductance: {say(same[0]) if same else '-'}." +
            (f" Changing only n: {say(only_n)}." if only_n else ""), ""]
    if cur in score and score[cur][0] - score[top][0] < 0.01 * score[cur][0]:
        out += ["**Choice**: the best setting scores within 1% of the current defaults: keep"
                " them.", ""]
    else:
        out += [f"**Choice** (the best, or the best with the current kernel and conductance when"
                f" that is within 1% of it): {say(top)}. engine/psm.hpp is not changed here; the"
                " comparison runs this setting as variant `psm calibrated`.", ""]
    if any(k[2:] == ("psm", "calibrated") for k in R.curves):
        n_cal = R.default_n[("psm", "calibrated")]
        rows = []
        held_out = [c for c in R.cells if c[0] not in meshes]
        for mesh, level in held_out:
            a = R.curves.get((mesh, level, "psm", "default"), {}).get(psm_n)
            b = R.curves.get((mesh, level, "psm", "calibrated"), {}).get(n_cal)
            if a and b:
                rows.append((mesh, level, f"{ev(a[0])} / {deg(a[1])}", f"{ev(b[0])} / {deg(b[1])}",
                             f"{a[0] / b[0]:.2f} / {a[1] / b[1]:.2f}"))
        if rows:
            out += [f"Check on the meshes the sweep did not see: `psm default` at n = {psm_n}"
                    f" against `psm calibrated` (methods.cpp, set to the choice) at n = {n_cal},"
                    " Ev/e / normal deg:", ""]
            out += table(["mesh", "level", "default", "calibrated",
                          "gain (default / calibrated)"], rows)
            # The same score there, against the best any variant of the comparison reached.
            sc = {}
            for v, n in (("default", psm_n), ("calibrated", n_cal)):
                r = []
                for c in held_out:
                    cs = [x for k, x in R.curves.items()
                          if k[:2] == c and not k[3].startswith("robust")]
                    ref_c = [min(best(x, m)[0] for x in cs) for m in (0, 1)]
                    e = R.curves[c + ("psm", v)][n]
                    r.append((e[0] / ref_c[0] + e[1] / ref_c[1]) / 2)
                sc[v] = sum(r) / len(r)
            out += [f"Score there (reference: the best of the comparison): default"
                    f" {sc['default']:.3f}, calibrated {sc['calibrated']:.3f}.", ""]
        # The decision for the paper variant's defaults, from the same figures: where the
        # calibrated setting loses in normal error, and what it does to the fandisk at 0.3 e.
        worse = [(c[0], c[1]) for c in R.cells
                 if (c + ("psm", "default")) in R.curves and (c + ("psm", "calibrated")) in R.curves
                 and R.curves[c + ("psm", "calibrated")][n_cal][1] >
                 R.curves[c + ("psm", "default")][psm_n][1]]
        fd = R.curves.get(("fandisk", "0.3", "psm", "calibrated"), {}).get(n_cal)
        fd0 = R.curves.get(("fandisk", "0.3", "psm", "default"), {}).get(psm_n)
        hi = [c for c in worse if float(c[1]) >= 0.3]
        out += [f"**Decision** for the paper variant (`Variant::paper`, `--variant paper`): its"
                f" defaults stay those of SPEC 1 (tau_rel 0.5, lambda_rel 0.2, n = {psm_n}). The"
                f" calibrated setting wins the score, mostly through Ev at low noise, but its"
                f" normal error is worse in {len(worse)} of {len(R.cells)} mesh-level cells"
                f" ({len(hi)} of them at 0.3 and 0.5 e), and it would break the acceptance"
                f" figure of the engine issue on the fandisk at 0.3 e (normal error"
                + (f" {deg(fd0[1])} -> {deg(fd[1])}," if fd and fd0 else "")
                + " where below 5 degrees is required). The calibrated setting remains one flag"
                f" away (`--variant paper --tau-rel 2 --lambda-rel 0.1 -n {n_cal}`). What the"
                " calibration showed instead, that no fixed setting and count serves every noise"
                " level, is what the variant `robust` (below) addresses with its data-driven"
                " lambda and its automatic stop; it is the default of `psm smooth`.", ""]
    # How sensitive the best setting is to n, and which n each level would want.
    per_level = []
    for level in levels:
        lc = [c for c in cells if c[1] == level]
        bn = min((sum(S[c + ("psm", top[0])][n][0] / ref[c][0] + S[c + ("psm", top[0])][n][1] /
                      ref[c][1] for c in lc) / (2 * len(lc)), n) for n in ns)
        per_level.append(f"{level} e: n = {bn[1]} (score {bn[0]:.3f})")
    out += [f"The best setting by n: " + ", ".join(f"n = {n}: {score[(top[0], n)][0]:.3f}"
                                                      for n in ns if abs(n - top[1]) <= 3) +
            ". Best n per level alone: " + "; ".join(per_level) + ".", ""]
    return out


def timing(R):
    t, cnt = defaultdict(float), defaultdict(int)
    for r in R.timing:
        k = (r["mesh"], (r["method"], r["variant"]))
        t[k] += float(r["smooth_seconds"])
        cnt[k] += 1
    keys = R.variants()
    out = ["## Time", "",
           "Milliseconds per iteration in each smoother (mean over the levels; evaluation"
           f" excluded; NIM: per filter call, averaged over its {R.n} sweep values; HC: its"
           f" captured walk costs 2n - 1 steps for n iterations), {R.info.get('threads', '?')}"
           " threads, wall time on a machine shared with other builds (indicative only;"
           " bench/ has the benchmarks). The robust rows with the normal-filtering stage run the"
           " stage at every point of their curve (each point is smooth() with that maximum), so"
           " their figure is a step plus a stage, not what one smooth() costs per iteration;"
           " normal-filter: per point, a normal iteration and a fit:", ""]
    rows = [[m] + [f"{1000 * t[(m, k)] / (cnt[(m, k)] * R.n):.2f}" if cnt[(m, k)] else "-"
                   for k in keys]
            for m in sorted({m for m, _ in t}, key=mesh_key)]
    return out + table(["mesh"] + [R.label(*k) for k in keys], rows)


def pictures(R, results, report_dir):
    """Links to the plots and renders of each mesh and level that exist in RESULTS_DIR/plots,
    relative to the report's folder; none of them is committed."""
    plots = os.path.join(results, "plots")
    rows = []
    for mesh in sorted({m for m, _ in R.cells}, key=mesh_key):
        row = [mesh]
        for level in R.levels:
            links = []
            for suffix, text in (("", "curves"), ("_best", "best"), ("_best_error", "error")):
                f = os.path.join(plots, f"{mesh}_{level}{suffix}.png")
                if os.path.exists(f):
                    links.append(f"[{text}]({os.path.relpath(f, report_dir)})")
            row.append(" / ".join(links) or "-")
        rows.append(row)
    if all(c == "-" for r in rows for c in r[1:]):
        return []
    return (["The pictures of the run this page was made from (links into the results folder,"
             " which is not in git: they work in the checkout where `bench/quality/run.sh` ran;"
             " `docs/make_figures.sh` makes the committed fandisk figures of README.md):", ""] +
            table(["mesh"] + [f"noise {l} e" for l in R.levels], rows))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "..", "..", "docs",
                                                  "QUALITY.md"))
    a = ap.parse_args()
    R = Results(a.results)
    I = R.info
    head = ["# Smoothing quality: PSM against the classic smoothers", "",
            "Generated by `bench/quality/report.py` from the CSV of `psm_quality`; do not edit"
            " by hand. Regenerate everything (build, experiment, calibration sweep, plots, this"
            " page) with `bench/quality/run.sh`.", ""]
    if I:
        head += [f"Last full run: {I.get('date', '?')}, {I.get('cpu', '?')},"
                 f" {I.get('threads', '?')} threads: {I.get('total_seconds', '?')} s in all (build"
                 f" {I.get('build_seconds', '?')} s, calibration sweep"
                 f" {I.get('sweep_seconds', '?')} s, comparison {I.get('main_seconds', '?')} s,"
                 f" plots, renders and report {I.get('plot_seconds', '?')} s)." +
                 (f" {I['note']}" if I.get("note") else ""), ""]
    head += ["Plots (the paper's Figure 6 for every mesh and level: Ev/e and normal error against"
             " the iteration, one curve per variant) are written to `<results>/plots/"
             "<mesh>_<level>.png` (default results folder `build-quality/quality`), and next to"
             " them renders of the best results (`bench/quality/render.py`):"
             " `<mesh>_<level>_best.png` shows noisy | PSM default at its default n | the best"
             " other method at its best iteration by normal error | the clean reference, flat"
             " shaded with one camera, and `<mesh>_<level>_best_error.png` the two results"
             " coloured by the distance to the clean mesh.", ""]
    head += pictures(R, a.results, os.path.dirname(os.path.abspath(a.out)))
    lines = (head + protocol(R) + summary(R) + robust_section(R) + calibration(R) + full(R) +
             timing(R))
    with open(a.out, "w") as f:
        f.write("\n".join(lines).rstrip() + "\n")
    print(f"report.py: wrote {os.path.normpath(a.out)}")


if __name__ == "__main__":
    main()
