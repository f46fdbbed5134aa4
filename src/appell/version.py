"""The package's version, in a module of its own that imports nothing: what needs it (the
``appell --version`` line, a cache key) imports it from here rather than from the
``appell`` package, whose lazy API would otherwise put those modules on an import circle."""

__version__ = "0.1.0"
