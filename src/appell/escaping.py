"""Text from a model (a robot's name, a parameter's description) made safe for each output.

A robot file's names and free text are checked when the file is read
(:mod:`appell.robots.spec`), but a :class:`~appell.symbolic.system.MechanicalSystem`
built in Python skips that check, and defence in depth says the writers of generated
code and documents must not trust it either.  Every piece of model text that reaches
generated C, generated Python, LaTeX or a terminal goes through one of these functions:

* :func:`comment_text`: for a C ``/* ... */`` comment and a Python ``\"\"\"...\"\"\"``
  docstring.  Only a small set of characters survives; ``*``, ``/``, ``\\``, ``?``
  (C trigraphs: ``??/`` is a backslash), quotes ``"``, newlines and every other
  character become ``_``, so the text cannot close the comment or the docstring,
  continue a line or start a directive.
* :func:`latex_text`: LaTeX text mode; the ten special characters are escaped and
  control characters become spaces, so the text cannot run a command
  (``\\input``, ``\\write18``) or end the paragraph.
* :func:`plain_text`: a terminal; control and format characters (ESC, NUL, bidi
  overrides, ...) are shown as ``\\x1b``-style escapes instead of being sent.

For a Python string literal use ``repr()``, which always produces a valid literal.
"""
from __future__ import annotations

import re
import unicodedata

__all__ = ["comment_text", "latex_text", "plain_text"]

_COMMENT_UNSAFE = re.compile(r"[^A-Za-z0-9_ .,:;='()\[\]{}+-]")
_LATEX = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#",
          "_": r"\_", "{": r"\{", "}": r"\}", "^": r"\^{}", "~": r"\~{}"}


def comment_text(text: str) -> str:
    """``text`` with every character outside ``A-Z a-z 0-9 _ space . , : ; = ' ( ) [ ] { } + -``
    replaced by ``_``: safe inside a C block comment and a Python docstring."""
    return _COMMENT_UNSAFE.sub("_", str(text))


def latex_text(text: str) -> str:
    """``text`` for LaTeX text mode: specials escaped, control characters as spaces."""
    out = []
    for c in str(text):
        if unicodedata.category(c).startswith("C"):
            out.append(" ")
        else:
            out.append(_LATEX.get(c, c))
    return "".join(out)


def plain_text(text: str) -> str:
    """``text`` for a terminal: control and format characters as visible escapes."""
    return "".join(_visible(c) if unicodedata.category(c).startswith("C") else c
                   for c in str(text))


def _visible(c: str) -> str:
    code = ord(c)
    return f"\\x{code:02x}" if code < 0x100 else (f"\\u{code:04x}" if code < 0x10000
                                                 else f"\\U{code:08x}")
