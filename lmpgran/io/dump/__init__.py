"""Streaming reader of LAMMPS and LIGGGHTS dumps → :class:`Frame`.

``read(paths)`` yields one :class:`Frame` per snapshot, in step order, from

* text dumps written by ``dump atom`` and ``dump custom`` (LAMMPS, LIGGGHTS): any
  columns in any order; the optional ``ITEM: UNITS`` and ``ITEM: TIME`` items;
  orthogonal, triclinic (``xy xz yz``) and general-triclinic (``abc origin``) boxes with
  or without boundary flags; bounds printed as ``%g`` or ``%1.16e``; trailing spaces;
  atom counts that change between frames;
* LAMMPS binary dumps (``dump … custom … file.bin``), old and new (``DUMPCUSTOM`` /
  ``DUMPATOM`` magic) headers;
* plain files or ``.gz``, ``.bz2``, ``.xz`` and (with the ``zstandard`` package) ``.zst``
  files, recognised by their first bytes; a glob pattern; several paths or patterns.

Several files (a series ``dump.*.txt``, a glob, several paths) are read in the order of
their first steps, whatever order they came in (a :class:`DumpNotice` says so when it was
not that one); an empty file is left out with a warning.  Where steps repeat or go back
(a dump appended to after a ``change_box``, a run restarted from an earlier restart file)
the reader warns once per file and keeps the first frame of each step (``dedupe="first"``,
the default), the frames written last (``"last"``: reads the steps first, in a quick pass
of its own), or every frame (None).

Columns come back as ``float64`` or, for integer quantities (``id``, ``type``, ``mol``,
image flags …), ``int64`` arrays of shape ``(n_atoms,)``; columns of words (``element``,
``typelabel``) as ``str`` arrays.  Positions are not shifted: :meth:`Frame.positions`
converts whichever of ``x``/``xs``/``xu``/``xsu`` (and image flags) a dump has into lab
coordinates.  ``columns=[…]`` converts only the columns asked for, ``id`` and the columns
of the positions always among them.

Memory is bounded by a few chunks of the file (``chunk_bytes``, default 8 MiB: the text reader keeps
four in its buffer, the binary one one) or by one frame if that is larger, never by the file.

A damaged file raises :class:`DumpFormatError`, naming the file, the line (text) or byte
offset (binary) and how many frames were complete before it.  With ``strict=False`` the
reader warns (:class:`DumpFormatWarning`) and goes on with the next complete frame, or
stops at a truncated end; it never drops a frame without a warning.

The text fast path uses polars's CSV reader when polars is importable, else pandas's C
tokenizer; both give the same numbers (they are tested against each other), and each checks
that every line holds one value per column.

The package, one thing per module:

* :mod:`.frame` — :class:`Frame`, :class:`Box`, lab positions from whichever coordinates a dump has;
* :mod:`.columns` — column names and values (integer columns, which columns to read);
* :mod:`.files` — :func:`expand_paths`, :func:`open_stream` (decompression), text or binary;
* :mod:`.text` — the text reader; :mod:`.text_header` its frame headers, :mod:`.text_atoms`
  its atom-line parsers (polars, pandas, numpy, token by token), :mod:`.text_run` runs of
  frames that repeat a header (found, parsed and cut in bulk);
* :mod:`.diagnose` — what is wrong with a damaged block (the messages of the errors);
* :mod:`.binary` — the binary reader; :mod:`.binary_layout` the layout of its frame records;
* :mod:`.series` — files in step order, steps that repeat or go back.
"""

from __future__ import annotations

import os
import typing
import warnings
from types import MappingProxyType

import numpy as np

from lmpgran.errors import DumpFormatError, DumpFormatWarning

from .binary import _binary_frames
from .columns import AXES, NO_COLUMNS, _read_only
from .columns import INTEGER_COLUMNS as INTEGER_COLUMNS
from .columns import STRING_COLUMNS as STRING_COLUMNS
from .files import DumpNotFoundError, DumpNotice, MissingDecompressorError, _is_binary, _peek, expand_paths, open_stream
from .frame import Box, Frame, _plain_columns
from .series import DEDUPE, _StepFilter, first_step, in_step_order, kept_last
from .text import _text_frames

