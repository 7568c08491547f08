"""Column names and values: which columns hold integers or words, which to read, frozen arrays.

Shared by the text and the binary reader.
"""

from __future__ import annotations

import functools

import numpy as np

#: Columns that hold integers (``type#2``, a repeated ``type``, too); they come back as int64.
INTEGER_COLUMNS = frozenset({"id", "type", "mol", "ix", "iy", "iz", "proc", "procp1"})
#: The axes, in order; a coordinate column is named by one of them and a suffix (``x``, ``xs``, ``xu``, ``xsu``).
AXES = ("x", "y", "z")
#: Columns that hold words (LAMMPS's ``element`` and ``typelabel``); they come back as str arrays.
STRING_COLUMNS = frozenset({"element", "typelabel"})
#: Columns LAMMPS always writes as numbers (a word there is damage, not a string column).
_NUMERIC_COLUMNS = INTEGER_COLUMNS | {a + k for a in AXES for k in ("", "s", "u", "su")} | {
    "mass", "q", "radius", "diameter", "heatflow", "temperature", "mu",
    *(p + a for p in ("v", "f", "omega", "angmom", "tq", "mu") for a in AXES)}
#: Prefixes of computed and custom per-atom columns (compute, fix, variable, custom property): numbers.
_NUMERIC_PREFIXES = ("c_", "f_", "v_", "d_", "i_", "d2_", "i2_")

_INT64_MIN, _INT64_MAX = np.iinfo(np.int64).min, np.iinfo(np.int64).max


def _unique_names(names):
    """Column names with repeats made unique.

    LIGGGHTS's tutorials dump ``id type type …``, and the second ``type`` becomes ``type#2``.
    """
    seen: dict[str, int] = {}
    out = []
    for n in names:
        seen[n] = seen.get(n, 0) + 1
        out.append(n if seen[n] == 1 else f"{n}#{seen[n]}")
    return tuple(out)


def _is_int(name):
    """Whether a column holds integers (``id``, ``type``, image flags …; ``type#2`` too)."""
    return name.split("#")[0] in INTEGER_COLUMNS


def _is_word(token):
    """Whether a token (bytes) is a word rather than a number: it starts with a letter and is not nan/inf."""
    if not token[:1].isalpha():
        return False
    try:
        float(token)
    except ValueError:
        return True
    return False


def _string_columns(names, tokens):
    """The columns that hold words, from the column names and the tokens (bytes) of a first atom line.

    ``element`` and ``typelabel`` always; any other column that LAMMPS does not write as a
    number (not ``id``, a coordinate, ``vx``, ``c_…`` …) when its first value is a word.
    """
    out = set()
    for name, token in zip(names, tokens):
        base = name.split("#")[0]
        if base in STRING_COLUMNS or (base not in _NUMERIC_COLUMNS and not base.startswith(_NUMERIC_PREFIXES)
                                      and _is_word(token)):
            out.add(name)
    return frozenset(out)


#: ``columns`` that reads no column at all (internal: a pass for the steps alone).
NO_COLUMNS = frozenset({"\x00none"})


@functools.lru_cache(maxsize=256)
def _expand_wanted(wanted, names):
    """Column names to read from those asked for, as a tuple in dump order.

    Axes bring all their coordinate forms and image flags; ``id`` and the columns that
    :meth:`Frame.positions` needs (per axis the first of x, xs, xu, xsu) are always read.
    """
    if wanted is None:
        return tuple(names)
    if wanted == NO_COLUMNS:
        return ()
    extra = {a + k for a in AXES if a in wanted for k in ("", "s", "u", "su")} | {f"i{a}" for a in AXES if a in wanted}
    extra.add("id")
    for a in AXES:
        extra.update([next((a + k for k in ("", "s", "u", "su") if a + k in names), "")])
    return tuple(n for n in names if n in wanted or n in extra)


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
