"""Simulation throughput: appell's RK4 against a hand-written C floor and against MuJoCo.

    python benchmarks/throughput.py [--quick] [--robots 1000] [--steps 1000] [--dt 0.01]
        [--repeats 3] [--threads 2] [--no-mujoco]

Prints markdown tables, all from one run (ratios are measured side by side, each timing
the best of ``--repeats`` interleaved runs):

1. Agreement: the hand-written C RK4 (``benchmarks/floor_rk4.c``, built here with
   ``cc -O2 -shared -fPIC`` and loaded with cffi in ABI mode) against appell's own RK4
   (``appell.simulate.simulate(..., method="rk4")`` and ``CompiledModel.rk4_batch``), and
   the accuracy of appell's RK4 at the time steps used against DOP853 (rtol 1e-12).
2. Throughput in robot-steps per second and in simulated robot-seconds per wall second:
   appell single robot (``simulate``, a Python loop calling C; ``rk4_batch`` with one row),
   appell batched (``CompiledModel.rk4_batch``; a NumPy RK4 over ``forward_dynamics_batch``
   when the model has no ``rk4_batch``, and always as an extra row), the C floor, and
   MuJoCo (``mj_step`` in a Python loop, ``mujoco.rollout`` with one robot, and batched
   ``rollout`` on 1 and ``--threads`` threads) at the largest time step found stable and
   accurate (section 3).
3. MuJoCo's time step: a sweep over dt, each run compared with a run at dt / 10.
4. Drift: MuJoCo's contact model against appell's exact rolling (DOP853) for the same
   torques from rest: the path of A, the heading, and the wheels' slip.

The MuJoCo model (``mujoco_amigobot.py``) is built from ``cm.parameters``. Without the
``mujoco`` package the MuJoCo rows are skipped with a message.
"""
from __future__ import annotations

import argparse
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import appell
from appell.numeric import compile_model
from appell.simulate import simulate

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import mujoco_amigobot as mja

FLOOR_PARAMETERS = ("r", "l1", "l2", "m1", "m3", "Iz1", "Ix1", "Iz3", "N1", "N2", "f1", "f2")
TAU = (0.05, 0.04)             # N m, the drift and accuracy torques (wheel 1 right, 2 left)
GENTLE_TAU = (0.025, 0.022)    # N m: the exact path stays below 1.4 m/s² lateral acceleration


# ----------------------------------------------------------------------------
# helpers


def best_of(repeats: int, variants: dict) -> tuple[dict, dict]:
    """Wall time of each callable, best of ``repeats`` rounds, the variants interleaved;
    and the process CPU time over the wall time of that best run (cores in use)."""
    best = dict.fromkeys(variants, float("inf"))
    cores = dict.fromkeys(variants, float("nan"))
    for _ in range(repeats):
        for name, fn in variants.items():
            c, t = time.process_time(), time.perf_counter()
            fn()
            wall, cpu = time.perf_counter() - t, time.process_time() - c
            if wall < best[name]:
                best[name], cores[name] = wall, cpu / wall
    return best, cores


def fmt(v: float, digits: int = 3) -> str:
    if math.isnan(v):
        return "—"
    if v == 0:
        return "0"
    a = abs(v)
    if a >= 1e5:
        return f"{v:.3g}".replace("e+0", "e").replace("e+", "e")
    if a >= 100:
        return f"{v:,.0f}".replace(",", " ")
    return f"{v:.{digits}g}"


def table(header, rows) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(out)


def cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def cc_version() -> str:
    try:
        out = subprocess.run(["cc", "--version"], capture_output=True, text=True, check=False)
        return out.stdout.splitlines()[0]
    except (OSError, IndexError):
        return "?"


# ----------------------------------------------------------------------------
# the hand-written C floor


