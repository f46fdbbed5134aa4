"""The soak on the wall clock: a good client's SIP timing while bad clients attack.

    python benchmarks/emulator_soak.py [--seconds 10] [--robots 2]

Starts ``appell emulate --robots N`` as a subprocess, opens a good client on robot 0
(the independent client of ``tests/emulator/aria_client.py``, its reader thread
time-stamping each SIP as it arrives), lets the bad clients of
``tests/emulator/attacks.py`` loose (garbage, bad checksums, bad COUNTs, truncated
packets, 1 MB floods, silent and non-reading connections, RSTs and reconnects) and
prints, for ``--seconds``, the SIPs received and the jitter |interval - 100 ms| at p50,
p95, p99 and max and the longest gap (ms), with the load average.  What the test
(``tests/emulator/test_soak.py``) asserts on the simulated clock, this measures in real
time: the figures depend on the machine and its load.
"""
from __future__ import annotations

import argparse
import gc
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests" / "emulator"))
import aria_client as A  # noqa: E402
from attacks import Attack, stats  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--robots", type=int, default=2)
    args = ap.parse_args()
    emu = A.EmulatorProcess(robots=args.robots, startup_timeout=300)
    switch = sys.getswitchinterval()
    # this process's own threads and collector must not blur the time stamps
    sys.setswitchinterval(0.0005)
    gc.collect()
    gc.disable()
    good, attack = emu.client(0), Attack(emu)
    try:
        good.connect_robot()
        good.next_sip(3.0)
        good.sips_for(0.5)
        attack.start()
        sips = good.sips_for(args.seconds)
    finally:
        attack.finish()
        gc.enable()
        sys.setswitchinterval(switch)
        good.close()
        emu.stop()
    s = stats([x.t for x in sips])
    print(f"load average {os.getloadavg()[0]:.2f}; attack rounds {attack.rounds}")
    print("| SIPs | jitter p50 (ms) | p95 (ms) | p99 (ms) | max (ms) | longest gap (ms) |")
    print("|---|---|---|---|---|---|")
    print(f"| {s['n']} ({args.seconds:g} s) | {s['p50'] * 1e3:.2f} | {s['p95'] * 1e3:.2f} | "
          f"{s['p99'] * 1e3:.2f} | {s['max_dev'] * 1e3:.2f} | {s['max_gap'] * 1e3:.1f} |")


if __name__ == "__main__":
    main()
