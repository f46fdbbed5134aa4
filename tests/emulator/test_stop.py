"""SIGTERM, Ctrl-C and --duration stop a served loop even while a computation holds it.

A child process runs an asyncio loop whose one task never yields (``while True``), as a
loop held by too much work would; the Stopper must end it within its grace period and
still run the main task's ``finally`` (where the emulator closes its clients and puts its
log in place).  Bounds are generous (tens of seconds against a grace of 0.5 s): the test
checks that it stops, not how fast.
"""
from __future__ import annotations

import signal
import subprocess
import sys
import textwrap
import time

import pytest

CHILD = textwrap.dedent("""
    import asyncio, sys
    from appell.emulator.stop import Stopper

    async def hog():
        await asyncio.sleep(0.1)
        print("hogging", flush=True)
        while True:
            pass

    async def main():
        stopper = Stopper(grace=0.5).install(float(sys.argv[1]) if sys.argv[1] != "-" else None)
        task = asyncio.create_task(hog())
        try:
            await asyncio.sleep(3600)
        finally:
            stopper.uninstall()
            print("cleanup ran", flush=True)

    try:
        asyncio.run(main())
    except (KeyboardInterrupt, asyncio.CancelledError):
        print("stopped", flush=True)
""")


def _child(duration: str) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-c", CHILD, duration], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "hogging"
    return proc


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_stops_a_loop_held_by_a_computation(signum):
    proc = _child("-")
    time.sleep(0.2)
    proc.send_signal(signum)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert out.split() == ["cleanup", "ran", "stopped"]
    assert "Traceback" not in err


def test_the_duration_stops_a_loop_held_by_a_computation():
    proc = _child("0.3")
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert out.split() == ["cleanup", "ran", "stopped"] and "Traceback" not in err
