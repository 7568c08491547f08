"""The LAMMPS binary dump reader (little-endian, 64-bit bigint), old and new headers.

The first frame, and any frame laid out unlike the one before, is read on its own
(:meth:`_BinaryReader.frame`); runs of frames laid out byte for byte like it, as a serial
run writes them, are parsed together straight from the buffer (:meth:`_BinaryReader.batch`).
A damaged frame raises :class:`DumpFormatError` naming its byte offset, or (``strict=False``)
warns and stops with the complete frames.
"""

from __future__ import annotations

import struct
import warnings
from types import MappingProxyType
from typing import Any

import numpy as np

from lmpgran.errors import DumpFormatError, DumpFormatWarning

from .binary_layout import _batch_boxes_plausible, _binary_box, _BinaryLayout, _implausible_box
from .columns import _as_int64, _expand_wanted, _is_int, _read_only, _unique_names
from .diagnose import _Bad
from .frame import Frame, _new_frame, _plain_columns

_STRUCTS: dict[str, struct.Struct] = {}
_DUMP_ATOM_BINARY_COLUMNS = ("id", "type", "xs", "ys", "zs")


def _index_or_slice(index):
    """A list of column indices as a slice when they are consecutive (a view instead of a copy)."""
    if index == list(range(index[0], index[0] + len(index))):
        return slice(index[0], index[0] + len(index))
    return index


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
        self.box_cache: Any = None  # (boundary codes and box numbers, their Box)
        self.layout = None  # of the last frame read alone, for batch()
        self.fixed: Any = None  # (offsets, bytes) that repeat in every record of that layout
        self.skip = self.backoff = 0  # frames to read alone before the next batch() try, and the current backoff

    # ----------------------------------------------------------------------- the buffer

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
        """The values of the struct format ``fmt`` at ``pos``, a tuple; EOFError at the end of the file."""
        unpacker = _STRUCTS.get(fmt) or _STRUCTS.setdefault(fmt, struct.Struct(fmt))
        if not self.need(unpacker.size):
            raise EOFError
        values = unpacker.unpack_from(self.buf, self.pos)
        self.pos += unpacker.size
        return values

    def take_bytes(self, n):
        """The next ``n`` bytes, a memoryview (of the buffer)."""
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
        view = out.data.cast("B")
        view[:have] = self.buf[self.pos:]
        self.offset += len(self.buf)
        self.buf, self.pos = memoryview(b""), 0
        got = have + self.stream.readinto(view[have:])
        if got < 8 * n:
            raise EOFError
        self.offset += got - have
        return out

    def here(self):
        """File offset of the next byte to read."""
        return self.offset + self.pos

    # ----------------------------------------------------------------------- frames

    def error(self, reason, offset):
        return DumpFormatError(self.path, reason, offset=offset, frames_complete=self.frames)

    def frames_iter(self):
        """Yield the frames of the file."""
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
        """Raise, or (lenient) warn and stop with the complete frames."""
        if self.strict:
            raise self.error(reason, offset)
        warnings.warn(f"{self.error(reason, offset)}; keeping the {self.frames} complete frames", DumpFormatWarning,
                      stacklevel=4)

    def frame(self):
        """The next frame, read on its own (its chunks may be views of the buffer until copied)."""
        try:
            return self._frame()
        finally:
            self.pinned = False

    def _frame(self):
        start = self.here()
        step, magic, revision, step_at = self._step(start)
        n_atoms, triclinic = self.take("<qi")
        if n_atoms < 0 or n_atoms > 1 << 40:
            raise _Bad(f"number of atoms {n_atoms} is implausible (not a LAMMPS binary dump?)",
                       self.here() - start - 12)
        if triclinic not in (0, 1, 2):
            raise _Bad(f"triclinic flag {triclinic} is not 0, 1 or 2", self.here() - start - 4)
        boundary_codes, box_at, box_len = self._box(start, triclinic)
        (size_one,) = self.take("<i")
        if not 0 < size_one < 10000:
            raise _Bad(f"{size_one} values per atom is implausible", self.here() - start - 4)
        units, time, time_at, names = self._units_time_names(start, magic is not None and revision > 1)
        names = self._column_names(names, size_one)
        table, segments = self._values(start, step, n_atoms, size_one)
        if units is not None:
            self.units = units
        cols, lab = self._columns(table, names, step)
        self._remember(_BinaryLayout(self.here() - start, step_at, time_at, box_at, box_len, triclinic, boundary_codes,
                                     segments, names, size_one, int(n_atoms)), start)
        return Frame(step, time, self.box_cache[1], MappingProxyType(cols), self.units, self.path, self.frames,
                     int(n_atoms), lab)

    def _step(self, start):
        """(step, magic string or None, revision, offset of the step in the record).

        Read from the new header's magic, then the step.
        """
        (step,) = self.take("<q")
        if step >= 0:
            return step, None, 1, 0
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
        return step, magic, revision, step_at

    def _box(self, start, triclinic):
        """Read the boundary codes and box numbers into ``box_cache``; (boundary codes, box offset, numbers)."""
        boundary_codes = self.take("<6i")
        box_at = self.here() - start
        numbers = self.take(("<6d", "<9d", "<12d")[triclinic])  # bounds; + tilt; or a, b, c and origin
        key = (boundary_codes, numbers)
        if self.box_cache is None or self.box_cache[0] != key:  # most dumps keep one box: build it once
            problem = _implausible_box(numbers, triclinic)
            if problem is not None:
                raise _Bad(f"{problem} (a damaged header?)", box_at)
            self.box_cache = (key, _binary_box(boundary_codes, numbers, triclinic))
        return boundary_codes, box_at, len(numbers)

    def _units_time_names(self, start, new_style):
        """(units, time, offset of the time, column names) of a revision 2 header; else the ``names`` given."""
        if not new_style:
            return None, None, None, self.names
        units = time = time_at = None
        (length,) = self.take("<i")
        if length:
            units = bytes(self.take_bytes(length)).decode("ascii", "replace")
        (has_time,) = self.take("<b")
        if has_time:
            time_at = self.here() - start
            (time,) = self.take("<d")
        (length,) = self.take("<i")
        names = _unique_names(bytes(self.take_bytes(length)).decode("ascii", "replace").split())
        return units, time, time_at, names

    @staticmethod
    def _column_names(names: tuple[str, ...] | None, size_one: int) -> tuple[str, ...]:
        """The column names as a tuple, ``id type xs ys zs`` for an old-style dump of 5 values per atom."""
        if names is None:
            if size_one != len(_DUMP_ATOM_BINARY_COLUMNS):
                raise _Bad(f"an old-style binary dump with {size_one} columns stores no column names: give them "
                           "(names=[…], or analyze --names id,type,x,y,z,…)", 0)
            names = _DUMP_ATOM_BINARY_COLUMNS
        names = tuple(names)
        if len(names) != size_one:
            raise _Bad(f"{len(names)} column names for {size_one} values per atom", 0)
        return names

    def _values(self, start, step, n_atoms, size_one):
        """The per-atom doubles of all processor chunks, shape (n_atoms, size_one), and (offset, atoms) per chunk."""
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
        return table, tuple(segments)

    def _columns(self, table, names, step):
        """The frame's columns (own, read-only arrays) from ``table``, and its positions (or None)."""
        use = _expand_wanted(self.wanted, names)
        plain = _plain_columns(tuple(use), False)
        lab = _read_only(table[:, _index_or_slice([names.index(c) for c in plain])].copy()) if plain else None
        cols = {}
        for name in use:
            if plain and name in plain:
                cols[name] = lab[:, plain.index(name)]  # type: ignore[index]  # (plain: lab is not None)
                continue
            values = table[:, names.index(name)]
            if _is_int(name):
                values, whole = _as_int64(values)
                if not whole.all():
                    raise _Bad(f"column {name} of the frame at step {step} holds values that are not integers", 0)
            cols[name] = _read_only(values.copy() if values.base is not None else values)
        return cols, lab

    def _remember(self, layout, start):
        """Keep the layout of the frame just read for :meth:`batch`, when its record is all in the buffer."""
        self.layout = None
        if start >= self.offset and layout.n_atoms and layout.size <= self.chunk // 4:
            self.layout = layout
            self.fixed = layout.fixed_bytes(np.frombuffer(self.buf, np.uint8, count=layout.size,
                                                          offset=start - self.offset))

    # ----------------------------------------------------------------------- batches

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
        numbers = layout.field(self.buf, self.pos, count, layout.box_at, "<f8", layout.box_len)
        count = _batch_boxes_plausible(numbers, layout.triclinic)  # stop before a damaged box: frame() names it
        if count < 2:
            self.layout = None
            return []
        numbers = numbers[:count]  # (the frames below are the first count; the arrays may hold more)
        steps = layout.field(self.buf, self.pos, count, layout.step_at, "<i8").tolist()
        times = ([None] * count if layout.time_at is None else
                 layout.field(self.buf, self.pos, count, layout.time_at, "<f8").tolist())
        boxes = self.batch_boxes(layout, numbers)
        self.pos += count * layout.size
        frames = []
        for i in range(count):
            # each frame gets its own arrays, as from frame(): a frame kept keeps neither its batch nor the buffer
            own = None if lab is None else _read_only(lab[i].copy())
            cols = {n: own[:, k] if v is None else _read_only(v[i].copy())  # type: ignore[index]  # (own: a position)
                    for n, v, k in sources}
            frames.append(_new_frame(steps[i], times[i], boxes[i], MappingProxyType(cols), self.units, self.path,
                                     self.frames + i, layout.n_atoms, own))
        self.frames += count
        return frames

    def batch_boxes(self, layout, numbers):
        """The Box of each record of a batch from its box numbers, shape (count, box_len); one Box while they repeat."""
        first = tuple(numbers[0].tolist())
        if self.box_cache[0] != (layout.boundary_codes, first):
            box = _binary_box(layout.boundary_codes, first, layout.triclinic)
            self.box_cache = ((layout.boundary_codes, first), box)
        if (numbers == numbers[0]).all():
            return [self.box_cache[1]] * len(numbers)
        boxes = []
        for row in numbers.tolist():
            key = (layout.boundary_codes, tuple(row))
            if self.box_cache[0] != key:
                self.box_cache = (key, _binary_box(layout.boundary_codes, key[1], layout.triclinic))
            boxes.append(self.box_cache[1])
        return boxes


def _binary_frames(stream, path, wanted, strict, names, chunk_bytes):
    """The frames of a binary dump (``stream``: a :class:`~lmpgran.io.dump.files._Peek`)."""
    return _BinaryReader(stream, path, wanted, strict, names, chunk_bytes).frames_iter()
