"""Monte Carlo study throughput: single process against a dask.distributed LocalCluster.

    python benchmarks/study.py [--samples 100] [--workers N] [--duration S] [--no-slip]

Runs ``run_study("amigobot", "figure8", ("computed-torque", "adaptive"))`` with
``--samples`` plants (mismatch 0.3, seed 0) in one process (``scheduler="single"``)
and on a fresh LocalCluster (``--workers``, default os.cpu_count()), with and
without the slip check, checks that the rows are identical bit for bit, and
prints a markdown table: wall time, of which cluster start-up, the experiments'
own wall and CPU time (summed over the experiments: CPU time well below the wall
time means the workers waited for a core, e.g. other processes on the machine),
and runs per second.  The single-process runs share one process,
so the first one pays for deriving the model and building the reference (about
1.5 s including imports); each LocalCluster pays for starting its workers and for
building the same in each of them.
"""
from __future__ import annotations

import argparse
import os
import platform
import struct
import time


def _bits(rows):
    return [{k: struct.pack("<d", v) if isinstance(v, float) else v for k, v in r.items()}
            for r in rows]


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=100)
    ap.add_argument("--workers", type=int, default=os.cpu_count())
    ap.add_argument("--duration", type=float, default=None,
                    help="seconds of the figure-eight (default: all of it, 20 s)")
    ap.add_argument("--no-slip", action="store_true", help="only without the slip check")
    args = ap.parse_args(argv)
    from appell.control.study import run_study
    t = time.perf_counter()
    import appell  # noqa: F401  (the import is timed apart)
    print(f"import appell: {time.perf_counter() - t:.2f} s; {platform.processor() or '?'}, "
          f"{os.cpu_count()} CPUs, Python {platform.python_version()}\n")
    rows = []
    for slip in ((False,) if args.no_slip else (False, True)):
        ref = None
        for sched in ("single", "local"):
            res = run_study("amigobot", "figure8", ("computed-torque", "adaptive"),
                            samples=args.samples, mismatch=0.3, seed=0, scheduler=sched,
                            workers=args.workers if sched == "local" else None,
                            check_slip=slip, duration=args.duration, progress=False)
            tm = res.timing
            same = "" if ref is None else ("yes" if _bits(ref) == _bits(res.rows) else "NO")
            ref = ref or res.rows
            rows.append((slip, res.scheduler, tm["workers"], tm["total_s"], tm["setup_s"],
                         tm["experiment_s"], tm["experiment_cpu_s"],
                         tm["experiments"] / tm["total_s"], same,
                         len(res.failures)))
            print(res.summary())
    print(f"{args.samples} samples x 2 controllers = {2 * args.samples} experiments, "
          f"figure-eight {'(whole)' if args.duration is None else f'{args.duration:g} s'}\n")
    print("| slip check | scheduler | workers | wall [s] | start-up [s] | experiments' "
          "wall / CPU time [s] | runs/s | same rows | failed |")
    print("|---|---|---|---|---|---|---|---|---|")
    for slip, sched, w, total, setup, own, cpu, rate, same, failed in rows:
        print(f"| {'yes' if slip else 'no'} | {sched} | {w} | {total:.1f} | {setup:.1f} | "
              f"{own:.1f} / {cpu:.1f} | {rate:.2f} | {same or '(reference)'} | {failed} |")


if __name__ == "__main__":
    main()
