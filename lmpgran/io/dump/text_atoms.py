"""The atom lines of text dump frames → one array per column.

Three parsers, fastest first: polars's CSV reader (:func:`_start_block_polars`, when polars is
installed), pandas's C tokenizer (:func:`_parse_block_pandas`; both give the same numbers, which a
test checks), and token by token (:func:`_parse_block_slow`) for valid blocks the fast ones reject
(ids written as '1.0', odd spacing).  A fast parser returns None on anything unusual; the text reader then has the block
diagnosed (:mod:`~lmpgran.io.dump.diagnose`) and, if it is valid, parsed slowly.

Every fast parser checks that every line holds exactly one value per column, so that a damaged
line is never read as a value: the last column is always parsed, so a line short of values leaves
it empty (null in polars, an error in pandas); polars reads one column more than the dump has,
which must be empty on every line (it reads a line with too many values without a word unless it
is the block's first, so a head line with that column goes first); pandas's path counts the spaces.  Several
frames go to a parser at once with a *sentinel* line after each frame's atoms (``id`` -1, a
value LAMMPS never writes); finding the sentinels exactly where the header's atom counts put
them shows that every frame had its number of lines.
"""

from __future__ import annotations

import contextlib
import io
import os
import typing

import numpy as np

from .columns import _is_int
from .diagnose import _int_token

_BLOCK = 1 << 16
#: Name of the empty column after a trailing space (LIGGGHTS ends every atom line with one).
_TRAILING = "\x00trailing"
#: Name of the column after the last, which must be empty on every line (polars's check of lines too long).
_EXTRA = "\x00extra"
#: The value of ``id`` on a sentinel line.
SENTINEL_ID = -1


def _dtype(name, strings):
    return np.str_ if name in strings else np.int64 if _is_int(name) else np.float64


def _parse_block(blob, names, use, n_lines, strings=frozenset(), sentinels=None):
    """Parse atom lines into arrays for the columns in ``use``.

    Parameters
    ----------
    blob : bytes or list of bytes-like
        ``n_lines`` atom lines, each ending in a newline (or pieces that joined are that).
    names : tuple of str
        The columns of each line.
    use : sequence of str
        The columns to return.
    n_lines : int
        Lines in ``blob``, sentinel lines included.
    strings : frozenset of str
        Columns that hold words (returned as str arrays).
    sentinels : ndarray of int or None
        Line indices of the sentinel lines in ``blob`` (then ``use`` holds ``id``), or None.

    Returns
    -------
    dict of str to ndarray, each shape (n_lines,), or None when the block is damaged (the caller diagnoses it).
    """
    return start_block(blob, names, use, n_lines, strings, sentinels).result()


def start_block(blob: bytes | typing.Sequence[bytes | memoryview], names: tuple[str, ...], use: tuple[str, ...],
                n_lines: int, strings: frozenset[str] = frozenset(), sentinels: np.ndarray | None = None
                ) -> _Done | _Sentinels:
    """:func:`_parse_block` begun: an object whose ``result()`` is its table (or None).

    With polars the parse runs in polars's own threads (no Python thread, so no wait for the GIL
    while the caller works on the frames parsed before); the other parsers parse at once.
    """
    if n_lines == 0:
        return _Done({n: np.empty(0, dtype=_dtype(n, strings)) for n in use})
    parsed = use if sentinels is None or "id" in use else (*use, "id")
    return _Sentinels(_fast_parser()(blob, names, parsed, n_lines, strings), sentinels)


class _Done:
    """A parse already done (``result()`` returns its table)."""

    def __init__(self, table):
        self.table = table

    def result(self):
        return self.table


class _Sentinels:
    """A parse whose result is None unless the sentinel lines (``id`` -1) are where the atom counts put them."""

    def __init__(self, parse, sentinels):
        self.parse, self.sentinels = parse, sentinels

    def result(self):
        table = self.parse.result()
        if table is None or self.sentinels is None:
            return table
        return table if np.array_equal(np.flatnonzero(table["id"] == SENTINEL_ID), self.sentinels) else None