#: Bytes read at a time (8 MiB).
CHUNK_BYTES = 8 << 20


def read(paths: str | os.PathLike | typing.Iterable[str | os.PathLike], *, columns: typing.Iterable[str] | None = None,
         sort: bool = False, strict: bool = True, names: typing.Sequence[str] | None = None,
         chunk_bytes: int = CHUNK_BYTES, dedupe: str | None = "first") -> typing.Iterator[Frame]:
    """Yield the frames of one or more dumps, in step order.

    Parameters
    ----------
    paths : str, Path, or iterable of them
        Files or glob patterns (see :func:`expand_paths`); several files are read in the
        order of their first steps.
    columns : iterable of str or None
        Columns to read (None: all).  ``id`` and the coordinate columns that
        :meth:`Frame.positions` needs are always read; asking for an axis (``"x"``) brings
        every coordinate column of that axis the dump has (``x``, ``xs``, ``xu``, ``xsu``,
        ``ix``).  Reading fewer columns is faster.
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
    dedupe : {"first", "last", None}
        Where a step repeats or steps go back (warned once per file): keep the first frame
        of each step, the frames written last (a restart's), or every frame.

    Yields
    ------
    Frame

    Raises
    ------
    DumpNotFoundError, DumpFormatError, MissingDecompressorError
        A path that names no file, a damaged dump or one that is not a dump, a ``.zst``
        without ``zstandard`` (all :class:`~lmpgran.errors.InputError`).
    """
    if chunk_bytes < 1024:
        raise ValueError(f"chunk_bytes = {chunk_bytes}: must be at least 1024")
    if dedupe not in DEDUPE:
        raise ValueError(f"dedupe = {dedupe!r}: must be 'first', 'last' or None")
    wanted = None if columns is None else frozenset(columns)
    files = in_step_order(expand_paths(paths))
    keep = None
    if dedupe == "last":
        with warnings.catch_warnings():  # the main pass says it all
            warnings.simplefilter("ignore")
            steps = [f.step for path in files for f in _file_frames(path, NO_COLUMNS, strict, names, chunk_bytes)]
        keep = kept_last(steps)
    order = _StepFilter(dedupe, keep)
    for path in files:
        frames = order.frames(_file_frames(path, wanted, strict, names, chunk_bytes), path)
        if not sort:
            yield from frames
            continue
        for frame in frames:
            yield _sorted(frame) if "id" in frame.columns else frame


def _file_frames(path, wanted, strict, names, chunk_bytes):
    """The frames of one file, text or binary; an empty file gives none, with a warning."""
    with open_stream(path) as stream:
        head = _peek(stream, 64)
        if not head.data.strip():
            warnings.warn(f"{path}: the file is empty (no frames)", DumpFormatWarning, stacklevel=3)
            return
        if _is_binary(head.data):
            yield from _binary_frames(head, path, wanted, strict, names, chunk_bytes)
        else:
            yield from _text_frames(head, path, wanted, strict, chunk_bytes)


def read_frames(paths: str | os.PathLike | typing.Iterable[str | os.PathLike], **options: typing.Any) -> list[Frame]:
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
    cols = MappingProxyType({k: lab[:, plain.index(k)] if k in plain else _read_only(v[order])  # type: ignore[index]
                             for k, v in frame.columns.items()})
    return Frame(frame.step, frame.time, frame.box, cols, frame.units, frame.source, frame.index, frame.n_atoms, lab)


__all__ = ["AXES", "Box", "DumpFormatError", "DumpFormatWarning", "DumpNotFoundError", "DumpNotice", "Frame",
           "MissingDecompressorError", "expand_paths", "first_step", "in_step_order", "open_stream", "read",
           "read_frames"]

