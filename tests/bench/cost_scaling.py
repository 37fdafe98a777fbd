#!/usr/bin/python3
"""Cost of a yieldscale strain step against N (2D, p~ = 0.05) and against p~ (2D, N = 256).
Called by cost_scaling.sh; see docs/benchmarks.md.

For every point, packings are prepared (not timed) with yieldscale's defaults, one per seed, and
each is sheared --from its prepared state (step 0 of the preparation run) for STEPS strain steps
of 1e-4 with the default relaxation (FIRE, force_tol 1e-6, pressure_tol 0.5%, predictor on), or
with --method newton (or damped_verlet) and the same tolerances.
Time per step = (CPU time of the run - CPU time of a 0-step run from the same state) / STEPS,
the median of REPEATS runs of each, summed over seeds. Small systems use more seeds
(max(1, 2048 / N)), so that every point averages over about as many particles and the
subtraction of the start-up time stays small against the measured time.
"""
import argparse
import os
import shutil
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import benchlib as bl  # noqa: E402

N_SCAN = [64, 128, 256, 512, 1024, 2048, 4096]
N_SCAN_P = 0.05
P_SCAN = [0.1, 0.03, 0.01, 3e-3, 1e-3, 3e-4]
P_SCAN_N = 256
DEFAULT_FORCE_TOL = 1e-6


