"""Stopping cleanly on SIGINT and SIGTERM.

A first SIGINT (Ctrl-C, to the whole process group or to the parent alone) or SIGTERM (what
SLURM and PBS send at the wall time) sets a flag; a run checks it between chunks of its
vibration and stops with :class:`lmpgran.errors.RunInterrupted`, after writing a checkpoint at the block it
reached when its engine can (:func:`lmpgran.driver.runner.checkpoint_here_on_stop`), else keeping its last one
(its manifest says running, its lock is free: it shows as *interrupted* and the next sweep
resumes it).  A sweep forwards the stop to its workers, waits for them (a few seconds), and
reports what it interrupted.  A second signal stops at once (the state on disk stays
consistent: manifests are only replaced whole, locks die with their processes).
"""

from __future__ import annotations

import contextlib
import os
import signal
from collections.abc import Callable, Iterator
from typing import Any

from lmpgran.errors import RunInterrupted

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
_state: dict[str, Any] = {"signum": None, "by_signal": False}


def requested() -> int | None:
    """The signal that asked this process to stop, or None."""
    return _state["signum"]


def request(signum: int, by_signal: bool = True) -> None:
    """Ask this process to stop, as the signal ``signum`` would (``by_signal`` False: lmpgran itself
    asks, e.g. when the disk is full).
    """
    if _state["signum"] is None:
        _state["signum"], _state["by_signal"] = int(signum), by_signal


def by_signal() -> bool:
    """Whether the stop asked for came from a signal (not from lmpgran itself)."""
    return _state["signum"] is not None and _state["by_signal"]


def reset() -> None:
    """Forget a stop request (for a new command in the same process, e.g. in tests)."""
    _state["signum"], _state["by_signal"] = None, False


def check(what: str = "") -> None:
    """Raise RunInterrupted if a stop was requested."""
    if (signum := _state["signum"]) is not None:
        raise RunInterrupted(signum, f"{what} stopped by {signal.Signals(signum).name}".strip())


def _worker_handler(signum, frame):
    request(signum)


def install_worker_handlers() -> None:
    """In a worker process: SIGINT and SIGTERM only set the flag (the run stops at its next chunk)."""
    for signum in STOP_SIGNALS:
        signal.signal(signum, _worker_handler)


@contextlib.contextmanager
def stopping(on_stop: Callable[[int], None] | None = None, on_second: Callable[[int], None] | None = None
             ) -> Iterator[None]:
    """Within the block, SIGINT and SIGTERM set the stop flag instead of raising KeyboardInterrupt.

    Parameters
    ----------
    on_stop : callable(signum) or None
        Called on the first signal (e.g. to forward it to workers).
    on_second : callable(signum) or None
        Called on a second signal before the process exits at once with 128 + signum.
    """
    def handler(signum, frame):
        if _state["signum"] is not None:
            if on_second is not None:
                on_second(signum)
            os._exit(128 + _state["signum"])
        request(signum)
        if on_stop is not None:
            on_stop(signum)

    # a signal the process was started with ignored (nohup, a shell's background job) stays ignored
    previous = {signum: signal.signal(signum, handler) for signum in STOP_SIGNALS
                if signal.getsignal(signum) is not signal.SIG_IGN}
    try:
        yield
    finally:
        for signum, old in previous.items():
            signal.signal(signum, old)
