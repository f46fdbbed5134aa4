"""The commands' shared arguments read into the API's terms: the robot (on the ground
``--slope`` gives it) and a built-in path's options.

The ``appell`` parser (:mod:`appell.cli`) declares these options, and the commands that
run on them (:mod:`appell.motion`, :mod:`appell.control.commands`) read them here, so
that no command module has to import the parser back.  Import-light: the robot file is
loaded only when a command asks for it.
"""
from __future__ import annotations

#: The options of the built-in paths (appell.paths), by the keyword each path takes.
PATH_OPTIONS = ("size", "period", "radius", "speed", "heading")


def robot_spec(args):
    """The robot of a command: its file, on the --slope where one is given."""
    from .robots.parts import with_slope
    from .robots.spec import load_robot
    spec = load_robot(args.robot)
    slope = getattr(args, "slope", None)
    return spec if slope is None else with_slope(spec, slope)


def path_options(args) -> dict[str, float | str]:
    """The path options given on the command line, by the paths' keywords (and the
    waypoints' ``ends``)."""
    given = {k: getattr(args, "path_period" if k == "period" else k, None)
             for k in (*PATH_OPTIONS, "ends", "facing", "facing_rate")}
    return {k: v for k, v in given.items() if v is not None}
