"""Wheel slip: appell's hybrid rolling/sliding run against MuJoCo on the same manoeuvres,
and what the switching costs.

    python benchmarks/wheel_slip.py [--repeats 3]

1. Braking on a low-mu floor (mu = 0.1): AmigoBot at 0.5 m/s whose wheels lock.  The
   closed form (load transfer onto the wheels, frictionless castor) against appell's
   hybrid run (``brakes``) and MuJoCo (wheel hinges with a 10 N m ``frictionloss``, the
   chassis started at 0.5 m/s, wheels still), at MuJoCo time steps of 2 and 0.5 ms.
2. Turning faster than mu g allows: 0.05 and 0.02 N m from rest for 8 s, mu = 0.6.
   When the axle starts to slide (appell: the switch; MuJoCo: the lateral slip speed of
   a wheel's contact first above 5 mm/s), the heading after 8 s, and the rolling run's.
3. The cost: wall time of the hybrid run against ``simulate`` of the reduced model alone
   (DOP853, the same torques, no slip) and MuJoCo's ``mj_step`` loop, best of
   ``--repeats``.

MuJoCo's model is ``benchmarks/mujoco_amigobot.py`` (elliptic cones and impratio 100 here,
the settings MuJoCo recommends against slip; its defaults creep, see BENCHMARKS.md).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

import appell
from appell.numeric import compile_model
from appell.simulate import simulate
from appell.simulate.wheel_slip import full_model, simulate_wheel_slip

sys.path.insert(0, str(Path(__file__).parent))
import mujoco_amigobot as mj  # noqa: E402

TORQUES = (0.05, 0.02)
CONTACTS = dict(cone="elliptic", impratio=100.0)


def best(fn, repeats):
    out, times = None, []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return out, min(times)


def closed_form_deceleration(p, mu):
    m = p["m3"] + 2 * p["m1"]
    x_G = -p["l2"] * p["m3"] / m
    h = (p["m3"] * p["h3"] + 2 * p["m1"] * p["r"]) / m
    return mu * p["g"] * (x_G - p["xc"]) / (-p["xc"] - mu * h)


def mujoco_braking(P, dt, v0, mu):
    import mujoco
    m, d = mj.build(P, dt, friction=mu, brake=10.0, **CONTACTS)
    x0 = d.qpos[0]
    d.qvel[:] = 0.0
    d.qvel[0] = v0
    t_stop = None
    for i in range(round(2.0 / dt)):
        mujoco.mj_step(m, d)
        if t_stop is None and d.qvel[0] <= 1e-4:
            t_stop = d.time
    return d.qpos[0] - x0, t_stop


def mujoco_turn(P, dt, duration):
    import mujoco
    m, d = mj.build(P, dt, **CONTACTS)
    b0 = mj.yaw(d.qpos[3:7])
    d.ctrl[:] = TORQUES
    body = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"wheel{i}") for i in (1, 2)]
    v6, down = np.zeros(6), np.array([0.0, 0.0, -P["r"]])
    onset, beta = None, [b0]
    for i in range(round(duration / dt)):
        mujoco.mj_step(m, d)
        beta.append(mj.yaw(d.qpos[3:7]))
        R = d.xmat[1].reshape(3, 3)
        ey = R[:, 1].copy()
        ey[2] = 0.0
        ey /= np.linalg.norm(ey)
        for b in body:
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, b, v6, 0)
            lateral = (v6[3:] + np.cross(v6[:3], down)) @ ey
            if onset is None and abs(lateral) > 5e-3:
                onset = d.time
    return onset, float(np.unwrap(beta)[-1] - b0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    model = appell.derive(appell.load_robot("amigobot"))
    c = compile_model(model)
    P = dict(c.parameters)
    print(f"# appell {appell.__version__ if hasattr(appell, '__version__') else ''} "
          f"wheel slip against MuJoCo {__import__('mujoco').__version__}\n")

    mu, v0 = 0.1, 0.5
    a = closed_form_deceleration(P, mu)
    cb = c.with_parameters(mu=mu)
    fm = full_model(model, cb.parameters)
    run, t_hyb = best(lambda: simulate_wheel_slip(
        model, cb, np.zeros(5), [v0, 0, 0, 0, 0], [0, 0], 0.8, dt=1e-3,
        brakes=("alpha1", "alpha2"), fm=fm), args.repeats)
    print("## 1. Locked wheels at 0.5 m/s, mu = 0.1\n")
    print("| | stopping distance, mm | stopping time, s | error vs closed form |")
    print("|---|---|---|---|")
    exact = v0 ** 2 / (2 * a)
    print(f"| closed form | {1e3 * exact:.4f} | {v0 / a:.4f} | — |")
    print(f"| appell hybrid | {1e3 * run.q[-1, 0]:.4f} | {run.intervals[0].end:.4f} | "
          f"{run.q[-1, 0] / exact - 1:.1e} |")
    for dt in (2e-3, 5e-4):
        dist, t_stop = mujoco_braking(P, dt, v0, mu)
        print(f"| MuJoCo, dt = {dt * 1e3:g} ms | {1e3 * dist:.4f} | "
              f"{t_stop if t_stop is not None else float('nan'):.4f} | {dist / exact - 1:.1e} |")
    print(f"\nappell's hybrid run took {t_hyb:.3f} s of wall time (0.8 s simulated, "
          f"{run.evaluations} evaluations).\n")

    print("## 2. Turning faster than mu g allows: 0.05, 0.02 N m from rest, mu = 0.6\n")
    cs = c.with_parameters(sign_smoothing_speed=1e-4)
    fm = full_model(model, cs.parameters, 1e-4)
    hyb, t_h = best(lambda: simulate_wheel_slip(model, cs, np.zeros(5), np.zeros(5),
                                                TORQUES, 8.0, fm=fm), args.repeats)
    roll, t_r = best(lambda: simulate(cs, np.zeros(5), np.zeros(2), TORQUES, 8.0,
                                      friction="smooth"), args.repeats)
    (onset, beta_mj), t_mj = best(lambda: mujoco_turn(P, 1e-3, 8.0), args.repeats)
    slid = ", ".join(f"{iv.start:.3f}–{iv.end:.3f} s" for iv in hyb.intervals[::2])
    print("| | slide starts, s | heading after 8 s, rad | wall time, s | × the rolling run |")
    print("|---|---|---|---|---|")
    print(f"| appell, rolling only (reduced model, DOP853) | never | {roll.q[-1, 2]:.4f} | "
          f"{t_r:.3f} | 1 |")
    print(f"| appell hybrid (slides {slid}) | {hyb.intervals[0].start:.3f} | "
          f"{hyb.q[-1, 2]:.4f} | {t_h:.3f} | {t_h / t_r:.1f} |")
    print(f"| MuJoCo, dt = 1 ms, elliptic cones, impratio 100 | "
          f"{onset if onset is not None else float('nan'):.3f} | {beta_mj:.4f} | {t_mj:.3f} | "
          f"{t_mj / t_r:.1f} |")
    print(f"\nThe hybrid run switched {hyb.switches} times; the re-stick impulses took "
          f"{hyb.impulse_energy:.2g} J; {hyb.evaluations} evaluations of the equations in "
          "all coordinates.")


if __name__ == "__main__":
    main()
