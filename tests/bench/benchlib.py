"""Helpers shared by the benchmark drivers in tests/bench (lammps_compare.py, cost_scaling.py).

Run with Debian's /usr/bin/python3 (h5py and numpy from apt). Nothing here is specific to one
benchmark: running a process and measuring its CPU and wall time, preparing packings with
yieldscale, converting data files, reading run files and LAMMPS logs, fitting power laws.
"""
import math
import os
import platform
import re
import resource
import signal
import statistics
import subprocess
import sys
import time


class BenchError(RuntimeError):
    """A failure the driver reports as one clear line before exiting non-zero."""


def exit_on_sigterm():
    """Turn SIGTERM into KeyboardInterrupt, so that run_timed stops its child on the way out."""
    def handler(signum, frame):
        raise KeyboardInterrupt
    signal.signal(signal.SIGTERM, handler)


def run_main(name, main):
    """The drivers' entry point: SIGTERM stops the driver like Ctrl-C (and its child with it);
    a BenchError is a one-line error and exit 1, an interrupt exit 130."""
    exit_on_sigterm()
    try:
        main()
    except BenchError as e:
        print(f"{name}: error: {e}", file=sys.stderr)
        sys.exit(1)
    except KeyboardInterrupt:
        print(f"{name}: interrupted", file=sys.stderr)
        sys.exit(130)


def log(msg):
    print(msg, file=sys.stderr, flush=True)


# ------------------------------------------------------------------ processes and timing


