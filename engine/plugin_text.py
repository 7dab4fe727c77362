"""Text a plugin supplies, made safe to show: names, labels, versions and exception messages.

Everything a plugin supplies can reach the terminal (``bezsurf plugins``, reports, the app,
error lines): :func:`printable` escapes control and bidirectional-override characters, names
must match :data:`NAME_PATTERN`, and :func:`describe_exception` says what a plugin raised and
where, in one line, without a traceback.
"""

from __future__ import annotations

import os
import re
import sysconfig
import traceback
import unicodedata
from typing import Any

import pluggy

#: Plugin names and registered objects' names: a letter, then letters, digits, ``_``, ``.`` or
#: ``-``; at most 64 characters. Safe on a terminal, usable on the command line (``--functions a,b``).
NAME_PATTERN = re.compile(r"[A-Za-z][A-Za-z0-9_.-]{0,63}")


def name_problem(name: Any) -> str | None:
    """Why ``name`` is not a valid plugin or object name, or ``None`` if it is.

    >>> name_problem("two words")
    "name 'two words' is not valid: use a letter, then letters, digits, '_', '.' or '-' (at most 64)"
    """
    if isinstance(name, str) and NAME_PATTERN.fullmatch(name):
        return None
    return f"name {printable(repr(name)[:80])} is not valid: use a letter, then letters, digits, '_', '.' or '-' (at most 64)"


def printable(text: str) -> str:
    r"""``text`` with control, format (bidi override) and line-separator characters escaped.

    >>> printable("\x1b]0;TITLE\x07 Bézier")
    '\\x1b]0;TITLE\\x07 Bézier'
    """
    if text.isprintable():
        return text
    return "".join((f"\\x{ord(ch):02x}" if ord(ch) < 0x100 else f"\\u{ord(ch):04x}")
                   if unicodedata.category(ch) in ("Cc", "Cf", "Zl", "Zp") else ch for ch in text)


_NOT_PLUGIN_CODE = (os.path.dirname(__file__) + os.sep, os.path.dirname(pluggy.__file__) + os.sep)
_STDLIB = sysconfig.get_paths()["stdlib"] + os.sep
_SITE = tuple(sysconfig.get_paths()[key] + os.sep for key in ("purelib", "platlib"))


def describe_exception(exc: BaseException) -> str:
    """``"ZeroDivisionError: division by zero (at plugin.py:12)"``: type, message, and the
    innermost frame of plugin code (not the engine, pluggy or the stdlib), so its author knows
    where to look without a traceback."""
    text = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
    frames = [f for f in traceback.extract_tb(exc.__traceback__) if not f.filename.startswith("<")
              and not os.path.abspath(f.filename).startswith(_NOT_PLUGIN_CODE)
              and (f.filename.startswith(_SITE) or not f.filename.startswith(_STDLIB))]
    if frames and not isinstance(exc, SyntaxError):  # a SyntaxError's message has file and line
        text += f" (at {os.path.basename(frames[-1].filename)}:{frames[-1].lineno})"
    return printable(text)
