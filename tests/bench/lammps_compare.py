#!/usr/bin/python3
"""yieldscale against LAMMPS on the same packings: cost per strain step, force evaluations per
step and mu(gamma). Called by lammps_compare.sh (which installs LAMMPS and makes the work dir);
see docs/benchmarks.md.

For each case (dimension, N, p~) a packing is prepared once with yieldscale (step 0 of a run with
gamma_max = 0), exported and converted to atom_style atomic; then the same file is sheared for
the same strain steps by
  - LAMMPS (the shared in.aqs2d / in.aqs3d with -var from_data 1): CG and FIRE,
  - yieldscale simulate --from: FIRE with the predictor (default), without it, and at the
    default tolerance,
each repeated; a run of 0 steps of each program gives the start-up cost to subtract. Further
packings of each case (seeds 2..K, K = 6 or --packings K) are
sheared the same way by LAMMPS CG and FIRE and yieldscale FIRE and Newton at the matched
tolerance: after the first plastic event the cost depends on the packing's path.

Tolerances. LAMMPS stops when the 2-norm of the whole force vector is below ftol (absolute);
yieldscale when the largest per-particle force is below force_tol * p (D_s = 1). Since
||F||_2 <= sqrt(N) max_i |F_i|, setting force_tol = ftol / (p sqrt(N)) makes yieldscale's
criterion imply LAMMPS's: it is at least as strict. ftol = 6.25e-9 p sqrt(N) (rounded to 3
digits) reproduces the tolerances of ../shared/lammps/README.md.
"""
import argparse
import json
import math
import os
import shutil
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import benchlib as bl  # noqa: E402

F_REL = 6.25e-9      # per-particle tolerance relative to p behind the shared README's ftol values
D_GAMMA = 1e-4
FIRE_DT = 0.05       # LAMMPS FIRE time step (the shared README's); yieldscale's default dt too

CASES = [  # (dimension, N, p~, strain steps): fewer steps for the two slow cases
    (2, 256, 0.05, 100), (2, 256, 1e-3, 100),
    (2, 1024, 0.05, 100), (2, 1024, 1e-3, 50),
    (3, 512, 0.05, 100), (3, 512, 1e-3, 50),
]
# Packings per case (seeds 1..K) unless --packings is given. After a plastic event the cost
# of the steps that follow depends on the path, and which minimum an instability ends in
# changes with the last bits of either program's arithmetic (one avalanche of 3D N = 512 at
# p~ = 1e-3 took 7.8k L-BFGS iterations on one path and a few hundred on another). At
# p~ = 1e-3 most strain steps cross events; at 0.05 they are rare but still most of Newton's
# cost (3D N = 512: the 2 drops of 100 steps made 59% of its evaluations, and three packings
# gave ratios of 8.8 to 11.1). So every case takes six, as many as its median needs at 1e-3.
PACKINGS = 6


SPLIT_VARIANTS = ("lmp_cg", "lmp_fire", "ys", "ys_newton")
FLOOR_EVALS = 20     # median evaluations per rising step read as 'a handful' in the text
TIGHT_PTOL = 1e-6    # pressure band of the extra mu check (both programs)
TIGHT_MAX_STEPS = 20

VARIANTS = [  # key, label
    ("lmp_cg", "LAMMPS CG"),
    ("lmp_fire", "LAMMPS FIRE"),
    ("ys", "yieldscale FIRE"),
    ("ys_nopred", "yieldscale FIRE, no predictor"),
    ("ys_default", "yieldscale FIRE, default tol"),
    ("ys_newton", "yieldscale Newton (matched tolerance)"),
]


def tolerances(n, p):
    ftol = float(f"{F_REL * p * math.sqrt(n):.3g}")
    force_tol = ftol / (p * math.sqrt(n))   # then sqrt(N) * force_tol * p = ftol exactly
    return ftol, force_tol


def case_name(d, n, p):
    return f"{d}D N={n} p~={p:g}"


class Runner:
    def __init__(self, args):
        self.args = args
        self.exe = args.exe or os.path.join(args.build, "yieldscale")
        self.work = args.work
        self.shared = args.lammps_scripts
        self.lmp = args.lmp
        self.env = dict(os.environ, OMP_NUM_THREADS="1")

    # -- LAMMPS
    def lammps(self, d, data, p, steps, ftol, minstyle, tag, extra=()):
        cmd = [self.lmp, "-in", os.path.join(self.shared, f"in.aqs{d}d"),
               "-var", "from_data", "1", "-var", "read", data, "-var", "P", repr(p),
               "-var", "nsteps", str(steps), "-var", "ftol", repr(ftol),
               "-var", "minstyle", minstyle, "-var", "dt", repr(FIRE_DT), "-var", "tag", tag,
               "-var", "incdir", self.shared, "-log", f"{tag}.log", "-screen", "none", *extra]
        for suffix in ("_steps.txt", "_tstart.txt", "_tend.txt"):
            path = os.path.join(self.work, tag + suffix)
            if os.path.exists(path):
                os.remove(path)
        wall, cpu, _ = bl.run_timed(cmd, cwd=self.work, env=self.env,
                                    what=f"LAMMPS ({minstyle}, {tag})")
        res = {"wall": wall, "cpu": cpu}
        if steps > 0:
            t0 = float(open(os.path.join(self.work, tag + "_tstart.txt")).read())
            t1 = float(open(os.path.join(self.work, tag + "_tend.txt")).read())
            res["loop_wall"] = t1 - t0
            res["log"] = bl.parse_lammps_log(os.path.join(self.work, tag + ".log"))
            res["steps"] = bl.read_lammps_steps(os.path.join(self.work, tag + "_steps.txt"))
            if len(res["steps"]["mu"]) != steps + 1:
                raise bl.BenchError(f"LAMMPS {tag}: {len(res['steps']['mu'])} rows in the "
                                    f"steps table, expected {steps + 1}")
        return res

    # -- yieldscale
    def yieldscale(self, d, data, p, steps, sets, tag):
        scene = os.path.join(self.work, f"scene-d{d}.toml")
        out_dir = os.path.join(self.work, "ys-" + tag)
        cmd = bl.yieldscale_simulate_cmd(self.exe, scene, out_dir, steps, from_file=data, sets=[
            f"p_tilde={p!r}", "output.snapshot_first=false", "output.snapshot_last=false",
            *sets])
        wall, cpu, out = bl.run_timed(cmd, cwd=self.work, what=f"yieldscale simulate ({tag})")
        res = {"wall": wall, "cpu": cpu}
        run_file = bl.run_file_from_stdout(out)
        if steps > 0:
            res["series"] = bl.read_series(run_file)
        shutil.rmtree(out_dir, ignore_errors=True)
        return res


def prepare_case(r, d, n, p, seed=1):
    ftol, force_tol = tolerances(n, p)
    run_file = bl.prepare(r.exe, r.work, d, n, p, seed=seed, force_tol=force_tol)
    prefix = os.path.join(r.work, f"prep-d{d}-N{n}-p{p:g}" + (f"-s{seed}" if seed != 1 else ""))
    bl.run_timed([r.exe, "export", run_file, "--step", "0", "--out", prefix,
                  "--format", "lammps"], what="yieldscale export")
    data = prefix + "-atomic.data"
    if bl.sphere_to_atomic(prefix + ".data", data) != d:
        raise bl.BenchError(f"{data}: dimension detection disagrees with the case")
    # The converted file must read back as the prepared state.
    _, _, js = bl.run_timed([r.exe, "inspect", data], what="yieldscale inspect")
    info = json.loads(js)
    if info["N"] != n or abs(info["p_tilde"] / p - 1) > 1e-4:
        raise bl.BenchError(f"{data}: inspect gives N={info['N']} p~={info['p_tilde']}")
    return data, ftol, force_tol, info


PACKING_VARIANTS = ("lmp_cg", "lmp_fire", "ys", "ys_newton")


def lammps_evals_per_step(log, steps):
    """LAMMPS's force evaluations per strain step: each minimize also evaluates once in its
    setup and once when it stops (Min::setup, Min::run), outside the count it reports."""
    return (log["evaluations"] + 2 * log["minimizations"]) / steps


