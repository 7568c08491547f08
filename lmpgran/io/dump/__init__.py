"""Streaming reader of LAMMPS and LIGGGHTS dumps → :class:`Frame`.

``read(paths)`` yields one :class:`Frame` per snapshot, in file order, from

* text dumps written by ``dump atom`` and ``dump custom`` (LAMMPS, LIGGGHTS): any
  columns in any order; the optional ``ITEM: UNITS`` and ``ITEM: TIME`` items;
  orthogonal, triclinic (``xy xz yz``) and general-triclinic (``abc origin``) boxes with
  or without boundary flags; bounds printed as ``%g`` or ``%1.16e``; trailing spaces;
  atom counts that change between frames;
* LAMMPS binary dumps (``dump … custom … file.bin``), old and new (``DUMPCUSTOM`` /
  ``DUMPATOM`` magic) headers;
* plain files or ``.gz``, ``.bz2``, ``.xz`` and (with the ``zstandard`` package) ``.zst``
  files, recognised by their first bytes; a glob pattern; several paths or patterns,
  read one after another, numbered series (``dump.*.txt``) in the order of their numbers.

Columns come back as ``float64`` or, for integer quantities (``id``, ``type``, ``mol``,
image flags …), ``int64`` arrays of shape ``(n_atoms,)``.  Positions are not shifted:
:meth:`Frame.positions` converts whichever of ``x``/``xs``/``xu``/``xsu`` (and image
flags) a dump has into lab coordinates.

Memory is bounded by a chunk of the file (``chunk_bytes``, default 8 MiB) or by one
frame if that is larger, never by the file.

A damaged file raises :class:`DumpFormatError`, naming the file, the line (text) or byte
offset (binary) and how many frames were complete before it.  With ``strict=False`` the
reader warns (:class:`DumpFormatWarning`) and goes on with the next complete frame, or
stops at a truncated end; it never drops a frame without a warning.

The text fast path uses pandas's C tokenizer when pandas is importable and numpy's
``loadtxt`` otherwise; both give the same numbers (they are tested against each other).
Apart from that optional accelerator this package needs nothing but numpy.

The package, one thing per module:

* :mod:`.frame` — :class:`Frame`, :class:`Box`, lab positions from whichever coordinates a dump has;
* :mod:`.columns` — column names and values (integer columns, which columns to read);
* :mod:`.files` — :func:`expand_paths`, :func:`open_stream` (decompression), text or binary;
* :mod:`.text` — the text reader; :mod:`.text_header` its frame headers, :mod:`.text_atoms`
  its atom-line parsers (pandas, numpy, token by token);
* :mod:`.diagnose` — what is wrong with a damaged block (the messages of the errors);
* :mod:`.binary` — the binary reader; :mod:`.binary_layout` the layout of its frame records.
"""

from __future__ import annotations

import os
import typing
from types import MappingProxyType

import numpy as np

from lmpgran.errors import DumpFormatError, DumpFormatWarning

from .binary import _binary_frames
from .columns import AXES, _read_only
from .columns import INTEGER_COLUMNS as INTEGER_COLUMNS
from .files import _is_binary, _peek, expand_paths, open_stream
from .frame import Box, Frame, _plain_columns
from .text import _text_frames
from .text_atoms import _parse_block_numpy as _parse_block_numpy  # (tests compare the two fast parsers)
from .text_atoms import _parse_block_pandas as _parse_block_pandas

#: Bytes read at a time (8 MiB).
CHUNK_BYTES = 8 << 20


def read(paths: str | os.PathLike | typing.Iterable[str | os.PathLike], *, columns: typing.Iterable[str] | None = None,
         sort: bool = False, strict: bool = True, names: typing.Sequence[str] | None = None,
         chunk_bytes: int = CHUNK_BYTES) -> typing.Iterator[Frame]:
    """Yield the frames of one or more dumps.

    Parameters
    ----------
    paths : str, Path, or iterable of them
        Files or glob patterns (see :func:`expand_paths`), read in order.
    columns : iterable of str or None
        Columns to read (None: all).  Asking for an axis (``"x"``) brings every coordinate
        column of that axis the dump has (``x``, ``xs``, ``xu``, ``xsu``, ``ix``).  Reading
        fewer columns is faster.
    sort : bool
        Sort the atoms of each frame by ``id``.
    strict : bool
        True: raise :class:`DumpFormatError` at the first damaged frame.  False: warn and
        yield every complete frame.
    names : sequence of str or None
        Column names for an old-style binary dump, which does not store them (default
        ``id type xs ys zs``, the ``dump atom`` layout, when it has 5 columns).
    chunk_bytes : int
        Bytes read at a time; memory use is a small multiple of this or of one frame.

    Yields
    ------
    Frame
    """
    if chunk_bytes < 1024:
        raise ValueError(f"chunk_bytes = {chunk_bytes}: must be at least 1024")
    wanted = None if columns is None else frozenset(columns)
    for path in expand_paths(paths):
        with open_stream(path) as stream:
            head = _peek(stream, 64)
            if _is_binary(head.data):
                frames = _binary_frames(head, path, wanted, strict, names, chunk_bytes)
            else:
                frames = _text_frames(head, path, wanted, strict, chunk_bytes)
            if not sort:
                yield from frames  # (delegated in C: no Python step per frame)
                continue
            for frame in frames:
                yield _sorted(frame) if "id" in frame.columns else frame


def read_frames(paths: str | os.PathLike | typing.Iterable[str | os.PathLike], **options) -> list[Frame]:
    """All frames of ``paths`` as a list (convenience for small dumps; see :func:`read`)."""
    return list(read(paths, **options))


def _sorted(frame):
    """``frame`` with its atoms in the order of their ids (the frame itself when they are in order)."""
    ids = frame.columns["id"]
    if ids.size < 2 or np.all(ids[1:] > ids[:-1]):
        return frame
    order = np.argsort(ids, kind="stable")
    lab = None if frame.lab is None else _read_only(frame.lab[order])
    plain = _plain_columns(frame.names, False) if lab is not None else ()
    cols = MappingProxyType({k: lab[:, plain.index(k)] if k in plain else _read_only(v[order])
                             for k, v in frame.columns.items()})
    return Frame(frame.step, frame.time, frame.box, cols, frame.units, frame.source, frame.index, frame.n_atoms, lab)


__all__ = ["AXES", "Box", "DumpFormatError", "DumpFormatWarning", "Frame", "expand_paths", "open_stream", "read",
           "read_frames"]

