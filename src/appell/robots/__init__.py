"""Robot files: schema, validation, the built-in library, and spec -> mechanical system."""

from ..lazy import lazy_api

__all__ = ["RobotSpec", "build_system", "builtin_robots", "load_robot", "parse_robot"]


def _load(name: str) -> dict:
    """The package's API, imported on first use (PEP 562): the light modules under it
    (:mod:`appell.robots.aria`, which the ``appell`` parser reads) cost no SymPy."""
    if name == "RobotSpec":
        from .parts import RobotSpec
        return {"RobotSpec": RobotSpec}
    if name == "build_system":
        from .build import build_system
        return {"build_system": build_system}
    if name in ("builtin_robots", "load_robot", "parse_robot"):
        from .spec import builtin_robots, load_robot, parse_robot
        return {"builtin_robots": builtin_robots, "load_robot": load_robot,
                "parse_robot": parse_robot}
    if name in ("build", "spec"):
        # imported with the package until it became lazy: ``appell.robots.spec`` as before
        # (not ``from . import spec``, which would ask this very function)
        import sys
        for api in ("build_system", "load_robot"):
            globals().update(_load(api))
        return {name: sys.modules[f"{__name__}.{name}"]}
    return {}


__getattr__, __dir__ = lazy_api(__name__, _load, __all__)