def check_repeats_agree(runs, what):
    """yieldscale is deterministic: every repeat of a run must give the same stress ratios."""
    mu = runs[0]["series"]["stress_ratio"]
    for x in runs[1:]:
        if not (x["series"]["stress_ratio"] == mu).all():
            raise bl.BenchError(f"yieldscale {what}: repeats differ")


def remove_outputs(work, tag):
    """The LAMMPS outputs of one case or packing (files named TAG-...)."""
    for f in os.listdir(work):
        if f.startswith(tag + "-"):
            os.remove(os.path.join(work, f))


def measure_packing(r, d, n, p, steps, repeats, seed):
    """Another packing of a case (prepared with `seed`): CPU ms per strain step (medians over
    repeats, start-up subtracted) and force evaluations per step of the two LAMMPS minimizers
    and yieldscale's two methods at the matched tolerance."""
    data, ftol, force_tol, _ = prepare_case(r, d, n, p, seed)
    tag = f"d{d}N{n}p{p:g}s{seed}"
    fire_sets = [f"relax.force_tol={force_tol!r}"]
    sets = {"ys": fire_sets, "ys_newton": fire_sets + ["relax.method=newton"]}
    cpu = {k: [] for k in PACKING_VARIANTS}
    evals = {}
    ys_runs = {"ys": [], "ys_newton": []}
    base = {"lmp": [], "ys": []}
    for rep in range(repeats):
        bl.log(f"  {case_name(d, n, p)}, packing {seed}: repeat {rep + 1}/{repeats}")
        base["lmp"].append(r.lammps(d, data, p, 0, ftol, "cg", f"{tag}-base")["cpu"])
        base["ys"].append(r.yieldscale(d, data, p, 0, fire_sets, f"{tag}-base")["cpu"])
        for key, style in (("lmp_cg", "cg"), ("lmp_fire", "fire")):
            x = r.lammps(d, data, p, steps, ftol, style, f"{tag}-{style}")
            cpu[key].append(x["cpu"])
            evals[key] = lammps_evals_per_step(x["log"], steps)
        for key in ys_runs:
            x = r.yieldscale(d, data, p, steps, sets[key], f"{tag}-{key}")
            cpu[key].append(x["cpu"])
            ys_runs[key].append(x)
    for key, runs in ys_runs.items():
        check_repeats_agree(runs, f"{key} {tag}")
        evals[key] = float(runs[0]["series"]["force_evaluations"][1:].mean())
    remove_outputs(r.work, tag)
    b = {k: bl.median(v) for k, v in base.items()}
    cpu_ms = {k: bl.median([(c - b["lmp" if k.startswith("lmp") else "ys"]) / steps * 1e3
                            for c in v]) for k, v in cpu.items()}
    return {"seed": seed, "cpu_ms": cpu_ms, "evals": evals}


def packing_ratio(q):
    """The faster LAMMPS minimizer over yieldscale's faster method, for one packing."""
    c = q["cpu_ms"]
    return min(c["lmp_cg"], c["lmp_fire"]) / min(c["ys"], c["ys_newton"])


def case_packings(c):
    """The case's packings as measure_packing() gives them, the main packing (seed 1) first."""
    v = c["variants"]
    first = {"seed": 1, "cpu_ms": {k: v[k]["cpu_ms"] for k in PACKING_VARIANTS},
             "evals": {k: v[k]["evals"] for k in PACKING_VARIANTS}}
    return [first] + list(c.get("packings", []))


def measure_case(r, d, n, p, steps, repeats, packings=1):  # noqa: C901
    data, ftol, force_tol, info = prepare_case(r, d, n, p)
    tag = f"d{d}N{n}p{p:g}"
    ys_sets = {
        "ys": [f"relax.force_tol={force_tol!r}"],
        "ys_nopred": [f"relax.force_tol={force_tol!r}", "relax.extrapolate=false"],
        "ys_default": [],
        "ys_newton": [f"relax.force_tol={force_tol!r}", "relax.method=newton"],
    }
    runs = {k: [] for k, _ in VARIANTS}
    base = {"lmp": [], "ys": []}
    for rep in range(repeats):
        bl.log(f"  {case_name(d, n, p)}: repeat {rep + 1}/{repeats}")
        base["lmp"].append(r.lammps(d, data, p, 0, ftol, "cg", f"{tag}-base"))
        runs["lmp_cg"].append(r.lammps(d, data, p, steps, ftol, "cg", f"{tag}-cg"))
        base["ys"].append(r.yieldscale(d, data, p, 0, ys_sets["ys"], f"{tag}-base"))
        for key in ("ys", "ys_nopred", "ys_default", "ys_newton"):
            runs[key].append(r.yieldscale(d, data, p, steps, ys_sets[key], f"{tag}-{key}"))
        runs["lmp_fire"].append(r.lammps(d, data, p, steps, ftol, "fire", f"{tag}-fire"))
    # The same comparison with the pressure held to TIGHT_PTOL in both programs, over the steps
    # before the first drop: what is left is the force tolerance.
    k = min(bl.first_drop(runs["ys"][0]["series"]["stress_ratio"]),
            bl.first_drop(runs["lmp_cg"][0]["steps"]["mu"]))
    tight = None
    nt = min(k - 1, TIGHT_MAX_STEPS, steps)
    if nt >= 1:
        bl.log(f"  {case_name(d, n, p)}: pressure band {TIGHT_PTOL:g}, {nt} steps")
        lt = r.lammps(d, data, p, nt, ftol, "cg", f"{tag}-tight",
                      extra=["-var", "ptol_hi", repr(TIGHT_PTOL), "-var", "ptol_lo",
                             repr(TIGHT_PTOL)])
        yt = r.yieldscale(d, data, p, nt, ys_sets["ys"] + [f"relax.pressure_tol={TIGHT_PTOL!r}"],
                          f"{tag}-tight")
        tight = mu_checks({"ys": {"mu": yt["series"]["stress_ratio"], "p": yt["series"]["p_tilde"]},
                           "lmp_cg": {"mu": lt["steps"]["mu"], "p": lt["steps"]["press"]}},
                          pairs=[("ys", "lmp_cg")])["ys:lmp_cg"]
        tight["steps"] = nt
        tight["lmp_rescales"] = float(lt["steps"]["nrescale_cumulative"][-1])
    remove_outputs(r.work, tag)

    b_cpu = {k: bl.median([x["cpu"] for x in v]) for k, v in base.items()}
    b_wall = {k: bl.median([x["wall"] for x in v]) for k, v in base.items()}
    out = {"d": d, "N": n, "p": p, "steps": steps, "repeats": repeats, "ftol": ftol,
           "force_tol": force_tol, "prepared_p": info["p_tilde"], "variants": {},
           "base_cpu": b_cpu, "base_wall": b_wall}
    for key, label in VARIANTS:
        rs = runs[key]
        prog = "lmp" if key.startswith("lmp") else "ys"
        cpu = [(x["cpu"] - b_cpu[prog]) / steps * 1e3 for x in rs]
        if prog == "lmp":
            wall = [x["loop_wall"] / steps * 1e3 for x in rs]
            lg = rs[0]["log"]
            v = {"mu": rs[0]["steps"]["mu"], "p": rs[0]["steps"]["press"],
                 "evals_reported": lg["evaluations"] / steps,
                 "evals": lammps_evals_per_step(lg, steps),
                 "iterations": lg["iterations"] / steps,
                 "minimizations": lg["minimizations"] / steps,
                 "neighbor_builds": (lg["neighbor_builds"] + lg["minimizations"]) / steps,
                 "rescales": rs[0]["steps"]["nrescale_cumulative"][-1],
                 "retries": rs[0]["steps"]["nretry_cumulative"][-1],
                 "stops": lg["stops"], "version": lg["version"],
                 "step_evals": lammps_step_evals(lg, rs[0]["steps"], steps)}
            # wall-time breakdown over all repeats, as fractions of the strain-step loop
            loop = sum(x["loop_wall"] for x in rs)
            v["breakdown"] = {s: sum(x["log"][s] for x in rs) / loop
                              for s in ("Pair", "Neigh", "Comm", "Modify", "Output", "Other")}
            v["breakdown"]["outside"] = 1 - sum(x["log"]["loop_wall"] for x in rs) / loop
            # CPU of the minimizer loops alone (LAMMPS's own Loop time x % CPU use)
            v["loop_cpu_ms"] = bl.median([x["log"]["loop_cpu"] / steps * 1e3 for x in rs])
        else:
            wall = [(x["wall"] - b_wall[prog]) / steps * 1e3 for x in rs]
            s = rs[0]["series"]
            v = {"mu": s["stress_ratio"], "p": s["p_tilde"],
                 "evals": float(s["force_evaluations"][1:].mean()),
                 "evals_reported": float(s["force_evaluations"][1:].mean()),
                 "iterations": float(s["relax_iterations"][1:].mean()),
                 "max_force": float(s["max_force"][1:].max()),
                 "step_evals": [float(e) for e in s["force_evaluations"][1:]]}
            check_repeats_agree(rs, f"{key} {tag}")
        v["cpu_ms"] = bl.median(cpu)
        v["cpu_ms_all"] = cpu
        v["wall_ms"] = bl.median(wall)
        v["ns_per_particle_eval"] = v["cpu_ms"] * 1e6 / (v["evals"] * n)
        out["variants"][key] = v
    out["mu_checks"] = mu_checks(out["variants"])
    out["mu_tight"] = tight
    out["packings"] = [measure_packing(r, d, n, p, steps, repeats, seed)
                       for seed in range(2, packings + 1)]
    return out


