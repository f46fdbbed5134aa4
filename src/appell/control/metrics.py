"""How well a tracking run went: errors, torques, energy, saturation and slip, as numbers."""
from __future__ import annotations

import math

import numpy as np
from scipy.integrate import trapezoid


def energy_used(motion, compiled=None) -> float | None:
    """Mechanical energy the motors deliver, J: the integral of sum_j max(tau_j w_j, 0)
    (braking is not recovered), by the trapezoidal rule over the control instants.

    w_j is the speed input j drives, (B^T u)_j with Q = B tau + Q0: the inputs' power is
    tau . B^T u.  Where the inputs are the independent speeds' own torques (AmigoBot:
    B = I) that is u itself, and ``compiled`` is not needed; else it gives B (None
    without it)."""
    if compiled is not None and compiled.layout.affine_inputs:
        speeds = np.array([compiled.input_map(q)[0].T @ u for q, u in zip(motion.q, motion.u)])
    elif motion.tau.shape == motion.u.shape:
        speeds = motion.u
    else:
        return None
    power = np.sum(np.maximum(motion.tau * speeds.reshape(motion.tau.shape), 0.0), axis=1)
    return float(trapezoid(power, motion.t)) if len(motion.t) > 1 else 0.0


def tracking_metrics(result, model=None, transient: float = 0.0,
                     load_transfer: bool = True, plant=None) -> dict:
    """The metrics of a TrackingResult (keys of ``appell track --format json``).

    Errors are taken after ``transient`` seconds (0: the whole run).  With the
    plant's DynamicModel ``model`` the friction forces are recovered along the
    motion and ``slip_events`` counts the intervals where a wheel leaves its
    friction cone (None without a model); ``plant`` is its CompiledModel (else
    compiled here with the plant's parameters).

    Every number is finite, so the metrics are strict JSON: a value that is not
    (no samples after ``transient``, a run that diverged) is None (``null``).
    ``peak_friction_use``, present with a model, is the largest |T| / (mu N) of the
    wheels that have a ``friction_coefficient``; None when no wheel has one (the
    robot file gives no friction cone to measure against) or when a wheel lost its
    load (N <= 0: the ratio is unbounded; ``slip_events`` counts it).
    """
    t = result.motion.t
    keep = t >= transient
    e, h, tau = result.position_error[keep], result.heading_error[keep], result.motion.tau
    out = {
        "controller": result.controller,
        "rms_position_error_m": _rms(e),
        "max_position_error_m": _finite(np.max(e)) if e.size else None,
        "rms_heading_error_rad": _rms(h),
        "rms_torque_Nm": _rms(tau),
        "peak_torque_Nm": _finite(np.max(np.abs(tau))) if tau.size else None,
        "energy_J": _finite(energy_used(result.motion, plant)),
        "saturated_fraction": _finite(np.mean(result.saturated)) if result.saturated.size
        else None,
        "final_position_error_m": _finite(result.position_error[-1]),
        "transient_s": float(transient),
        "slip_events": None,
    }
    if model is not None:
        from ..contact import contact_forces, slip_events
        forces = contact_forces(model, plant or _plant(result, model), result.motion,
                                load_transfer=load_transfer)
        out["slip_events"] = len(slip_events(forces))
        out["peak_friction_use"] = peak_friction_use(forces)
    return out


def peak_friction_use(forces) -> float | None:
    """The largest |T| / (mu N) over the wheels with a friction coefficient, or None
    (none has one, or the peak is not finite); no reduction over all-NaN columns."""
    given = np.isfinite(forces.mu)
    if not given.any() or len(forces.t) == 0:
        return None
    return _finite(np.max(forces.friction_use[:, given]))


def _finite(value) -> float | None:
    """``value`` as a float, or None when it is None, NaN or infinite (not JSON)."""
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def _rms(values) -> float | None:
    return _finite(np.sqrt(np.mean(np.square(values)))) if np.size(values) else None


def _plant(result, model):
    """A compiled model with the plant's parameters (for the contact forces)."""
    from ..numeric import compile_model
    return compile_model(model).with_parameters(**result.plant_parameters)