class Floor:
    """benchmarks/floor_rk4.c, compiled into a temporary directory, loaded with cffi."""

    def __init__(self, parameters: dict, build_dir: str):
        import cffi
        so = Path(build_dir) / "floor_rk4.so"
        cmd = ["cc", "-O2", "-shared", "-fPIC", "-o", str(so), str(HERE / "floor_rk4.c"), "-lm"]
        subprocess.run(cmd, check=True)
        self.command = "cc -O2 -shared -fPIC floor_rk4.c -lm"
        self.ffi = cffi.FFI()
        self.ffi.cdef("void floor_rk4_batch(int count, int steps, double dt, double *x, "
                      "const double *tau, const double *p);")
        self.lib = self.ffi.dlopen(str(so))
        self.p = np.array([parameters[k] for k in FLOOR_PARAMETERS], dtype=float)
        self._pp = self.ffi.cast("double *", self.p.ctypes.data)

    def run(self, x: np.ndarray, tau: np.ndarray, dt: float, steps: int) -> None:
        assert x.dtype == np.float64 and x.flags.c_contiguous and x.shape[1] == 7
        tau = np.ascontiguousarray(tau, dtype=float)
        self.lib.floor_rk4_batch(x.shape[0], steps, dt, self.ffi.cast("double *", x.ctypes.data),
                                 self.ffi.cast("double *", tau.ctypes.data), self._pp)


def numpy_rk4(cm, x: np.ndarray, tau: np.ndarray, dt: float, steps: int) -> None:
    """RK4 over ``forward_dynamics_batch`` (the loop in NumPy), x updated in place."""
    n = cm.n

    def f(y):
        qd, ud = cm.forward_dynamics_batch(y[:, :n], y[:, n:], tau)
        return np.concatenate([qd, ud], axis=1)

    for _ in range(steps):
        k1 = f(x)
        k2 = f(x + dt / 2 * k1)
        k3 = f(x + dt / 2 * k2)
        k4 = f(x + dt * k3)
        x += dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def appell_batch(cm):
    """(callable(x, tau, dt, steps), label): rk4_batch when the model has it, else NumPy RK4."""
    if hasattr(cm, "rk4_batch"):
        def run(x, tau, dt, steps):
            failed = cm.rk4_batch(x, tau, dt, steps)
            if failed:
                raise RuntimeError(f"rk4_batch: {failed} rows failed")
        return run, "`CompiledModel.rk4_batch` (loop in C)"
    return (lambda x, tau, dt, steps: numpy_rk4(cm, x, tau, dt, steps),
            "NumPy RK4 over `forward_dynamics_batch` (no `rk4_batch` in this appell)")


# ----------------------------------------------------------------------------
# sections


def section_agreement(cm, floor, batch, rng, out):
    rows = []
    x0 = np.zeros(7)
    # the floor writes rolling resistance with the plain sign, as rk4_batch steps it
    res = simulate(cm, x0[:5], x0[5:], TAU, 1.0, method="rk4", dt=1e-3, friction="sign")
    ref = np.concatenate([res.q[-1], res.u[-1]])
    x = x0[None].copy()
    floor.run(x, np.array([TAU]), 1e-3, 1000)
    rows.append(["floor vs `simulate(method='rk4')`, from rest, 1000 steps of 1 ms",
                 f"{np.max(np.abs(x[0] - ref)):.1e}", f"{np.max(np.abs(ref)):.3g}"])
    X0 = np.column_stack([rng.uniform(-1, 1, (100, 3)), rng.uniform(-3, 3, (100, 2)),
                          rng.uniform(-8, 8, (100, 2))])
    T = rng.uniform(-0.08, 0.08, (100, 2))
    Xf = X0.copy()
    floor.run(Xf, T, 1e-3, 1000)
    Xa = X0.copy()
    batch(Xa, T, 1e-3, 1000)
    rows.append(["floor vs appell batched, 100 random states and torques, 1000 steps of 1 ms",
                 f"{np.max(np.abs(Xf - Xa)):.1e}", f"{np.max(np.abs(Xa)):.3g}"])
    worst = max(float(r[1]) / float(r[2]) for r in rows)
    out.append("### Agreement of the floor with appell\n")
    out.append(table(["comparison", "max abs difference", "max abs state"], rows))
    out.append("")
    if worst > 1e-11:
        raise SystemExit(f"the floor does not compute what appell computes (relative {worst:.1e})")