def lammps_step_evals(log, table, steps):
    """Force evaluations of each strain step of a LAMMPS run, with the 2 per `minimize` it does
    not report: a step's minimizations are its first one, one per pressure rescale and one per
    CG restart (the steps table's cumulative counts), in the log's order."""
    per_min = log["per_minimize_evaluations"]
    resc, retry = table["nrescale_cumulative"], table["nretry_cumulative"]
    out, k = [], 0
    for i in range(1, steps + 1):
        m = 1 + int(round(resc[i] - resc[i - 1])) + int(round(retry[i] - retry[i - 1]))
        out.append(float(sum(e + 2 for e in per_min[k:k + m])))
        k += m
    if k != len(per_min):
        raise bl.BenchError(f"LAMMPS log: {len(per_min)} minimizations, the steps table "
                            f"accounts for {k}")
    return out


def has_split(c):
    """Whether a case has the per-step counts of every split variant (runs from before they
    were recorded do not)."""
    return all("step_evals" in c["variants"][k] for k in SPLIT_VARIANTS)


def event_split(v):
    """A run's strain steps split by whether its stress ratio fell (a plastic event) or not,
    with the force evaluations of each kind."""
    import numpy as np
    mu = np.asarray(v["mu"], dtype=float)
    ev = np.asarray(v["step_evals"], dtype=float)
    drop = mu[1:] < mu[:-1]
    rise = ~drop
    return {"steps": int(len(ev)), "drops": int(drop.sum()),
            "median_rise": float(np.median(ev[rise])) if rise.any() else float("nan"),
            "mean_rise": float(ev[rise].mean()) if rise.any() else float("nan"),
            "mean_drop": float(ev[drop].mean()) if drop.any() else float("nan"),
            "share_drop": float(ev[drop].sum() / ev.sum()) if ev.sum() > 0 else float("nan")}


MU_PAIRS = [("ys", "lmp_cg"), ("ys", "lmp_fire"), ("lmp_cg", "lmp_fire"), ("ys", "ys_nopred"),
            ("ys", "ys_default"), ("ys", "ys_newton"), ("ys_newton", "lmp_cg"),
            ("ys_newton", "lmp_fire")]


def mu_checks(variants, pairs=MU_PAIRS):
    res = {}
    for a, b in pairs:
        ma, mb = variants[a]["mu"], variants[b]["mu"]
        k = min(bl.first_drop(ma), bl.first_drop(mb))
        dmu = abs(ma - mb)
        inc = abs(ma[1:k] - ma[:k - 1]) if k > 1 else abs(ma[1:] - ma[:-1])
        dp = abs(variants[a]["p"] / variants[b]["p"] - 1)
        res[f"{a}:{b}"] = {"first_drop": k, "states": len(ma), "max_dmu": float(dmu[:k].max()),
                           "max_dmu_all": float(dmu.max()),
                           "mean_step_increment": float(inc.mean()) if len(inc) else float("nan"),
                           "max_dp_rel": float(dp[:k].max())}
    return res


# ------------------------------------------------------------------ pair-kernel micro benchmark

MICRO_IN = """units lj
dimension {d}
atom_style atomic
boundary p p p
atom_modify map array sort 0 0.0
read_data {data}
neighbor 0.3 bin
neigh_modify delay 0 every 1 check yes
{pair}
timestep 0.0
thermo_style custom step {thermo}
thermo {every}
run {steps}
"""

MICRO_VARIANTS = [  # key, label, pair, thermo keywords, thermo every
    ("forces", "table, forces only", "table", "", 0),
    ("energy", "table, + energy every evaluation", "table", "pe", 1),
    ("virial", "table, + energy and virial every evaluation", "table", "pe press", 1),
    ("small_table", "table of 1,001 points (instead of 50,001), forces only", "table1001", "", 0),
    ("lj", "analytic pair style (lj/cut, same cutoffs), forces only", "lj", "", 0),
]


def micro_pair(r, d, data, repeats, steps):
    """LAMMPS's pair loop per particle per evaluation (CPU ns), on a prepared packing: `run` with
    a zero time step evaluates the forces `steps` times with no motion and no rebuild."""
    tables = {"table": ("harmonic.table", 50001), "table1001": ("small/harmonic.table", 1001)}
    res = {}
    for key, label, pair, thermo, every in MICRO_VARIANTS:
        if pair in tables:
            t, npts = tables[pair]
            pair_lines = (f"pair_style table linear {npts}\npair_coeff 1 1 {t} SS\n"
                          f"pair_coeff 1 2 {t} SL\npair_coeff 2 2 {t} LL")
        else:
            pair_lines = ("pair_style lj/cut 1.4\npair_coeff 1 1 1.0 0.8909 1.0\n"
                          "pair_coeff 1 2 1.0 1.0691 1.2\npair_coeff 2 2 1.0 1.2473 1.4")
        inp = os.path.join(r.work, f"micro-{key}.in")
        with open(inp, "w") as f:
            f.write(MICRO_IN.format(d=d, data=data, pair=pair_lines, thermo=thermo,
                                    every=every, steps=steps))
        vals, other = [], []
        for _ in range(repeats):
            logf = os.path.join(r.work, f"micro-{key}.log")
            bl.run_timed([r.lmp, "-in", inp, "-log", logf, "-screen", "none"], cwd=r.work,
                         env=r.env, what=f"LAMMPS micro benchmark {key}")
            lg = bl.parse_lammps_log(logf, after=None)
            cpu_frac = lg["loop_cpu"] / lg["loop_wall"]
            n = int(open(data).read().split(" atoms")[0].split()[-1])
            vals.append(lg["Pair"] * cpu_frac / (steps * n) * 1e9)
            other.append((lg["Comm"] + lg["Other"]) * cpu_frac / (steps * n) * 1e9)
        res[key] = {"label": label, "pair_ns": bl.median(vals), "rest_ns": bl.median(other)}
    return res


def yieldscale_kernel(build):
    """yieldscale's force kernel, from the Google Benchmark target if it is built."""
    exe = os.path.join(build, "tests", "sim_bench")
    if not os.access(exe, os.X_OK):
        return None
    try:
        _, _, out = bl.run_timed([exe, "--benchmark_filter=BM_Forces<",
                                  "--benchmark_format=json", "--benchmark_repetitions=3",
                                  "--benchmark_report_aggregates_only"], what="sim_bench")
    except bl.BenchError as e:   # optional: the report says n/a
        bl.log(f"warning: {e}")
        return None
    res = {}
    for b in json.loads(out)["benchmarks"]:
        if b.get("aggregate_name") == "median" and "per_particle" in b:
            res[b["run_name"]] = b["per_particle"] * 1e9
    return res


