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
Apart from that optional accelerator this module needs nothing but numpy.
"""

from __future__ import annotations

import bz2
import functools
import glob
import gzip
import io
import lzma
import math
import os
import re
import struct
import typing
import warnings
import zlib
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from lmpgran.errors import DumpFormatError, DumpFormatWarning

CHUNK_BYTES = 8 << 20
INTEGER_COLUMNS = frozenset({"id", "type", "mol", "ix", "iy", "iz", "proc", "procp1"})
AXES = ("x", "y", "z")
_BOUNDARY_CODES = {0: "p", 1: "f", 2: "s", 3: "m"}
_STRUCTS = {}
_DUMP_ATOM_BINARY_COLUMNS = ("id", "type", "xs", "ys", "zs")


@dataclass(frozen=True)
class Box:
    """The simulation box of a frame.

    Attributes
    ----------
    bounds : ndarray of float64, shape (3, 2)
        ``lo, hi`` per axis as written in the dump.  For a triclinic box these are the
        bounding box (``xlo_bound`` …); :attr:`lo` and :attr:`hi` give the box itself.
    tilt : ndarray of float64, shape (3,)
        Tilt factors ``xy, xz, yz`` (zeros for an orthogonal box).
    boundary : tuple of str or None
        Boundary flags per axis as written (``"pp"``, ``"fm"`` …), None when the dump has none.
    triclinic : bool
        True for a tilted box (restricted or general).
    vectors : ndarray of float64, shape (3, 3) or None
        Edge vectors **a**, **b**, **c** as rows, for a general-triclinic dump
        (``ITEM: BOX BOUNDS abc origin``); None otherwise.
    origin : ndarray of float64, shape (3,) or None
        Origin of a general-triclinic box.

    The arrays are made read-only: a box is a frozen value, shared by the frames that have it.
    """

    bounds: np.ndarray
    tilt: np.ndarray
    boundary: tuple | None = None
    triclinic: bool = False
    vectors: np.ndarray | None = None
    origin: np.ndarray | None = None

    def __post_init__(self):
        for array in (self.bounds, self.tilt, self.vectors, self.origin):
            if isinstance(array, np.ndarray):
                array.setflags(write=False)

    @property
    def lo(self):
        """Box origin, shape (3,): ``xlo, ylo, zlo`` of the (restricted) box."""
        if self.vectors is not None:
            return self.origin
        if not self.triclinic:
            return self.bounds[:, 0]
        xy, xz, yz = self.tilt
        return np.array([self.bounds[0, 0] - min(0.0, xy, xz, xy + xz),
                         self.bounds[1, 0] - min(0.0, yz), self.bounds[2, 0]])

    @property
    def hi(self):
        """``xhi, yhi, zhi`` of the restricted box, shape (3,)."""
        if not self.triclinic:
            return self.bounds[:, 1]
        xy, xz, yz = self.tilt
        return np.array([self.bounds[0, 1] - max(0.0, xy, xz, xy + xz),
                         self.bounds[1, 1] - max(0.0, yz), self.bounds[2, 1]])

    @property
    def matrix(self):
        """Edge vectors **a**, **b**, **c** as rows, shape (3, 3); lab = lo + scaled @ matrix."""
        if self.vectors is not None:
            return self.vectors
        lx, ly, lz = self.hi - self.lo
        xy, xz, yz = self.tilt
        return np.array([[lx, 0.0, 0.0], [xy, ly, 0.0], [xz, yz, lz]])

    @property
    def periodic(self):
        """Whether each axis is periodic, shape (3,) of bool (False when flags are absent)."""
        if self.boundary is None:
            return np.zeros(3, dtype=bool)
        return np.array([flags == "pp" for flags in self.boundary])


@dataclass(frozen=True)
class Frame:
    """One snapshot of a dump.

    Attributes
    ----------
    step : int
        Timestep.
    time : float or None
        Simulated time from ``ITEM: TIME`` (None when the dump has none).
    box : Box
    columns : mapping of str to ndarray, each shape (n_atoms,)
        Per-atom values by the dump's column names, float64 or int64, read-only (a frame is
        a frozen value; ``np.array(frame["x"])`` gives a copy to change).  When the dump has
        ``x``, ``y`` (and ``z``), those columns are views of :meth:`positions`.
    units : str or None
        LAMMPS unit style from ``ITEM: UNITS`` (it is written once, so later frames of
        the same file carry it too).
    source : str
        File the frame came from.
    index : int
        0-based position of the frame in its file.
    """

    step: int
    time: float | None
    box: Box
    columns: MappingProxyType
    units: str | None = None
    source: str = ""
    index: int = 0
    n_atoms: int = 0
    lab: np.ndarray | None = field(default=None, repr=False, compare=False)  # positions() precomputed, (n, d)

    def __getitem__(self, name):
        return self.columns[name]

    def __contains__(self, name):
        return name in self.columns

    @property
    def names(self):
        """Column names in dump order."""
        return tuple(self.columns)

    @property
    def axes(self):
        """Axes (among x, y, z) for which the frame has a coordinate column."""
        return _axes(tuple(self.columns))

    def positions(self, unwrap=False):
        """Lab coordinates, shape (n_atoms, len(axes)), float64, not shifted by the box origin.

        The array may be the frame's own, read-only (when the dump's columns already hold the
        positions asked for: then ``x``, ``y``, ``z`` are its columns); ``np.array(frame.positions())``
        gives a copy to change.

        Parameters
        ----------
        unwrap : bool
            False: positions inside the periodic box (``x``; else ``xs`` scaled; else
            ``xu``/``xsu`` wrapped back along periodic axes).  True: unwrapped positions
            (``xu``; else ``xsu``; else ``x``/``xs`` plus image flags times the box edges;
            without image flags, ``x`` as it is).

        Raises
        ------
        ValueError
            If the frame has no coordinate column.
        """
        if not unwrap and self.lab is not None:
            return self.lab
        return _lab_positions(self, unwrap)

    def position(self, axis, unwrap=False):
        """Lab coordinate along one axis (``"x"``, ``"y"`` or ``"z"``), shape (n_atoms,).

        Returns the dump's own column, without arithmetic, when it already holds what is
        asked for (``x`` for wrapped, ``xu`` for unwrapped positions).
        """
        axes = self.axes
        if axis not in axes:
            raise ValueError(f"axis = {axis!r}: the dump has coordinates for {', '.join(axes) or 'no axis'}")
        plain = _plain_columns(tuple(self.columns), unwrap)
        if plain:
            return self.columns[plain[axes.index(axis)]]
        return self.positions(unwrap)[:, axes.index(axis)]


def _new_frame(step, time, box, columns, units, source, index, n_atoms, lab):
    """``Frame(...)`` without the frozen dataclass's one ``object.__setattr__`` per field.

    The readers make one Frame per dump frame; for 100-atom frames its construction is a
    tenth of the reading time, and this halves it.  A test checks that it sets exactly the
    dataclass's fields.
    """
    frame = object.__new__(Frame)
    frame.__dict__.update(step=step, time=time, box=box, columns=columns, units=units, source=source, index=index,
                          n_atoms=n_atoms, lab=lab)
    return frame


# --------------------------------------------------------------------------- coordinates


@functools.lru_cache(maxsize=64)
def _axes(names):
    return tuple(a for a in AXES if any(k in names for k in (a, a + "s", a + "u", a + "su")))


@functools.lru_cache(maxsize=256)
def _plain_columns(names, unwrap):
    """The columns that already hold the positions asked for, or None when arithmetic is needed."""
    axes = _axes(names)
    if unwrap and all(a + "u" in names for a in axes):
        return tuple(a + "u" for a in axes)
    if all(a in names for a in axes) and (not unwrap or not any(f"i{a}" in names for a in AXES)):
        return axes
    return None


def _lab_positions(frame, unwrap):
    """Lab coordinates of a frame (see :meth:`Frame.positions`)."""
    cols, box = frame.columns, frame.box
    plain = _plain_columns(tuple(cols), unwrap)
    if plain:
        return np.column_stack([cols[c] for c in plain])  # the dump's own lab columns
    axes = frame.axes
    if not axes:
        raise ValueError(f"{frame.source}: frame at step {frame.step} has no x, xs, xu or xsu column")
    order = ("u", "su", "", "s") if unwrap else ("", "s", "u", "su")
    kinds = [next(k for k in order if a + k in cols) for a in axes]
    n = frame.n_atoms
    scaled = ["s" in k for k in kinds]
    if box.triclinic and any(scaled) and not all(scaled):
        raise ValueError(f"{frame.source}: step {frame.step}: a triclinic frame mixes scaled and lab coordinates")
    index = [AXES.index(a) for a in axes]
    values = np.empty((n, 3))
    values[:, :] = 0.0
    for a, k, i in zip(axes, kinds, index):
        values[:, i] = cols[a + k]
    matrix = box.matrix
    if any(scaled):
        sub = np.zeros(3, dtype=bool)
        sub[index] = scaled
        if unwrap:  # scaled + image flags
            for a, k, i in zip(axes, kinds, index):
                if k == "s" and f"i{a}" in cols:
                    values[:, i] += cols[f"i{a}"]
        elif any(k == "su" for k in kinds):  # wrap scaled unwrapped coordinates along periodic axes
            for a, k, i in zip(axes, kinds, index):
                if k == "su" and box.periodic[i]:
                    values[:, i] -= np.floor(values[:, i])
        lab = box.lo + values @ matrix
        values = np.where(sub, lab, values)
    else:
        images = np.zeros((n, 3))
        if unwrap:
            for a, k, i in zip(axes, kinds, index):
                if k == "" and f"i{a}" in cols:
                    images[:, i] = cols[f"i{a}"]
        elif any(k == "u" for k in kinds):  # wrap unwrapped lab coordinates along periodic axes
            fractional = (values - box.lo) @ np.linalg.inv(matrix)
            for a, k, i in zip(axes, kinds, index):
                if k == "u" and box.periodic[i]:
                    images[:, i] = -np.floor(fractional[:, i])
        if images.any():
            values = values + images @ matrix
    return values[:, index]


# --------------------------------------------------------------------------- opening files


def _natural_key(path):
    """Sort key that orders embedded numbers by value (dump.100 after dump.20)."""
    return [int(p) if p.isdigit() else p for p in re.split(r"(\d+)", str(path))]


def expand_paths(paths):
    """The files named by ``paths``: one path, a glob pattern, or a sequence of them.

    Patterns expand in natural order (numbers by value); the order of the arguments is kept.

    Raises
    ------
    FileNotFoundError
        A path or pattern that names no file.
    """
    if isinstance(paths, (str, os.PathLike)):
        paths = [paths]
    files = []
    for p in paths:
        p = os.fspath(p)
        if os.path.exists(p):
            files.append(p)
            continue
        matches = sorted(glob.glob(p), key=_natural_key) if glob.has_magic(p) else []
        if not matches:
            raise FileNotFoundError(f"dump {p!r}: no such file" + (" (the pattern matches nothing)" if
                                                                      glob.has_magic(p) else ""))
        files.extend(matches)
    return files


_MAGIC = [(b"\x1f\x8b", "gz"), (b"BZh", "bz2"), (b"\xfd7zXZ\x00", "xz"), (b"\x28\xb5\x2f\xfd", "zst")]


def open_stream(path):
    """Open a dump for binary reading, decompressing by the file's first bytes.

    Returns
    -------
    file object
        Yields the uncompressed bytes.

    Raises
    ------
    ModuleNotFoundError
        A ``.zst`` file without the ``zstandard`` package (the message says how to install it).
    """
    with open(path, "rb") as f:
        head = f.read(6)
    kind = next((k for magic, k in _MAGIC if head.startswith(magic)), None)
    if kind == "gz":
        return gzip.open(path, "rb")
    if kind == "bz2":
        return bz2.open(path, "rb")
    if kind == "xz":
        return lzma.open(path, "rb")
    if kind == "zst":
        try:
            import zstandard
        except ModuleNotFoundError:
            raise ModuleNotFoundError(f"{path}: a zstd-compressed dump needs the zstandard package: "
                                      "pip install zstandard") from None
        return zstandard.ZstdDecompressor().stream_reader(open(path, "rb"), closefd=True)
    return open(path, "rb", buffering=0)


def _is_binary(head):
    """Whether the first bytes of an (uncompressed) dump are a LAMMPS binary header."""
    if head.startswith(b"ITEM:") or len(head) < 8:
        return False
    (first,) = struct.unpack("<q", head[:8])
    if first < 0:
        return head[8:8 + min(-first, 8)].startswith(b"DUMP")
    return head.lstrip()[:5] != b"ITEM:"


# --------------------------------------------------------------------------- public entry


def read(paths, *, columns=None, sort=False, strict=True, names=None, chunk_bytes=CHUNK_BYTES):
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


def read_frames(paths, **options):
    """All frames of ``paths`` as a list (convenience for small dumps; see :func:`read`)."""
    return list(read(paths, **options))


def _sorted(frame):
    ids = frame.columns["id"]
    if ids.size < 2 or np.all(ids[1:] > ids[:-1]):
        return frame
    order = np.argsort(ids, kind="stable")
    lab = None if frame.lab is None else _read_only(frame.lab[order])
    plain = _plain_columns(frame.names, False) if lab is not None else ()
    cols = MappingProxyType({k: lab[:, plain.index(k)] if k in plain else _read_only(v[order])
                             for k, v in frame.columns.items()})
    return Frame(frame.step, frame.time, frame.box, cols, frame.units, frame.source, frame.index, frame.n_atoms, lab)


def _expand_wanted(wanted, names):
    """Column names to read from those asked for (axes bring all their coordinate forms)."""
    if wanted is None:
        return list(names)
    extra = {a + k for a in AXES if a in wanted for k in ("", "s", "u", "su")} | {f"i{a}" for a in AXES if a in wanted}
    return [n for n in names if n in wanted or n in extra]


class _Peek:
    """A stream with its first bytes already read, whose decompression errors end it.

    A damaged gzip/bz2/xz stream reads as the end of the file, and ``damage`` says why, so
    the readers report it like a truncation (error, or a warning in lenient mode).
    """

    #: Bytes asked of a decompressor at a time: a damaged stream loses at most this much
    #: before the damage (the decompressor drops what it decoded in the call that fails).
    PIECE = 1 << 16

    def __init__(self, stream, data):
        self.stream, self.data, self.damage = stream, data, None
        self.piece = None if isinstance(stream, io.RawIOBase) else self.PIECE

    def read(self, n):
        if self.damage:
            return b""
        out, self.data = self.data, b""
        if len(out) >= n:
            return out
        pieces, wanted = [out], n - len(out)
        try:
            while wanted > 0:
                # read1: a decompression error drops only what the failing call decoded, not the whole request
                piece = self.stream.read1(min(wanted, self.piece)) if self.piece else self.stream.read(wanted)
                if not piece:
                    break
                pieces.append(piece)
                wanted -= len(piece)
        except (OSError, EOFError, ValueError, lzma.LZMAError, zlib.error) as err:
            self.damage = f"the compressed data is damaged after {getattr(self.stream, 'tell', lambda: '?')()} bytes: {err}"
        if len(pieces) == 2 and not pieces[0]:
            return pieces[1]  # a plain file's one read: no copy
        return b"".join(pieces)

    def readinto(self, view):
        """Fill ``view`` (a writable byte memoryview) as far as the stream goes; returns the bytes filled.

        Plain files are read straight into ``view``; decompressors in pieces of :attr:`PIECE`.
        """
        got = 0
        if self.data:
            got = min(len(self.data), len(view))
            view[:got], self.data = self.data[:got], self.data[got:]
        try:
            while got < len(view) and not self.damage:
                filled = self.stream.readinto1(view[got:got + self.piece]) if self.piece else self.stream.readinto(view[got:])
                if not filled:
                    break
                got += filled
        except (OSError, EOFError, ValueError, lzma.LZMAError, zlib.error) as err:
            self.damage = f"the compressed data is damaged after {getattr(self.stream, 'tell', lambda: '?')()} bytes: {err}"
        return got


def _peek(stream, n):
    peek = _Peek(stream, b"")
    peek.data = peek.read(n)
    return peek


# --------------------------------------------------------------------------- text dumps


class _Header(typing.NamedTuple):
    step: int
    time: float | None
    units: str | None
    n_atoms: int
    box: Box
    names: tuple
    end: int  # offset of the first atom line in the buffer
    lines: int = 0  # header lines (0: not known, count them)


_FAST_HEADER = re.compile(
    rb"(?:ITEM: UNITS[ \t]*\n(?P<units>[^\n]*)\n)?"
    rb"(?:ITEM: TIME[ \t]*\n(?P<time>[^\n]*)\n)?"
    rb"ITEM: TIMESTEP[ \t]*\n(?P<step>[^\n]*)\n"
    rb"ITEM: NUMBER OF ATOMS[ \t]*\n(?P<natoms>[^\n]*)\n"
    rb"ITEM: BOX BOUNDS(?P<box>[^\n]*\n[^\n]*\n[^\n]*\n[^\n]*)\n"
    rb"ITEM: ATOMS(?P<names>[^\n]*)\n"
)


class _Bad(Exception):
    """A damaged header or block: message and line offset within the buffer."""

    def __init__(self, reason, pos):
        super().__init__(reason)
        self.reason, self.pos = reason, pos


def _int(text, what, pos):
    try:
        value = int(text)
    except ValueError:
        raise _Bad(f"{what}: expected an integer, got {text.strip()[:40]!r}", pos) from None
    return value


def _float(text, what, pos):
    try:
        return float(text)
    except ValueError:
        raise _Bad(f"{what}: expected a number, got {text.strip()[:40]!r}", pos) from None


def _parse_box(text, pos):
    """Box from the ``ITEM: BOX BOUNDS`` line remainder and its three lines (bytes)."""
    lines = text.split(b"\n")
    flags = lines[0].decode("ascii", "replace").split()
    rows = []
    for k, line in enumerate(lines[1:4]):
        try:
            rows.append([float(v) for v in line.split()])
        except ValueError:
            raise _Bad(f"box bounds: expected numbers, got {line.strip()[:60]!r}", pos + k + 1) from None
    if flags[:2] == ["abc", "origin"]:
        if any(len(r) != 4 for r in rows):
            raise _Bad("box bounds abc origin: expected 4 numbers per line", pos + 1)
        m = np.array(rows)
        boundary = tuple(flags[2:5]) if len(flags) >= 5 else None
        vectors, origin = m[:, :3].copy(), m[:, 3].copy()
        lo = origin
        hi = origin + vectors.sum(axis=0)
        return Box(np.stack([np.minimum(lo, hi), np.maximum(lo, hi)], axis=1), np.zeros(3), boundary, True, vectors,
                   origin)
    triclinic = flags[:3] == ["xy", "xz", "yz"]
    width = 3 if triclinic else 2
    if any(len(r) != width for r in rows):
        bad = next(k for k, r in enumerate(rows) if len(r) != width)
        raise _Bad(f"box bounds: expected {width} numbers per line, got {len(rows[bad])}", pos + bad + 1)
    m = np.array(rows)
    boundary = tuple(flags[3:6] if triclinic else flags[:3]) or None
    if boundary is not None and (len(boundary) != 3 or any(len(b) != 2 or set(b) - set("pfsm") for b in boundary)):
        raise _Bad(f"box bounds: boundary flags {' '.join(flags)!r} are not three of pp/ff/ss/mm…", pos)
    tilt = m[:, 2].copy() if triclinic else np.zeros(3)
    return Box(m[:, :2].copy(), tilt, boundary, triclinic)


_ITEM_LINES = {"UNITS": 1, "TIME": 1, "TIMESTEP": 1, "NUMBER OF ATOMS": 1, "BOX BOUNDS": 3}


def _parse_header(buf, pos, line, previous_box):
    """Parse a frame header at ``buf[pos:]``.

    Returns
    -------
    _Header or None
        None when the buffer ends before the header does.

    Raises
    ------
    _Bad
        The header is damaged; ``pos`` of the exception counts lines from ``line``.
    """
    m = _FAST_HEADER.match(buf, pos)
    if m is not None:
        box_text = m.group("box")
        box = previous_box[1] if previous_box and previous_box[0] == box_text else None
        ln = line + (2 if m.group("units") is not None else 0) + (2 if m.group("time") is not None else 0)
        if box is None:
            box = _parse_box(box_text, ln + 4)
        units = m.group("units")
        time = m.group("time")
        names = _names(m.group("names"))
        n_atoms = _int(m.group("natoms"), "number of atoms", ln + 3)
        if n_atoms < 0:
            raise _Bad(f"number of atoms: {n_atoms} is negative", ln + 3)
        return _Header(_int(m.group("step"), "timestep", ln + 1),
                       None if time is None else _float(time, "time", ln - 1),
                       None if units is None else units.decode("ascii", "replace").strip(),
                       n_atoms, box, names, m.end(), ln + 9 - line), box_text
    return _parse_header_slow(buf, pos, line)


def _parse_header_slow(buf, pos, line):
    """Item by item, for header layouts the fast pattern does not cover (and for errors)."""
    items = {}
    box_text = None
    start_line = line
    while True:
        eol = buf.find(b"\n", pos)
        if eol < 0:
            return None
        text = buf[pos:eol].rstrip(b"\r \t")
        if not text.startswith(b"ITEM:"):
            if not text.strip() and not items:  # blank lines between frames
                pos, line = eol + 1, line + 1
                continue
            raise _Bad(f"expected an 'ITEM:' line, got {text[:60].decode('ascii', 'replace')!r}", line)
        name = text[5:].strip().decode("ascii", "replace")
        if name.startswith("ATOMS"):
            names = _unique_names(name[5:].split())
            break
        key = "BOX BOUNDS" if name.startswith("BOX BOUNDS") else name if name in _ITEM_LINES else None
        if key is None:
            hint = " (a dump local or other non-atom dump?)" if name.startswith("ENTRIES") else ""
            raise _Bad(f"unknown header item 'ITEM: {name}'{hint}", line)
        if key in items:
            raise _Bad(f"'ITEM: {key}' twice in one frame header (missing ITEM: ATOMS before it?)", line)
        body_start, k = eol + 1, 0
        end = eol
        for k in range(_ITEM_LINES[key]):
            end = buf.find(b"\n", end + 1)
            if end < 0:
                return None
        body = buf[body_start:end]
        if key == "BOX BOUNDS":
            box_text = text[len(b"ITEM: BOX BOUNDS"):] + b"\n" + body
            items[key] = _parse_box(box_text, line)
        else:
            items[key] = (body, line + 1)
        line += 1 + _ITEM_LINES[key]
        pos = end + 1
    for key in ("TIMESTEP", "NUMBER OF ATOMS", "BOX BOUNDS"):
        if key not in items:
            raise _Bad(f"frame header has no 'ITEM: {key}'", start_line)
    step = _int(*items["TIMESTEP"][:1], "timestep", items["TIMESTEP"][1])
    n_atoms = _int(items["NUMBER OF ATOMS"][0], "number of atoms", items["NUMBER OF ATOMS"][1])
    if n_atoms < 0:
        raise _Bad(f"number of atoms: {n_atoms} is negative", items["NUMBER OF ATOMS"][1])
    time = _float(items["TIME"][0], "time", items["TIME"][1]) if "TIME" in items else None
    units = items["UNITS"][0].decode("ascii", "replace").strip() if "UNITS" in items else None
    return _Header(step, time, units, n_atoms, items["BOX BOUNDS"], names, eol + 1), box_text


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


@functools.lru_cache(maxsize=64)
def _names(raw):
    """Column names from the bytes after ``ITEM: ATOMS`` (cached: every frame repeats them)."""
    return _unique_names(raw.decode("ascii", "replace").split())


def _column_dtypes(names):
    return [np.int64 if _is_int(n) else np.float64 for n in names]


def _parse_block(blob, names, use, n_lines):
    """Parse atom lines (bytes) into arrays for the columns in ``use``.

    Returns
    -------
    dict of str to ndarray, or None when the block is damaged (the caller diagnoses it).
    """
    if n_lines == 0:
        return {n: np.empty(0, dtype=d) for n, d in zip(use, _column_dtypes(use))}
    try:
        import pandas as pd
    except ModuleNotFoundError:  # pragma: no cover - pandas is a dependency; the numpy path is tested directly
        return _parse_block_numpy(blob, names, use)
    return _parse_block_pandas(pd, blob, names, use, n_lines)


def _parse_block_pandas(pd, blob, names, use, n_lines):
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


def _diagnose_block(blob, names, first_line):
    """Find the first bad atom line of a block; returns (reason, line) or None if all are fine."""
    lines = blob.split(b"\n")
    for k, text in enumerate(lines):
        if k == len(lines) - 1 and not text.strip():
            break  # after the last newline
        tokens = text.split()
        if len(tokens) != len(names):
            return f"atom line has {len(tokens)} values, the header names {len(names)} columns", first_line + k
        for name, tok in zip(names, tokens):
            try:
                float(tok)
            except ValueError:
                return f"column {name}: {tok[:30].decode('ascii', 'replace')!r} is not a number", first_line + k
            if _is_int(name) and _int_token(tok) is None:
                return (f"column {name}: {tok[:30].decode('ascii', 'replace')!r} is not an integer that int64 holds",
                        first_line + k)
    return None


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


_BLOCK = 1 << 16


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


def _next_item(buf, start):
    """Offset of the next line starting with ``ITEM:`` at or after ``start``, or -1."""
    while True:
        i = buf.find(b"I", start)  # a one-byte search (memchr); numbers never hold an 'I'
        if i < 0 or (buf.startswith(b"ITEM:", i) and (i == 0 or buf[i - 1] == 10)):
            return i
        start = i + 1


class _Pending(typing.NamedTuple):
    header: _Header
    start: int  # offset of the atom lines in the buffer
    end: int
    line: int  # file line of the first atom line


_NON_SPACE = re.compile(rb"\S")
_FRAME_START = re.compile(rb"(?m)^ITEM: (?:UNITS|TIME|TIMESTEP)\b")


class _TextReader:
    """One text dump being read: its buffer, line count and the frames done so far."""

    def __init__(self, stream, path, wanted, strict, chunk_bytes):
        self.stream, self.path, self.wanted, self.strict = stream, str(path), wanted, strict
        self.chunk = chunk_bytes
        self.buf = b""
        self.codes = np.frombuffer(self.buf, dtype=np.uint8)
        self.pos = 0
        self.line = 1  # file line number at self.pos
        self.eof = False
        self.frames = 0  # frames complete (yielded or about to be)
        self.units = None
        self.box_cache = None
        self.repeat = None  # (header bytes after the step line, the header they came with)

    def fill(self):
        """Drop consumed bytes and append another chunk; False at the end of the file."""
        if self.eof:
            return False
        rest = self.buf[self.pos:]
        data = self.stream.read(max(self.chunk, len(rest)))
        self.buf, self.pos = rest + data, 0
        self.codes = np.frombuffer(self.buf, dtype=np.uint8)
        if not data:
            self.eof = True
            return False
        return True

    def error(self, reason, line):
        return DumpFormatError(self.path, reason, line=line, frames_complete=self.frames)

    def warn(self, reason, line, then):
        warnings.warn(f"{self.error(reason, line)}; {then}", DumpFormatWarning, stacklevel=5)

    def frames_iter(self):
        """Yield the frames of the file."""
        while True:
            batch = self.scan()
            if batch is None:
                return
            yield from self.emit(batch)

    def scan(self):
        """Headers and atom-block extents of the next complete frames in the buffer.

        Returns a non-empty list of _Pending, or None at the end of the file.
        """
        batch = []
        while True:
            hit = _NON_SPACE.search(self.buf, self.pos)
            if hit is None:  # only white space left in the buffer
                if batch:
                    return batch
                if not self.fill():
                    if self.stream.damage:
                        self.truncated(self.stream.damage, self.line)
                    return None
                continue
            if hit.start() != self.pos:
                self.line += self.buf.count(b"\n", self.pos, hit.start())
                self.pos = hit.start()
            try:
                parsed = self.repeated_header() or _parse_header(self.buf, self.pos, self.line, self.box_cache)
            except _Bad as bad:
                if batch:
                    return batch  # emit the complete frames first
                self.damaged(bad.reason, bad.pos)
                continue
            if parsed is None:  # header not all in the buffer
                if batch:
                    return batch
                if not self.fill():
                    self.truncated("the file ends inside a frame header", self.line)
                    return None
                continue
            header, box_text = parsed
            if box_text is not None:
                self.box_cache = (box_text, header.box)
                self.remember_header(header)
            start = header.end
            nxt = _next_item(self.buf, start)
            if nxt < 0 and not self.eof:  # the atom lines may go on past the buffer
                if batch:
                    return batch
                self.fill()
                continue
            first_line = self.line + (header.lines or self.buf.count(b"\n", self.pos, start))
            end = len(self.buf) if nxt < 0 else nxt
            block_lines = _count_byte(self.buf, self.codes, 10, start, end)
            if end > start and self.buf[end - 1] != 10:
                block_lines += 1  # a last line without its newline
            if block_lines != header.n_atoms:
                atoms_end = self._nth_line_end(start, header.n_atoms)
                if not (block_lines > header.n_atoms and _NON_SPACE.search(self.buf, atoms_end, end) is None):
                    if batch:
                        return batch
                    if nxt < 0 and block_lines < header.n_atoms:
                        self.truncated(f"the last frame (step {header.step}) is truncated: {block_lines} of "
                                       f"{header.n_atoms} atom lines", first_line + block_lines)
                        return None
                    self.damaged(f"frame at step {header.step} declares {header.n_atoms} atoms but has "
                                 f"{block_lines} atom lines before the next ITEM", first_line)
                    continue
                end = atoms_end  # blank lines after the atoms
            batch.append(_Pending(header, start, end, first_line))
            self.line = first_line + header.n_atoms
            self.pos = end
            if end - batch[0].start > self.chunk:
                return batch

    def remember_header(self, header):
        """Keep the part of a plain header after its step line, which the next frames usually repeat."""
        self.repeat = None
        if header.time is None and header.units is None and self.buf.startswith(b"ITEM: TIMESTEP\n", self.pos):
            step_end = self.buf.find(b"\n", self.pos + 15) + 1
            if 0 < step_end < header.end:
                self.repeat = (self.buf[step_end:header.end], header)

    def repeated_header(self):
        """The header at ``pos`` if it repeats the remembered one but for its step, else None.

        Two byte comparisons and one int() instead of the header pattern: on dumps of small
        frames the header costs about as much as the atoms.
        """
        if self.repeat is None or not self.buf.startswith(b"ITEM: TIMESTEP\n", self.pos):
            return None
        tail, header = self.repeat
        step_end = self.buf.find(b"\n", self.pos + 15) + 1
        if step_end <= 0 or not self.buf.startswith(tail, step_end):
            return None
        try:
            step = int(self.buf[self.pos + 15:step_end])
        except ValueError:
            return None  # the pattern names the damage
        return _Header(step, None, None, header.n_atoms, header.box, header.names, step_end + len(tail), header.lines), None

    def _nth_line_end(self, start, n):
        """Offset just past the n-th newline from ``start`` (or the buffer end)."""
        end = start
        for _ in range(n):
            end = self.buf.find(b"\n", end) + 1
            if end == 0:
                return len(self.buf)
        return end

    def damaged(self, reason, line):
        """Raise, or (lenient) warn and move on to the next frame."""
        if self.strict:
            raise self.error(reason, line)
        self.warn(reason, line, "skipping to the next frame")
        self.skip_to_next_frame()

    def truncated(self, reason, line):
        """Raise, or (lenient) warn and stop with the complete frames."""
        if self.stream.damage and self.stream.damage != reason:
            reason = f"{reason} ({self.stream.damage})"
        if self.strict:
            raise self.error(reason, line)
        self.warn(reason, line, f"keeping the {self.frames} complete frames")
        self.buf, self.pos = b"", 0

    def skip_to_next_frame(self):
        """Move to the line that starts the next frame's header (not the current frame's own TIMESTEP)."""
        own_timestep = self.buf.startswith((b"ITEM: UNITS", b"ITEM: TIME\n", b"ITEM: TIME\r"), self.pos)
        while True:
            hit = _FRAME_START.search(self.buf, self.pos + 1)
            if hit is not None and own_timestep:
                own_timestep = not self.buf.startswith(b"ITEM: TIMESTEP", hit.start())
                self.line += self.buf.count(b"\n", self.pos, hit.start())
                self.pos = hit.start()
                continue
            if hit is not None:
                self.line += self.buf.count(b"\n", self.pos, hit.start())
                self.pos = hit.start()
                return
            self.line += self.buf.count(b"\n", self.pos)
            self.pos = len(self.buf)
            if not self.fill():
                return

    def emit(self, batch):
        """Parse the atom lines of a batch, one call per run of equal columns, and yield Frames."""
        k = 0
        while k < len(batch):
            names = batch[k].header.names
            j = k
            while j < len(batch) and batch[j].header.names == names:
                j += 1
            yield from self.emit_group(batch[k:j], names)
            k = j

    def emit_group(self, group, names):
        use = _expand_wanted(self.wanted, names)
        if not names:
            self.frames_bad(group, "'ITEM: ATOMS' names no columns", group[0].line - 1)
            return
        counts = [p.header.n_atoms for p in group]
        table = _parse_block(self._blob(group), names, use, sum(counts))
        if table is None and len(group) > 1:  # find the damaged frame one by one
            for p in group:
                yield from self.emit_group([p], names)
            return
        if table is None:
            p = group[0]
            blob = self._blob(group)
            problem = _diagnose_block(blob, names, p.line)
            if problem is not None:
                self.frames_bad(group, *problem)
                return
            table = _parse_block_slow(blob, names, use)  # valid, e.g. 'nan' values or odd spacing
        offsets = np.cumsum([0, *counts]).tolist()
        plain = _plain_columns(tuple(use), False) or ()
        # positions() once for the batch, shared by its frames (and their x, y, z): read-only, so that none
        # changes another's
        lab = _read_only(np.column_stack([table[c] for c in plain])) if plain else None
        sources = [(name, None, plain.index(name)) if name in plain else (name, _read_only(table[name]), None)
                   for name in use]
        for n, p in enumerate(group):
            h = p.header
            if h.units is not None:
                self.units = h.units
            a, b = offsets[n], offsets[n + 1]
            own = None if lab is None else lab[a:b]
            cols = MappingProxyType({name: own[:, k] if v is None else v[a:b] for name, v, k in sources})
            frame = _new_frame(h.step, h.time, h.box, cols, self.units, self.path, self.frames, h.n_atoms, own)
            self.frames += 1
            yield frame

    def frames_bad(self, group, reason, line):
        """A damaged atom block: raise, or (lenient) warn and drop its frame."""
        if self.strict:
            raise self.error(reason, line)
        self.warn(reason, line, f"skipping the frame at step {group[0].header.step}")

    def _blob(self, group):
        """The atom lines of a group of frames as one bytes object, each block ending in a newline."""
        buf, view = self.buf, memoryview(self.buf)
        pieces = [view[p.start:p.end] for p in group]  # views: join copies each block once
        for k, p in enumerate(group):
            if p.end > p.start and buf[p.end - 1] != 10:  # a last line without its newline (end of the file)
                pieces[k] = bytes(pieces[k]) + b"\n"
        return b"".join(pieces)


def _text_frames(stream, path, wanted, strict, chunk_bytes):
    return _TextReader(stream, path, wanted, strict, chunk_bytes).frames_iter()


# --------------------------------------------------------------------------- binary dumps


class _BinaryReader:
    """A LAMMPS binary dump read frame by frame (little-endian, 64-bit bigint)."""

    def __init__(self, stream, path, wanted, strict, names, chunk_bytes):
        self.stream, self.path, self.wanted, self.strict = stream, str(path), wanted, strict
        self.names = names
        self.chunk = chunk_bytes
        self.buf = memoryview(b"")  # the buffered bytes: a view of ``store``
        self.store = None
        self.pinned = False  # views of the buffer are alive (frame() is reading): need() must not overwrite it
        self.eof = False
        self.pos = 0
        self.offset = 0  # file offset of buf[0]
        self.frames = 0
        self.units = None
        self.box_cache = None
        self.layout = None  # of the last frame read alone, for batch()
        self.fixed = None  # (offsets, bytes) that repeat in every record of that layout
        self.skip = self.backoff = 0  # frames to read alone before the next batch() try, and the current backoff

    def need(self, n):
        """Make sure ``n`` bytes are buffered from ``pos``; False at end of file.

        The buffer is one bytearray of ``chunk`` bytes refilled in place (no fresh pages to
        fault in per chunk), except at the start of the file and for requests above a chunk
        (read to the size of what is there), and while :meth:`frame` holds views of it
        (``pinned``), when a new one is started.
        """
        have = len(self.buf) - self.pos
        if have >= n:
            return True
        if self.eof:
            return False
        size = max(self.chunk, n)
        store, rest = self.store, self.buf[self.pos:]
        self.offset += self.pos
        if self.pinned or self.offset == 0 or size > self.chunk:  # (a damaged size must not allocate what is not there)
            data = self.stream.read(size - have)
            self.eof = len(data) < size - have
            self.store, self.buf, self.pos = None, memoryview(bytes(rest) + data), 0
            return len(self.buf) >= n
        if store is None or len(store) < size:
            store = bytearray(size)
        store[:have] = bytes(rest) if store is self.store and self.pos < have else rest  # the ranges may overlap
        view = memoryview(store)
        got = self.stream.readinto(view[have:])
        self.eof = got < size - have
        self.store, self.buf, self.pos = store, view[:have + got], 0
        return len(self.buf) >= n

    def take(self, fmt):
        unpacker = _STRUCTS.get(fmt) or _STRUCTS.setdefault(fmt, struct.Struct(fmt))
        if not self.need(unpacker.size):
            raise EOFError
        values = unpacker.unpack_from(self.buf, self.pos)
        self.pos += unpacker.size
        return values

    def take_bytes(self, n):
        if n < 0 or n > 1 << 40 or not self.need(n):
            raise EOFError
        out = self.buf[self.pos:self.pos + n]
        self.pos += n
        return out

    def take_doubles(self, n):
        """``n`` little-endian doubles; a large block is read straight into its array, without copies."""
        if n > 1 << 37:
            raise EOFError
        have = len(self.buf) - self.pos
        if 8 * n <= have or 8 * n < self.chunk:
            return np.frombuffer(self.take_bytes(8 * n), dtype="<f8")
        out = np.empty(n, dtype="<f8")
        view = memoryview(out).cast("B")
        view[:have] = self.buf[self.pos:]
        self.offset += len(self.buf)
        self.buf, self.pos = memoryview(b""), 0
        got = have + self.stream.readinto(view[have:])
        if got < 8 * n:
            raise EOFError
        self.offset += got - have
        return out

    def error(self, reason, offset):
        return DumpFormatError(self.path, reason, offset=offset, frames_complete=self.frames)

    def frames_iter(self):
        while True:
            start = self.here()
            if not self.need(8):
                if len(self.buf) - self.pos or self.stream.damage:
                    self.fail(self.stream.damage or f"{len(self.buf) - self.pos} stray bytes at the end of the file",
                              start)
                return
            batch = self.batch()
            if batch:
                yield from batch
                continue
            try:
                frame = self.frame()
            except EOFError:
                self.fail("the last frame is truncated" + (f" ({self.stream.damage})" if self.stream.damage else ""),
                          start)
                return
            except _Bad as bad:
                self.fail(bad.reason, start + bad.pos)
                return
            self.frames += 1
            yield frame

    def fail(self, reason, offset):
        if self.strict:
            raise self.error(reason, offset)
        warnings.warn(f"{self.error(reason, offset)}; keeping the {self.frames} complete frames", DumpFormatWarning,
                      stacklevel=4)

    def here(self):
        """File offset of the next byte to read."""
        return self.offset + self.pos

    def frame(self):
        """The next frame, read on its own (its chunks may be views of the buffer until copied)."""
        try:
            return self._frame()
        finally:
            self.pinned = False

    def _frame(self):
        start = self.here()
        (step,) = self.take("<q")
        step_at = 0
        magic, revision = None, 1
        if step < 0:
            if -step > 64:
                raise _Bad(f"magic string length {-step} is implausible", 0)
            magic = bytes(self.take_bytes(-step)).decode("ascii", "replace")
            if not magic.startswith("DUMP"):
                raise _Bad(f"unknown binary dump magic {magic!r}", 8)
            endian, revision = self.take("<ii")
            if endian != 1:
                raise _Bad(f"endian flag {endian:#x}: the dump was written on a big-endian machine", 8 - step)
            step_at = self.here() - start
            (step,) = self.take("<q")
        n_atoms, triclinic = self.take("<qi")
        if n_atoms < 0 or n_atoms > 1 << 40:
            raise _Bad(f"number of atoms {n_atoms} is implausible (not a LAMMPS binary dump?)", self.here() - start - 12)
        if triclinic not in (0, 1, 2):
            raise _Bad(f"triclinic flag {triclinic} is not 0, 1 or 2", self.here() - start - 4)
        boundary_codes = self.take("<6i")
        box_at = self.here() - start
        numbers = self.take(("<6d", "<9d", "<12d")[triclinic])  # bounds; + tilt; or a, b, c and origin
        key = (boundary_codes, numbers)
        if self.box_cache is None or self.box_cache[0] != key:  # most dumps keep one box: build it once
            self.box_cache = (key, _binary_box(boundary_codes, numbers, triclinic))
        (size_one,) = self.take("<i")
        if not 0 < size_one < 10000:
            raise _Bad(f"{size_one} values per atom is implausible", self.here() - start - 4)
        units, time, names, time_at = None, None, self.names, None
        if magic is not None and revision > 1:
            (length,) = self.take("<i")
            if length:
                units = bytes(self.take_bytes(length)).decode("ascii", "replace")
            (has_time,) = self.take("<b")
            if has_time:
                time_at = self.here() - start
                (time,) = self.take("<d")
            (length,) = self.take("<i")
            names = _unique_names(bytes(self.take_bytes(length)).decode("ascii", "replace").split())
        if names is None:
            if size_one != len(_DUMP_ATOM_BINARY_COLUMNS):
                raise _Bad(f"an old-style binary dump with {size_one} columns: pass names=… (it stores none)", 0)
            names = _DUMP_ATOM_BINARY_COLUMNS
        names = tuple(names)
        if len(names) != size_one:
            raise _Bad(f"{len(names)} column names for {size_one} values per atom", 0)
        (n_chunks,) = self.take("<i")
        if n_chunks < 0:
            raise _Bad(f"{n_chunks} processor chunks", self.here() - start - 4)
        parts, total, segments = [], 0, []
        for _ in range(n_chunks):
            (n,) = self.take("<i")
            if n < 0 or n % size_one:
                raise _Bad(f"a chunk of {n} values is not a whole number of {size_one}-value atoms",
                           self.here() - start - 4)
            segments.append((self.here() - start, n // size_one))
            parts.append(self.take_doubles(n))
            self.pinned = True  # parts may be views of the buffer: the next need() must not overwrite it
            total += n
        if total != n_atoms * size_one:
            raise _Bad(f"frame at step {step} declares {n_atoms} atoms but holds {total // size_one}", 0)
        table = (parts[0] if len(parts) == 1 else np.concatenate(parts) if parts else np.empty(0)).reshape(
            n_atoms, size_one)
        if units is not None:
            self.units = units
        use = _expand_wanted(self.wanted, names)
        plain = _plain_columns(tuple(use), False)
        lab = _read_only(table[:, _index_or_slice([names.index(c) for c in plain])].copy()) if plain else None
        cols = {}
        for name in use:
            if plain and name in plain:
                cols[name] = lab[:, plain.index(name)]  # a view of the frame's positions
                continue
            values = table[:, names.index(name)]
            if _is_int(name):
                values, whole = _as_int64(values)
                if not whole.all():
                    raise _Bad(f"column {name} of the frame at step {step} holds values that are not integers", 0)
            cols[name] = _read_only(values.copy() if values.base is not None else values)
        layout = _BinaryLayout(self.here() - start, step_at, time_at, box_at, len(numbers), triclinic, boundary_codes,
                               tuple(segments), names, size_one, int(n_atoms))
        self.layout = None
        if start >= self.offset and n_atoms and layout.size <= self.chunk // 4:  # the record is in the buffer
            self.layout = layout
            self.fixed = layout.fixed_bytes(np.frombuffer(self.buf, np.uint8, count=layout.size,
                                                          offset=start - self.offset))
        return Frame(step, time, self.box_cache[1], MappingProxyType(cols), self.units, self.path, self.frames,
                     int(n_atoms), lab)

    def batch(self):
        """Frames laid out byte for byte like the last one, parsed together from the buffer.

        A serial LAMMPS run writes every frame of a dump with the same layout: only the
        step, the time and the box numbers change.  When the buffer holds several such
        records after the last frame read one by one (:meth:`frame`), their bytes are
        compared with that frame's (everything but the step, time and box) in one numpy
        operation, and their columns are cut out of the buffer for all of them at once.
        Returns the frames (possibly none: the caller then reads the next frame alone).
        """
        layout = self.layout
        if layout is None:
            return []
        if self.skip:  # the layouts kept changing: try again only every few frames
            self.skip -= 1
            return []
        count = (len(self.buf) - self.pos) // layout.size
        if count < 2:
            return []
        raw = np.frombuffer(self.buf, np.uint8, count=count * layout.size, offset=self.pos).reshape(count, layout.size)
        if not np.array_equal(raw[0, self.fixed[0]], self.fixed[1]):
            # the layout changed (MPI chunk sizes, a pour): back off, up to 64 frames read alone between tries
            self.layout, self.backoff = None, min(2 * self.backoff + 1, 64)
            self.skip = self.backoff
            return []
        self.backoff = 0
        same = np.all(raw[:, self.fixed[0]] == self.fixed[1], axis=1)
        count = count if same.all() else int(np.argmin(same))
        if count < 2:
            return []
        table = layout.values(self.buf, self.pos, count)  # (count, n_atoms, size_one), a view of the buffer
        use = _expand_wanted(self.wanted, layout.names)
        plain = _plain_columns(tuple(use), False) or ()
        sources = []  # (name, its (count, n_atoms) values or None for a position, its index in positions())
        for name in use:
            values = table[:, :, layout.names.index(name)]
            if _is_int(name):  # stop before the first frame with a bad integer: frame() reads it and names it
                values, whole = _as_int64(values)
                whole = whole.all(axis=1)
                if not whole.all():
                    count = int(np.argmin(whole))
                    if count < 2:
                        self.layout = None
                        return []
                    table = table[:count]
            sources.append((name, None, plain.index(name)) if name in plain else (name, values, None))
        lab = table[:, :, _index_or_slice([layout.names.index(c) for c in plain])] if plain else None
        steps = layout.field(self.buf, self.pos, count, layout.step_at, "<i8").tolist()
        times = ([None] * count if layout.time_at is None else
                 layout.field(self.buf, self.pos, count, layout.time_at, "<f8").tolist())
        numbers = layout.field(self.buf, self.pos, count, layout.box_at, "<f8", layout.box_len)
        boxes = self.batch_boxes(layout, numbers)
        self.pos += count * layout.size
        frames = []
        for i in range(count):
            # each frame gets its own arrays, as from frame(): a frame kept keeps neither its batch nor the buffer
            own = None if lab is None else _read_only(lab[i].copy())
            cols = {n: own[:, k] if v is None else _read_only(v[i].copy()) for n, v, k in sources}
            frames.append(_new_frame(steps[i], times[i], boxes[i], MappingProxyType(cols), self.units, self.path,
                                     self.frames + i, layout.n_atoms, own))
        self.frames += count
        return frames

    def batch_boxes(self, layout, numbers):
        """The Box of each record of a batch from its box numbers, shape (count, box_len); one Box while they repeat."""
        first = tuple(numbers[0].tolist())
        if self.box_cache[0] != (layout.boundary_codes, first):
            self.box_cache = ((layout.boundary_codes, first), _binary_box(layout.boundary_codes, first, layout.triclinic))
        if (numbers == numbers[0]).all():
            return [self.box_cache[1]] * len(numbers)
        boxes = []
        for row in numbers.tolist():
            key = (layout.boundary_codes, tuple(row))
            if self.box_cache[0] != key:
                self.box_cache = (key, _binary_box(layout.boundary_codes, key[1], layout.triclinic))
            boxes.append(self.box_cache[1])
        return boxes


class _BinaryLayout(typing.NamedTuple):
    """Where the parts of one binary frame record lie, in bytes from its start."""

    size: int
    step_at: int
    time_at: int | None
    box_at: int
    box_len: int  # doubles
    triclinic: int
    boundary_codes: tuple
    segments: tuple  # (offset of the doubles, atoms) per processor chunk
    names: tuple
    size_one: int
    n_atoms: int

    def fixed_bytes(self, template):
        """(byte offsets, their values) of the record that must repeat exactly: all but step, time, box, values."""
        where = _fixed_offsets(self)
        return where, template[where]

    def field(self, buf, offset, count, at, dtype, n=1):
        """One 8-byte field (or ``n`` of them) of the ``count`` records at ``buf[offset:]``: (count,) or (count, n)."""
        if n == 1:
            return np.ndarray((count,), dtype, buf, offset + at, (self.size,))
        return np.ndarray((count, n), dtype, buf, offset + at, (self.size, 8))

    def values(self, buf, offset, count):
        """The per-atom doubles of the ``count`` records at ``buf[offset:]``, a view of shape (count, n_atoms, size_one)."""
        parts = [np.ndarray((count, atoms, self.size_one), "<f8", buf, offset + at, (self.size, 8 * self.size_one, 8))
                 for at, atoms in self.segments]
        return parts[0] if len(parts) == 1 else np.concatenate(parts, axis=1)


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


_INT64_MIN, _INT64_MAX = np.iinfo(np.int64).min, np.iinfo(np.int64).max


def _index_or_slice(index):
    """A list of column indices as a slice when they are consecutive (a view instead of a copy)."""
    if index == list(range(index[0], index[0] + len(index))):
        return slice(index[0], index[0] + len(index))
    return index


@functools.lru_cache(maxsize=64)
def _fixed_offsets(layout):
    """Byte offsets of a record of ``layout`` that are neither step, time, box nor per-atom values."""
    varying = np.zeros(layout.size, dtype=bool)
    for at, length in ((layout.step_at, 8), (layout.time_at, 8), (layout.box_at, 8 * layout.box_len)):
        if at is not None:
            varying[at:at + length] = True
    for at, atoms in layout.segments:
        varying[at:at + 8 * atoms * layout.size_one] = True
    where = np.flatnonzero(~varying)
    where.flags.writeable = False
    return where


def _binary_box(boundary_codes, numbers, triclinic):
    """Box of a binary header: 6 bounds (orthogonal), + 3 tilts (triclinic), or a, b, c, origin (general)."""
    boundary = tuple(_BOUNDARY_CODES.get(a, "?") + _BOUNDARY_CODES.get(b, "?")
                     for a, b in zip(boundary_codes[::2], boundary_codes[1::2]))
    if triclinic == 2:
        m = np.array(numbers).reshape(4, 3)
        vectors, origin = m[:3].copy(), m[3].copy()
        corners = origin + np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)]) @ vectors
        bounds = np.stack([corners.min(axis=0), corners.max(axis=0)], axis=1)
        return Box(bounds, np.zeros(3), boundary, True, vectors, origin)
    bounds = np.array(numbers[:6]).reshape(3, 2)
    return Box(bounds, np.array(numbers[6:9]) if triclinic else np.zeros(3), boundary, bool(triclinic))


def _binary_frames(stream, path, wanted, strict, names, chunk_bytes):
    return _BinaryReader(stream, path, wanted, strict, names, chunk_bytes).frames_iter()


__all__ = ["AXES", "Box", "DumpFormatError", "DumpFormatWarning", "Frame", "expand_paths", "open_stream", "read",
           "read_frames"]