def section_accuracy(cm, dts, duration, out):
    ref = simulate(cm, np.zeros(5), np.zeros(2), TAU, duration, method="DOP853", dt=0.01,
                   rtol=1e-12, atol=1e-14)
    rows = []
    for dt in dts:
        res = simulate(cm, np.zeros(5), np.zeros(2), TAU, duration, method="rk4", dt=dt)
        every = round(0.01 / dt)
        q = res.q[::every]
        d = np.hypot(q[:, 0] - ref.q[:, 0], q[:, 1] - ref.q[:, 1])
        rows.append([f"{dt:g}", f"{d[-1] * 1e3:.2g}", f"{d.max() * 1e3:.2g}",
                     f"{abs(q[-1, 2] - ref.q[-1, 2]):.1e}"])
    out.append(f"### appell RK4 against DOP853 (rtol 1e-12), torques {TAU} N m from rest, "
               f"{duration:g} s\n")
    out.append(table(["RK4 dt (s)", "final error of A (mm)", "max error of A (mm)",
                      "final heading error (rad)"], rows))
    out.append("")
    return ref


def section_mujoco_dt(P, out, horizon, tol_mm):
    import mujoco
    rows, chosen, stable_max = [], None, None
    candidates = [0.0005, 0.001, 0.002, 0.004, 0.005, 0.01, 0.02, 0.025, 0.05]
    ref_appell = simulate(compile_model_cached(), np.zeros(5), np.zeros(2), TAU, horizon,
                          method="DOP853", dt=0.1, rtol=1e-12, atol=1e-14)
    for dt in candidates:
        a = mja.path(P, dt, TAU, horizon, sample=0.1)
        b = mja.path(P, dt / 10, TAU, horizon, sample=0.1)
        finite = bool(np.all(np.isfinite(a["A"])))
        grounded = finite and a["min_contacts"] >= 3 and a["max_penetration"] < 1e-3
        d = np.hypot(*(a["A"] - b["A"]).T).max() if finite else float("inf")
        da = (np.hypot(*(a["A"] - ref_appell.q[:, :2]).T).max() if finite else float("inf"))
        ok = grounded and d * 1e3 <= tol_mm
        if grounded:
            stable_max = dt
        if ok:
            chosen = dt
        rows.append([f"{dt:g}", "yes" if finite else "**no**",
                     f"{a['max_penetration'] * 1e3:.2f}" if finite else "—",
                     "yes" if grounded else "no", f"{d * 1e3:.2f}", f"{da * 1e3:.1f}",
                     "**yes**" if ok else "no"])
    out.append(f"### MuJoCo time step: {horizon:g} s from rest, torques {TAU} N m, default "
               f"contacts (MuJoCo {mujoco.__version__}, Euler)\n")
    out.append(table(["dt (s)", "finite", "max penetration (mm)",
                      "3 contacts throughout, penetration < 1 mm",
                      "max ΔA from dt/10 (mm)", "max ΔA from exact rolling (mm)",
                      f"accepted (≤ {tol_mm:g} mm)"], rows))
    out.append("")
    if chosen is None:
        chosen = candidates[0]
    return chosen, stable_max


_cm_cache = {}


def compile_model_cached():
    if "cm" not in _cm_cache:
        cm = compile_model(appell.derive("amigobot"), backend="c")
        if cm.parameters.get("sign_smoothing_speed", 0.0):
            cm = cm.with_parameters(sign_smoothing_speed=0.0)
        _cm_cache["cm"] = cm
    return _cm_cache["cm"]