# ------------------------------------------------------------------ report


def wall_text(v):
    # A wall time by subtraction below the CPU time means the start-up wall time varied more
    # than the run took: no number.
    return bl.fmt(v["wall_ms"]) if v["wall_ms"] >= 0.9 * v["cpu_ms"] else "n/a*"


def drop_text(m):
    if m["first_drop"] >= m["states"]:
        return f"none in {m['states'] - 1}"
    return str(m["first_drop"])


GOAL_RATIO = 10.0  # the goal: yieldscale at least 10x faster per converged strain step


def summary(results):
    """Per case: both LAMMPS minimizers against yieldscale's faster method at the matched
    tolerance, and whether the goal is met against the faster of the two LAMMPS minimizers."""
    L = ["CPU ms per strain step at the matched tolerance (medians; the full table is below). "
         "'fastest' is yieldscale's faster method of FIRE and Newton in this run; the ratios "
         "are LAMMPS / that method, and the goal is "
         f"{GOAL_RATIO:g}x against the faster LAMMPS minimizer.", "",
         "| case | LAMMPS CG | LAMMPS FIRE | yieldscale FIRE | yieldscale Newton | fastest | "
         "ratio to CG | ratio to FIRE | goal met | packings | ratio, median (range) | "
         "goal met by the median |",
         "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    met = 0
    met_median = 0
    for c in results:
        ratios = [packing_ratio(q) for q in case_packings(c)]
        med = bl.median(ratios)
        ok_median = med >= GOAL_RATIO
        met_median += ok_median
        v = c["variants"]
        best_key = min(("ys", "ys_newton"), key=lambda k: v[k]["cpu_ms"])
        best = v[best_key]["cpu_ms"]
        to_cg, to_fire = v["lmp_cg"]["cpu_ms"] / best, v["lmp_fire"]["cpu_ms"] / best
        ok = min(to_cg, to_fire) >= GOAL_RATIO
        met += ok
        L.append(f"| {case_name(c['d'], c['N'], c['p'])} | {bl.fmt(v['lmp_cg']['cpu_ms'])} | "
                 f"{bl.fmt(v['lmp_fire']['cpu_ms'])} | {bl.fmt(v['ys']['cpu_ms'])} | "
                 f"{bl.fmt(v['ys_newton']['cpu_ms'])} | "
                 f"{'Newton' if best_key == 'ys_newton' else 'FIRE'} | {to_cg:.1f} | "
                 f"{to_fire:.1f} | {'yes' if ok else 'no'} | {len(ratios)} | {med:.1f} "
                 f"({min(ratios):.1f}-{max(ratios):.1f}) | {'yes' if ok_median else 'no'} |")
    L.append("")
    L.append(f"Goal met in {met} of {len(results)} cases on the first packing, and by the median "
             f"over each case's packings in {met_median} of {len(results)}. 'ratio, median "
             "(range)' is the faster LAMMPS minimizer over yieldscale's faster method on each "
             "packing (seeds 1 to K, the section 'Other packings'): after the first plastic "
             "event each program's path, and so its cost, depends on the packing.")
    return "\n".join(L)


def write_packings(w, results):
    w("## Other packings")
    w("")
    w("CPU ms per strain step (medians over the repeats, start-up subtracted) and force "
      "evaluations per step (in brackets; LAMMPS's with the 2 per `minimize` it does not "
      "report) on each packing of each case, prepared and exported as the first one with the "
      "seed in column 'packing', at the matched tolerance. 'ratio' is the faster LAMMPS "
      "minimizer over yieldscale's faster method. Packing 1 is the one of every other table.")
    w("")
    w("| case | packing | LAMMPS CG | LAMMPS FIRE | yieldscale FIRE | yieldscale Newton | "
      "ratio |")
    w("|---|---|---|---|---|---|---|")
    for c in results:
        for q in case_packings(c):
            cells = " | ".join(f"{bl.fmt(q['cpu_ms'][k])} ({q['evals'][k]:.0f})"
                               for k in PACKING_VARIANTS)
            w(f"| {case_name(c['d'], c['N'], c['p'])} | {q['seed']} | {cells} | "
              f"{packing_ratio(q):.1f} |")
    w("")


def write_split(w, results):
    w("## Steps with and without a plastic event")
    w("")
    w("Force evaluations per strain step (LAMMPS's with the 2 per `minimize` it does not "
      "report), each run's steps split by its own stress ratio: 'rise' where mu_k >= mu_{k-1} "
      "(loading between events, where the response is nearly linear), 'drop' where mu fell (a "
      "plastic event). After the first event the programs' paths part, so each is split by its "
      "own curve. 'share' is the fraction of the run's evaluations made in the drop steps.")
    w("")
    w("| case | program | drops / steps | median evals, rise | mean evals, rise | "
      "mean evals, drop | share in drops |")
    w("|---|---|---|---|---|---|---|")
    for c in results:
        for key in SPLIT_VARIANTS:
            e = event_split(c["variants"][key])
            w(f"| {case_name(c['d'], c['N'], c['p'])} | {dict(VARIANTS)[key]} | "
              f"{e['drops']} / {e['steps']} | {e['median_rise']:.0f} | {e['mean_rise']:.0f} | "
              f"{e['mean_drop']:.0f} | {100 * e['share_drop']:.0f}% |")
    w("")


def write_report(path, results, micro, ys_kernel, meta):
    L = []
    w = L.append
    w("# yieldscale and LAMMPS on the same packings")
    w("")
    w(f"Written by `tests/bench/lammps_compare.sh` on {meta['date']}; machine: {meta['machine']}; "
      f"load average {meta['load_start']} at the start, {meta['load_end']} at the end (the "
      f"machine is shared). yieldscale {meta['git']}, {meta['lammps']}. "
      f"Total run time {meta['runtime']:.0f} s.")
    w("")
    counts = sorted({len(case_packings(c)) for c in results})
    k = counts[-1]
    if k == 1:
        others = ""
    elif len(counts) == 1:
        others = "; the section 'Other packings' adds seed" + (" 2" if k == 2 else f"s 2-{k}")
    else:
        others = ("; the section 'Other packings' adds seeds 2 to "
                  + " or ".join(str(c) for c in counts if c > 1)
                  + " (the summary's column 'packings')")
    w("Each case: one packing prepared by yieldscale (seed 1, force_tol 6.25e-9, pressure within "
      f"1e-8 relative{others}), exported, converted to atom_style atomic, and sheared from "
      "that same file by both "
      f"programs for the same strain steps of {D_GAMMA:g} (column 'steps') at fixed pressure "
      "(rescale when |p/P - 1| > 0.5%). LAMMPS: `../shared/lammps/in.aqs2d` / `in.aqs3d` with "
      f"`-var from_data 1`, CG (quadratic line search) or FIRE (dt {FIRE_DT:g}). yieldscale: "
      "`simulate --from`, FIRE and Newton (`relax.method = \"newton\"`). One process, one core "
      "each.")
    w("")
    w("Tolerances: LAMMPS stops at ||F||_2 < ftol (2-norm of the whole force vector, absolute); "
      "yieldscale at max_i |F_i| < force_tol p. As ||F||_2 <= sqrt(N) max_i |F_i|, "
      "force_tol = ftol / (p sqrt(N)) makes yieldscale at least as strict; here "
      "ftol = 6.25e-9 p sqrt(N) (the shared README's values), so force_tol = 6.25e-9. "
      "'default tol' is yieldscale's default force_tol 1e-6 (equivalent to ftol = 1e-6 p sqrt(N), "
      "160x looser), for reference only.")
    w("")
    w("Times: **CPU ms per strain step** = (CPU time of the run - CPU time of a 0-step run of the "
      "same program on the same file) / steps, median over repeats (CPU time from getrusage, so "
      "waiting for the shared core is not counted). Wall ms per step: LAMMPS from its own clock "
      "around the strain-step loop, yieldscale by the same subtraction as CPU. Force evaluations "
      "per step: yieldscale's `force_evaluations` series (every evaluation, including the "
      "pressure check); LAMMPS's reported `force evaluations` summed over the minimizations of "
      "the strain steps, and in brackets with the 2 evaluations per `minimize` that it does not "
      "count (setup and final). ratio = LAMMPS / yieldscale FIRE (predictor, matched "
      "tolerance).")
    w("")
    w("## Summary")
    w("")
    w(summary(results))
    w("")
    write_packings(w, results)
    w("## Every variant")
    w("")
    w("| case | steps | program | ftol / force_tol | force evals per step | CPU ms per step | "
      "wall ms per step | ns per particle per eval | CPU ratio | evals ratio |")
    w("|---|---|---|---|---|---|---|---|---|---|")
    for c in results:
        ref = c["variants"]["ys"]
        for key, label in VARIANTS:
            v = c["variants"][key]
            if key.startswith("lmp"):
                tol = f"ftol {c['ftol']:.3g}"
                ev = f"{v['evals_reported']:.0f} ({v['evals']:.0f})"
                ratio = f"**{v['cpu_ms'] / ref['cpu_ms']:.1f}**"
                eratio = f"{v['evals'] / ref['evals']:.1f}"
            else:
                tol = ("force_tol 1e-6" if key == "ys_default"
                       else f"force_tol {c['force_tol']:.3g}")
                ev = f"{v['evals']:.0f}"
                ratio = "1" if key == "ys" else f"{v['cpu_ms'] / ref['cpu_ms']:.2f}"
                eratio = "1" if key == "ys" else f"{v['evals'] / ref['evals']:.2f}"
            w(f"| {case_name(c['d'], c['N'], c['p'])} | {c['steps']} | {label} | {tol} | {ev} | "
              f"{bl.fmt(v['cpu_ms'])} | {wall_text(v)} | "
              f"{v['ns_per_particle_eval']:.0f} | {ratio} | {eratio} |")
    if any(wall_text(v) == "n/a*" for c in results for v in c["variants"].values()):
        w("")
        w("n/a*: the wall time by subtraction came out below the CPU time (the start-up wall "
          "time of the shared machine varied by more than the run took).")
    w("")
    w(f"Repeats: {results[0]['repeats']} per case. CPU ms per step of every repeat, in order:")
    w("")
    for c in results:
        parts = []
        for key, label in VARIANTS:
            vals = c["variants"][key]["cpu_ms_all"]
            parts.append(label + " " + ", ".join(bl.fmt(x) for x in vals))
        w(f"- {case_name(c['d'], c['N'], c['p'])}: " + "; ".join(parts))
    w("")
    # Raw numbers of a run from before the per-step counts were recorded have no split.
    if all(has_split(c) for c in results):
        write_split(w, results)
    w("## mu(gamma) before the first plastic event")
    w("")
    w("max |d mu| over steps 0 to k-1, k the first drop of mu (the first step with "
      "mu_k < mu_{k-1} in either series), next to the mean |mu_i - mu_{i-1}| per step over the "
      "same steps (the resolution of the curve), the largest relative pressure difference over "
      "those steps, and max |d mu| over all steps (after an event the two programs may land in "
      "different minima).")
    w("")
    w("| case | compared | first drop at step | max abs d mu | mean abs mu step | "
      "d mu / mu step | max abs dp/p | max abs d mu, all steps |")
    w("|---|---|---|---|---|---|---|---|")
    names = dict(VARIANTS)
    for c in results:
        for pair, m in c["mu_checks"].items():
            a, b = pair.split(":")
            w(f"| {case_name(c['d'], c['N'], c['p'])} | {names[a]} vs {names[b]} | "
              f"{drop_text(m)} | {m['max_dmu']:.1e} | {m['mean_step_increment']:.1e} | "
              f"{m['max_dmu'] / m['mean_step_increment']:.0e} | "
              f"{m['max_dp_rel']:.1e} | {m['max_dmu_all']:.1e} |")
        m = c["mu_tight"]
        if m:
            w(f"| {case_name(c['d'], c['N'], c['p'])} | yieldscale FIRE vs LAMMPS CG, both "
              f"with pressure band {TIGHT_PTOL:g} ({m['steps']} steps) | {drop_text(m)} | "
              f"{m['max_dmu']:.1e} | {m['mean_step_increment']:.1e} | "
              f"{m['max_dmu'] / m['mean_step_increment']:.0e} | {m['max_dp_rel']:.1e} | "
              f"{m['max_dmu_all']:.1e} |")
    w("")
    w(f"The rows 'pressure band {TIGHT_PTOL:g}' repeat the first comparison over the steps "
      f"before the first drop (at most {TIGHT_MAX_STEPS}) with the pressure held to "
      f"|p/P - 1| < {TIGHT_PTOL:g} in both programs (LAMMPS: -var ptol_hi and ptol_lo; "
      "yieldscale: relax.pressure_tol), so that what remains is the force tolerance.")
    w("")
    w("## Where LAMMPS's time goes")
    w("")
    w("Per strain step of the shared scripts: `minimize` calls (1 + pressure rescales + CG "
      "restarts), full neighbor-list builds (one in every `minimize` setup plus those triggered "
      "by the skin/2 check), and the wall-time split of the strain-step loop by LAMMPS's timers "
      "(Pair: pair style; Neigh: list builds; Comm: ghost-atom copies; Other: the minimizer's "
      "own vector work; outside: everything between minimizations, i.e. `minimize` setup "
      "(init, the setup build and evaluation), `change_box`, the input script's variables, "
      "`if` and `jump`, and the per-minimization statistics output). Pressure rescales and CG "
      "restarts are totals over the run.")
    w("")
    w("| case | minimizer | minimize per step | neighbor builds per step | rescales | "
      "CG restarts | Pair | Neigh | Comm | Other + Modify + Output | outside minimize | "
      "CPU ms in minimize loops | stop reasons |")
    w("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for c in results:
        for key in ("lmp_cg", "lmp_fire"):
            v = c["variants"][key]
            b = v["breakdown"]
            stops = ", ".join(f"{k}: {n}" for k, n in sorted(v["stops"].items()))
            w(f"| {case_name(c['d'], c['N'], c['p'])} | {names[key].split()[1]} | "
              f"{v['minimizations']:.2f} | {v['neighbor_builds']:.2f} | {v['rescales']:.0f} | "
              f"{v['retries']:.0f} | {100 * b['Pair']:.0f}% | {100 * b['Neigh']:.0f}% | "
              f"{100 * b['Comm']:.0f}% | {100 * (b['Other'] + b['Modify'] + b['Output']):.0f}% | "
              f"{100 * b['outside']:.0f}% | {bl.fmt(v['loop_cpu_ms'])} | {stops} |")
    w("")
    w("### The pair loop alone")
    w("")
    w("LAMMPS `run` with a zero time step on the prepared 2D N=1024 and 3D N=512 packings at "
      "p~=0.05 (no motion, no list rebuild): CPU ns per particle per evaluation in the pair "
      "style (Pair timer x % CPU use, median of the repeats), and in Comm + Other. Inside "
      "`minimize` LAMMPS computes the "
      "energy at every evaluation (Min::ev_set sets eflag_global always) and the virial only "
      "when a pressure compute needs it (the first and last evaluation, for thermo output).")
    w("")
    w("| variant | 2D N=1024 pair | 2D N=1024 comm+other | 3D N=512 pair | "
      "3D N=512 comm+other |")
    w("|---|---|---|---|---|")
    for key, label, *_ in MICRO_VARIANTS:
        a, b = micro[2][key], micro[3][key]
        w(f"| {label} | {a['pair_ns']:.1f} | {a['rest_ns']:.1f} | {b['pair_ns']:.1f} | "
          f"{b['rest_ns']:.1f} |")
    if ys_kernel:
        k2 = ys_kernel.get("BM_Forces<2>/N:1024/p_low:0")
        k3 = ys_kernel.get("BM_Forces<3>/N:512/p_low:0")
        w(f"| yieldscale `compute_forces` (sim_bench BM_Forces, median of 3, its own packing) | "
          f"{bl.fmt(k2)} | - | {bl.fmt(k3)} | - |")
    w("")
    w(explanation(results, micro, ys_kernel))
    with open(path, "w") as f:
        f.write("\n".join(L) + "\n")


def decomposition(c):
    """LAMMPS's CPU per evaluation per particle, split by its timers, next to yieldscale's."""
    n = c["N"]
    rows = {}
    for key in ("lmp_cg", "lmp_fire"):
        v = c["variants"][key]
        b = v["breakdown"]
        inside = 1 - b["outside"]            # fraction of the loop's wall time in minimize loops
        per = 1e6 / (v["evals"] * n)         # ms per step -> ns per particle per evaluation
        loop_cpu = min(v["loop_cpu_ms"], v["cpu_ms"])
        split = {s: loop_cpu * b[s] / inside * per if inside > 0 else float("nan")
                 for s in ("Pair", "Neigh", "Comm")}
        split["Min"] = loop_cpu * (b["Other"] + b["Modify"] + b["Output"]) / inside * per
        split["outside"] = (v["cpu_ms"] - loop_cpu) * per
        split["total"] = v["ns_per_particle_eval"]
        rows[key] = split
    return rows


def explanation(results, micro, ys_kernel):
    """The 'where the gap comes from' section, with this run's numbers."""
    def rng(vals, f="{:.1f}"):
        vals = [x for x in vals if not math.isnan(x)]
        if not vals:
            return "n/a"
        lo, hi = f.format(min(vals)), f.format(max(vals))
        return lo if lo == hi else f"{lo}-{hi}"

    V = lambda key, field: [c["variants"][key][field] for c in results]  # noqa: E731
    ratio = lambda a, b, field: [x / y for x, y in zip(V(a, field), V(b, field))]  # noqa: E731
    cpu_cg, cpu_fire = ratio("lmp_cg", "ys", "cpu_ms"), ratio("lmp_fire", "ys", "cpu_ms")
    ev_cg, ev_fire = ratio("lmp_cg", "ys", "evals"), ratio("lmp_fire", "ys", "evals")
    ev_fire_np = ratio("lmp_fire", "ys_nopred", "evals")
    ev_cg_np = ratio("lmp_cg", "ys_nopred", "evals")
    pred = ratio("ys_nopred", "ys", "evals")
    cg_per_it = [e / i for e, i in zip(V("lmp_cg", "evals_reported"), V("lmp_cg", "iterations"))]
    per_cg = ratio("lmp_cg", "ys", "ns_per_particle_eval")
    per_fire = ratio("lmp_fire", "ys", "ns_per_particle_eval")
    m2, m3 = micro[2], micro[3]
    k2 = (ys_kernel or {}).get("BM_Forces<2>/N:1024/p_low:0")
    k3 = (ys_kernel or {}).get("BM_Forces<3>/N:512/p_low:0")
    vir = max(abs(m2["virial"]["pair_ns"] / m2["energy"]["pair_ns"] - 1),
              abs(m3["virial"]["pair_ns"] / m3["energy"]["pair_ns"] - 1))
    virial_note = (" (about the same: the cost is the per-pair tally call, not what it sums)"
                   if vir < 0.15 else "")
    L = ["## Where the gap comes from", ""]
    L.append(
        f"LAMMPS / yieldscale CPU time per strain step: {rng(cpu_cg)} with CG, {rng(cpu_fire)} "
        f"with FIRE, over these cases. Time per step = (force evaluations per step) x (cost per "
        f"evaluation), and the ratio factors the same way:")
    L.append("")
    L.append("| case | evals ratio CG | evals ratio FIRE | cost per eval ratio CG | "
             "cost per eval ratio FIRE | yieldscale evals, no predictor / predictor |")
    L.append("|---|---|---|---|---|---|")
    for c, a, b, x, y, z in zip(results, ev_cg, ev_fire, per_cg, per_fire, pred):
        L.append(f"| {case_name(c['d'], c['N'], c['p'])} | {a:.2f} | {b:.2f} | {x:.2f} | "
                 f"{y:.2f} | {z:.2f} |")
    L.append("")
    L.append(
        "**Evaluations.** LAMMPS's counts here include the two evaluations of every `minimize` "
        "it does not report (setup and final). yieldscale's predictor (start each step from "
        "the affine step plus the previous step's non-affine displacement and box scale) "
        f"saves a factor {rng(pred, '{:.2f}')}; against yieldscale without it LAMMPS needs "
        f"{rng(ev_cg_np, '{:.2f}')}x the evaluations with CG and {rng(ev_fire_np, '{:.2f}')}x "
        f"with FIRE. The rest is the minimizers and the script: CG's quadratic line search "
        f"spends {rng(cg_per_it, '{:.2f}')} evaluations per iteration; LAMMPS's FIRE waits "
        "`delaystep` = 20 downhill steps before it grows dt or lowers alpha (yieldscale's "
        "N_delay is 5), and each `minimize` restarts from rest at the initial dt. Pressure: "
        "both programs rescale once |p/P - 1| > 0.5% and relax again, but the shared scripts "
        "rescale until |p/P - 1| < 0.1% (an estimated bulk modulus, one `minimize` from "
        "scratch per try), while yieldscale takes a Newton step on p and accepts any pressure "
        "back inside the 0.5% band.")
    L.append("")
    L.append(
        "**Cost per evaluation**, in CPU ns per particle per evaluation: the whole strain step "
        "divided by its evaluations, and for LAMMPS split by its timers (minimize-loop CPU "
        "time apportioned by the Pair / Neigh / Comm / rest-of-minimizer wall-time shares; "
        "'outside' = CPU time per step not inside a minimize loop: `minimize` init and setup "
        "with its neighbor build and evaluation, statistics output, `change_box`, the "
        "script's variables, `if` and `jump`):")
    L.append("")
    L.append("| case | minimizer | LAMMPS total | pair | neighbor | comm | minimizer rest | "
             "outside minimize | yieldscale total |")
    L.append("|---|---|---|---|---|---|---|---|---|")
    for c in results:
        dec = decomposition(c)
        for key in ("lmp_cg", "lmp_fire"):
            d = dec[key]
            L.append(f"| {case_name(c['d'], c['N'], c['p'])} | {key[4:].upper()} | "
                     f"{d['total']:.0f} | {d['Pair']:.0f} | {d['Neigh']:.1f} | {d['Comm']:.1f} | "
                     f"{d['Min']:.1f} | {d['outside']:.1f} | "
                     f"{c['variants']['ys']['ns_per_particle_eval']:.1f} |")
    L.append("")
    decs = [decomposition(c)[k] for c in results for k in ("lmp_cg", "lmp_fire")]
    share = lambda part: [d[part] / d["total"] for d in decs]  # noqa: E731
    ns = lambda part: [d[part] for d in decs]  # noqa: E731
    small = [d["Neigh"] + d["Comm"] for d in decs]
    ys_rest = []   # yieldscale's cost per evaluation besides the force routine, where known
    for c in results:
        low = 0 if c["p"] == 0.05 else 1 if c["p"] == 1e-3 else None
        name = {(2, 1024): "BM_Forces<2>/N:1024", (3, 512): "BM_Forces<3>/N:512"}.get(
            (c["d"], c["N"]))
        kern = (ys_kernel or {}).get(f"{name}/p_low:{low}") if name and low is not None else None
        if kern:
            ys_rest.append(c["variants"]["ys"]["ns_per_particle_eval"] - kern)
    tab2 = m2["forces"]["pair_ns"] / m2["lj"]["pair_ns"] - 1
    tab3 = m3["forces"]["pair_ns"] / m3["lj"]["pair_ns"] - 1
    size2 = m2["forces"]["pair_ns"] / m2["small_table"]["pair_ns"] - 1
    size3 = m3["forces"]["pair_ns"] / m3["small_table"]["pair_ns"] - 1
    ref = next((c for c in results if (c["d"], c["N"], c["p"]) == (2, 1024, 0.05)), None)
    inside_note = ""
    if ref:
        inside = decomposition(ref)["lmp_cg"]["Pair"]
        if abs(inside / m2["energy"]["pair_ns"] - 1) < 0.25:
            inside_note = (f", close to the pair style's {inside:.0f} ns inside `minimize` for "
                           f"2D N=1024 p~=0.05 above")
    L.append("What LAMMPS does per evaluation that yieldscale does not, largest first:")
    L.append("")
    L.append(
        f"- *The pair style*: {rng(share('Pair'), '{:.0%}')} of LAMMPS's cost per evaluation, "
        f"{rng(ns('Pair'), '{:.0f}')} ns per particle"
        + (f", against {k2:.1f} (2D N=1024) and {k3:.1f} ns (3D N=512, both p~=0.05) for "
           f"yieldscale's whole force routine (sim_bench BM_Forces: forces, largest force, "
           f"list validity check)"
           if k2 and k3 else "")
        + ". The pair-loop benchmark takes it apart:")
    L.append(
        f"  - *energy at every evaluation*: `minimize` requests the energy at every evaluation "
        f"(Min::ev_set sets eflag_global always: CG's line search uses it; FIRE would only "
        f"for the energy criterion, which etol = 0 switches off), so the pair style calls its "
        f"per-pair tally. That takes the table style from {m2['forces']['pair_ns']:.1f} to "
        f"{m2['energy']['pair_ns']:.1f} ns (2D) and from {m3['forces']['pair_ns']:.1f} to "
        f"{m3['energy']['pair_ns']:.1f} ns (3D){inside_note}; energy and virial together: "
        f"{m2['virial']['pair_ns']:.1f} "
        f"and {m3['virial']['pair_ns']:.1f} ns{virial_note}. yieldscale's FIRE computes "
        f"forces and the largest force only, and energy and stress once per relaxation.")
    L.append(
        f"  - *table interpolation*: `pair_style table linear` (bin index from r^2, "
        f"interpolation of f/r, and of e when tallied) against the analytic `lj/cut` with the "
        f"same cutoffs, forces only: {m2['forces']['pair_ns']:.1f} vs "
        f"{m2['lj']['pair_ns']:.1f} ns (2D, {100 * tab2:+.0f}%), {m3['forces']['pair_ns']:.1f} "
        f"vs {m3['lj']['pair_ns']:.1f} ns (3D, {100 * tab3:+.0f}%). "
        + ("Part of that is the table's size" if max(size2, size3) > 0.15 else
           "The table's size hardly matters")
        + f": the full table costs {100 * size2:+.0f}% (2D) and {100 * size3:+.0f}% (3D) "
        f"against one of 1,001 points (three tables of 50,001 points and six arrays each, "
        f"about 7 MB, against a 2 MB L2 cache).")
    L.append(
        f"  - what remains, LAMMPS's analytic `lj/cut` ({m2['lj']['pair_ns']:.1f} / "
        f"{m3['lj']['pair_ns']:.1f} ns) against yieldscale's routine"
        + (f" ({k2:.1f} / {k3:.1f} ns)" if k2 and k3 else "")
        + ", is the generic pair loop: per-pair type lookups of cutoff and coefficients, a "
        "half list over local and ghost atoms with Newton's third law applied to ghosts, "
        "and 3-component vectors in 2D.")
    L.append(
        f"- *The minimizer's own vector work* (LAMMPS's 'Other' timer: CG directions, dot "
        f"products and the line search's saved vectors; FIRE's velocity mixing; the force "
        f"norm at every iteration): {rng(ns('Min'), '{:.1f}')} ns per particle per evaluation, "
        f"always over 3 components per atom, also in 2D"
        + (f"; all of yieldscale's work besides its force routine (its whole cost per "
           f"evaluation less the sim_bench figure at the same d, N and p~) is "
           f"{rng(ys_rest, '{:.1f}')} ns." if ys_rest else "."))
    L.append(
        f"- *Per-step fixed cost* ('outside minimize', {rng(ns('outside'), '{:.1f}')} ns per "
        f"particle per evaluation, the most for small N and few evaluations per step): every "
        f"`minimize` re-initialises (init, setup with a full neighbor-list build and one "
        f"evaluation, thermo output with the virial at its first and last step, statistics and "
        f"the timing summary), and the input-script loop (variables, `if`, `jump SELF`, which "
        f"re-reads the script from its top) runs once per step.")
    L.append(
        f"- *Neighbor lists and ghost atoms* cost little here: the skin/2 criterion rarely "
        f"triggers a rebuild inside a minimization ('neighbor builds per step' is about one, "
        f"the setup build, which is counted in 'outside'), and ghost-atom copies plus "
        f"in-loop builds come to {rng(small, '{:.1f}')} ns per particle per evaluation. "
        f"yieldscale keeps pairs with their periodic-image shift, continuous across the "
        f"Lees-Edwards boundary, and rebuilds only when motion or accumulated strain can "
        f"have brought an unlisted pair within range (docs/physics.md): with skin 0.3 and list "
        f"radius 1.7 the strain alone uses the skin up after a strain of about 0.35.")
    L.append(
        "- Not in the comparison: `fix box/relax`. The shared scripts hold the pressure by "
        "rescaling at fixed box like yieldscale; they use box/relax only once, to bring the "
        "read configuration to P before the first step, and both 0-step baselines subtract "
        "it. (Their README measures box/relax under shear at ~13x the cost per step.)")
    L.append("")
    newton_faster = [case_name(c["d"], c["N"], c["p"]) for c in results
                     if c["variants"]["ys_newton"]["cpu_ms"] < c["variants"]["ys"]["cpu_ms"]]
    newton_slower = [case_name(c["d"], c["N"], c["p"]) for c in results
                     if c["variants"]["ys_newton"]["cpu_ms"] >= c["variants"]["ys"]["cpu_ms"]]
    L.append(
        "**Newton** (`relax.method = \"newton\"`): force evaluations per strain step, Newton "
        "against LAMMPS FIRE, "
        + "; ".join(f"{case_name(c['d'], c['N'], c['p'])} "
                    f"{c['variants']['ys_newton']['evals']:.0f} vs "
                    f"{c['variants']['lmp_fire']['evals']:.0f}" for c in results)
        + ". Between plastic events the response is nearly linear, so one or two Newton steps "
        "from the predictor converge (the counts include the iterations through events: "
        "L-BFGS's, and FIRE's where L-BFGS stops or after the last hand-over). "
        f"Its cost is then the linear algebra (the LDL^T factorisation of the contact Hessian, "
        f"kept across strain steps as the preconditioner of conjugate gradients, "
        f"docs/physics.md), not the evaluations. It is the faster of yieldscale's two methods "
        f"in {', '.join(newton_faster) or 'no case'}"
        + (f", and the slower in {', '.join(newton_slower)}" if newton_slower else "") + ". "
        "Where it falls short of the goal: at p~ = 1e-3 most strain steps of the larger systems "
        "cross a plastic event (the first drop of mu comes within a few steps), where the "
        "Hessian is not positive definite and Newton hands over to L-BFGS, whose iterations "
        "through the events are most of the cost (and in 3D each event also costs "
        "refactorisations); in 3D the factor fills in (about 240k non-zeros for 1536 unknowns, "
        "10x the Hessian's: sim_bench BM_NewtonAlgebra), so one factorisation by particle blocks "
        "costs as much as 300-500 force evaluations and each PCG iteration about 10. Between "
        "events the "
        "kept factorisation, corrected for the contacts made and broken since (docs/physics.md), "
        "saves most refactorisations, which is what puts Newton ahead of FIRE in 3D at "
        "p~ = 0.05; each PCG iteration still costs as much as several of FIRE's evaluations.")
    split = [(c, event_split(c["variants"]["ys_newton"]), event_split(c["variants"]["lmp_fire"]))
             for c in results if has_split(c)]
    if split:
        L.append("")
        floor = [case_name(c["d"], c["N"], c["p"]) for c, e, _ in split
                 if e["median_rise"] <= FLOOR_EVALS]
        above = [case_name(c["d"], c["N"], c["p"]) for c, e, _ in split
                 if e["median_rise"] > FLOOR_EVALS]
        text = ("Split by stress drops ('Steps with and without a plastic event'): on the steps "
                "where mu rose, the median evaluations per step, Newton against LAMMPS FIRE, "
                "were "
                + "; ".join(f"{case_name(c['d'], c['N'], c['p'])} {e['median_rise']:.0f} vs "
                            f"{f['median_rise']:.0f}" for c, e, f in split) + ". ")
        if floor:
            text += (f"Where that median is at most {FLOOR_EVALS} ({', '.join(floor)}), Newton "
                     "is at the floor of a handful of evaluations per step between events. ")
        if above:
            text += (f"In {', '.join(above)} even the median rising step crossed an "
                     "instability (a rearrangement without a net drop of mu, or one set off by a "
                     "pressure rescale), so most steps there are relaxed through L-BFGS. ")
        text += ("The steps where mu fell made "
                 + ", ".join(f"{100 * e['share_drop']:.0f}%" for _, e, _ in split)
                 + " of Newton's evaluations (same order). Through an instability Newton hands "
                 "over to L-BFGS, with which whole Newton runs at p~ = 1e-3 take about 0.6 of the "
                 "evaluations they took with FIRE there, at a higher cost per iteration "
                 "(docs/benchmarks.md): there the ratio is set by the cost of "
                 "an evaluation and the iterations an event takes, not by the floor.")
        L.append(text)
    L.append("")
    same_p, diff_p, ratios = [], [], []
    for c in results:
        for pair in ("ys:lmp_cg", "ys:lmp_fire"):
            m = c["mu_checks"][pair]
            (same_p if m["max_dp_rel"] < 1e-6 else diff_p).append(m["max_dmu"])
            ratios.append(m["max_dmu"] / m["mean_step_increment"])
    lmp_self = [c["mu_checks"]["lmp_cg:lmp_fire"]["max_dmu"] for c in results]
    tight = [c["mu_tight"]["max_dmu"] for c in results if c["mu_tight"]]
    e = "{:.1e}"
    L.append(
        "**mu(gamma).** Before the first drop of mu, yieldscale and LAMMPS (either minimizer) "
        f"give the same mu(gamma): where both held the packing at the same pressure (no "
        f"rescale before the drop, |dp/p| < 1e-6) max |d mu| is {rng(same_p, e)}, the level "
        f"at which LAMMPS's CG and FIRE differ from each other ({rng(lmp_self, e)}), i.e. the "
        f"force tolerance. Where a pressure rescale came before the drop in one program, the "
        f"two pressures differ by up to the band (|dp/p| up to a few 1e-3 in the table) and "
        f"mu by {rng(diff_p, e)}: LAMMPS rescales back to within 0.1%, yieldscale "
        f"accepts anything within 0.5%. With the band narrowed to {TIGHT_PTOL:g} in both, "
        f"that difference goes away ({rng(tight, e)}). All of it is at most "
        f"{max(ratios):.0e} of the change of mu in one strain step. After a plastic event "
        f"the curves can part ('all steps' column): the minimizers may end in different "
        f"minima after an instability, and the pressure band is then crossed at different "
        f"steps.")
    return "\n".join(L)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--build", required=True)
    ap.add_argument("--exe", help="yieldscale executable (default BUILD/yieldscale)")
    ap.add_argument("--work", help="scratch directory (must exist)")
    ap.add_argument("--out", required=True, help="Markdown report to write")
    ap.add_argument("--json", help="also write the raw numbers here")
    ap.add_argument("--lammps-scripts", default="/work/shared/lammps")
    ap.add_argument("--lmp", default="lmp")
    ap.add_argument("--steps", type=int, help="strain steps of every case (default: per case)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--packings", type=int,
                    help="packings per case (seeds 1..K; the detailed tables are seed 1's; "
                         f"default {PACKINGS})")
    ap.add_argument("--micro-steps", type=int, default=5000)
    ap.add_argument("--micro-repeats", type=int, default=5)
    ap.add_argument("--cases", help="comma-separated indices into the case list (testing)")
    ap.add_argument("--render-json", metavar="FILE",
                    help="only rewrite the report from the raw numbers of an earlier --json")
    args = ap.parse_args()
    if args.render_json:
        with open(args.render_json) as f:
            raw = json.load(f)
        import numpy as np
        for c in raw["cases"]:
            for v in c["variants"].values():
                v["mu"], v["p"] = np.asarray(v["mu"]), np.asarray(v["p"])
            # Pairs added to MU_PAIRS since the run are computed from its series.
            missing = [pair for pair in MU_PAIRS if ":".join(pair) not in c["mu_checks"]]
            c["mu_checks"].update(mu_checks(c["variants"], missing))
        micro = {int(k): v for k, v in raw["micro"].items()}
        write_report(args.out, raw["cases"], micro, raw["yieldscale_kernel"], raw["meta"])
        bl.log(f"wrote {args.out} (from {args.render_json})")
        return
    if not args.work:
        ap.error("--work is required")
    if args.packings is not None and args.packings < 1:
        ap.error("--packings must be at least 1")
    t_start = time.time()
    load_start = bl.load_average()
    r = Runner(args)
    for f in ("in.aqs2d", "in.aqs3d", "relax.inc", "make_table.py"):
        if not os.path.exists(os.path.join(args.lammps_scripts, f)):
            raise bl.BenchError(f"{args.lammps_scripts}/{f} not found (--lammps-scripts)")
    if not os.access(r.exe, os.X_OK):
        raise bl.BenchError(f"{r.exe} not found or not executable")
    # The shared scripts read harmonic.table from the working directory.
    bl.run_timed([sys.executable, os.path.join(args.lammps_scripts, "make_table.py")],
                 cwd=args.work, what="make_table.py")
    os.makedirs(os.path.join(args.work, "small"), exist_ok=True)
    bl.run_timed([sys.executable, os.path.join(args.lammps_scripts, "make_table.py"), "1000"],
                 cwd=os.path.join(args.work, "small"), what="make_table.py 1000")
    cases = CASES
    if args.cases:
        cases = [CASES[int(i)] for i in args.cases.split(",")]
    results = []
    for d, n, p, steps in cases:
        bl.log(f"case {case_name(d, n, p)}")
        results.append(measure_case(r, d, n, p, args.steps or steps, args.repeats,
                                    args.packings or PACKINGS))
    bl.log("pair-loop micro benchmark")
    micro = {}
    for d, n in ((2, 1024), (3, 512)):
        data, *_ = prepare_case(r, d, n, 0.05)
        micro[d] = micro_pair(r, d, data, args.micro_repeats, args.micro_steps)
    ys_kernel = yieldscale_kernel(args.build)
    repo = os.path.abspath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
    lammps_version = next((c["variants"]["lmp_cg"]["version"] for c in results), None)
    meta = {"date": time.strftime("%Y-%m-%d %H:%M %Z"), "machine": bl.machine_description(),
            "load_start": load_start, "load_end": bl.load_average(), "git": bl.git_revision(repo),
            "lammps": lammps_version or "LAMMPS", "runtime": time.time() - t_start}
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    write_report(args.out, results, micro, ys_kernel, meta)
    if args.json:
        def clean(o):
            if isinstance(o, dict):
                return {str(k): clean(v) for k, v in o.items()}
            if isinstance(o, (list, tuple)):
                return [clean(v) for v in o]
            if hasattr(o, "tolist"):
                return o.tolist()
            return o
        with open(args.json, "w") as f:
            json.dump(clean({"meta": meta, "cases": results, "micro": micro,
                             "yieldscale_kernel": ys_kernel}), f, indent=1)
    bl.log(f"wrote {args.out} ({time.time() - t_start:.0f} s)")


if __name__ == "__main__":
    bl.run_main("lammps_compare", main)
