"""appell: exact dynamic models of wheeled mobile robots by Appell's and Maggi's equations.

    >>> import appell
    >>> model = appell.derive(appell.load_robot("amigobot"))
    >>> model.M, model.C, model.F, model.Q      # SymPy matrices
"""
from .errors import AppellError, ModelError, RobotFileError
from .lazy import lazy_api
from .version import __version__ as _version

__version__ = _version   # its home is appell.version, which imports nothing
__all__ = ["AppellError", "DynamicModel", "ModelError", "RobotFileError", "RobotSpec",
           "build_system", "builtin_robots", "derive", "load_robot"]


def _load(name: str) -> dict:
    """The names that need SymPy, imported on first use (PEP 562): ``import appell`` and
    ``appell --version`` cost no SymPy.  Plain import statements, not ``import_module``,
    so that the import graph (tests/test_imports.py) sees them (appell.lazy)."""
    if name in ("DynamicModel", "derive"):
        from .symbolic.model import DynamicModel, derive
        return {"DynamicModel": DynamicModel, "derive": derive}
    if name == "RobotSpec":
        from .robots.parts import RobotSpec
        return {"RobotSpec": RobotSpec}
    if name == "build_system":
        from .robots.build import build_system
        return {"build_system": build_system}
    if name in ("builtin_robots", "load_robot"):
        from .robots.spec import builtin_robots, load_robot
        return {"builtin_robots": builtin_robots, "load_robot": load_robot}
    if name in ("robots", "symbolic"):
        # ``import appell`` used to import these two with the API, so ``appell.robots.spec``
        # after a plain ``import appell`` still works: the API's modules imported, the
        # packages are set (not ``from . import robots``, which would ask this function)
        import sys
        for api in ("derive", "load_robot", "build_system"):
            globals().update(_load(api))
        return {name: sys.modules[f"{__name__}.{name}"]}
    return {}


__getattr__, __dir__ = lazy_api(__name__, _load, __all__)
