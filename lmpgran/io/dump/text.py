"""The text dump reader: a buffer of whole frames at a time → :class:`~lmpgran.io.dump.frame.Frame`.

:meth:`_TextReader.scan` finds the headers (:mod:`.text_header`) and the extents of the
atom blocks of the complete frames in a chunk of the file; :meth:`_TextReader.emit` parses
the atom lines of all frames with the same columns in one call (:mod:`.text_atoms`).  A
damaged header or block raises :class:`DumpFormatError`, or (``strict=False``) warns and
goes on with the next frame.

Runs of frames whose headers repeat the last one but for the step (every frame of most
dumps) are found with a few byte comparisons per frame and no line counting (:mod:`.text_run`):
their blocks are parsed with a sentinel line after each, and the sentinels' places check each
frame's number of lines.  When they do not check out, the reader goes back to the run's start
and reads it frame by frame, counting lines, so that the error names the line.
"""

from __future__ import annotations

import collections
import re
import typing
import warnings
from types import MappingProxyType

import numpy as np

from lmpgran.errors import DumpFormatError, DumpFormatWarning

from .columns import _expand_wanted, _read_only, _string_columns
from .diagnose import _Bad, _diagnose_block
from .files import DumpNotice, _first_line
from .frame import _new_frame, _plain_columns
from .text_atoms import _count_byte, _parse_block, _parse_block_slow
from .text_header import _Header, _parse_header
from .text_run import _IN_FLIGHT, _next_item, _repeat_head, _Run, _RunReader

_NON_SPACE = re.compile(rb"\S")
_FRAME_START = re.compile(rb"(?m)^ITEM: (?:UNITS|TIME|TIMESTEP)\b")


class _Pending(typing.NamedTuple):
    """A complete frame found in the buffer, its atom lines not parsed yet."""

    header: _Header
    start: int  # offset of the atom lines in the buffer
    end: int
    line: int  # file line of the first atom line


# What stops a batch of frames at ``pos`` (_Stop.what)
_MORE = "more"  # the buffer ends before the frame does (reason: what to say when the file ends there)
_READ_ON = "read on"  # the atom lines may go on past the buffer
_DAMAGED = "damaged"
_TRUNCATED = "truncated"


class _Stop(typing.NamedTuple):
    """Why the buffer has no complete frame at ``pos``: one of _MORE, _READ_ON, _DAMAGED, _TRUNCATED."""

    what: str
    reason: str | None = None
    line: int | None = None


#: The buffer holds this many chunks, and a batch of frames is at most a chunk over this many.  Small batches
#: keep polars's threads busy (up to :data:`~lmpgran.io.dump.text_run._IN_FLIGHT` in the background) while the
#: reader finds the next ones; a larger buffer is emptied (every run parsed) before a refill less often.
#: Measured on the 100-atom bed dump: 2 MiB batches in a 32 MiB buffer read it about 20 % faster than 4 MiB
#: batches in 16 MiB (docs/speed.md).
BUFFER_CHUNKS = 4
BATCHES_PER_CHUNK = 4


