"""How well a tracking run went: errors, torques, energy, saturation and slip, as numbers."""
from __future__ import annotations

import numpy as np
from scipy.integrate import trapezoid


def energy_used(motion) -> float:
    """Mechanical energy the motors deliver, J: the integral of sum_j max(tau_j u_j, 0)
    (braking is not recovered), by the trapezoidal rule over the control instants."""
    power = np.sum(np.maximum(motion.tau * motion.u, 0.0), axis=1)
    return float(trapezoid(power, motion.t)) if len(motion.t) > 1 else 0.0


def tracking_metrics(result, model=None, transient: float = 0.0,
                     load_transfer: bool = True, plant=None) -> dict:
    """The metrics of a TrackingResult (keys of ``appell track --format json``).

    Errors are taken after ``transient`` seconds (0: the whole run).  With the
    plant's DynamicModel ``model`` the friction forces are recovered along the
    motion and ``slip_events`` counts the intervals where a wheel leaves its
    friction cone (None without a model); ``plant`` is its CompiledModel (else
    compiled here with the plant's parameters).
    """
    t = result.motion.t
    keep = t >= transient
    e, h, tau = result.position_error[keep], result.heading_error[keep], result.motion.tau
    out = {
        "controller": result.controller,
        "rms_position_error_m": float(np.sqrt(np.mean(e ** 2))),
        "max_position_error_m": float(np.max(e)),
        "rms_heading_error_rad": float(np.sqrt(np.mean(h ** 2))),
        "rms_torque_Nm": float(np.sqrt(np.mean(tau ** 2))),
        "peak_torque_Nm": float(np.max(np.abs(tau))),
        "energy_J": energy_used(result.motion),
        "saturated_fraction": float(np.mean(result.saturated)),
        "final_position_error_m": float(result.position_error[-1]),
        "transient_s": float(transient),
        "slip_events": None,
    }
    if model is not None:
        from ..contact import contact_forces, slip_events
        forces = contact_forces(model, plant or _plant(result, model), result.motion,
                                load_transfer=load_transfer)
        out["slip_events"] = len(slip_events(forces))
        out["peak_friction_use"] = float(np.nanmax(forces.friction_use))
    return out


def _plant(result, model):
    """A compiled model with the plant's parameters (for the contact forces)."""
    from ..numeric import compile_model
    return compile_model(model).with_parameters(**result.plant_parameters)
