"""Progress bars: the one setting (:class:`Progress`) and the one place a tqdm bar is built (:func:`bar`).

Every part of lmpgran that shows progress (a run's cycles, a sweep's runs, the frames of a dump
being read, the frames of a movie being written) takes a :class:`Progress` (or a bool, which
:meth:`Progress.of` turns into one) and builds its bar here.  Messages are not progress: the
library logs them through :mod:`logging` (``logging.getLogger(__name__)``), and the command line
decides where they go.

>>> Progress.of(False).bars, Progress().for_run(line=2, label="a1b2 Γ=2").bars
(False, False)
>>> Progress(run_bars=True).for_run(line=2, label="a1b2 Γ=2")
Progress(bars=True, run_bars=False, line=2, label='a1b2 Γ=2')
"""

from __future__ import annotations

import dataclasses
import threading
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Progress:
    """How much progress a call shows on the terminal (stderr).

    Attributes
    ----------
    bars : bool
        Show progress bars at all (the command line's ``-q`` turns them off).
    run_bars : bool
        In a sweep, also one bar per run under the sweep's bar (local worker pool only).
    line : int or None
        The terminal line of this bar, counted from the first bar's (None: the next free one; several
        bars at once each need one).
    label : str or None
        Text in front of the bar (None: the caller's own).
    """

    bars: bool = True
    run_bars: bool = False
    line: int | None = None
    label: str | None = None

    @classmethod
    def of(cls, value: Progress | bool | None) -> Progress:
        """``value`` as a Progress: a Progress itself, True (bars) or False/None (no bars)."""
        if isinstance(value, Progress):
            return value
        return cls(bars=bool(value))

    def for_run(self, line: int | None, label: str | None) -> Progress:
        """The setting of one run of a sweep: its bar shown only with ``run_bars``, on ``line``, after ``label``."""
        return dataclasses.replace(self, bars=self.bars and self.run_bars, run_bars=False, line=line, label=label)


#: No bars anywhere.
QUIET = Progress(bars=False)


def bar(progress: Progress | bool | None, *, total: int | None = None, unit: str = "it", desc: str | None = None,
        iterable: Iterable[Any] | None = None, initial: int = 0, leave: bool = True, when_terminal: bool = False) -> Any:
    """A tqdm progress bar, on stderr, shown as ``progress`` says.

    Parameters
    ----------
    progress : Progress, bool or None
        The setting; its ``label`` and ``line``, when given, replace ``desc`` and the bar's position.
    total : int or None
        Units to go (None: unknown, or the length of ``iterable``).
    unit : str
        What is counted ("cycle", "run", "frame").
    desc : str or None
        Text in front of the bar.
    iterable : iterable or None
        Items to wrap (the bar counts them as they are taken).
    initial : int
        Units already done.
    leave : bool
        Keep the bar on the terminal when it is closed.
    when_terminal : bool
        Show it only when stderr is a terminal.

    Returns
    -------
    tqdm.tqdm
        The bar (iterate over it when ``iterable`` is given; close it, or use it as a context manager).
    """
    from tqdm import tqdm

    setting = Progress.of(progress)
    disable = None if (setting.bars and when_terminal) else not setting.bars
    return tqdm(iterable, total=total, unit=unit, desc=setting.label or desc, initial=initial, leave=leave,
                position=setting.line, disable=disable)


def write(line: str) -> None:
    """Print ``line`` on stdout above the bars shown (the command line's way to print while bars run)."""
    from tqdm import tqdm

    tqdm.write(line)


def use_thread_lock() -> None:
    """Make this process's bars share a thread lock instead of tqdm's default multiprocessing lock.

    tqdm's default lock holds a POSIX semaphore that the multiprocessing resource tracker records; a
    worker process killed (SIGSEGV, SIGKILL) before it exits cannot release it, and the tracker reports
    it as leaked when the sweep ends.  A worker's bars need no lock shared with other processes.
    """
    from tqdm import tqdm

    tqdm.set_lock(threading.RLock())