def section_throughput(cm, floor, batch, batch_label, args, mj_dt, out):
    B, N, dt, R = args.robots, args.steps, args.dt, args.repeats
    rng = np.random.default_rng(1)
    X0 = np.zeros((B, 7))
    X0[:, :2] = rng.uniform(-1, 1, (B, 2))
    X0[:, 2] = rng.uniform(-np.pi, np.pi, B)
    T = rng.uniform(0.03, 0.06, (B, 2))
    single_steps = max(N, 2000)
    bufs = {}

    def fresh(name, rows):
        bufs[name] = X0[:rows].copy()
        return bufs[name]

    all_threads = cm.threads() if hasattr(cm, "threads") else 1

    def one_thread(fn):
        if hasattr(cm, "threads"):
            cm.threads(1)
        try:
            fn()
        finally:
            if hasattr(cm, "threads"):
                cm.threads(all_threads)

    variants = {
        "appell_single_sim": lambda: simulate(cm, X0[0, :5], X0[0, 5:], T[0], single_steps * dt,
                                              method="rk4", dt=dt),
        "floor_single": lambda: floor.run(fresh("fs", 1), T[:1], dt, single_steps),
        "floor_batch": lambda: floor.run(fresh("fb", B), T, dt, N),
        "appell_batch": lambda: batch(fresh("ab", B), T, dt, N),
        "appell_batch_1": lambda: one_thread(lambda: batch(fresh("a1", B), T, dt, N)),
        "numpy_batch": lambda: numpy_rk4(cm, fresh("nb", B), T, dt, N),
    }
    if hasattr(cm, "rk4_batch"):
        variants["appell_single_c"] = lambda: batch(fresh("as", 1), T[:1], dt, single_steps)
    work = {"appell_single_sim": single_steps, "floor_single": single_steps,
            "appell_single_c": single_steps, "floor_batch": B * N, "appell_batch": B * N,
            "appell_batch_1": B * N,
            "numpy_batch": B * N}
    mj = None
    if mj_dt is not None:
        mj = mja.Bench(cm.parameters, mj_dt, B, args.mj_steps, T, X0, threads=args.threads)
        variants.update({"mj_step_loop": mj.step_loop, "mj_rollout_1": mj.rollout_single,
                         "mj_rollout_batch_1": mj.rollout_batch_1thread,
                         "mj_rollout_batch_n": mj.rollout_batch_nthread})
        work.update({"mj_step_loop": mj.single_steps, "mj_rollout_1": mj.single_steps,
                     "mj_rollout_batch_1": B * args.mj_steps,
                     "mj_rollout_batch_n": B * args.mj_steps})
    for fn in variants.values():          # warm-up
        fn()
    best, cores = best_of(R, variants)
    rate = {k: work[k] / best[k] for k in variants}
    floor_rate = {"single": rate["floor_single"], "batch": rate["floor_batch"]}
    mj_ref = rate.get("mj_rollout_batch_n")
    mj_ref1 = rate.get("mj_rollout_batch_1")

    rows = []
    mj_same = {"single": rate.get("mj_rollout_1"), "batch": mj_ref, "batch1": mj_ref1}

    def row(label, key, step, kind, threads=1):
        if key not in rate:
            return
        r = rate[key]
        sim = r * step
        ours = not key.startswith("mj_")
        floor_kind = "batch" if kind == "batch1" else kind
        cells = [label, f"{step:g}", f"{threads} ({cores[key]:.2f})", fmt(r), fmt(sim),
                 fmt(r / floor_rate[floor_kind], 2)
                 if key.startswith(("appell", "numpy")) and threads == 1 else "—"]
        if mj_ref:
            ref = mj_same[kind]
            cells += [f"{fmt(r / ref, 2)}×" if ours else "—",
                      f"{fmt(sim / (ref * mj_dt), 2)}×" if ours else "—"]
        rows.append(cells)

    row("appell single robot: `simulate(method='rk4')` (Python loop over C)", "appell_single_sim",
        dt, "single")
    row("appell single robot: `rk4_batch` with 1 row", "appell_single_c", dt, "single")
    row("C floor single robot (floor_rk4.c, 1 row)", "floor_single", dt, "single")
    row(f"appell batched, {B} robots: {batch_label}, 1 thread", "appell_batch_1", dt, "batch1")
    row(f"appell batched, {B} robots: {batch_label}, {all_threads} threads (OpenMP)",
        "appell_batch", dt, "batch", threads=all_threads)
    if batch_label.startswith("`CompiledModel"):
        row(f"appell batched, {B} robots: NumPy RK4 over `forward_dynamics_batch`",
            "numpy_batch", dt, "batch")
    row(f"C floor batched, {B} robots (floor_rk4.c)", "floor_batch", dt, "batch")
    if mj is not None:
        row("MuJoCo single robot: `mj_step` in a Python loop", "mj_step_loop", mj_dt, "single")
        row("MuJoCo single robot: `rollout`, 1 robot", "mj_rollout_1", mj_dt, "single")
        row(f"MuJoCo batched `rollout`, {B} robots, 1 thread", "mj_rollout_batch_1", mj_dt,
            "batch")
        row(f"MuJoCo batched `rollout`, {B} robots, {args.threads} threads",
            "mj_rollout_batch_n", mj_dt, "batch", threads=args.threads)
        mj.close()
    header = ["simulation", "dt (s)", "threads (CPU s / wall s)", "robot-steps/s",
              "simulated robot-s per wall s", "fraction of the C floor"]
    if mj_ref:
        header += [(f"× MuJoCo `rollout` with as many threads (single: 1 robot; batched: {B} "
                    "robots), per step"), "× the same, per simulated second"]
    out.append(f"### Throughput: {B} robots × {N} steps (MuJoCo {args.mj_steps} steps), "
               f"best of {R}\n")
    out.append(table(header, rows))
    out.append("")
    if mj_ref:
        a, a1 = rate["appell_batch"], rate["appell_batch_1"]
        out.append(f"Batched appell against batched MuJoCo `rollout`, both on {args.threads} "
                   f"threads: **{a / mj_ref:.1f}×** per step (one thread each: "
                   f"{a1 / mj_ref1:.1f}×); per simulated second, with appell's RK4 at "
                   f"dt = {dt:g} s and MuJoCo at dt = {mj_dt:g} s, "
                   f"**{a * dt / (mj_ref * mj_dt):.0f}×** (one thread each: "
                   f"{a1 * dt / (mj_ref1 * mj_dt):.0f}×). Goal: ≥ 50×.")
        out.append("")
        if cores["mj_rollout_batch_n"] < 0.75 * args.threads:
            out.append(f"> MuJoCo's {args.threads}-thread rollout kept only "
                       f"{cores['mj_rollout_batch_n']:.2f} cores busy in its best run: other work "
                       "shared the machine, and its row understates MuJoCo on an idle machine.\n")
    return rate


