"""What is wrong with a damaged part of a dump.

The exception the parsers raise, and the line-by-line diagnosis of an atom block the fast parsers reject.

The readers turn a diagnosis into :class:`~lmpgran.errors.DumpFormatError` (naming the
file, the line or byte offset, and the frames complete before it) or, with
``strict=False``, into a :class:`~lmpgran.errors.DumpFormatWarning`.
"""

from __future__ import annotations

import math

from .columns import _is_int


class _Bad(Exception):
    """A damaged header or block.

    Its message, and its line offset within the buffer (text) or its byte offset in the frame (binary).
    """

    def __init__(self, reason, pos):
        super().__init__(reason)
        self.reason, self.pos = reason, pos


def _int_token(tok):
    """The integer a token of an integer column holds ('12', '12.0', '1.2e1'), or None if int64 cannot hold one."""
    try:
        value = int(tok)
    except ValueError:
        try:
            number = float(tok)
        except ValueError:
            return None
        if not (math.isfinite(number) and number == int(number)):
            return None
        value = int(number)
    return value if -(1 << 63) <= value < (1 << 63) else None


def _diagnose_block(blob, names, first_line, strings=frozenset()):
    """Find the first bad atom line of a block.

    Parameters
    ----------
    blob : bytes
        The atom lines.
    names : tuple of str
        The columns the header names.
    first_line : int
        File line number of the first atom line.
    strings : frozenset of str
        Columns that hold words (any token is fine there).

    Returns
    -------
    (str, int) or None
        What is wrong and the file line, or None if every line is fine.
    """
    lines = blob.split(b"\n")
    for k, text in enumerate(lines):
        if k == len(lines) - 1 and not text.strip():
            break  # after the last newline
        tokens = text.split()
        if len(tokens) != len(names):
            return f"atom line has {len(tokens)} values, the header names {len(names)} columns", first_line + k
        for name, tok in zip(names, tokens):
            if name in strings:
                continue
            try:
                float(tok)
            except ValueError:
                return f"column {name}: {tok[:30].decode('ascii', 'replace')!r} is not a number", first_line + k
            if _is_int(name) and _int_token(tok) is None:
                return (f"column {name}: {tok[:30].decode('ascii', 'replace')!r} is not an integer that int64 holds",
                        first_line + k)
    return None
