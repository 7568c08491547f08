"""Runs of text dump frames whose headers repeat but for the step: found, parsed and cut into Frames in bulk.

:class:`_RunReader` is the part of the text reader (:class:`~lmpgran.io.dump.text._TextReader`)
that handles them: :meth:`_RunReader.fast_run` finds a run with a few byte comparisons per frame
and no line counting; :meth:`_RunReader.start_run` joins its atom blocks with a sentinel line after
each and parses them (in a worker thread while the reader goes on); :meth:`_RunReader.finish_run`
checks that the sentinels are where the atom counts put them, and else sends the reader back to
the run's start to read it frame by frame.
"""

from __future__ import annotations

import concurrent.futures
import os
import typing
from types import MappingProxyType

import numpy as np

from .columns import _expand_wanted, _read_only
from .frame import Frame, _plain_columns
from .text_atoms import SENTINEL_ID, _parse_block
from .text_header import _Header


def _next_item(buf, start):
    """Offset of the next line starting with ``ITEM:`` at or after ``start``, or -1."""
    while True:
        i = buf.find(b"I", start)  # a one-byte search (memchr); numbers never hold an 'I'
        if i < 0 or (buf.startswith(b"ITEM:", i) and (i == 0 or buf[i - 1] == 10)):
            return i
        start = i + 1


class _Run(typing.NamedTuple):
    """Frames found by :meth:`_TextReader.fast_run`: the header of each repeats ``header`` but for its step.

    Their numbers of lines are not counted yet: :meth:`_TextReader.emit_run` checks them.
    """

    header: _Header  # the remembered header (its step is the first frame's)
    steps: list
    spans: list  # (start, end) of each frame's atom lines in the buffer
    start: int  # offset of the first frame's header
    line: int  # file line of the first frame's header


class _RunReader:
    """The run-handling methods of the text reader (it supplies ``buf``, ``pos``, ``line``, ``repeat`` …)."""

    def fast_run(self, batch_start, size):
        """The frames at ``pos`` whose headers repeat the remembered one but for the step: a _Run, or None.

        Per frame: two byte comparisons, the step, and a search for the next ``ITEM:``; the
        frame's lines are not counted (:meth:`finish_run` checks them).  Stops before anything
        else (a new header, blank lines, the end of the buffer, a batch of ``size`` bytes).
        Headers with ``ITEM: TIME`` or ``ITEM: UNITS`` are not remembered: such frames are read
        one by one (:meth:`~lmpgran.io.dump.text._TextReader.locate`).
        """
        tail, header = self.repeat
        buf, pos, length = self.buf, self.pos, len(tail)
        limit = batch_start + size
        steps, spans = [], []
        while pos < limit and buf.startswith(b"ITEM: TIMESTEP\n", pos):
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
        if len(steps) < 2 and not (steps and spans[0][1] - spans[0][0] > size // 4):
            return None  # (a small frame alone: the general path batches it with its neighbours)
        return _Run(header, steps, spans, self.pos, self.line)

    def emit_run(self, run):
        """The Frames of a _Run (a list), or None after rewinding to its start when its lines do not check out."""
        return self.finish_run(self.start_run(run), run)

    def start_run(self, run, worker=None):
        """Start parsing a _Run's atom lines: (table, or a future of it, or None; rows per frame; the columns read).

        With an ``id`` column a sentinel line follows each frame's atoms (rows per frame n + 1);
        without, each frame's lines are counted first (table None when they do not match).
        """
        names, n, k = run.header.names, run.header.n_atoms, len(run.steps)
        use = _expand_wanted(self.wanted, names)
        strings = self.strings_of(names, run.spans[0][0]) if n else frozenset()
        view = memoryview(self.buf)
        if n and "id" in names:
            sentinel = " ".join(str(SENTINEL_ID) if c == "id" else "0" for c in names).encode()
            eol = self.buf.find(b"\n", run.spans[0][0])
            sentinel += b" \n" if self.buf[eol - 1] == 32 else b"\n"
            pieces = [sentinel] * (2 * k)
            pieces[::2] = [view[a:b] for a, b in run.spans]
            job = (pieces, names, use, k * (n + 1), strings, np.arange(n, k * (n + 1), n + 1))
            stride = n + 1
        elif names and all(self.buf.count(b"\n", a, b) == n for a, b in run.spans):
            job, stride = ([view[a:b] for a, b in run.spans], names, use, k * n, strings, None), n
        else:
            return None, n, use
        # (the buffer is not refilled before finish_run: the pieces stay valid while the worker joins them)
        return (_join_and_parse(*job) if worker is None else worker.submit(_join_and_parse, *job)), stride, use

    def finish_run(self, started, run):
        """The Frames of a _Run from :meth:`start_run`'s result, or None after going back to the run's start."""
        table, stride, use = started
        table = table.result() if isinstance(table, concurrent.futures.Future) else table
        if table is None:
            self.pos, self.line, self.careful_until = run.start, run.line, run.spans[-1][1]
            return None
        return self.frames_of_run(run, table, stride, use)

    def frames_of_run(self, run, table, stride, use):
        """The Frames of a parsed _Run: its frames' rows lie ``stride`` apart, so each column is a (frames, atoms)
        view, whose rows are the frames' columns (no slicing per frame)."""
        k, n, h = len(run.steps), run.header.n_atoms, run.header
        plain = _plain_columns(use, False) or ()
        lab = table["\x00lab"].reshape(k, stride, len(plain))[:, :n] if plain else None
        rows = [lab[:, :, plain.index(c)] if c in plain else _read_only(table[c]).reshape(k, stride)[:, :n] for c in use]
        # each Frame's fields: a copy of one dict, its own four set (a third of the time of keyword arguments)
        template = {"step": 0, "time": h.time, "box": h.box, "columns": None, "units": self.units, "source": self.path,
                    "index": 0, "n_atoms": n, "lab": None}
        new, set_dict, proxy, first = object.__new__, object.__setattr__, MappingProxyType, self.frames
        frames = []
        per_frame = zip(*rows) if rows else [()] * k  # (no columns: a pass for the steps alone)
        for i, (step, own, values) in enumerate(zip(run.steps, lab if lab is not None else [None] * k, per_frame)):
            fields = template.copy()
            fields["step"], fields["index"], fields["lab"] = step, first + i, own
            fields["columns"] = proxy(dict(zip(use, values)))
            frame = new(Frame)
            set_dict(frame, "__dict__", fields)
            frames.append(frame)
        self.frames += k
        return frames


def _join_and_parse(pieces, names, use, n_lines, strings, sentinels):
    """:func:`~lmpgran.io.dump.text_atoms._parse_block` of the joined pieces, and the positions stacked
    (``table["\x00lab"]``); the join and the copies release the GIL, so the worker does them."""
    table = _parse_block(b"".join(pieces), names, use, n_lines, strings, sentinels)
    plain = _plain_columns(use, False)
    if table is not None and plain:
        table["\x00lab"] = _read_only(np.column_stack([table[c] for c in plain]))
    return table


_WORKER = {}


def _worker():
    """The thread that parses runs of frames while the reader finds the next ones: one per process (a forked
    child has none of its parent's threads, so it starts its own)."""
    pid = os.getpid()
    if pid not in _WORKER:
        _WORKER.clear()
        _WORKER[pid] = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="lmpgran-dump")
    return _WORKER[pid]
