"""The generated code as callables: the C library built and loaded with cffi (ABI mode,
cached by :mod:`appell.numeric.cache`) or the generated Python executed; both offer the
same calls, so that :class:`~appell.numeric.compiled.CompiledModel` drives either alike.
"""
from __future__ import annotations

import hashlib
import linecache
from pathlib import Path

import numpy as np

from ..progress import stage
from . import c_emitter, codegen
from .cache import NoCompiler, load_library

_ffi_instance = None


def _ffi():
    global _ffi_instance
    if _ffi_instance is None:
        try:
            import cffi
        except ImportError as e:  # pragma: no cover - cffi is a dependency
            raise NoCompiler(f"cffi is not installed ({e})") from None
        ffi = cffi.FFI()
        ffi.cdef(c_emitter.c_declarations())
        _ffi_instance = ffi
    return _ffi_instance


def load_c(model, cache_dir) -> CFunctions:
    """The model's generated C, compiled (or found in the cache) and loaded."""
    from ..symbolic.model_cache import generated_source    # a cached model's, kept with it
    lay = codegen.layout(model)
    with stage(f"generating C for {lay.name}") as shown:
        source = generated_source(model, "c", c_emitter.c_source, cache_dir, shown)
    lib, path = load_library(_ffi(), source, lay.name, cache_dir)
    dims = _ffi().new("int[4]")
    lib.appell_dims(dims)
    if tuple(dims) != (lay.n, lay.m, lay.k, lay.n_parameters):
        raise NoCompiler(f"the compiled library {path} does not match the model")
    return CFunctions(_ffi(), lib, path, source)


def load_python(model) -> PyFunctions:
    """The model's generated Python, executed into its functions."""
    with stage(f"generating Python for {codegen.layout(model).name}"):
        source = codegen.numpy_source(model)
    digest = hashlib.sha256(source.encode()).hexdigest()[:12]
    filename = f"<appell-generated {codegen.comment_text(codegen.layout(model).name)} {digest}>"
    linecache.cache[filename] = (len(source), None, source.splitlines(True), filename)
    namespace: dict = {}
    exec(compile(source, filename, "exec"), namespace)
    return PyFunctions(namespace, source)


class CFunctions:
    """The loaded C library. Arguments are cffi pointers into float64 arrays."""
    backend = "c"

    def __init__(self, ffi, lib, path: Path, source: str):
        self.ffi, self.lib, self.library_path, self.source = ffi, lib, path, source
        ctype = ffi.typeof("double[]")
        from_buffer = ffi.from_buffer
        self.arg = self.handle = lambda a: from_buffer(ctype, a)

        def prepare(cache, slot, x, size, what):
            """A pointer to x's data; the last array of each slot is remembered in
            ``cache`` (a Data's), so passing the same array again costs nothing."""
            if cache is not None and cache[slot] is x:
                return cache[slot + 1]
            a = float_vector(x, size, what)
            ptr = from_buffer(ctype, a)
            if cache is not None and a is x:
                cache[slot], cache[slot + 1] = x, ptr
            return ptr
        self.prepare = prepare
        self.qdot, self.mass, self.bias = lib.appell_qdot, lib.appell_mass, lib.appell_bias
        self.friction = lib.appell_friction
        self.inputs, self.input_map = lib.appell_inputs, lib.appell_input_map
        self.forward, self.forward_batch = lib.appell_forward, lib.appell_forward_batch
        self.inverse, self.inverse_inputs = lib.appell_inverse, lib.appell_inverse_inputs
        self.qddot, self.rk4_batch = lib.appell_qddot, lib.appell_rk4_batch
        self.rk4_modes_batch = lib.appell_rk4_modes_batch
        self.forward_modes = lib.appell_forward_modes
        self.threads = lib.appell_threads

    def batch_arg(self, a):
        return self.arg(a)


class PyFunctions:
    """The generated Python. Inputs as lists, outputs as flat NumPy views."""
    backend = "numpy"
    library_path = None

    def __init__(self, ns: dict, source: str):
        self.source = source
        self.qdot, self.mass, self.bias = ns["appell_qdot"], ns["appell_mass"], ns["appell_bias"]
        self.friction = ns["appell_friction"]
        self.inputs, self.input_map = ns["appell_inputs"], ns["appell_input_map"]
        self.forward, self.forward_batch = ns["appell_forward"], ns["appell_forward_batch"]
        self.inverse, self.inverse_inputs = ns["appell_inverse"], ns["appell_inverse_inputs"]
        self.qddot, self.rk4_batch = ns["appell_qddot"], ns["appell_rk4_batch"]
        self.threads = lambda n: 1

    @staticmethod
    def arg(a):
        return a.tolist()

    @staticmethod
    def prepare(cache, slot, x, size, what):
        return float_vector(x, size, what).tolist()

    @staticmethod
    def batch_arg(a):
        return a.reshape(-1).tolist()

    @staticmethod
    def handle(a):
        return a.reshape(-1)


def float_vector(x, size: int, what: str) -> np.ndarray:
    """``x`` as a C-contiguous float64 vector of ``size``, else ValueError naming it."""
    a = np.asarray(x, dtype=np.float64)
    if a.shape != (size,):
        raise ValueError(f"{what}: expected shape ({size},), got {a.shape}")
    if not a.flags.c_contiguous:
        a = np.ascontiguousarray(a)
    return a