def _joined(blob):
    """The bytes of a blob given whole or in pieces."""
    return blob if isinstance(blob, (bytes, bytearray)) else b"".join(blob)


_PARSER: dict[int, typing.Any] = {}  # process id → the parser chosen in that process


def _fast_parser():
    """The fastest parser installed: polars, else pandas (a function like :func:`_parse_block`).

    In a process forked after its parent chose one, never polars: polars's thread pool does
    not survive a fork (its threads are not in the child).
    """
    pid = os.getpid()
    parser = _PARSER.get(pid)
    if parser is None:
        forked = bool(_PARSER)
        _PARSER.clear()
        parser = _PARSER[pid] = _choose_parser(polars_ok=not forked)
    return parser


def _choose_parser(polars_ok):
    if polars_ok:
        try:
            import polars
        except ModuleNotFoundError:
            pass
        else:
            return lambda *args: _start_block_polars(polars, *args)
    import pandas

    return lambda blob, *args: _Done(_parse_block_pandas(pandas, _joined(blob), *args))


def _layout(blob, names):
    """(names as the parser reads them, trailing) for atom lines that may end in a space; None for a leading space."""
    if not blob or blob[0] <= 32:
        return None
    eol = blob.find(b"\n")
    trailing = eol > 0 and blob[eol - 1 - (blob[eol - 1] == 13)] == 32
    return ([*names, _TRAILING] if trailing else list(names)), trailing


def _start_block_polars(pl, blob, names, use, n_lines, strings=frozenset()):
    """:func:`_parse_block` with polars's CSV reader (``pl``: the polars module), started in the background.

    It is started as a query, and ``result()`` collects it.

    polars takes the number of values per line from the first line and reads a longer line after it without a
    word, so a *head* line with one value more than the columns goes first: its last column (``_EXTRA``) must
    be empty on every atom line, or a line was too long; the last column of the dump is read (as text when not
    asked for), so that a line too short leaves it empty.
    """
    pieces = [blob] if isinstance(blob, (bytes, bytearray, memoryview)) else blob
    layout = _layout(_first_line(next((p for p in pieces if len(p)), b"")), names)
    if layout is None:
        return _Done(None)
    read_names, trailing = layout
    columns = [*read_names, _EXTRA]
    head = b" ".join([b"0"] * len(columns)) + b"\n"
    wanted = list(dict.fromkeys([*use, names[-1], *([_TRAILING] if trailing else []), _EXTRA]))
    kinds = {n: (pl.String if n in strings or n not in use or n in (_TRAILING, _EXTRA) else
                 pl.Int64 if _is_int(n) else pl.Float64) for n in columns}
    try:
        query = pl.scan_csv(b"".join([head, *pieces]), has_header=False, separator=" ", quote_char=None,
                            new_columns=columns, schema_overrides=kinds, infer_schema=False,
                            raise_if_empty=False).select(wanted).collect(background=True)
    except (pl.exceptions.PolarsError, ValueError, OverflowError, pl.exceptions.PanicException):
        return _Done(None)
    return _PolarsParse(pl, query, use, n_lines, strings, trailing)


def _first_line(piece):
    """The first line of a bytes-like ``piece`` (with its newline) as bytes, without copying the rest."""
    size = 256
    while True:
        head = bytes(piece[:size])
        eol = head.find(b"\n")
        if eol >= 0 or size >= len(piece):
            return head[:eol + 1] if eol >= 0 else head
        size *= 4


