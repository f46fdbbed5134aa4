"""Forward dynamics in time: integrators, torque inputs, results, batches."""
from .batch import (BatchResult, chosen_parameters, draw_parameters, inertial_parameters,
                    simulate_batch)
from .integrators import rk4, rk4_step
from .run import SimulationError, SimulationResult, simulate, torque_input

__all__ = ["BatchResult", "chosen_parameters", "draw_parameters", "inertial_parameters", "SimulationError", "SimulationResult", "rk4", "rk4_step", "simulate",
           "simulate_batch", "torque_input"]