def run_timed(cmd, cwd=None, env=None, what=None):
    """Runs `cmd` to completion; returns (wall seconds, CPU seconds = user + system, stdout).

    CPU time comes from getrusage(RUSAGE_CHILDREN) around the call (microseconds): it counts
    only this process and its children, not the time they waited for a core, so on a shared
    machine it is the steadier of the two numbers.
    Raises BenchError with the tail of stderr when the command fails.
    """
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    try:
        proc = subprocess.Popen(cmd, cwd=cwd, env=env, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
    except OSError as e:
        raise BenchError(f"cannot start {cmd[0]}: {e}") from e
    try:
        out, err = proc.communicate()
    except BaseException:  # interrupted (SIGINT/SIGTERM): do not leave the child running
        proc.kill()
        proc.wait()
        raise
    wall = time.perf_counter() - t0
    # communicate() has reaped the child: its usage is now in this process's children counters.
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if proc.returncode != 0:
        tail = "\n".join((err or out).strip().splitlines()[-8:])
        raise BenchError(f"{what or cmd[0]} failed (exit {proc.returncode}): "
                         f"{' '.join(map(str, cmd))}\n{tail}")
    return wall, cpu, out


def median(values):
    values = [v for v in values if v is not None and not math.isnan(v)]
    return statistics.median(values) if values else float("nan")


def machine_description():
    model = "unknown CPU"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return f"{model}, {os.cpu_count()} cores, {platform.system()} {platform.release()}"


def load_average():
    try:
        return "%.2f %.2f %.2f" % os.getloadavg()
    except OSError:
        return "?"


def git_revision(repo):
    try:
        out = subprocess.run(["git", "-C", repo, "rev-parse", "--short", "HEAD"],
                             capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", repo, "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, check=True).stdout.strip()
        return out + (" (tree has uncommitted changes)" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


# ------------------------------------------------------------------ yieldscale


def write_scene(path, dimension, n, p_tilde):
    """A minimal scene; with --from, N and the dimension come from the configuration file."""
    with open(path, "w") as f:
        f.write(f"dimension = {dimension}\nN = {n}\np_tilde = {p_tilde!r}\nd_gamma = 1e-4\n"
                f"gamma_max = 0.0\nseed = 1\n")


def strain_text(steps, d_gamma=1e-4):
    # gamma_max must be a whole multiple of d_gamma (to 1e-9 relative): the shortest repr does.
    return repr(round(steps * d_gamma, 12))


def yieldscale_simulate_cmd(exe, scene, out_dir, steps, sets=(), from_file=None, seed=None):
    cmd = [exe, "simulate", "--scene", scene, "--out", out_dir, "--quiet", "--force",
           "--set", f"gamma_max={strain_text(steps)}", "--set", "d_gamma=1e-4"]
    if from_file:
        cmd += ["--from", from_file]
        if from_file.endswith(".h5"):
            cmd += ["--from-step", "0"]
    if seed is not None:
        cmd += ["--seed", str(seed)]
    for s in sets:
        cmd += ["--set", s]
    return cmd


def run_file_from_stdout(out):
    lines = [ln for ln in out.strip().splitlines() if ln.endswith(".h5")]
    if not lines:
        raise BenchError(f"yieldscale simulate printed no run file path:\n{out}")
    return lines[-1].strip()


def prepare(exe, work, dimension, n, p_tilde, seed, force_tol, pressure_tol=1e-8):
    """Prepares a packing (gamma_max = 0: the prepared state is step 0); returns the run file."""
    scene = os.path.join(work, f"scene-d{dimension}.toml")
    write_scene(scene, dimension, n, p_tilde)
    out_dir = os.path.join(work, "prepared")
    cmd = yieldscale_simulate_cmd(exe, scene, out_dir, 0, seed=seed, sets=[
        f"N={n}", f"p_tilde={p_tilde!r}", f"relax.force_tol={force_tol!r}",
        f"relax.pressure_tol={pressure_tol!r}", "output.snapshot_first=true"])
    _, _, out = run_timed(cmd, what=f"preparation of d={dimension} N={n} p~={p_tilde}")
    return run_file_from_stdout(out)


def read_series(run_file, names=("shear_strain", "stress_ratio", "p_tilde", "relax_iterations",
                                 "force_evaluations", "max_force")):
    import h5py  # Debian's python3-h5py
    import numpy as np
    out = {}
    with h5py.File(run_file, "r") as f:
        for name in names:
            key = f"observables/{name}/value"
            if key not in f:
                raise BenchError(f"{run_file}: no {key}")
            out[name] = np.asarray(f[key][:])
    return out


# ------------------------------------------------------------------ LAMMPS data files


def sphere_to_atomic(src, dst):
    """Rewrites a LAMMPS data file in atom_style sphere (yieldscale export) as atom_style atomic
    (what the shared scripts read): Atoms `id type x y z 0 0 0`, plus a Masses section
    (1 and 1.96 in 2D, 1 and 2.744 in 3D: mass proportional to D^d). Box lines are copied
    verbatim, so the numbers are exactly those of the export."""
    with open(src) as f:
        lines = f.read().splitlines()
    if not lines:
        raise BenchError(f"{src}: empty data file")
    header, atoms, section = [], [], None
    for raw in lines[1:]:
        text = raw.split("#", 1)[0].strip()
        if not text:
            continue
        word = text.split()[0]
        if word[0].isalpha():
            section = word
            continue
        if section is None:
            header.append(text)
        elif section == "Atoms":
            t = text.split()
            if len(t) < 7:
                raise BenchError(f"{src}: Atoms line is not atom_style sphere: {raw!r}")
            atoms.append((t[0], t[1], t[4], t[5], t[6]))
    counts = [h for h in header if h.endswith(" atoms")]
    if not counts or int(counts[0].split()[0]) != len(atoms):
        raise BenchError(f"{src}: atom count does not match the Atoms section")
    zs = {a[4] for a in atoms}
    dimension = 2 if len(zs) == 1 else 3
    heavy = "1.96" if dimension == 2 else "2.744"
    with open(dst, "w") as f:
        f.write("yieldscale packing for the LAMMPS scripts, atom_style atomic\n\n")
        for h in header:
            f.write(h + "\n")
        f.write(f"\nMasses\n\n1 1\n2 {heavy}\n\nAtoms # atomic\n\n")
        for a in atoms:
            f.write(" ".join(a) + " 0 0 0\n")
    return dimension


# ------------------------------------------------------------------ LAMMPS logs


_SECTIONS = ("Pair", "Neigh", "Comm", "Output", "Modify", "Other")


def parse_lammps_log(path, after="PREP done"):
    """Minimizer statistics of every `minimize` after the line starting with `after`.

    Returns a dict: minimizations, iterations, evaluations (as LAMMPS reports them), loop_wall
    and loop_cpu (sum of the 'Loop time' and of Loop time x '% CPU use'), section walls
    (Pair, Neigh, ...), neighbor_builds (during the minimizations, setups not included),
    stop reasons (counts), and per_minimize_evaluations (the reported count of each `minimize`,
    in order)."""
    stats = {"minimizations": 0, "iterations": 0, "evaluations": 0, "loop_wall": 0.0,
             "loop_cpu": 0.0, "neighbor_builds": 0, "stops": {}, "version": None,
             "per_minimize_evaluations": []}
    stats.update({s: 0.0 for s in _SECTIONS})
    started = after is None
    loop = None
    with open(path) as f:
        for line in f:
            if stats["version"] is None and line.startswith("LAMMPS ("):
                stats["version"] = line.strip()
            if not started:
                started = line.startswith(after)
                continue
            if line.startswith("Loop time of"):
                loop = float(line.split()[3])
                stats["loop_wall"] += loop
                stats["minimizations"] += 1
            elif "% CPU use" in line and loop is not None:
                stats["loop_cpu"] += loop * float(line.split("%")[0]) / 100.0
                loop = None
            elif line.strip().startswith("Stopping criterion"):
                reason = line.split("=", 1)[1].strip()
                stats["stops"][reason] = stats["stops"].get(reason, 0) + 1
            elif line.strip().startswith("Iterations, force evaluations"):
                a, b = line.split("=")[1].split()
                stats["iterations"] += int(a)
                stats["evaluations"] += int(b)
                stats["per_minimize_evaluations"].append(int(b))
            elif line.startswith("Neighbor list builds"):
                stats["neighbor_builds"] += int(line.split("=")[1])
            else:
                m = re.match(r"^(Pair|Neigh|Comm|Output|Modify|Other)\s*\|", line)
                if m:
                    fields = [x.strip() for x in line.split("|")]
                    stats[m.group(1)] += float(fields[2])
    if not started:
        raise BenchError(f"{path}: no line starting with {after!r} (did LAMMPS fail?)")
    return stats


def read_lammps_steps(path):
    """The ${tag}_steps.txt table of the shared scripts: {name: list} from its header."""
    import numpy as np
    names, rows = None, []
    with open(path) as f:
        for line in f:
            t = line.split()
            if not t or t[0] != "STEP":
                continue
            if t[1] == "i":
                names = t[1:]
            else:
                rows.append([float(x) for x in t[1:]])
    if names is None or not rows:
        raise BenchError(f"{path}: no STEP table")
    a = np.array(rows)
    return {n: a[:, k] for k, n in enumerate(names)}


# ------------------------------------------------------------------ analysis


def first_drop(mu):
    """Index of the first step whose stress ratio is below the previous one (len(mu) if none)."""
    for i in range(1, len(mu)):
        if mu[i] < mu[i - 1]:
            return i
    return len(mu)


def power_law_fit(x, y):
    """Least-squares fit of log y = c + s log x; returns (s, standard error of s, c)."""
    import numpy as np
    lx, ly = np.log(np.asarray(x, float)), np.log(np.asarray(y, float))
    A = np.vstack([lx, np.ones_like(lx)]).T
    coef, res, _, _ = np.linalg.lstsq(A, ly, rcond=None)
    n = len(lx)
    if n > 2:
        resid = ly - A @ coef
        s2 = float(resid @ resid) / (n - 2)
        cov = s2 * np.linalg.inv(A.T @ A)
        err = math.sqrt(cov[0, 0])
    else:
        err = float("nan")
    return float(coef[0]), err, float(coef[1])


def fmt(x, digits=3):
    """Compact number for tables: 3 significant digits, no exponent for ordinary sizes."""
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "n/a"
    if x == 0:
        return "0"
    a = abs(x)
    if 1e-3 <= a < 1e5:
        d = max(0, digits - 1 - int(math.floor(math.log10(a))))
        return f"{x:.{d}f}"
    return f"{x:.{digits - 1}e}"
