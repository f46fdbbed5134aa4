"""Inverse dynamics: torques from wheel-angle trajectories or from a planar path."""
from .dynamics import inverse_path, inverse_wheels, speed_matrix

__all__ = ["inverse_path", "inverse_wheels", "speed_matrix"]
