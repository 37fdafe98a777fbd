#!/usr/bin/python3
"""Figures of a yieldscale report, from tables only (matplotlib, Agg backend).

Inputs: the pipeline's tables (F.csv, gamma_slip.csv, gamma_ms.csv, contacts.csv,
contacts_gamma.csv), the study's figure data (traces.csv, snapshots.csv) and params.json, the
fitted critical parameters per (d, p~) that the report builder extracted from fit.json.
Writes one PNG per figure of the paper it mirrors and prints their names.
"""
import argparse
import csv
import json
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.collections import PatchCollection  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402


def read_csv(path):
    if not os.path.exists(path):
        return []
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    out = []
    for r in rows:
        conv = {}
        for k, v in r.items():
            try:
                conv[k] = float(v)
            except (TypeError, ValueError):
                conv[k] = v
        out.append(conv)
    return out


def finite(*xs):
    return all(isinstance(x, float) and math.isfinite(x) for x in xs)


def groups(rows, keys):
    out = {}
    for r in rows:
        out.setdefault(tuple(r[k] for k in keys), []).append(r)
    return out


def save(fig, out, name, written):
    path = os.path.join(out, name)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    written.append(name)


def fig_traces(figdata, out, written):
    rows = read_csv(os.path.join(figdata, "traces.csv"))
    if not rows:
        return
    by_p = groups(rows, ["d", "p_tilde"])
    fig, axes = plt.subplots(1, len(by_p), figsize=(5 * len(by_p), 3.4), squeeze=False)
    for ax, ((d, p), rs) in zip(axes[0], sorted(by_p.items())):
        for (n, seed), run in sorted(groups(rs, ["N", "seed"]).items()):
            ax.plot([r["gamma"] for r in run], [r["mu"] for r in run], lw=0.6,
                    label=f"N = {int(n)}")
        ax.set_xlabel(r"$\gamma$")
        ax.set_ylabel(r"$\mu$")
        ax.set_title(f"{int(d)}D, $\\tilde p$ = {p:g} (single runs)")
        ax.legend(fontsize=8)
    save(fig, out, "fig1c_traces.png", written)


def fig_snapshots(figdata, out, written):
    rows = read_csv(os.path.join(figdata, "snapshots.csv"))
    rows = [r for r in rows if r["d"] == 2.0]
    if not rows:
        return
    by_p = sorted(groups(rows, ["p_tilde", "N"]).items())
    fig, axes = plt.subplots(1, len(by_p), figsize=(4 * len(by_p), 4), squeeze=False)
    for ax, ((p, n), rs) in zip(axes[0], by_p):
        lx, ly, off = rs[0]["Lx"], rs[0]["Ly"], rs[0]["offset"]
        patches, colors = [], []
        for r in rs:
            for sx in (-1, 0, 1):
                for sy in (-1, 0, 1):
                    x = r["x"] + sx * lx + sy * off
                    y = r["y"] + sy * ly
                    if -1 < x < lx + 1 and -1 < y < ly + 1:
                        patches.append(Circle((x, y), r["diameter"] / 2))
                        colors.append("tab:orange" if r["diameter"] > 1.2 else "tab:blue")
        ax.add_collection(PatchCollection(patches, facecolor=colors, edgecolor="k", lw=0.3,
                                          alpha=0.85))
        ax.plot([0, lx, lx + off, off, 0], [0, 0, ly, ly, 0], "k-", lw=1)
        ax.set_aspect("equal")
        ax.set_xlim(-1, lx + abs(off) + 1)
        ax.set_ylim(-1, ly + 1)
        ax.set_title(f"N = {int(n)}, $\\tilde p$ = {p:g}")
        ax.axis("off")
    save(fig, out, "fig1ab_snapshots.png", written)


def fig_contacts(tables, out, written):
    prof = read_csv(os.path.join(tables, "contacts_gamma.csv"))
    mean = read_csv(os.path.join(tables, "contacts.csv"))
    if not prof and not mean:
        return
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.6))
    for (d, n, p), rs in sorted(groups(prof, ["d", "N", "p_tilde"]).items()):
        rs = [r for r in rs if finite(r["gamma"], r["dZ_over_Ziso"])]
        if n == min(r["N"] for r in prof):
            a.plot([r["gamma"] for r in rs], [r["dZ_over_Ziso"] for r in rs], lw=0.8,
                   label=f"$\\tilde p$ = {p:g}")
    a.set_xlabel(r"$\gamma$")
    a.set_ylabel(r"$\Delta Z / Z_{\rm iso}$")
    a.set_yscale("log")
    a.set_title(f"smallest N, ensemble mean per strain bin")
    a.legend(fontsize=8)
    for (d, n), rs in sorted(groups(mean, ["d", "N"]).items()):
        rs = sorted([r for r in rs if finite(r["p_tilde"], r["dZ_over_Ziso"], r["se"])],
                    key=lambda r: r["p_tilde"])
        b.errorbar([r["p_tilde"] for r in rs], [r["dZ_over_Ziso"] for r in rs],
                   yerr=[r["se"] for r in rs], marker="o", ms=4, capsize=2,
                   label=f"{int(d)}D N = {int(n)}")
    ps = sorted({r["p_tilde"] for r in mean})
    if ps:
        ref = [r for r in mean if r["p_tilde"] == ps[-1]]
        c = ref[0]["dZ_over_Ziso"] / math.sqrt(ps[-1]) if ref else 1.0
        b.plot(ps, [c * math.sqrt(p) for p in ps], "k--", lw=0.8, label=r"$\propto \tilde p^{1/2}$")
    b.set_xscale("log")
    b.set_yscale("log")
    b.set_xlabel(r"$\tilde p$")
    b.set_ylabel(r"$\langle \Delta Z \rangle / Z_{\rm iso}$")
    b.legend(fontsize=8)
    save(fig, out, "fig2_contacts.png", written)