class _PolarsParse:
    """A polars query under way (:func:`_start_block_polars`); ``result()`` waits for it and checks it.

    Its result must be fetched before it is dropped: polars 2.2 aborts the whole process (a panic in
    its thread pool) when a query in the background finishes after its handle is gone, cancelled or
    not.  So a parse dropped unfetched (the reader went back, the caller stopped reading) waits for
    its query when it is collected.
    """

    def __init__(self, pl, query, use, n_lines, strings, trailing):
        self.pl, self.query, self.use, self.n_lines, self.strings, self.trailing = pl, query, use, n_lines, strings, \
            trailing
        self.fetched = False

    def __del__(self):
        if not self.fetched:
            with contextlib.suppress(Exception):
                self.query.fetch_blocking()

    def result(self):
        pl, n_lines = self.pl, self.n_lines
        try:
            table = self.query.fetch_blocking()
        except (pl.exceptions.PolarsError, ValueError, OverflowError, pl.exceptions.PanicException):
            return None  # a value that is not a number: the caller diagnoses
        finally:
            self.fetched = True
        if table.height != n_lines + 1:
            return None
        nulls = dict(zip(table.columns, table.null_count().row(0)))  # an empty or missing value is null
        blank = (_TRAILING, _EXTRA) if self.trailing else (_EXTRA,)  # empty on every atom line (the head has them)
        if any(nulls[n] for n in table.columns if n not in blank) or any(nulls[n] != n_lines for n in blank):
            return None
        table = table.slice(1)
        return {n: table.get_column(n).to_numpy().astype(np.str_) if n in self.strings else
                table.get_column(n).to_numpy() for n in self.use}


def _parse_block_pandas(pd, blob, names, use, n_lines, strings=frozenset()):
    """:func:`_parse_block` with pandas's C tokenizer (``pd``: the pandas module)."""
    # The spaces add up to n_lines × (columns − 1 + trailing) and the last column is always
    # parsed (a short line leaves it empty, which is an error without NA filtering), so with
    # no line short, no line can be long either.
    layout = _layout(blob, names)
    if layout is None:
        return None
    read_names, trailing = layout
    if _count_byte(blob, np.frombuffer(blob, dtype=np.uint8), 32) != n_lines * (len(names) - 1 + trailing):
        return None
    usecols = list(dict.fromkeys([*use, names[-1]]))
    dtypes = {n: (object if n in strings else np.int64 if _is_int(n) else np.float64) for n in usecols}
    try:
        table = pd.read_csv(io.BytesIO(blob), sep=" ", header=None, names=read_names, usecols=usecols, dtype=dtypes,
                            engine="c", na_filter=False)
    except (ValueError, pd.errors.ParserError, OverflowError):
        return None  # a value that is not a number (or is 'nan'): the slow path decides
    if len(table) != n_lines or any((table[n] == "").any() for n in usecols if n in strings):
        return None
    return {n: table[n].to_numpy().astype(np.str_) if n in strings else table[n].to_numpy() for n in use}


def _parse_block_slow(blob, names, use, strings=frozenset()):
    """Token by token (for blocks the fast paths reject but that are valid, e.g. '1.0' ids).

    Integer columns are converted from their tokens, exactly (not through float64).
    """
    rows = [line.split() for line in blob.split(b"\n") if line.strip()]
    out = {}
    for n in use:
        i = names.index(n)
        if n in strings:
            out[n] = np.array([r[i].decode("utf-8", "replace") for r in rows], dtype=np.str_)
        elif _is_int(n):
            out[n] = np.array([_int_token(r[i]) for r in rows], dtype=np.int64)
        else:
            out[n] = np.array([r[i] for r in rows], dtype=np.float64)
    return out


def _count_byte(buf, codes, byte, start=0, end=None):
    """Occurrences of ``byte`` in ``buf[start:end]``; ``codes`` is the same buffer as a uint8 array (or None).

    Large ranges are counted by numpy in cache-sized blocks (about 3× ``bytes.count``), small
    ones by ``bytes.count`` (no per-call numpy overhead).
    """
    end = len(buf) if end is None else end
    if end - start <= _BLOCK:
        return buf.count(bytes((byte,)), start, end)
    codes = np.frombuffer(buf, dtype=np.uint8) if codes is None else codes
    total = 0
    for lo in range(start, end, _BLOCK):
        total += int(np.count_nonzero(codes[lo:min(lo + _BLOCK, end)] == byte))
    return total
