"""How long the ``appell`` command takes to answer without any work: ``--version``,
``--help``, a command's ``--help`` and an argument error (BENCHMARKS.md, "The CLI
starts at once").

    python benchmarks/cli_start.py [--runs 10] [--src DIR]

Each case is the installed ``appell`` script run ``--runs`` times in a fresh process;
the figures are the median and the fastest wall time.  ``--src DIR`` puts another
checkout's ``src`` first on PYTHONPATH (the same interpreter and packages), to time an
older version beside this one.
"""
from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

CASES = {
    "appell --version": ["--version"],
    "appell --help": ["--help"],
    "appell simulate --help": ["simulate", "--help"],
    "appell simulate --duration -1 (error)": ["simulate", "--torques", "0,0",
                                              "--duration", "-1"],
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--src", help="a checkout's src directory to time instead")
    args = parser.parse_args()
    script = shutil.which("appell", path=str(Path(sys.executable).parent)) or "appell"
    env = dict(os.environ)
    if args.src:
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [args.src, env.get("PYTHONPATH")]))
    for label, argv in CASES.items():
        times = []
        for _ in range(args.runs):
            t = time.perf_counter()
            subprocess.run([script, *argv], env=env, stdout=subprocess.DEVNULL,
                           stderr=subprocess.DEVNULL, check=False)
            times.append(time.perf_counter() - t)
        print(f"{label:<40} median {statistics.median(times):.3f} s, "
              f"fastest {min(times):.3f} s ({args.runs} runs)")


if __name__ == "__main__":
    main()
