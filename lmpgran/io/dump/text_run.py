"""Runs of text dump frames whose headers repeat but for the step: found, parsed and cut into Frames in bulk.

:class:`_RunReader` is the part of the text reader (:class:`~lmpgran.io.dump.text._TextReader`)
that handles them: :meth:`_RunReader.fast_run` finds a run with a few byte comparisons per frame
and no line counting; :meth:`_RunReader.start_run` joins its atom blocks with a sentinel line after
each and starts parsing them (in polars's threads, while the reader goes on); :meth:`_RunReader.finish_run`
checks that the sentinels are where the atom counts put them, and else sends the reader back to
the run's start to read it frame by frame.
"""

from __future__ import annotations

import typing
from typing import Any

import numpy as np

from .columns import _expand_wanted, _read_only
from .frame import Frame, _plain_columns, _RowColumns
from .text_atoms import SENTINEL_ID, start_block
from .text_header import _Header


def _next_item(buf, start):
    """Offset of the next line starting with ``ITEM:`` at or after ``start``, or -1."""
    while True:
        i = buf.find(b"I", start)  # a one-byte search (memchr); numbers never hold an 'I'
        if i < 0 or (buf.startswith(b"ITEM:", i) and (i == 0 or buf[i - 1] == 10)):
            return i
        start = i + 1


class _Run(typing.NamedTuple):
    """Frames found by :meth:`_TextReader.fast_run`, whose headers repeat ``header`` but for the step.

    (And but for the time, for dumps with ``ITEM: TIME``.)  Their numbers of lines are not counted yet:
    :meth:`_TextReader.emit_run` checks them.
    """

    header: _Header  # the remembered header (its step is the first frame's)
    steps: list
    spans: list  # (start, end) of each frame's atom lines in the buffer
    start: int  # offset of the first frame's header
    line: int  # file line of the first frame's header
    times: list | None = None  # each frame's ITEM: TIME (None: the dump has none)


#: Runs of frames parsed at once (polars's queries in the background) while the reader goes on.
_IN_FLIGHT = 8

_TIME = b"ITEM: TIME\n"
_TIMESTEP = b"ITEM: TIMESTEP\n"


def _repeat_head(buf, pos, tail, timed):
    """(step, time, offset of the first atom line) of the frame at ``pos`` if its header repeats; else None.

    It repeats when it is ``ITEM: TIME`` and its line (when ``timed``), ``ITEM: TIMESTEP`` and its line, then
    ``tail``.
    """
    time = None
    if timed:
        if not buf.startswith(_TIME, pos):
            return None
        eol = buf.find(b"\n", pos + 11) + 1
        if eol <= 0:
            return None
        try:
            time = float(buf[pos + 11:eol])
        except ValueError:
            return None  # the header pattern names the damage
        pos = eol
    if not buf.startswith(_TIMESTEP, pos):
        return None
    step_end = buf.find(b"\n", pos + 15) + 1
    if step_end <= 0 or not buf.startswith(tail, step_end):
        return None
    try:
        step = int(buf[pos + 15:step_end])
    except ValueError:
        return None
    return step, time, step_end + len(tail)