def section_drift(cm, P, mj_dt, duration, out):
    mu = P.get("mu", 1.0)
    settings = [
        (f"default solver settings (pyramidal cone, condim 3), μ = {mu:g}", mj_dt, {}),
        (f"tuned: elliptic cone, impratio 10, noslip_iterations 10, μ = {mu:g}", mj_dt,
         {"cone": "elliptic", "impratio": 10, "noslip_iterations": 10}),
        ("stiff, for validation: tuned + solref (0.002, 1), μ = 2", 2e-4,
         {"cone": "elliptic", "impratio": 10, "noslip_iterations": 20, "friction": 2.0,
          "solref": (0.002, 1.0)}),
    ]
    marks = [t for t in (1.0, 5.0) if t < duration]
    rows = []
    captions = []
    for tau in (TAU, GENTLE_TAU):
        ref = simulate(cm, np.zeros(5), np.zeros(2), tau, duration, method="DOP853", dt=0.01,
                       rtol=1e-12, atol=1e-14)
        v = P["r"] * (ref.u[:, 0] + ref.u[:, 1]) / 2
        omega = P["r"] * (ref.u[:, 0] - ref.u[:, 1]) / (2 * P["l1"])
        a_lat = np.abs(v * omega)
        travelled = np.sum(np.hypot(*np.diff(ref.q[:, :2], axis=0).T))
        over = np.flatnonzero(a_lat > 3.0)
        captions.append(
            f"- torques {tau} N m: on the exact path A travels {travelled:.2f} m, the heading "
            f"turns {ref.q[-1, 2]:.1f} rad, the lateral acceleration v β̇ of A peaks at "
            f"{a_lat.max():.1f} m/s² (t = {ref.t[np.argmax(a_lat)]:.1f} s)"
            + (f", above 3 m/s² from t = {ref.t[over[0]]:.1f} s" if over.size else ""))
        for label, dt, kw in settings:
            d = mja.drift(P, dt, tau, duration, **kw)
            A, beta = d["A"], d["beta"]
            err = np.hypot(A[:, 0] - ref.q[:, 0], A[:, 1] - ref.q[:, 1])
            at = [f"{err[round(t / 0.01)] * 1e3:.1f}" for t in marks]
            lost = (f"{d['first_contact_loss']:.2f}" if d["first_contact_loss"] is not None
                    else "never")
            rows.append([f"{tau}", label, f"{dt:g}", *at, f"{err[-1] * 1e3:.1f}",
                         f"{err.max() * 1e3:.1f}", f"{beta[-1] - ref.q[-1, 2]:+.3f}",
                         f"{d['slip_max_long'] * 1e3:.1f} / {d['slip_max_lat'] * 1e3:.1f}",
                         f"{d['slip_distance'] * 1e3:.0f}", lost,
                         f"{d['contact_missing'] * 100:.2g}"])
    out.append(f"### Drift from exact rolling: MuJoCo against appell (DOP853), from rest, "
               f"{duration:g} s\n")
    out.append("\n".join(captions) + "\n")
    out.append(table(["torques (N m)", "MuJoCo contact setting", "dt (s)",
                      *[f"ΔA at {t:g} s (mm)" for t in marks],
                      f"ΔA at {duration:g} s (mm)", "max ΔA (mm)", "Δheading at end (rad)",
                      "max slip speed, along / across the heading (mm/s)",
                      "slip distance, both wheels (mm)", "a contact first open ≥ 10 ms at (s)",
                      "steps with a contact open (%)"], rows))
    out.append("")
    out.append("ΔA: distance between MuJoCo's point A (axle midpoint, on the ground) and "
               "appell's. Slip: velocity of each wheel's material point at its contact.\n")