class _TextReader(_RunReader):
    """One text dump being read: its buffer, line count and the frames done so far."""

    def __init__(self, stream, path, wanted, strict, chunk_bytes):
        self.stream, self.path, self.wanted, self.strict = stream, str(path), wanted, strict
        self.chunk = chunk_bytes
        self.buf = b""  # a bytearray refilled in place once reading starts (fresh buffers cost page faults)
        self.pos = 0
        self.line = 1  # file line number at self.pos
        self.eof = False
        self.frames = 0  # frames complete (yielded or about to be)
        self.units = None
        self.box_cache = None
        self.repeat = None  # (header bytes after the step line, the header they came with, timed)
        self.careful_until = 0  # buffer offset before which frames are read one by one (after a failed run)
        self.strings = {}  # column names → the columns among them that hold words (decided at the first atom line)
        if stream.data.lstrip()[:5] != b"ITEM:":
            raise DumpFormatError(self.path, f"not a LAMMPS dump: first line {_first_line(stream.data)!r}", line=1)
        eol = stream.data.find(b"\n")
        if eol > 0 and stream.data[eol - 1] == 13:
            warnings.warn(f"{self.path}: CRLF (Windows) line ends, read as LF", DumpNotice, stacklevel=4)

    def fill(self):
        """Drop consumed bytes and read on into the rest of the buffer; False at the end of the file.

        The buffer keeps its size of :data:`BUFFER_CHUNKS` chunks (the bytes after ``pos`` copied to its front, the
        rest of it read after them, so that batches are parsed while the next are found), growing
        only for a frame larger than a chunk, and is cut to what was read only at the end of the
        file.  (A buffer made anew costs its pages' faults: about 5 ms for 16 MiB.)
        """
        if self.eof:
            return False
        rest = len(self.buf) - self.pos
        size = max(BUFFER_CHUNKS * self.chunk, 2 * rest)
        store = self.buf if isinstance(self.buf, bytearray) and len(self.buf) >= size else bytearray(size)
        store[:rest] = self.buf[self.pos:]
        with memoryview(store) as view, view[rest:] as free:
            got = self.stream.readinto(free)
        if rest + got < len(store):  # the end of the file (or of what a damaged stream gives)
            del store[rest + got:]
            self.eof = True
        self.careful_until = max(0, self.careful_until - self.pos)
        self.buf, self.pos = store, 0
        return got > 0

    def error(self, reason, line):
        return DumpFormatError(self.path, reason, line=line, frames_complete=self.frames)

    def warn(self, reason, line, then):
        warnings.warn(f"{self.error(reason, line)}; {then}", DumpFormatWarning, stacklevel=5)

    def frames_iter(self):
        """Yield the frames of the file.

        The atom lines of each run of frames are parsed in polars's threads (a query in the
        background), up to :data:`_IN_FLIGHT` runs at once, while the next batch is found in the
        same buffer and the frames parsed before are yielded.  Frames come out in file order: a
        batch of other frames waits for every run before it, and the buffer is not refilled while
        runs are pending (a run whose lines do not check out is read again from its start, and the
        runs found after it are dropped).
        """
        pending: collections.deque[tuple] = collections.deque()  # (the parse under way, its run), oldest first
        while True:
            batch = self.scan(can_fill=not pending)
            if batch and len(batch) == 1 and batch[0].__class__ is _Run:  # most batches: one run
                pending.append((self.start_run(batch[0]), batch[0]))
                if len(pending) < _IN_FLIGHT:
                    continue  # find the next run while this one is parsed
                batch = []
            # the oldest run's frames (every run's before a batch of other frames, or at the end of the file)
            rewound = False
            while pending:
                done = self.finish_run(*pending.popleft())
                if done is None:  # the run did not check out: the reader went back to its start
                    pending.clear()
                    rewound = True
                    break
                yield from done
                if batch == []:
                    break
            if rewound or batch == []:
                continue
            if batch is None:
                return
            last = batch[-1] if batch[-1].__class__ is _Run else None
            yield from self.emit(batch[:-1] if last is not None else batch)
            if last is not None and self.pos >= last.spans[-1][1]:  # (emit did not go back)
                pending.append((self.start_run(last), last))

    # ----------------------------------------------------------------------- finding frames

    def scan(self, can_fill=True):
        """Headers and atom-block extents of the next complete frames in the buffer.

        Returns a non-empty list of _Pending and _Run, or None at the end of the file; with
        ``can_fill`` False (frames before these are still being parsed), only what the buffer
        holds, possibly an empty list, and no damage is acted on yet.
        """
        batch: list = []
        size = self.chunk // BATCHES_PER_CHUNK
        while True:
            if self.repeat is not None and self.pos >= self.careful_until:
                run = self.fast_run(batch[0].start if batch else self.pos, size)
                if run is not None:
                    batch.append(run)
                    self.line = run.line + len(run.steps) * (run.header.lines + run.header.n_atoms)
                    self.pos = run.spans[-1][1]
                    if self.pos - batch[0].start > size:
                        return batch
                    continue
            found = self.locate()
            if found.__class__ is _Pending:
                batch.append(found)
                self.line = found.line + found.header.n_atoms
                self.pos = found.end
                if found.end - batch[0].start > size:
                    return batch
                continue
            if batch or not can_fill:
                return batch  # emit the complete frames first
            what, reason, line = found
            if what == _DAMAGED:
                self.damaged(reason, line)
            elif what == _TRUNCATED:
                self.truncated(reason, line)
                return None
            elif not self.fill() and what != _READ_ON:  # the end of the file
                reason = reason or self.stream.damage
                if reason:
                    self.truncated(reason, self.line)
                return None

    def locate(self):
        """The frame at ``pos`` (past white space) if the buffer holds all of it: a _Pending, else a _Stop.

        Keeps the box and the header of a frame for the next frames, which usually repeat them.
        """
        hit = _NON_SPACE.search(self.buf, self.pos)
        if hit is None:  # only white space left in the buffer (at the end of the file: only a damaged stream to say)
            return _Stop(_MORE)
        if hit.start() != self.pos:
            self.line += self.buf.count(b"\n", self.pos, hit.start())
            self.pos = hit.start()
        try:
            parsed = self.repeated_header() or _parse_header(self.buf, self.pos, self.line, self.box_cache)
        except _Bad as bad:
            return _Stop(_DAMAGED, bad.reason, bad.pos)
        if parsed is None:  # header not all in the buffer
            return _Stop(_MORE, "the file ends inside a frame header")
        header, box_text = parsed
        if box_text is not None:
            self.box_cache = (box_text, header.box)
            self.remember_header(header)
        return self.atom_block(header)

    def atom_block(self, header):
        """The frame of ``header`` with the extent of its atom lines (a _Pending), or a _Stop."""
        start = header.end
        nxt = _next_item(self.buf, start)
        if nxt < 0 and not self.eof:
            return _Stop(_READ_ON)
        first_line = self.line + (header.lines or self.buf.count(b"\n", self.pos, start))
        end = len(self.buf) if nxt < 0 else nxt
        block_lines = _count_byte(self.buf, None, 10, start, end)
        if end > start and self.buf[end - 1] != 10:
            block_lines += 1  # a last line without its newline
        if block_lines != header.n_atoms:
            atoms_end = self._nth_line_end(start, header.n_atoms)
            if not (block_lines > header.n_atoms and _NON_SPACE.search(self.buf, atoms_end, end) is None):
                return self.miscounted(header, block_lines, first_line, at_end=nxt < 0)
            end = atoms_end  # blank lines after the atoms
        return _Pending(header, start, end, first_line)

    @staticmethod
    def miscounted(header: _Header, block_lines: int, first_line: int, at_end: bool) -> _Stop:
        """The _Stop of a block with another number of lines than the header's atoms."""
        if at_end and block_lines < header.n_atoms:
            return _Stop(_TRUNCATED, f"the last frame (step {header.step}) is truncated: {block_lines} of "
                                     f"{header.n_atoms} atom lines", first_line + block_lines)
        return _Stop(_DAMAGED, f"frame at step {header.step} declares {header.n_atoms} atoms but has "
                               f"{block_lines} atom lines before the next ITEM", first_line)

    def remember_header(self, header):
        """Keep the part of a header after its step line, which the next frames usually repeat.

        Headers of the usual layout (:data:`~lmpgran.io.dump.text_header._FAST_HEADER`) may
        start with ``ITEM: UNITS`` (the first frame's) and ``ITEM: TIME``: the next frames are
        then expected to start with ``ITEM: TIME`` and its line.
        """
        self.repeat = None
        buf, pos = self.buf, self.pos
        at = buf.find(b"ITEM: TIMESTEP\n", pos, header.end) if header.lines else pos  # (lines: the fast pattern's)
        if at < 0 or not buf.startswith(b"ITEM: TIMESTEP\n", at):
            return
        timed = at > pos and header.time is not None and buf.find(b"ITEM: TIME\n", pos, at) >= 0
        if at > pos and not timed:
            return
        step_end = buf.find(b"\n", at + 15) + 1
        if 0 < step_end < header.end:
            tail = bytes(buf[step_end:header.end])
            lines = 2 + tail.count(b"\n") + 2 * timed  # the header lines of the frames that repeat it
            self.repeat = (tail, header._replace(units=None, lines=lines), timed)

    def repeated_header(self):
        """The header at ``pos`` if it repeats the remembered one but for its step (and time), else None.

        Two byte comparisons and one int() instead of the header pattern: on dumps of small
        frames the header costs about as much as the atoms.
        """
        if self.repeat is None:
            return None
        tail, header, timed = self.repeat
        head = _repeat_head(self.buf, self.pos, tail, timed)
        if head is None:
            return None  # (the pattern names any damage)
        step, time, end = head
        return header._replace(step=step, time=time if timed else header.time, end=end), None

    def _nth_line_end(self, start, n):
        """Offset just past the n-th newline from ``start`` (or the buffer end)."""
        end = start
        for _ in range(n):
            end = self.buf.find(b"\n", end) + 1
            if end == 0:
                return len(self.buf)
        return end

    # ----------------------------------------------------------------------- damage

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

    def frames_bad(self, group, reason, line):
        """A damaged atom block: raise, or (lenient) warn and drop its frame."""
        if self.strict:
            raise self.error(reason, line)
        self.warn(reason, line, f"skipping the frame at step {group[0].header.step}")

    # ----------------------------------------------------------------------- parsing atoms

    def emit(self, batch):
        """Parse the atom lines of a batch, one call per run of equal columns, and yield Frames."""
        k = 0
        while k < len(batch):
            if batch[k].__class__ is _Run:
                frames = self.emit_run(batch[k])
                if frames is None:  # a line too many or too few somewhere: read the rest again, one by one
                    return
                yield from frames
                k += 1
                continue
            names = batch[k].header.names
            j = k
            while j < len(batch) and batch[j].__class__ is _Pending and batch[j].header.names == names:
                j += 1
            yield from self.emit_group(batch[k:j], names)
            k = j

    def strings_of(self, names, start):
        """The columns of ``names`` that hold words, decided at the first atom line (at ``start``) read with them."""
        known = self.strings.get(names)
        if known is None:
            eol = self.buf.find(b"\n", start)
            known = self.strings[names] = _string_columns(names, self.buf[start:eol if eol >= 0 else None].split())
        return known

    def emit_group(self, group, names):
        """Yield the Frames of a run of frames with the same columns ``names``, parsed together."""
        use = _expand_wanted(self.wanted, names)
        if not names:
            self.frames_bad(group, "'ITEM: ATOMS' names no columns", group[0].line - 1)
            return
        counts = [p.header.n_atoms for p in group]
        first = next((p for p in group if p.header.n_atoms), None)
        strings = self.strings_of(names, first.start) if first is not None else frozenset()
        table = _parse_block(self._blob(group), names, use, sum(counts), strings)
        if table is None and len(group) > 1:  # find the damaged frame one by one
            for p in group:
                yield from self.emit_group([p], names)
            return
        if table is None:
            p = group[0]
            blob = self._blob(group)
            problem = _diagnose_block(blob, names, p.line, strings)
            if problem is not None:
                self.frames_bad(group, *problem)
                return
            table = _parse_block_slow(blob, names, use, strings)  # valid, e.g. '1.0' ids or odd spacing
        offsets = np.cumsum([0, *counts]).tolist()
        yield from self.frames_of([(p.header.step, offsets[i], p.header) for i, p in enumerate(group)], table, use)

    def frames_of(self, places, table, use):
        """Frames cut out of a parsed ``table``: ``places`` holds (step, first row, header) per frame.

        The frames share the table's arrays (read-only) and one positions() array, of which
        their x, y, z are views.
        """
        plain = _plain_columns(use, False) or ()
        lab = _read_only(np.column_stack([table[c] for c in plain])) if plain else None
        sources = [(name, None, plain.index(name)) if name in plain else (name, _read_only(table[name]), None)
                   for name in use]
        frames = []
        for step, a, h in places:
            if h.units is not None:
                self.units = h.units
            n = h.n_atoms
            own = None if lab is None else lab[a:a + n]
            cols = MappingProxyType({name: own[:, k] if v is None else v[a:a + n]  # type: ignore[index]  # (a position)
                                     for name, v, k in sources})
            frames.append(_new_frame(step, h.time, h.box, cols, self.units, self.path, self.frames, n, own))
            self.frames += 1
        return frames

    def _blob(self, group):
        """The atom lines of a group of frames as one bytes object, each block ending in a newline."""
        buf, view = self.buf, memoryview(self.buf)
        pieces: list[bytes | memoryview] = [view[p.start:p.end] for p in group]  # views: join copies each block once
        for k, p in enumerate(group):
            if p.end > p.start and buf[p.end - 1] != 10:  # a last line without its newline (end of the file)
                pieces[k] = bytes(pieces[k]) + b"\n"
        return b"".join(pieces)


def _text_frames(stream, path, wanted, strict, chunk_bytes):
    """The frames of a text dump (``stream``: a :class:`~lmpgran.io.dump.files._Peek`)."""
    return _TextReader(stream, path, wanted, strict, chunk_bytes).frames_iter()
