"""Forward-dynamics evaluation time (q-dot and u-dot from q, u, tau): ns per evaluation.

    python benchmarks/rhs_eval.py [--robots amigobot amigobot_castor] [--seconds 0.3]
        [--batch 10000] [--no-kane]

Rows, per robot:

* C ``appell_forward``, one call through cffi (pointers prepared beforehand);
* C through ``CompiledModel.forward_dynamics(q, u, tau, data)`` (checks, pointer cache);
* C ``appell_forward_batch``: the loop in C, per row;
* the NumPy backend (generated Python) through ``forward_dynamics`` and per batch row;
* SymPy ``KanesMethod`` + ``lambdify`` (``cse=True``), solved with ``numpy.linalg.solve``
  (u-dot only: Kane's reduced equations carry no q-dot = D u).

Prints a markdown table; best of several timed runs of each.
"""
from __future__ import annotations

import argparse
import platform
import tempfile
import time

import numpy as np
import sympy as sp

import appell
from appell.numeric import compile_model
from appell.verify.kane import kane_model


def ns_per_call(fn, seconds: float, per_call: int = 1) -> float:
    """Best ns per evaluation over 5 runs of about ``seconds`` / 5 each."""
    n = 1
    while True:                                  # calibrate
        t = time.perf_counter()
        for _ in range(n):
            fn()
        dt = time.perf_counter() - t
        if dt > seconds / 50 or n > 1 << 24:
            break
        n *= 4
    n = max(1, int(n * (seconds / 5) / max(dt, 1e-9)))
    best = float("inf")
    for _ in range(5):
        t = time.perf_counter_ns()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter_ns() - t) / n)
    return best / per_call


def kane_rhs(spec, model):
    """u-dot from SymPy's KanesMethod, lambdified over q, u, tau, p.

    ``p`` holds the model's own parameters (``model.parameters``, in that order): the
    compiled model's vector has more (``sign_smoothing_speed``, added by the code
    generator), so take the values by name (:func:`kane_parameters`).
    """
    kane = kane_model(spec)
    by_name = {s.name: s for s in kane.mass_matrix.free_symbols | kane.forcing.free_symbols}
    def args(symbols):
        return [by_name.get(s.name, sp.Symbol(s.name)) for s in symbols]
    params = [p.symbol for p in model.parameters.values()]
    fn = sp.lambdify([args(model.q), args(model.u), args(model.inputs), args(params)],
                     [kane.mass_matrix, kane.forcing], modules="numpy", cse=True)
    def rhs(q, u, tau, p):
        M, f = fn(q, u, tau, p)
        return np.linalg.solve(np.asarray(M, dtype=float), np.asarray(f, dtype=float).ravel())
    return rhs


def kane_parameters(model, compiled) -> np.ndarray:
    """The compiled model's values of the model's own parameters, in ``kane_rhs``'s order."""
    values = compiled.parameters
    return np.array([values[name] for name in model.parameters], dtype=float)


def bench_robot(name: str, args, cache: str, rng) -> list[tuple[str, float]]:
    spec = appell.load_robot(name)
    model = appell.derive(spec)
    c = compile_model(model, backend="c", cache_dir=cache)
    py = compile_model(model, backend="numpy")
    n, m, k, B = c.n, c.m, c.k, args.batch
    q, u, tau = rng.uniform(-3, 3, n), rng.uniform(-3, 3, m), rng.uniform(-1, 1, k)
    Q, U, T = (rng.uniform(-3, 3, (B, size)) for size in (n, m, k))
    rows = []
    # one raw call through cffi: every pointer made beforehand
    f = c._functions
    lib, ptr = f.lib, f.handle
    pq, pu, pt, pp = ptr(q), ptr(u), ptr(tau), c._p
    qdot, udot = np.empty(n), np.empty(m)
    pqd, pud = ptr(qdot), ptr(udot)
    forward = lib.appell_forward
    rows.append(("C `appell_forward`, one cffi call",
                 ns_per_call(lambda: forward(pq, pu, pt, pp, pqd, pud), args.seconds)))
    data = c.create_data()
    rows.append(("C `forward_dynamics(q, u, tau, data)`",
                 ns_per_call(lambda: c.forward_dynamics(q, u, tau, data), args.seconds)))
    pQ, pU, pT = ptr(Q), ptr(U), ptr(T)
    Qd, Ud = np.empty((B, n)), np.empty((B, m))
    pQd, pUd = ptr(Qd), ptr(Ud)
    batch = lib.appell_forward_batch
    rows.append((f"C `appell_forward_batch`, per row ({B} rows)",
                 ns_per_call(lambda: batch(B, pQ, pU, pT, pp, pQd, pUd),
                             args.seconds, per_call=B)))
    pydata = py.create_data()
    rows.append(("NumPy backend `forward_dynamics(q, u, tau, data)`",
                 ns_per_call(lambda: py.forward_dynamics(q, u, tau, pydata), args.seconds)))
    small = min(B, 1000)
    Qs, Us, Ts = Q[:small], U[:small], T[:small]
    rows.append((f"NumPy backend `forward_dynamics_batch`, per row ({small} rows)",
                 ns_per_call(lambda: py.forward_dynamics_batch(Qs, Us, Ts),
                             args.seconds, per_call=small)))
    if not args.no_kane:
        rhs = kane_rhs(spec, model)
        p = kane_parameters(model, c)
        assert np.allclose(rhs(q, u, tau, p), c.forward_dynamics(q, u, tau)[1],
                           rtol=1e-9, atol=0), name
        rows.append(("SymPy `KanesMethod` + `lambdify` + `numpy.linalg.solve` (u-dot only)",
                     ns_per_call(lambda: rhs(q, u, tau, p), args.seconds)))
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", nargs="+", default=["amigobot", "amigobot_castor"])
    ap.add_argument("--seconds", type=float, default=0.3, help="time per row")
    ap.add_argument("--batch", type=int, default=10000, help="rows per batch call")
    ap.add_argument("--no-kane", action="store_true")
    args = ap.parse_args()
    print(f"# appell {appell.__version__}, NumPy {np.__version__}, SymPy {sp.__version__}, "
          f"Python {platform.python_version()}, {platform.machine()}")
    print("\n| robot | evaluation | ns / evaluation |")
    print("|---|---|---|")
    rng = np.random.default_rng(0)
    with tempfile.TemporaryDirectory() as cache:
        for name in args.robots:
            for what, ns in bench_robot(name, args, cache, rng):
                print(f"| {name} | {what} | {ns:,.0f} |")


if __name__ == "__main__":
    main()
