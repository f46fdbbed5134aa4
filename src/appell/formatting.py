"""Numbers as the reports print them: significant digits, and zero as zero.

A computed quantity that is zero in exact arithmetic comes out of floating point as
noise (``x_A = -2.44929e-16`` after a full circle, ``dissipated 2.84e-14 J`` for a robot
without rolling resistance).  Every report prints through :func:`number`, which shows a
magnitude below ``1e-9`` of the quantity's scale as ``0``.
"""
from __future__ import annotations

#: Relative size below which a printed number is shown as 0.
NOISE = 1e-9


def number(value, scale: float = 1.0, digits: int = 6) -> str:
    """``value`` to ``digits`` significant digits, or ``0`` where it is below ``NOISE``
    times ``scale`` (the size of what it is compared with: the run's largest energy, the
    largest torque, 1 m for a position).  Not finite: as Python prints it."""
    value = float(value)
    if abs(value) < NOISE * abs(float(scale)) or value == 0:
        return "0"
    return f"{value:.{digits}g}"


def scale_of(*values) -> float:
    """The largest magnitude among ``values`` (arrays or numbers), for :func:`number`."""
    import numpy as np
    finite = [abs(float(v)) for x in values for v in np.ravel(x) if np.isfinite(v)]
    return max(finite, default=0.0)
