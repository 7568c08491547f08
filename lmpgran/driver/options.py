"""How a run is run: :class:`RunOptions`, one frozen value passed from the sweep to the run's checkpoints.

>>> RunOptions(dump_every=500).checkpoint_every
5
>>> RunOptions(checkpoint_every=0).checkpoint_every is None   # 0: no checkpoints
True
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from lmpgran.errors import ParameterError
from lmpgran.model.params import StatePoint

#: Default checkpoint interval, in blocks of vibration.
CHECKPOINT_EVERY = 5


def _check_interval(name: str, value: int | None) -> None:
    if value is not None and (isinstance(value, bool) or not isinstance(value, int) or value < 1):
        raise ParameterError(name, value, "must be a positive integer, or None")


@dataclass(frozen=True)
class RunOptions:
    """What a run writes besides its results, and how it treats what its folder already holds.

    Attributes
    ----------
    dump_every : int or None
        Also write a dump every so many steps of the vibration (None: no dump).  In a sweep, None
        takes the spec's ``dump_every``.
    checkpoint_every : int or None
        Write a restart file every so many blocks of vibration (None, or 0: never).  A run that
        converges checkpoints after every block, whatever this says (it may stop, or be extended, there).
    resume : bool
        Continue from the folder's checkpoint when it has one of this run (same StatePoint, template,
        ``dump_every`` and ``checkpoint_every``); else start anew.
    reuse : bool
        If the folder already holds this run finished, return its manifest (with ``"reused": True``)
        instead of running it again.  A sweep always reuses.
    wait : bool
        Wait for another process's lock on the folder instead of raising
        :class:`~lmpgran.errors.RunLockedError`.
    """

    dump_every: int | None = None
    checkpoint_every: int | None = CHECKPOINT_EVERY
    resume: bool = True
    reuse: bool = False
    wait: bool = False

    def __post_init__(self) -> None:
        if self.checkpoint_every == 0 and not isinstance(self.checkpoint_every, bool):
            object.__setattr__(self, "checkpoint_every", None)
        _check_interval("dump_every", self.dump_every)
        _check_interval("checkpoint_every", self.checkpoint_every)

    def replace(self, **changes: Any) -> RunOptions:
        """A copy with ``changes`` (field → value)."""
        return dataclasses.replace(self, **changes)

    def for_point(self, sp: StatePoint) -> RunOptions:
        """The options ``sp`` runs with: a run that converges checkpoints after every block."""
        return self.replace(checkpoint_every=1) if sp.converges else self

    def recorded(self) -> dict[str, int | None]:
        """What a manifest and a checkpoint record of these options (``dump_every``, ``checkpoint_every``)."""
        return {"dump_every": self.dump_every, "checkpoint_every": self.checkpoint_every}

    def wrote(self, record: dict[str, Any]) -> bool:
        """Whether a checkpoint ``record`` was written with these dump and checkpoint intervals."""
        return all(record.get(key) == value for key, value in self.recorded().items())
