#!/usr/bin/env python3
"""psm / peer ratios from one run of psm_bench_peers (bench_peers.cpp).

Usage:
  build/bench/psm_bench_peers --benchmark_repetitions=3 --benchmark_report_aggregates_only=true \
      --benchmark_out=peers.json --benchmark_out_format=json
  bench/peer_ratios.py peers.json [--markdown]

Reads items_per_second (vertex-iterations per second) of every row, the median aggregate when the
run has repetitions (else the mean over the runs of a row), and prints, per vertex order
(shuffled 0 / 1), each row's rate and the matrix psm row / peer row. Standard library only.
"""
import json
import re
import sys
from collections import defaultdict


def rates(path):
    with open(path) as f:
        data = json.load(f)
    medians, plain = {}, defaultdict(list)
    for b in data["benchmarks"]:
        if b.get("error_occurred"):
            continue
        name = b.get("run_name", b["name"])
        ips = b.get("items_per_second")
        if ips is None:
            continue
        if b.get("run_type") == "aggregate":
            if b.get("aggregate_name") == "median":
                medians[name] = ips
        else:
            plain[name].append(ips)
    out = dict(medians)
    for name, v in plain.items():
        out.setdefault(name, sum(v) / len(v))
    return out, data.get("context", {})


def label(name):
    """'BM_OpenMesh/uniform/V:1000000/shuffled:0/threads:1/real_time' -> ('OpenMesh uniform 1t', 0)."""
    parts = name.split("/")
    shuffled = int(re.search(r"shuffled:(\d+)", name).group(1))
    threads = re.search(r"threads:(\d+)", name).group(1)
    words = [parts[0].removeprefix("BM_")] + [p for p in parts[1:] if ":" not in p and p != "real_time"]
    return " ".join(words) + f" {threads}t", shuffled


def main(argv):
    if len(argv) < 2:
        print(__doc__, file=sys.stderr)
        return 2
    markdown = "--markdown" in argv
    r, ctx = rates(argv[1])
    groups = defaultdict(dict)
    for name, ips in r.items():
        lab, shuffled = label(name)
        groups[shuffled][lab] = ips
    if ctx:
        print(f"# {ctx.get('host_name', '')} {ctx.get('num_cpus', '')} CPUs, "
              f"load {ctx.get('load_avg', '')}, {ctx.get('date', '')}")
    for shuffled in sorted(groups):
        g = groups[shuffled]
        ours = [k for k in g if k.startswith("Psm")]
        peers = [k for k in g if not k.startswith("Psm")]
        order = "shuffled vertex order" if shuffled else "generator vertex order"
        print(f"\n## {order}: vertex-iterations/s")
        for k in ours + peers:
            print(f"  {k:32s} {g[k]:10.3e}")
        print(f"\n## {order}: psm / peer (columns: psm rows, lines: peers)")
        if markdown:
            print("| peer | " + " | ".join(ours) + " |")
            print("|---|" + "---|" * len(ours))
            for p in peers:
                print(f"| {p} | " + " | ".join(f"{g[o] / g[p]:.2f}" for o in ours) + " |")
        else:
            print("  " + " " * 32 + "".join(f"{o:>20s}" for o in ours))
            for p in peers:
                print(f"  {p:32s}" + "".join(f"{g[o] / g[p]:20.2f}" for o in ours))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