# ----------------------------------------------------------------------------


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes, about 30 s")
    ap.add_argument("--robots", type=int, default=1000)
    ap.add_argument("--steps", type=int, default=1000, help="appell and floor steps per robot")
    ap.add_argument("--mj-steps", type=int, default=500, help="MuJoCo steps per robot")
    ap.add_argument("--dt", type=float, default=0.01, help="appell's RK4 step (s)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--threads", type=int, default=os.cpu_count() or 1,
                    help="threads of MuJoCo's batched rollout")
    ap.add_argument("--mj-tol-mm", type=float, default=5.0,
                    help="MuJoCo dt accepted when A's path is within this of dt/10's (mm)")
    ap.add_argument("--no-mujoco", action="store_true")
    args = ap.parse_args(argv)
    if args.quick:
        args.robots, args.steps, args.mj_steps, args.repeats = 200, 300, 200, 3

    try:
        if args.no_mujoco:
            raise ImportError("--no-mujoco")
        import mujoco
        mj_version = mujoco.__version__
    except ImportError as e:
        mujoco = None
        mj_version = None
        print(f"> **MuJoCo rows skipped**: `import mujoco` failed ({e}); "
              "`pip install mujoco` to include them.\n")

    cm = compile_model_cached()
    if cm.backend != "c":
        raise SystemExit("appell's C backend is needed (a C compiler)")
    batch, batch_label = appell_batch(cm)
    out = []
    command = "python benchmarks/throughput.py " + " ".join(sys.argv[1:] if argv is None else argv)
    out.append("## Simulation throughput: appell, a hand-written C RK4, MuJoCo\n")
    out.append(f"```sh\n{command.strip()}\n```\n")
    import cffi
    import scipy
    out.append(f"Machine: {cpu_name()}, {os.cpu_count()} cores, {platform.system()} "
               f"{platform.release()}; Python {platform.python_version()}, NumPy "
               f"{np.__version__}, SciPy {scipy.__version__}, cffi {cffi.__version__}, "
               f"{cc_version()}, appell {getattr(appell, '__version__', '?')}, MuJoCo "
               f"{mj_version or 'not installed'}; {time.strftime('%Y-%m-%d')}.\n")
    with tempfile.TemporaryDirectory() as build:
        floor = Floor(cm.parameters, build)
        rng = np.random.default_rng(0)
        section_agreement(cm, floor, batch, rng, out)
        section_accuracy(cm, sorted({args.dt, 1e-3, 1e-2}), 10.0, out)
        mj_dt = None
        if mujoco is not None:
            mj_dt, stable_max = section_mujoco_dt(cm.parameters, out, 4.0, args.mj_tol_mm)
            out.append(f"MuJoCo time step used below: **dt = {mj_dt:g} s** (largest accepted); "
                       f"largest grounded and finite: {stable_max:g} s.\n")
        section_throughput(cm, floor, batch, batch_label, args, mj_dt, out)
        if mujoco is not None:
            section_drift(cm, cm.parameters, mj_dt, 10.0, out)
    print("\n".join(out))


if __name__ == "__main__":
    main()
