"""Pareto plot of the accuracy study: error against cost, one panel per (d, p~).

Reads accuracy_summary.csv (written by `yieldscale report` on an accuracy workspace) and writes
accuracy_pareto.png into --out; prints the file name. matplotlib only (Debian's python3).
"""
import argparse
import csv
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--summary", required=True)
    parser.add_argument("--out", required=True)
    args = parser.parse_args()
    with open(args.summary, newline="") as f:
        rows = list(csv.DictReader(f))
    groups = sorted({(int(r["d"]), float(r["p_tilde"])) for r in rows})
    if not groups:
        print("accuracy_figures: no rows in " + args.summary, file=sys.stderr)
        return 1
    cols = min(2, len(groups))
    rows_n = (len(groups) + cols - 1) // cols
    fig, axes = plt.subplots(rows_n, cols, figsize=(6.0 * cols, 4.6 * rows_n), squeeze=False)
    for ax in axes.flat[len(groups):]:
        ax.set_visible(False)
    for ax, (d, p) in zip(axes.flat, groups):
        points = []
        for r in rows:
            if int(r["d"]) != d or float(r["p_tilde"]) != p or r["reference"] == "1":
                continue
            cost = float(r["cpu_per_strain"])
            err = float(r["median_max_dmu"])
            if not (math.isfinite(cost) and math.isfinite(err)):
                continue
            # A zero error cannot be drawn on a log axis: put it at the axis floor.
            points.append((cost, max(err, 1e-12), r["variant"], r["acceptable"] == "1",
                           r["baseline"] == "1"))
        ref = [r for r in rows if int(r["d"]) == d and float(r["p_tilde"]) == p
               and r["reference"] == "1"]
        for cost, err, name, ok, base in points:
            ax.scatter([cost], [err], marker="s" if base else "o",
                       color="tab:green" if ok else "tab:red", zorder=3)
            ax.annotate(name, (cost, err), textcoords="offset points", xytext=(4, 3),
                        fontsize=7)
        front = []
        for c, e, *_ in sorted(points):
            if not front or e < front[-1][1]:
                front.append((c, e))
        if len(front) > 1:
            ax.plot([c for c, _ in front], [e for _, e in front], color="0.5", lw=1, zorder=2)
        if ref and math.isfinite(float(ref[0]["cpu_per_strain"])):
            ax.axvline(float(ref[0]["cpu_per_strain"]), color="0.3", ls=":", lw=1)
            ax.annotate("reference", (float(ref[0]["cpu_per_strain"]), ax.get_ylim()[0]),
                        rotation=90, fontsize=7, va="bottom", ha="right")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("CPU seconds per unit strain (N = %s)" % (ref[0]["N_max"] if ref else "?"))
        ax.set_ylabel("median max |mu - mu_ref| before the first slip")
        ax.set_title("d = %d, p~ = %g (green: acceptable)" % (d, p), fontsize=9)
    fig.tight_layout()
    os.makedirs(args.out, exist_ok=True)
    name = "accuracy_pareto.png"
    fig.savefig(os.path.join(args.out, name), dpi=130)
    print(name)
    return 0


if __name__ == "__main__":
    sys.exit(main())
