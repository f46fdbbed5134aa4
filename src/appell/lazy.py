"""A package's API imported on first use (PEP 562), so that ``import appell`` and ``appell
--version`` cost no SymPy.

Each package writes its own ``_load(name) -> {name: value}`` with plain import statements
(not ``importlib.import_module``), so that the import graph (tests/test_imports.py) sees
every edge; this module gives it the module-level ``__getattr__`` and ``__dir__``.
Standard library only.
"""
from __future__ import annotations

import sys
from typing import Callable


def lazy_api(package: str, load: Callable[[str], dict], names: list[str]):
    """``(__getattr__, __dir__)`` for ``package``: an attribute it lacks is asked of
    ``load``, and what comes back is set on the package, so the next access is plain."""
    def __getattr__(name: str):
        loaded = load(name)
        if name not in loaded:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        vars(sys.modules[package]).update(loaded)
        return loaded[name]

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(names))
    return __getattr__, __dir__
