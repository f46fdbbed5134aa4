"""Derivation time: appell (Appell + Maggi) against SymPy's KanesMethod, same run.

    python benchmarks/derive_vs_kane.py [--repeat 3] [--trailers 3] [--trailer-limit 300]
        [--sympy-trigsimp]

Both sides end with the same fully simplified result: appell's model, and
Kane's reduced mass matrix and forcing passed through the same canonical
simplifier (checked equal).  ``--sympy-trigsimp`` also times Kane simplified
with ``sympy.trigsimp`` instead, as a SymPy user would (AmigoBot only: slow).
Each timing starts from empty SymPy and appell caches; the best of ``--repeat`` runs counts.

Then the tractor pulling N = 1 ... ``--trailers`` trailers (``--trailers 0``: none), each
derived once; the family stops early once one derivation takes longer than
``--trailer-limit`` seconds.  How long (2-core VM, see BENCHMARKS.md): the two robots
take about 15 s at ``--repeat 3``; N = 1, 2, 3 take about 3 s, 20 s and 4 min; N = 4 over
half an hour.  With no flags (up to N = 3) the script takes about 5 minutes.
"""
from __future__ import annotations

import argparse
import platform
import time

import sympy as sp
from sympy.core.cache import clear_cache

import appell
from appell.examples import tractor_with_trailers
from appell.symbolic.simplify import clear_caches
from appell.verify.kane import kane_equations_agree, kane_model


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
    ap.add_argument("--trailers", type=int, default=3,
                    help="largest number of trailers N of the tractor family, 0: none "
                         "(N = 3 takes about 4 min, N = 4 over half an hour)")
    ap.add_argument("--trailer-limit", type=float, default=300.0,
                    help="stop the trailer family once one derivation takes longer (s)")
    ap.add_argument("--sympy-trigsimp", action="store_true",
                    help="also time Kane simplified by sympy.trigsimp (AmigoBot, about 5 s)")
    args = ap.parse_args()
    if args.trailers < 0 or args.repeat < 1:
        ap.error("--trailers must be >= 0 and --repeat >= 1")
    print(f"# appell {appell.__version__}, SymPy {sp.__version__}, Python "
          f"{platform.python_version()}, {platform.machine()}")
    print("\n| robot | appell derive (s) | Kane + same simplification (s) | Kane / appell |")
    print("|---|---|---|---|")
    for name in ("amigobot", "amigobot_castor"):
        spec = appell.load_robot(name)
        t_appell, model = best_time(lambda: appell.derive(spec), args.repeat)
        t_kane, kane = best_time(lambda: kane_model(spec), args.repeat)
        assert kane_equations_agree(model, spec, "symbolic", kane=kane), name
        print(f"| {name} | {t_appell:.2f} | {t_kane:.2f} | {t_kane / t_appell:.2f} |")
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
    print("\n| tractor + N trailers | coordinates | appell derive (s) |")
    print("|---|---|---|")
    for n in range(1, args.trailers + 1):
        system = tractor_with_trailers(n)
        t, _ = best_time(lambda: appell.derive(system), 1)
        print(f"| N = {n} | {len(system.coords)} | {t:.1f} |", flush=True)
        if t > args.trailer_limit:
            print(f"(stopped: N = {n} took longer than {args.trailer_limit:.0f} s)")
            break


if __name__ == "__main__":
    main()
