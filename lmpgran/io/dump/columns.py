"""Column names and values: which columns hold integers, which to read, frozen arrays.

Shared by the text and the binary reader.
"""

from __future__ import annotations

import numpy as np

#: Columns that hold integers (``type#2``, a repeated ``type``, too); they come back as int64.
INTEGER_COLUMNS = frozenset({"id", "type", "mol", "ix", "iy", "iz", "proc", "procp1"})
#: The axes, in order; a coordinate column is named by one of them and a suffix (``x``, ``xs``, ``xu``, ``xsu``).
AXES = ("x", "y", "z")

_INT64_MIN, _INT64_MAX = np.iinfo(np.int64).min, np.iinfo(np.int64).max


def _unique_names(names):
    """Column names with repeats made unique: LIGGGHTS's tutorials dump ``id type type …``,
    and the second ``type`` becomes ``type#2``."""
    seen = {}
    out = []
    for n in names:
        seen[n] = seen.get(n, 0) + 1
        out.append(n if seen[n] == 1 else f"{n}#{seen[n]}")
    return tuple(out)


def _is_int(name):
    """Whether a column holds integers (``id``, ``type``, image flags …; ``type#2`` too)."""
    return name.split("#")[0] in INTEGER_COLUMNS


def _expand_wanted(wanted, names):
    """Column names to read from those asked for (axes bring all their coordinate forms)."""
    if wanted is None:
        return list(names)
    extra = {a + k for a in AXES if a in wanted for k in ("", "s", "u", "su")} | {f"i{a}" for a in AXES if a in wanted}
    return [n for n in names if n in wanted or n in extra]


def _read_only(array):
    """``array``, marked read-only (a frame's arrays are frozen values)."""
    array.setflags(write=False)  # (half the time of ``array.flags.writeable = False``)
    return array


def _as_int64(values):
    """Doubles as int64, and which of them are integers that int64 holds (binary dumps store ids as doubles).

    Returns
    -------
    ints : ndarray of int64, the shape of ``values``
    whole : ndarray of bool, the shape of ``values``
        False where the value is not an integer, is not finite or is beyond int64 (its cast
        does not convert back to it).
    """
    with np.errstate(invalid="ignore"):
        ints = values.astype(np.int64)
    whole = ints == values
    whole &= ints != _INT64_MIN  # a NaN or a value beyond int64 casts to INT64_MIN (x86) or saturates (ARM)
    whole &= ints != _INT64_MAX
    return ints, whole