def params_for(params, d, p):
    for g in params.get("groups", []):
        if g.get("d") == d and abs(g.get("p_tilde", -1) - p) <= 1e-12 * max(1.0, p):
            return g
    return None


def fig_observable(tables, params, out, written, fname, value, se, ylabel, nu_key, bon_key,
                   figname, log_y):
    rows = read_csv(os.path.join(tables, fname))
    if not rows:
        return
    for (d, p), rs in sorted(groups(rows, ["d", "p_tilde"]).items()):
        g = params_for(params, d, p)
        fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.8))
        for (n,), run in sorted(groups(rs, ["N"]).items()):
            run = sorted([r for r in run if finite(r["mu"], r[value], r[se])],
                         key=lambda r: r["mu"])
            a.errorbar([r["mu"] for r in run], [r[value] for r in run],
                       yerr=[r[se] for r in run], lw=0.8, ms=2, marker=".", capsize=0,
                       label=f"N = {int(n)}")
            if g and finite(g.get("mu_c"), g.get(nu_key)):
                L = r_L = run[0]["L"] if run else 1.0
                scale = r_L ** (1.0 / g[nu_key])
                bon = g.get(bon_key, 0.0) if bon_key else 0.0
                bon = bon if finite(bon) else 0.0
                xs = [(r["mu"] - g["mu_c"]) * scale for r in run]
                ys = [r[value] * L ** (-bon) for r in run]
                b.plot(xs, ys, ".", ms=3, label=f"N = {int(n)}")
        a.set_xlabel(r"$\mu$")
        a.set_ylabel(ylabel)
        a.set_title(f"{int(d)}D, $\\tilde p$ = {p:g}: unscaled")
        if log_y:
            a.set_yscale("log")
            b.set_yscale("log")
        a.legend(fontsize=7)
        if g and finite(g.get("mu_c"), g.get(nu_key)):
            b.set_xlabel(r"$(\mu - \mu_c) L^{1/\nu}$")
            b.set_ylabel(ylabel + (r" $L^{-\beta/\nu}$" if bon_key else ""))
            b.set_title(f"collapsed: $\\mu_c$ = {g['mu_c']:.4f}, $\\nu$ = {g[nu_key]:.3f}")
            b.legend(fontsize=7)
        else:
            b.text(0.5, 0.5, "no converged fit for this group", ha="center", va="center",
                   transform=b.transAxes)
            b.axis("off")
        save(fig, out, f"{figname}_d{int(d)}_p{p:g}.png", written)


def fig_parameters(params, out, written):
    gs = [g for g in params.get("groups", []) if finite(g.get("mu_c"), g.get("nu_slip"))]
    if not gs:
        return
    fig, (a, b, c) = plt.subplots(1, 3, figsize=(13, 3.6))
    for d in sorted({g["d"] for g in gs}):
        sel = sorted([g for g in gs if g["d"] == d], key=lambda g: g["p_tilde"])
        ps = [g["p_tilde"] for g in sel]
        err = lambda k: [g.get(k + "_error", 0.0) if finite(g.get(k + "_error")) else 0.0
                         for g in sel]
        a.errorbar(ps, [g["mu_c"] for g in sel], yerr=err("mu_c"), marker="o", capsize=3,
                   label=f"{int(d)}D")
        b.errorbar(ps, [g["nu_slip"] for g in sel], yerr=err("nu_slip"), marker="o", capsize=3,
                   label=f"{int(d)}D")
        c.plot(ps, [g["mu_c"] for g in sel], "-o", label=f"yield line {int(d)}D")
        c.fill_between(ps, [0] * len(ps), [g["mu_c"] for g in sel], alpha=0.2)
    paper = [(0.05, 0.061)]
    a.plot([p for p, _ in paper], [m for _, m in paper], "k*", ms=10, label="paper (2D)")
    for ax in (a, b, c):
        ax.set_xscale("log")
        ax.set_xlabel(r"$\tilde p$")
        ax.legend(fontsize=8)
    a.set_ylabel(r"$\mu_c$")
    b.set_ylabel(r"$\nu_{\rm slip}$")
    b.axhline(1.1, color="k", ls=":", lw=0.8)
    c.set_ylabel(r"$\mu$")
    c.set_title("jammed below the line")
    c.text(0.05, 0.9, "unjammed / flowing", transform=c.transAxes, fontsize=8)
    save(fig, out, "fig6_parameters.png", written)


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--tables", required=True)
    ap.add_argument("--figdata", required=True)
    ap.add_argument("--params", required=True)
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    params = {}
    if os.path.exists(args.params):
        with open(args.params) as f:
            params = json.load(f)
    written = []
    fig_traces(args.figdata, args.out, written)
    fig_snapshots(args.figdata, args.out, written)
    fig_contacts(args.tables, args.out, written)
    fig_observable(args.tables, params, args.out, written, "F.csv", "F", "F_se", r"$F$",
                   "nu_slip", None, "fig3_F", False)
    fig_observable(args.tables, params, args.out, written, "gamma_slip.csv", "mean", "se",
                   r"$\langle\gamma_{\rm slip}\rangle$", "nu_slip", "beta_over_nu",
                   "fig4_gamma_slip", True)
    fig_observable(args.tables, params, args.out, written, "gamma_ms.csv", "mean", "se",
                   r"$\langle\gamma_{\rm ms}\rangle$", "nu_ms", "beta_ms_over_nu_ms",
                   "fig5_gamma_ms", True)
    fig_parameters(params, args.out, written)
    for w in written:
        print(w)
    return 0


if __name__ == "__main__":
    sys.exit(main())