class _RunReader:
    """The run-handling methods of the text reader (it supplies ``buf``, ``pos``, ``line``, ``repeat`` …).

    ``repeat`` is (the header bytes after the step line, the header they came with, whether each header
    starts with ``ITEM: TIME`` and its line).
    """

    # supplied by the text reader
    buf: bytes | bytearray
    pos: int
    line: int
    frames: int
    careful_until: int
    repeat: Any
    wanted: Any
    units: str | None
    path: str

    def strings_of(self, names, start):
        """The columns of ``names`` that hold words (the text reader's)."""
        raise NotImplementedError

    def fast_run(self, batch_start, size):
        """The frames at ``pos`` whose headers repeat the remembered one but for the step: a _Run, or None.

        Per frame: two byte comparisons, the step, and a search for the next ``ITEM:`` (with
        ``ITEM: TIME``: one comparison and the time more); the frame's lines are not counted
        (:meth:`finish_run` checks them).  Stops before anything else (a new header, blank
        lines, the end of the buffer, a batch of ``size`` bytes).  A header with ``ITEM: UNITS``
        (written once, in the first frame) is not repeated: that frame is read alone
        (:meth:`~lmpgran.io.dump.text._TextReader.locate`).
        """
        tail, header, timed = self.repeat
        if timed:
            return self.fast_timed_run(batch_start, size)
        buf, pos, length = self.buf, self.pos, len(tail)
        limit = batch_start + size
        steps, spans = [], []
        while pos < limit and buf.startswith(_TIMESTEP, pos):
            step_end = buf.find(b"\n", pos + 15) + 1
            if step_end <= 0 or not buf.startswith(tail, step_end):
                break
            start = step_end + length
            end = _next_item(buf, start)
            if end < 0 or (end > start and buf[end - 2] == 10):
                break  # the buffer may end inside the block; or blank lines (counted one by one)
            try:
                steps.append(int(buf[pos + 15:step_end]))
            except ValueError:
                break
            spans.append((start, end))
            pos = end
        return self.as_run(header, steps, spans, size)

    def fast_timed_run(self, batch_start, size):
        """:meth:`fast_run` for frames whose headers start with ``ITEM: TIME`` (``dump_modify time yes``)."""
        tail, header, _ = self.repeat
        buf, pos, limit = self.buf, self.pos, batch_start + size
        steps, spans, times = [], [], []
        while pos < limit:
            head = _repeat_head(buf, pos, tail, True)
            if head is None:
                break
            end = _next_item(buf, head[2])
            if end < 0 or (end > head[2] and buf[end - 2] == 10):
                break
            steps.append(head[0])
            times.append(head[1])
            spans.append((head[2], end))
            pos = end
        return self.as_run(header, steps, spans, size, times)

    def as_run(self, header, steps, spans, size, times=None):
        """The _Run of the frames found at ``pos``, or None for fewer than two (unless the one is large)."""
        if len(steps) < 2 and not (steps and spans[0][1] - spans[0][0] > size // 4):
            return None  # (a small frame alone: the general path batches it with its neighbours)
        return _Run(header, steps, spans, self.pos, self.line, times)

    def emit_run(self, run):
        """The Frames of a _Run (a list), or None after rewinding to its start when its lines do not check out."""
        return self.finish_run(self.start_run(run), run)

    def start_run(self, run):
        """Start parsing a _Run's atom lines: (the parse under way, or None; rows per frame; the columns read).

        With an ``id`` column a sentinel line follows each frame's atoms (rows per frame n + 1);
        without, each frame's lines are counted first (table None when they do not match).
        """
        names, n, k = run.header.names, run.header.n_atoms, len(run.steps)
        use = _expand_wanted(self.wanted, names)
        strings = self.strings_of(names, run.spans[0][0]) if n else frozenset()
        view = memoryview(self.buf)
        job: tuple[Any, ...]
        if n and "id" in names:
            sentinel = " ".join(str(SENTINEL_ID) if c == "id" else "0" for c in names).encode()
            eol = self.buf.find(b"\n", run.spans[0][0])
            sentinel += b" \n" if self.buf[eol - 1] == 32 else b"\n"
            pieces: list[bytes | memoryview] = [sentinel] * (2 * k)
            pieces[::2] = [view[a:b] for a, b in run.spans]
            job = (pieces, names, use, k * (n + 1), strings, np.arange(n, k * (n + 1), n + 1))
            stride = n + 1
        elif names and all(self.buf.count(b"\n", a, b) == n for a, b in run.spans):
            job, stride = ([view[a:b] for a, b in run.spans], names, use, k * n, strings, None), n
        else:
            return None, n, use
        return start_block(*job), stride, use

    def finish_run(self, started, run):
        """The Frames of a _Run from :meth:`start_run`'s result, or None after going back to the run's start."""
        parse, stride, use = started
        table = None if parse is None else parse.result()
        if table is None:
            self.pos, self.line, self.careful_until = run.start, run.line, run.spans[-1][1]
            return None
        return self.frames_of_run(run, table, stride, use)

    def frames_of_run(self, run, table, stride, use):
        """The Frames of a parsed _Run.

        Its frames' rows lie ``stride`` apart, so each column is a (frames, atoms) view, and a frame's columns are
        a :class:`~lmpgran.io.dump.frame._RowColumns` of its row (no slicing per frame but of its positions).
        """
        k, n, h = len(run.steps), run.header.n_atoms, run.header
        plain = _plain_columns(use, False) or ()
        stacked = _read_only(np.column_stack([table[c] for c in plain])).reshape(k, stride, len(plain))[:, :n] \
            if plain else np.empty((k, 0, 0))
        rows = {c: stacked[:, :, plain.index(c)] if c in plain else _read_only(table[c]).reshape(k, stride)[:, :n]
                for c in use}
        lab = stacked if plain else None
        # each Frame's fields: a copy of one dict, its own few set (a third of the time of keyword arguments)
        template = {"step": 0, "time": h.time, "box": h.box, "columns": None, "units": self.units, "source": self.path,
                    "index": 0, "n_atoms": n, "lab": None}
        new, set_dict, first = object.__new__, object.__setattr__, self.frames
        frames = []
        labs = lab if lab is not None else [None] * k
        for i, (step, own) in enumerate(zip(run.steps, labs)):
            columns = new(_RowColumns)  # (what _row_columns does, inlined)
            columns._rows, columns._index = rows, i
            fields = template.copy()
            fields["step"], fields["index"], fields["lab"], fields["columns"] = step, first + i, own, columns
            frame = new(Frame)
            set_dict(frame, "__dict__", fields)
            frames.append(frame)
        if run.times is not None:
            for frame, time in zip(frames, run.times):
                frame.__dict__["time"] = time
        self.frames += k
        return frames
