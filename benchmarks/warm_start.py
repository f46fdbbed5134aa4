"""Wall time from a command's start to its first real work, cold (an empty cache) and warm.

    .venv/bin/python benchmarks/warm_start.py            # about 4 minutes on 2 cores
    .venv/bin/python benchmarks/warm_start.py --warm 5   # best of 5 warm runs

"First real work" is the moment a command says it has begun it: the emulator's
``listening`` line on stdout, the first ``appell: verifying`` stage on stderr, the
``appell: simulating`` stage of a wheel-slip run (appell.progress begins a stage's line as
the stage starts). Cold runs get a fresh ``APPELL_CACHE_DIR=$(mktemp -d)``; warm runs reuse
the directory the cold run filled (and are stopped once they said it: the rest is the
command's own work, the same warm or cold).
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

APPELL = str(Path(sys.executable).with_name("appell"))
COMMANDS = [
    ("appell emulate pioneer3dx", ["emulate", "pioneer3dx", "--port", "0",
                                   "--duration", "600"], "stdout", "listening"),
    ("appell verify amigobot_castor", ["verify", "amigobot_castor"], "stderr",
     "appell: verifying"),
    ("appell simulate amigobot --torques 0.05,0.02 --duration 8 --wheel-slip",
     ["simulate", "amigobot", "--torques", "0.05,0.02", "--duration", "8", "--wheel-slip"],
     "stderr", "appell: simulating"),
]


def run(argv, stream: str, marker: str, cache: str, stop: bool) -> tuple[float, float]:
    """(seconds to ``marker`` on ``stream``, seconds to the end); with ``stop`` the command
    is stopped at its marker (the emulator always is)."""
    env = dict(os.environ, APPELL_CACHE_DIR=cache)
    start = time.perf_counter()
    proc = subprocess.Popen([APPELL, *argv], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env=env)
    seen = threading.Event()
    found: list[float] = []

    def watch(pipe, look):
        text = b""
        while True:
            chunk = os.read(pipe.fileno(), 4096)
            if not chunk:
                break
            text += chunk
            if look and not found and marker.encode() in text:
                found.append(time.perf_counter() - start)
                seen.set()
    threads = [threading.Thread(target=watch, args=(proc.stdout, stream == "stdout")),
               threading.Thread(target=watch, args=(proc.stderr, stream == "stderr"))]
    for t in threads:
        t.start()
    if stop or argv[0] == "emulate":
        seen.wait(900)
        proc.terminate()
    proc.wait(1800)
    for t in threads:
        t.join()
    if not found:
        raise SystemExit(f"{' '.join(argv)}: never said {marker!r} (exit {proc.returncode})")
    return found[0], time.perf_counter() - start


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--warm", type=int, default=3, help="warm runs, the best taken (default 3)")
    args = p.parse_args()
    print("| command | cold: to first work (s) | cold: total (s) | warm: to first work (s), "
          f"best of {args.warm} |")
    print("|---|---|---|---|")
    for label, argv, stream, marker in COMMANDS:
        with tempfile.TemporaryDirectory() as cache:
            cold = run(argv, stream, marker, cache, stop=False)
            warm = min(run(argv, stream, marker, cache, stop=True)[0]
                       for _ in range(args.warm))
        total = "—" if argv[0] == "emulate" else f"{cold[1]:.2f}"
        print(f"| `{label}` | {cold[0]:.2f} | {total} | **{warm:.2f}** |", flush=True)


if __name__ == "__main__":
    main()
