"""From a derived model to fast numbers: generated C (or Python) for M, h, Q, q-dot.

    >>> import appell
    >>> from appell.numeric import compile_model
    >>> robot = compile_model(appell.derive("amigobot"))     # C if a compiler is found
    >>> data = robot.create_data()                            # scratch buffers
    >>> qdot, udot = robot.forward_dynamics(q, u, tau, data)

A :class:`CompiledModel` is constant (names, parameter values, functions);
a :class:`Data` holds the buffers results are written into, Pinocchio-style.
"""
from .c_emitter import c_source
from .codegen import Layout, numpy_source
from .compiled import CacheWarning, CompiledModel, CompilerWarning, Data, compile_model

__all__ = ["CacheWarning", "CompiledModel", "CompilerWarning", "Data", "Layout", "c_source",
           "compile_model", "numpy_source"]
