"""Reference paths of a mobile robot's reference point, with exact derivatives."""
from .planar import (
    ENDS,
    MIN_SPEED,
    PATHS,
    Circle,
    Facing,
    FigureEight,
    FlatOutputs,
    Line,
    PlanarPath,
    RestEnd,
    SplinePath,
    builtin_path,
    check_resolution,
    circle,
    facing,
    figure_eight,
    flat_outputs,
    line,
    load_waypoints,
    path_from,
    waypoints,
)

__all__ = ["ENDS", "MIN_SPEED", "PATHS", "Circle", "Facing", "FigureEight", "FlatOutputs", "Line",
           "PlanarPath", "RestEnd", "SplinePath", "builtin_path", "check_resolution", "circle", "facing", "figure_eight",
           "flat_outputs", "line",
           "load_waypoints", "path_from", "waypoints"]
