"""Derivation time: appell (Appell + Maggi) against SymPy's KanesMethod, same run.

    python benchmarks/derive_vs_kane.py [--repeat 3] [--robots all] [--trailers 10]
        [--expanded 2] [--kane-trailers 2]
        [--trailer-limit 300] [--sympy-trigsimp]

Both sides end with the same fully simplified result: appell's model, and
Kane's reduced mass matrix and forcing passed through the same canonical
simplifier (checked equal).  ``--sympy-trigsimp`` also times Kane simplified
with ``sympy.trigsimp`` instead, as a SymPy user would (AmigoBot only: slow).
Each timing starts from empty SymPy and appell caches; the best of ``--repeat`` runs counts.

Then the tractor pulling N = 1 ... ``--trailers`` trailers (``--trailers 0``: none), each
derived once with its chain's named intermediates (``appell.symbolic.structure``), and
for N <= ``--expanded`` also written out in full (the canonical form), and for N <=
``--kane-trailers`` by KanesMethod on the same MechanicalSystem with the same simplifier
(the peer; checked equal to appell's model written out); the
family stops early once one derivation takes longer than ``--trailer-limit`` seconds.
How long (2-core VM, see BENCHMARKS.md): the two robots take about 15 s at
``--repeat 3``; N = 1 ... 10 structured about 5 minutes together, N = 1, 2 in full
about 3 s and 30 s.
"""
from __future__ import annotations

import argparse
import platform
import time

import numpy as np
import sympy as sp
from sympy.core.cache import clear_cache

import appell
from appell.examples import tractor_with_trailers
from appell.symbolic.simplify import clear_caches
from appell.symbolic.simplify import is_zero
from appell.verify.kane import kane_equations_agree, kane_model
from appell.verify.kane_system import kane_system_model


def best_time(fn, repeat: int):
    best, result = float("inf"), None
    for _ in range(repeat):
        clear_cache()
        clear_caches()
        t = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - t)
    return best, result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="timed runs per robot; the best counts")
    ap.add_argument("--trailers", type=int, default=10,
                    help="largest number of trailers N of the tractor family, 0: none "
                         "(N = 5 takes about 15 s, N = 10 about 100 s)")
    ap.add_argument("--kane-trailers", type=int, default=2,
                    help="also derive N <= this by KanesMethod on the same system, with the "
                         "same simplifier (appell.verify.kane_system; N = 2 about a minute)")
    ap.add_argument("--expanded", type=int, default=2,
                    help="also derive N <= this written out in full, without named "
                         "intermediates (N = 2 takes about 30 s, N = 3 minutes)")
    ap.add_argument("--trailer-limit", type=float, default=300.0,
                    help="stop the trailer family once one derivation takes longer (s)")
    ap.add_argument("--robots", default="amigobot,amigobot_castor",
                    help="built-in robots to derive both ways, comma-separated, or 'all' "
                         "(steered robots: appell only, their Kane output is compared in "
                         "numbers by appell verify)")
    ap.add_argument("--sympy-trigsimp", action="store_true",
                    help="also time Kane simplified by sympy.trigsimp (AmigoBot, about 5 s)")
    args = ap.parse_args()
    if args.trailers < 0 or args.repeat < 1 or args.expanded < 0:
        ap.error("--trailers and --expanded must be >= 0 and --repeat >= 1")
    print(f"# appell {appell.__version__}, SymPy {sp.__version__}, Python "
          f"{platform.python_version()}, {platform.machine()}")
    print("\n| robot | appell derive (s) | Kane + same simplification (s) | Kane / appell |")
    print("|---|---|---|---|")
    names = appell.builtin_robots() if args.robots == "all" else args.robots.split(",")
    for name in names:
        spec = appell.load_robot(name)
        t_appell, model = best_time(lambda: appell.derive(spec), args.repeat)
        if any(w.kind == "steered" for w in spec.wheels):
            print(f"| {name} | {t_appell:.2f} | - | - |", flush=True)
            continue
        t_kane, kane = best_time(lambda: kane_model(spec), args.repeat)
        how = "numeric" if model.intermediates else "symbolic"     # trailers: structured
        assert kane_equations_agree(model, spec, how, kane=kane), name
        print(f"| {name} | {t_appell:.2f} | {t_kane:.2f} | {t_kane / t_appell:.2f} |",
              flush=True)
    if args.sympy_trigsimp:
        spec = appell.load_robot("amigobot")
        simplify = lambda A: A.applyfunc(sp.trigsimp)
        t, kane = best_time(lambda: kane_model(spec, simplify=simplify), 1)
        t_appell, model = best_time(lambda: appell.derive(spec), args.repeat)
        same = kane_equations_agree(model, spec, "symbolic", kane=kane)
        print(f"| amigobot, Kane + sympy.trigsimp | {t_appell:.2f} | {t:.2f} | "
              f"{t / t_appell:.2f} (same result: {same}) |")
    if args.trailers == 0:
        return
    print("\n| tractor + N trailers | coordinates | appell derive, structured (s) | "
          "named intermediates | operations in M, C | written out in full (s) | "
          "Kane + same simplification (s) | Kane / appell |")
    print("|---|---|---|---|---|---|---|---|")
    times = []
    for n in range(1, args.trailers + 1):
        system = tractor_with_trailers(n)
        t, model = best_time(lambda: appell.derive(system), 1)
        times.append((n, t))
        ops = sum(sp.count_ops(e) for e in model.M), sum(sp.count_ops(e) for e in model.C)
        full = kane_time = ratio = "-"
        if n <= args.expanded:
            t_full, plain = best_time(lambda: appell.derive(system, structured=False), 1)
            assert not plain.intermediates
            full = f"{t_full:.1f}"
        if n <= args.kane_trailers:
            t_kane, kane = best_time(lambda: kane_system_model(system), 1)
            expanded = model.expanded()
            assert is_zero(kane.mass_matrix - expanded.M), n
            kane_time, ratio = f"{t_kane:.1f}", f"{t_kane / t:.1f}"
        print(f"| N = {n} | {len(system.coords)} | {t:.1f} | "
              f"{len(model.intermediates.definitions)} | {ops[0]}, {ops[1]} | {full} | "
              f"{kane_time} | {ratio} |", flush=True)
        if t > args.trailer_limit:
            print(f"(stopped: N = {n} took longer than {args.trailer_limit:.0f} s)")
            break
    if len(times) >= 4:
        (n0, t0), (n1, t1) = times[len(times) // 2 - 1], times[-1]
        print(f"\ngrowth: time ~ N^{np.log(t1 / t0) / np.log(n1 / n0):.1f} "
              f"from N = {n0} to N = {n1}")

if __name__ == "__main__":
    main()
