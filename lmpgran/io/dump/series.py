"""The order of a trajectory in several files or parts: files by their first step, and steps that go back.

A shell glob hands files over in lexicographic order (``dump.0``, ``dump.100``, ``dump.1000``,
``dump.50``); :func:`in_step_order` sorts them by the first step each holds.  Within and across
files a step may repeat (a dump appended to after a ``change_box`` writes its step again) or go
back (a run restarted from an earlier restart file appends to the same dump):
:class:`_StepFilter` warns, and keeps the first frame of each step (``dedupe="first"``), the
last (``"last"``: the frames a restart wrote again replace the earlier ones), or all (None).
"""

from __future__ import annotations

import re
import struct
import typing
import warnings
from pathlib import Path

import numpy as np

from lmpgran.errors import DumpFormatWarning

from .files import DumpNotice, _is_binary, _peek, open_stream

#: What ``dedupe`` may be.
DEDUPE = ("first", "last", None)
_EMPTY = "empty"
_TEXT_STEP = re.compile(rb"(?m)^ITEM: TIMESTEP[ \t\r]*\n[ \t]*(-?\d+)")


def first_step(path: str) -> int | str | None:
    """The first step of a dump, ``"empty"`` for an empty file, or None when the first bytes do not say.

    Raises
    ------
    MissingDecompressorError
        A zstd file without the ``zstandard`` package.
    """
    with open_stream(path) as stream:
        data = _peek(stream, 1 << 16).data
    if not data.strip():
        return _EMPTY
    if not _is_binary(data):
        found = _TEXT_STEP.search(data)
        return int(found.group(1)) if found else None
    (first,) = struct.unpack_from("<q", data)
    if first >= 0:
        return first
    at = 8 - first + 8  # past the magic string, the endian flag and the revision
    return struct.unpack_from("<q", data, at)[0] if -first <= 64 and len(data) >= at + 8 else None


def in_step_order(files: typing.Sequence[str]) -> list[str]:
    """The files of a series sorted by their first step, empty files left out with a warning.

    Files whose first step cannot be read keep their order after the others (reading them
    says what is wrong).  Warns (:class:`DumpNotice`) when the order given was not step order.

    Parameters
    ----------
    files : sequence of str

    Returns
    -------
    list of str
    """
    if len(files) < 2:
        return list(files)
    keyed = []
    for k, path in enumerate(files):
        step = first_step(path)
        if step == _EMPTY:
            warnings.warn(f"{path}: the file is empty (no frames); left out of the series", DumpFormatWarning,
                          stacklevel=3)
            continue
        keyed.append((step is None, step or 0, k, path, step))
    ordered = sorted(keyed)
    if [k for _, _, k, _, _ in ordered] != sorted(k for _, _, k, _, _ in ordered):
        shown = ", ".join(f"{Path(p).name} ({s})" for _, _, _, p, s in ordered[:6]) + (" …" if len(ordered) > 6 else "")
        warnings.warn(f"{len(ordered)} files given out of step order, read by their first steps: {shown}", DumpNotice,
                      stacklevel=3)
    return [p for _, _, _, p, _ in ordered]


def kept_last(steps: typing.Sequence[int] | np.ndarray) -> np.ndarray:
    """Which frames ``dedupe="last"`` keeps, from the steps of a whole series in reading order.

    A frame is kept when every frame after it has a higher step (the frames a restart wrote
    again, and the first of a repeated step, are superseded).  Shape (n_frames,) of bool.
    """
    order = np.asarray(steps, dtype=np.int64)
    if order.size == 0:
        return np.zeros(0, dtype=bool)
    later_min = np.minimum.accumulate(order[::-1])[::-1]
    keep = np.ones(order.size, dtype=bool)
    keep[:-1] = order[:-1] < later_min[1:]
    return keep


class _StepFilter:
    """Frames of a series in reading order, with a warning per file where steps repeat or go back.

    Parameters
    ----------
    dedupe : {"first", "last", None}
    keep : ndarray of bool or None
        For ``"last"``: :func:`kept_last` of the whole series.
    """

    def __init__(self, dedupe, keep=None):
        if dedupe not in DEDUPE:
            raise ValueError(f"dedupe = {dedupe!r}: must be 'first', 'last' or None")
        self.dedupe, self.keep = dedupe, keep
        self.highest = None  # highest step seen so far in the series
        self.index = 0  # frames of the series seen so far

    def frames(self, frames, path):
        """Yield the frames of one file that ``dedupe`` keeps; warn once at the end of the file."""
        first_back, dropped, highest = None, 0, self.highest
        if self.keep is None and self.dedupe is not None:  # the usual case, per frame one comparison
            for frame in frames:
                if highest is None or frame.step > highest:
                    highest = frame.step
                    yield frame
                    continue
                first_back = first_back or (highest, frame.step, frame.index)
                dropped += 1
            self.highest = highest
            if first_back is not None:
                self.warn(path, first_back, dropped)
            return
        for frame in frames:
            index, self.index = self.index, self.index + 1
            back = self.highest is not None and frame.step <= self.highest
            if not back:
                self.highest = frame.step
            elif first_back is None:
                first_back = (self.highest, frame.step, frame.index)
            if self.keep is not None and not self.keep[index]:
                dropped += 1
                continue
            yield frame
        if first_back is not None:
            self.warn(path, first_back, dropped)

    def warn(self, path, first_back, dropped):
        before, step, index = first_back
        what = (f"step {step} repeats" if step == before else f"steps go back from {before} to {step}")
        kept = {"first": f"kept the first frame of each step, left out {dropped}",
                "last": f"kept the frames written last, left out {dropped} written before",
                None: "kept every frame (dedupe=None)"}[self.dedupe]
        warnings.warn(f"{path}: {what} at frame {index} of the file; {kept}", DumpFormatWarning, stacklevel=4)
