"""The simulation's own errors, shared by the integrators of every friction mode
(:mod:`~appell.simulate.run`, :mod:`~appell.simulate.stick_slip`,
:mod:`~appell.simulate.wheel_slip`), which all stop a run the same way."""
from __future__ import annotations

from ..errors import AppellError

#: A state, input or acceleration beyond this (SI) has diverged.
DIVERGED = 1e9


class SimulationError(AppellError):
    """The state became non-finite or diverged."""


class StallError(SimulationError):
    """The adaptive integrator stalled at time ``t`` (after ``evaluations`` right-hand sides)."""

    def __init__(self, t: float, evaluations: int, advice: str):
        self.t, self.evaluations = t, evaluations
        super().__init__(f"the integrator stalled at t = {t:.6g} s after {evaluations} "
                         "evaluations (a wheel speed crossing zero or held near rest makes "
                         f"the rolling resistance's sign(speed) chatter); {advice}")
