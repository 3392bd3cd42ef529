"""User text made safe to show (private): names, descriptions and messages are data.

A scenario's names reach the terminal, figures and reports.  Printed raw, an
escape sequence would clear a screen, a newline would forge a line ("feasible,
verified"), a bidirectional override would reorder what follows.  Everything
spmkit prints goes through :func:`printable`.
"""

from __future__ import annotations

import unicodedata

__all__ = ["printable"]

_NAMED = {"\n": "\\n", "\r": "\\r", "\t": "\\t"}


def printable(text: object) -> str:
    """``text`` with every control or format character (C0, C1, DEL, bidi overrides,
    line and paragraph separators) shown as an escape: ``\\x1b``, ``\\n``, ``\\u202e``."""
    s = str(text)
    if s.isprintable():
        return s
    out = []
    for ch in s:
        if ch.isprintable() or ch == " ":
            out.append(ch)
        elif ch in _NAMED:
            out.append(_NAMED[ch])
        elif ord(ch) < 0x100:
            out.append(f"\\x{ord(ch):02x}")
        elif unicodedata.category(ch) in ("Cc", "Cf", "Zl", "Zp", "Cs", "Co", "Cn"):
            out.append(f"\\u{ord(ch):04x}" if ord(ch) <= 0xFFFF else f"\\U{ord(ch):08x}")
        else:
            out.append(ch)
    return "".join(out)
