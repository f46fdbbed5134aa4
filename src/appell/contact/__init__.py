"""The contact forces the model eliminated: friction recovered, normal loads, slip.

    >>> from appell.contact import contact_forces, slip_report
    >>> forces = contact_forces(model, compiled, run)
    >>> print(slip_report(forces))
"""
from .friction import FrictionEquations, determined, indeterminate_combinations
from .loads import NormalLoads, load_transfer_terms
from .report import (ContactForces, SlipEvent, contact_forces, slip_events, slip_report,
                     static_normal_loads)

__all__ = ["ContactForces", "FrictionEquations", "NormalLoads", "SlipEvent", "contact_forces",
           "determined", "indeterminate_combinations", "load_transfer_terms", "slip_events",
           "slip_report", "static_normal_loads"]