def seeds_for(n):
    return max(1, 2048 // n)


def measure_point(exe, work, n, p, steps, repeats, method="fire"):
    scene = os.path.join(work, "scene-d2.toml")
    bl.write_scene(scene, 2, n, p)
    res = {"N": n, "p": p, "seeds": seeds_for(n), "cpu": 0.0, "wall": 0.0, "iterations": [],
           "evals": [], "drops": 0, "steps": 0, "unconverged": 0, "prep_cpu": 0.0}
    for seed in range(1, seeds_for(n) + 1):
        prep_dir = os.path.join(work, "prep")
        cmd = bl.yieldscale_simulate_cmd(exe, scene, prep_dir, 0, seed=seed,
                                         sets=[f"N={n}", f"p_tilde={p!r}"])
        _, prep_cpu, out = bl.run_timed(cmd, what=f"preparation N={n} p~={p:g} seed {seed}")
        res["prep_cpu"] += prep_cpu
        prepared = bl.run_file_from_stdout(out)
        run_dir = os.path.join(work, "run")
        sets = [f"p_tilde={p!r}", "output.snapshot_first=false", "output.snapshot_last=false",
                f"relax.method={method}"]
        cpu, wall, cpu0, wall0 = [], [], [], []
        series = None
        for _ in range(repeats):
            w0, c0, _ = bl.run_timed(bl.yieldscale_simulate_cmd(
                exe, scene, run_dir, 0, from_file=prepared, seed=seed, sets=sets),
                what=f"0-step run N={n} p~={p:g}")
            w1, c1, out = bl.run_timed(bl.yieldscale_simulate_cmd(
                exe, scene, run_dir, steps, from_file=prepared, seed=seed, sets=sets),
                what=f"shear run N={n} p~={p:g}")
            cpu0.append(c0)
            wall0.append(w0)
            cpu.append(c1)
            wall.append(w1)
            if series is None:
                series = bl.read_series(bl.run_file_from_stdout(out))
        res["cpu"] += bl.median(cpu) - bl.median(cpu0)
        res["wall"] += bl.median(wall) - bl.median(wall0)
        res["iterations"] += list(series["relax_iterations"][1:])
        res["evals"] += list(series["force_evaluations"][1:])
        mu = series["stress_ratio"]
        res["drops"] += int(sum(1 for i in range(1, len(mu)) if mu[i] < mu[i - 1]))
        res["steps"] += steps
        res["unconverged"] += int(sum(1 for f in series["max_force"][1:]
                                      if f >= DEFAULT_FORCE_TOL * p))
        os.remove(prepared)
        shutil.rmtree(run_dir, ignore_errors=True)
    total = res["steps"]
    res["ms_per_step"] = res["cpu"] / total * 1e3
    res["wall_ms_per_step"] = res["wall"] / total * 1e3
    res["iterations_per_step"] = sum(res["iterations"]) / total
    res["evals_per_step"] = sum(res["evals"]) / total
    res["ns_per_particle_eval"] = res["ms_per_step"] * 1e6 / (res["evals_per_step"] * n)
    del res["iterations"], res["evals"]
    return res


METHOD_TEXT = {"fire": "FIRE", "newton": "Newton (relax.method = \"newton\")",
               "damped_verlet": "damped Verlet"}


def write_report(path, n_scan, p_scan, fits, meta, steps, repeats):
    method = meta.get("method", "fire")
    L = []
    w = L.append
    w("# Cost of a strain step against N and p~"
      + ("" if method == "fire" else f": {METHOD_TEXT[method]}"))
    w("")
    w(f"Written by `tests/bench/cost_scaling.sh` on {meta['date']}; machine: {meta['machine']}; "
      f"load average {meta['load_start']} at the start, {meta['load_end']} at the end (the "
      f"machine is shared). yieldscale {meta['git']}. Total run time {meta['runtime']:.0f} s.")
    w("")
    w(f"2D bidisperse harmonic disks. Each point: packings prepared with the defaults (not "
      f"timed), one per seed (max(1, 2048/N) seeds), each sheared from its prepared state by "
      f"`yieldscale simulate --from` for {steps} strain steps of 1e-4 with "
      + ("the default relaxation (FIRE, " if method == "fire" else
         f"{METHOD_TEXT[method]} and the default tolerances (")
      + "force_tol 1e-6 p, pressure within 0.5%, predictor on). "
      f"**CPU ms per step** = sum over seeds of (median CPU time of {repeats} runs - median of "
      f"{repeats} 0-step runs from the same state) / (seeds x {steps}); wall ms per step the "
      f"same with wall time. Iterations and force evaluations per step: the `relax_iterations` "
      f"and `force_evaluations` series, mean over all timed steps. 'mu fell' counts the timed "
      f"steps over which the stress ratio decreased (plastic events, and stretches of "
      f"negative slope in small systems), over all seeds.")
    w("")
    w(f"## Against N (p~ = {N_SCAN_P:g})")
    w("")
    w("| N | seeds | CPU ms per step | wall ms per step | iterations per step | "
      "force evals per step | ns per particle per eval | mu fell / steps |")
    w("|---|---|---|---|---|---|---|---|")
    for r in n_scan:
        w(f"| {r['N']} | {r['seeds']} | {bl.fmt(r['ms_per_step'])} | "
          f"{bl.fmt(r['wall_ms_per_step'])} | {r['iterations_per_step']:.1f} | "
          f"{r['evals_per_step']:.1f} | {r['ns_per_particle_eval']:.1f} | "
          f"{r['drops']} / {r['steps']} |")
    w("")
    f = fits
    w(f"Fit over N = {n_scan[0]['N']}-{n_scan[-1]['N']} (least squares in log-log, +- one "
      f"standard error): **cost per step ~ N^{f['a']:.2f}** (+-{f['a_err']:.2f}); force "
      f"evaluations per step ~ N^{f['a_evals']:.2f} (+-{f['a_evals_err']:.2f}); CPU time per "
      f"particle per evaluation ~ N^{f['a_cost_eval']:.2f} (+-{f['a_cost_eval_err']:.2f}) "
      f"(the three exponents satisfy a = 1 + evals + per-particle cost)."
      + (f" Over N >= 512 alone: cost ~ N^{f['a_large']:.2f} (+-{f['a_large_err']:.2f})."
         if f["a_large"] == f["a_large"] else ""))
    w("")
    w(f"## Against p~ (N = {P_SCAN_N})")
    w("")
    w("| p~ | seeds | CPU ms per step | wall ms per step | iterations per step | "
      "force evals per step | ns per particle per eval | mu fell / steps |")
    w("|---|---|---|---|---|---|---|---|")
    for r in p_scan:
        w(f"| {r['p']:g} | {r['seeds']} | {bl.fmt(r['ms_per_step'])} | "
          f"{bl.fmt(r['wall_ms_per_step'])} | {r['iterations_per_step']:.1f} | "
          f"{r['evals_per_step']:.1f} | {r['ns_per_particle_eval']:.1f} | "
          f"{r['drops']} / {r['steps']} |")
    w("")
    w(f"Fit over p~ = {p_scan[-1]['p']:g}-{p_scan[0]['p']:g}: **iterations per step ~ "
      f"p~^-{f['b']:.2f}** (+-{f['b_err']:.2f}); force evaluations per step ~ "
      f"p~^-{f['b_evals']:.2f} (+-{f['b_evals_err']:.2f}); cost per step ~ "
      f"p~^-{f['b_cost']:.2f} (+-{f['b_cost_err']:.2f})."
      + (f" Over p~ <= 0.01 alone: iterations ~ p~^-{f['b_low']:.2f} "
         f"(+-{f['b_low_err']:.2f})." if f["b_low"] == f["b_low"] else ""))
    w("")
    per = [r["ns_per_particle_eval"] for r in n_scan]
    n_max = n_scan[per.index(max(per))]["N"]
    why = (", where what each step costs regardless of the evaluations (the run-file row, the "
           "stress and the predictor update) weighs most" if n_max == n_scan[0]["N"] else "")
    w(f"Reading: cost per step = N x (force evaluations per step) x (CPU time per particle per "
      f"evaluation). The last factor ranges over {min(per):.1f}-{max(per):.1f} ns here; it "
      f"is highest at N = {n_max}{why}. " + (
          (f"The evaluations per step grow as N^{f['a_evals']:.2f}; FIRE's iteration count "
           f"follows the slowest relaxation mode, and the lowest vibrational frequency of a "
           f"2D box falls as 1/L ~ N^-1/2. " if method == "fire" else
           f"The evaluations per step grow as N^{f['a_evals']:.2f}: larger systems meet more "
           f"instabilities per strain step (local rearrangements, most too small to make mu "
           f"fall), which Newton hands to L-BFGS (FIRE where L-BFGS stops). ")
          if f["a_evals"] > 0.05 else "The evaluations per step barely change with N. ") +
      ("For Newton the cost per evaluation includes the linear algebra (factorisations and "
       "PCG iterations), and is lower where L-BFGS's evaluations through instabilities make up "
       "more of the total. " if method == "newton" else "") +
      "The largest N have one packing each, so their points carry the most noise. " +
      ("Against p~ the evaluations per step grow as p~ falls: the softest modes of a jammed "
       "packing soften towards jamming, and the force tolerance (force_tol x p) tightens in "
       "absolute terms with p~." if f["b_evals"] > 0.05 else ""))
    unconverged = sum(r["unconverged"] for r in n_scan + p_scan)
    w("")
    w(f"Steps whose relaxation ended above the force tolerance: {unconverged}.")
    with open(path, "w") as fh:
        fh.write("\n".join(L) + "\n")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--build", required=True)
    ap.add_argument("--exe", help="yieldscale executable (default BUILD/yieldscale)")
    ap.add_argument("--work")
    ap.add_argument("--out", required=True)
    ap.add_argument("--json")
    ap.add_argument("--steps", type=int, default=50)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--n-list", help="comma-separated N (testing)")
    ap.add_argument("--p-list", help="comma-separated p~ (testing)")
    ap.add_argument("--method", choices=sorted(METHOD_TEXT), default="fire",
                    help="relax.method of the sheared runs (default fire)")
    ap.add_argument("--render-json", metavar="FILE",
                    help="only rewrite the report from the raw numbers of an earlier --json")
    args = ap.parse_args()
    if args.render_json:
        import json
        with open(args.render_json) as fh:
            raw = json.load(fh)
        first = raw["n_scan"][0]
        steps = raw["meta"].get("steps", first["steps"] // first["seeds"])
        write_report(args.out, raw["n_scan"], raw["p_scan"], raw["fits"], raw["meta"], steps,
                     raw["meta"].get("repeats", args.repeats))
        bl.log(f"wrote {args.out} (from {args.render_json})")
        return
    if not args.work:
        ap.error("--work is required")
    exe = args.exe or os.path.join(args.build, "yieldscale")
    if not os.access(exe, os.X_OK):
        raise bl.BenchError(f"{exe} not found or not executable")
    t0 = time.time()
    load_start = bl.load_average()
    n_list = [int(x) for x in args.n_list.split(",")] if args.n_list else N_SCAN
    p_list = [float(x) for x in args.p_list.split(",")] if args.p_list else P_SCAN
    n_scan, p_scan = [], []
    for n in n_list:
        bl.log(f"N = {n}, p~ = {N_SCAN_P:g}, {seeds_for(n)} seeds")
        n_scan.append(measure_point(exe, args.work, n, N_SCAN_P, args.steps, args.repeats,
                                    args.method))
    for p in p_list:
        bl.log(f"N = {P_SCAN_N}, p~ = {p:g}, {seeds_for(P_SCAN_N)} seeds")
        p_scan.append(measure_point(exe, args.work, P_SCAN_N, p, args.steps, args.repeats,
                                    args.method))
    if len(n_scan) < 2 or len(p_scan) < 2:
        raise bl.BenchError("need at least two N and two p~ to fit exponents")
    fits = {}
    ns = [r["N"] for r in n_scan]
    fits["a"], fits["a_err"], _ = bl.power_law_fit(ns, [r["ms_per_step"] for r in n_scan])
    fits["a_evals"], fits["a_evals_err"], _ = bl.power_law_fit(
        ns, [r["evals_per_step"] for r in n_scan])
    nan = float("nan")
    large = [r for r in n_scan if r["N"] >= 512]
    fits["a_large"], fits["a_large_err"], _ = bl.power_law_fit(
        [r["N"] for r in large], [r["ms_per_step"] for r in large]) if len(large) > 1 else (
        nan, nan, nan)
    fits["a_cost_eval"], fits["a_cost_eval_err"], _ = bl.power_law_fit(
        ns, [r["ns_per_particle_eval"] for r in n_scan])
    ps = [r["p"] for r in p_scan]
    b, fits["b_err"], _ = bl.power_law_fit(ps, [r["iterations_per_step"] for r in p_scan])
    fits["b"] = -b
    b, fits["b_evals_err"], _ = bl.power_law_fit(ps, [r["evals_per_step"] for r in p_scan])
    fits["b_evals"] = -b
    b, fits["b_cost_err"], _ = bl.power_law_fit(ps, [r["ms_per_step"] for r in p_scan])
    fits["b_cost"] = -b
    low = [r for r in p_scan if r["p"] <= 0.01]
    b, fits["b_low_err"], _ = bl.power_law_fit(
        [r["p"] for r in low], [r["iterations_per_step"] for r in low]) if len(low) > 1 else (
        nan, nan, nan)
    fits["b_low"] = -b
    repo = os.path.abspath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
    meta = {"date": time.strftime("%Y-%m-%d %H:%M %Z"), "machine": bl.machine_description(),
            "load_start": load_start, "load_end": bl.load_average(),
            "git": bl.git_revision(repo), "runtime": time.time() - t0,
            "steps": args.steps, "repeats": args.repeats, "method": args.method}
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    write_report(args.out, n_scan, p_scan, fits, meta, args.steps, args.repeats)
    if args.json:
        import json
        with open(args.json, "w") as fh:
            json.dump({"meta": meta, "n_scan": n_scan, "p_scan": p_scan, "fits": fits}, fh,
                      indent=1)
    bl.log(f"wrote {args.out} ({time.time() - t0:.0f} s)")


if __name__ == "__main__":
    bl.run_main("cost_scaling", main)
