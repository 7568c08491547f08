"""The atom lines of text dump frames → one array per column.

Three parsers, fastest first: pandas's C tokenizer (:func:`_parse_block_pandas`), numpy's
``loadtxt`` when pandas is missing (:func:`_parse_block_numpy`; both give the same numbers,
which a test checks), and token by token (:func:`_parse_block_slow`) for valid blocks the
fast ones reject ('nan' values, ids written as '1.0', odd spacing).  A fast parser returns
None on anything unusual; the text reader then has the block diagnosed
(:mod:`~lmpgran.io.dump.diagnose`) and, if it is valid, parsed slowly.
"""

from __future__ import annotations

import io

import numpy as np

from .columns import _as_int64, _is_int
from .diagnose import _int_token

_BLOCK = 1 << 16


def _column_dtypes(names):
    return [np.int64 if _is_int(n) else np.float64 for n in names]


def _parse_block(blob, names, use, n_lines):
    """Parse atom lines into arrays for the columns in ``use``.

    Parameters
    ----------
    blob : bytes
        ``n_lines`` atom lines, each ending in a newline.
    names : tuple of str
        The columns of each line.
    use : list of str
        The columns to return.
    n_lines : int

    Returns
    -------
    dict of str to ndarray, each shape (n_lines,), or None when the block is damaged (the caller diagnoses it).
    """
    if n_lines == 0:
        return {n: np.empty(0, dtype=d) for n, d in zip(use, _column_dtypes(use))}
    try:
        import pandas as pd
    except ModuleNotFoundError:  # pragma: no cover - pandas is a dependency; the numpy path is tested directly
        return _parse_block_numpy(blob, names, use)
    return _parse_block_pandas(pd, blob, names, use, n_lines)


def _parse_block_pandas(pd, blob, names, use, n_lines):
    """:func:`_parse_block` with pandas's C tokenizer (``pd``: the pandas module)."""
    # pandas's C tokenizer on the single spaces LAMMPS and LIGGGHTS write, with or without a
    # trailing space.  Every line is checked to hold exactly one value per column: the last
    # column is always parsed (a short line leaves it empty, which is an error without NA
    # filtering), and the spaces add up to n_lines × (columns − 1 + trailing), so with no
    # line short, no line can be long either.
    eol = blob.find(b"\n")
    trailing = eol > 0 and blob[eol - 1] == 32
    if _count_byte(blob, np.frombuffer(blob, dtype=np.uint8), 32) != n_lines * (len(names) - 1 + trailing) or blob[0] <= 32:
        return None
    read_names = [*names, "\x00trailing"] if trailing else list(names)
    usecols = list(dict.fromkeys([*use, names[-1]]))
    dtypes = {n: (np.int64 if _is_int(n) else np.float64) for n in usecols}
    try:
        table = pd.read_csv(io.BytesIO(blob), sep=" ", header=None, names=read_names, usecols=usecols, dtype=dtypes,
                            engine="c", na_filter=False)
    except (ValueError, pd.errors.ParserError, OverflowError):
        return None  # a value that is not a number (or is 'nan'): the slow path decides
    if len(table) != n_lines:
        return None
    return {n: table[n].to_numpy() for n in use}


def _parse_block_numpy(blob, names, use):
    """The same as the pandas path with numpy only (slower)."""
    idx = [names.index(n) for n in use]
    try:
        table = np.loadtxt(io.BytesIO(blob), dtype=np.float64, ndmin=2, comments=None)
    except ValueError:
        return None
    if table.shape[1] != len(names):
        return None
    out = {}
    for n, i in zip(use, idx):
        values = table[:, i]
        if _is_int(n):
            values, whole = _as_int64(values)
            if not whole.all():
                return None
        out[n] = np.ascontiguousarray(values)
    return out


def _parse_block_slow(blob, names, use):
    """Token by token (for blocks the fast paths reject but that are valid, e.g. 'nan' values or '1.0' ids).

    Integer columns are converted from their tokens, exactly (not through float64).
    """
    rows = [line.split() for line in blob.split(b"\n") if line.strip()]
    out = {}
    for n in use:
        i = names.index(n)
        if _is_int(n):
            out[n] = np.array([_int_token(r[i]) for r in rows], dtype=np.int64)
        else:
            out[n] = np.array([r[i] for r in rows], dtype=np.float64)
    return out


def _count_byte(buf, codes, byte, start=0, end=None):
    """Occurrences of ``byte`` in ``buf[start:end]``; ``codes`` is the same buffer as a uint8 array.

    Large ranges are counted by numpy in cache-sized blocks (about 3× ``bytes.count``), small
    ones by ``bytes.count`` (no per-call numpy overhead).
    """
    end = len(buf) if end is None else end
    if end - start <= _BLOCK:
        return buf.count(bytes((byte,)), start, end)
    total = 0
    for lo in range(start, end, _BLOCK):
        total += int(np.count_nonzero(codes[lo:min(lo + _BLOCK, end)] == byte))
    return total
