"""The picture of a controller study (:func:`appell.control.study.run_study`): how each
controller's tracking error and peak torques are spread over the drawn robots."""
from __future__ import annotations


import numpy as np

from .study import StudyResult


def plot_study(result: StudyResult, path=None, title: str | None = None):
    """Error distribution per controller: histograms of the RMS position error (log
    x axis, medians dashed) and the peak torques (box plots over the range of the
    peaks; the motor limit dashed when near them, else named in the legend as off the
    axis).  Saved to ``path`` (PNG, PDF or SVG) when given; returns the Figure."""
    from ..plotting import clear_legends, pyplot, save
    plt = pyplot()
    groups = result.groups()
    fig, ax = plt.subplots(1, 2, figsize=(12, 4.5 + 0.25 * len(groups)),
                           constrained_layout=True)
    a = ax[0]
    errors = [np.array([r["rms_position_error_m"] for r in rows if not r.get("error")],
                       dtype=float) * 1e3 for _, rows in groups]
    positive = np.concatenate([e[np.isfinite(e) & (e > 0)] for e in errors] + [np.empty(0)])
    if positive.size:
        lo, hi = positive.min(), positive.max()
        if hi <= lo * 1.01:
            lo, hi = lo / 1.5, hi * 1.5
        bins = np.geomspace(lo, hi, max(10, min(60, int(np.sqrt(positive.size)) + 5)))
        for j, ((label, rows), e) in enumerate(zip(groups, errors)):
            e = e[np.isfinite(e) & (e > 0)]
            failed = len(rows) - len([r for r in rows if not r.get("error")])
            tag = f"{label} (n={len(e)}" + (f", {failed} failed)" if failed else ")")
            if e.size:
                a.hist(e, bins=bins, histtype="step", lw=1.6, color=f"C{j}", label=tag)
                a.axvline(np.median(e), color=f"C{j}", ls="--", lw=1)
            else:
                a.plot([], [], color=f"C{j}", label=tag)
        a.set_xscale("log")
        _log_ticks(a.xaxis, lo, hi)
        a.legend(fontsize=8, loc="best")
    else:
        a.text(0.5, 0.5, "no successful run", ha="center", va="center", transform=a.transAxes)
    a.set(xlabel="RMS position error after the transient [mm]", ylabel="runs",
          title="tracking error (median dashed)")
    a = ax[1]
    torques = [np.array([r["peak_torque_Nm"] for r in rows if not r.get("error")], dtype=float)
               for _, rows in groups]
    shown = [(j, t) for j, t in enumerate(torques) if t.size]
    if shown:
        import matplotlib
        horizontal = ({"orientation": "horizontal"}
                      if tuple(int(x) for x in matplotlib.__version__.split(".")[:2]) >= (3, 10)
                      else {"vert": False})
        a.boxplot([t for _, t in shown], positions=[j for j, _ in shown], widths=0.6,
                  showfliers=False, **horizontal)
        jitter = np.random.default_rng(0)           # the picture is reproducible too
        for j, t in shown:
            every = max(1, t.size // 2000)
            a.plot(t[::every], j + jitter.uniform(-0.2, 0.2, t[::every].size), ".",
                   color=f"C{j}", ms=3, alpha=0.35)
        values = np.concatenate([t for _, t in shown])
        values = values[np.isfinite(values)]
        lo, hi = (values.min(), values.max()) if values.size else (0.0, 1.0)
        limit = result.limits.get("max_wheel_torque")
        near = bool(limit) and limit <= hi + 0.5 * max(hi - lo, 0.1 * abs(hi))
        if near:
            hi = max(hi, limit)
        pad = max(0.1 * (hi - lo), 0.02 * max(abs(hi), 1e-12))
        a.set_xlim(lo - pad, hi + pad)
        for j, t in shown:                   # no spread: a box of no width, so say so
            t = t[np.isfinite(t)]
            if t.size and np.ptp(t) <= 1e-6 * max(np.abs(t).max(), 1e-12):
                a.plot([t[0]], [j], "D", color=f"C{j}", ms=8, mec="black", zorder=4)
                a.annotate(f"all {t[0]:.4g} N m", (t[0], j), xytext=(-8, 10),
                           textcoords="offset points", ha="right", fontsize=8)
        if limit:
            a.axvline(limit, color="red", ls="--", lw=1, label=f"motor limit {limit:g} N m"
                      + ("" if near else " (off the axis, right)"))
            a.legend(fontsize=8, loc="best")
    a.set_yticks(range(len(groups)), [label for label, _ in groups])
    a.set_ylim(-0.5, len(groups) - 0.5)
    a.invert_yaxis()
    a.set(xlabel="peak wheel torque [N m]", title="peak torque (box: quartiles)")
    fig.suptitle(title or f"{result.robot}, {result.trajectory}: {result.samples} plants within "
                 f"+-{result.mismatch:.0%} (seed {result.seed})")
    clear_legends(fig)
    if path is not None:
        save(fig, path)
    return fig


def _log_ticks(axis, lo: float, hi: float) -> None:
    """Labels on a log axis that cannot run together: 1, 2, 5 per decade over up to
    two decades, 1 and 3 up to four, every decade (or every n-th) beyond; written
    as plain numbers (0.02, 0.5, 1e-05), unlabelled minor ticks."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter
    decades = np.log10(hi / lo) if hi > lo > 0 else 1.0
    subs = (1.0, 2.0, 5.0) if decades <= 2.2 else (1.0, 3.0) if decades <= 4 else (1.0,)
    axis.set_major_locator(LogLocator(base=10, subs=subs, numticks=8))
    axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:.3g}"))
    axis.set_minor_formatter(NullFormatter())
