"""What a run folder records of its run: its state (:class:`RunState`) and its manifest (:class:`Manifest`).

The manifest is a frozen record.  It is changed by making a new one (:meth:`Manifest.replace`,
:meth:`Manifest.with_attempt`, :meth:`Manifest.closed`) and written whole by the run folder that holds
its lock (:meth:`lmpgran.io.runfolder.RunFolder.write_manifest`).  It carries the schema version it was
written in (:data:`SCHEMA_VERSION`); a manifest without one (version 1) reads the same, and what a
manifest holds that this version does not know is kept as it was (:attr:`Manifest.extra`).
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

#: The manifest's schema.  1: written before the version was recorded (the same fields, no ``schema_version``).
SCHEMA_VERSION = 2


class RunState(StrEnum):
    """Where a run stands.  Its value is the word written in the manifest and shown by ``status``."""

    #: The sweep knows the point; nothing has run.
    PENDING = "pending"
    #: An attempt started (the engine is running, or the process was killed).
    RUNNING = "running"
    #: The outputs are complete; nothing will run it again.
    FINISHED = "finished"
    #: The engine (or the runner) stopped with an error, recorded in the manifest.
    FAILED = "failed"
    #: Shown, never written as a run's state: a ``running`` manifest whose lock is free (an attempt's end, written).
    INTERRUPTED = "interrupted"
    #: Shown, never written: a file of the folder cannot be read.
    DAMAGED = "damaged"

    @property
    def recorded(self) -> bool:
        """Whether a manifest may say it (pending, running, finished, failed)."""
        return self in RECORDED


#: The states a manifest may record.
RECORDED = (RunState.PENDING, RunState.RUNNING, RunState.FINISHED, RunState.FAILED)


def _state(value: Any, where: str) -> RunState:
    try:
        return RunState(value)
    except ValueError:
        raise ValueError(f"{where} {value!r} is not one of {', '.join(RECORDED)}") from None


def _fields_of(cls) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(cls) if f.metadata.get("json", True))


def _without_none(data: dict) -> dict:
    return {k: v for k, v in data.items() if v is not None}


@dataclass(frozen=True)
class Attempt:
    """One attempt at a run, as its manifest records it.

    Attributes
    ----------
    started, ended : str or None
        UTC times (ISO 8601, seconds); ``ended`` None while it runs.
    host : str or None
    pid : int or None
    resumed_from_step : int
        The vibration step it continued from (0: from the start).
    status : RunState or None
        How it ended: finished, failed, interrupted (None while it runs).
    error : str or None
    wall_s : float or None
        The engine's wall time, in s (recorded when it finished).
    checkpoint_damaged : str or None
        Which checkpoint was damaged, for an attempt that resumed from the one before it.
    extra : Mapping
        What the record holds that these fields do not name (kept as written).
    """

    started: str | None = None
    host: str | None = None
    pid: int | None = None
    resumed_from_step: int = 0
    checkpoint_damaged: str | None = None
    wall_s: float | None = None
    ended: str | None = None
    status: RunState | None = None
    error: str | None = None
    extra: Mapping[str, Any] = field(default_factory=dict, metadata={"json": False})

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Attempt:
        """The attempt of a manifest's ``attempts`` entry."""
        known = {k: data[k] for k in _fields_of(cls) if k in data}
        if known.get("status") is not None:
            known["status"] = _state(known["status"], "attempt status")
        return cls(**known, extra={k: v for k, v in data.items() if k not in known})

    def to_dict(self) -> dict:
        """The JSON-ready entry."""
        return {**_without_none({k: getattr(self, k) for k in _fields_of(type(self))}), **self.extra}


@dataclass(frozen=True)
class Manifest:
    """A run folder's ``manifest``: the run's state, its parameters, attempts, versions and timings.

    Attributes
    ----------
    status : RunState
        One of :data:`RECORDED`.
    run_id : str or None
    statepoint : Mapping or None
        The StatePoint's parameters (``StatePoint.to_dict``).
    engine : str or None
        The engine's name (None in a pending manifest, and in those written before there were two engines,
        which ran LAMMPS).
    engine_info : Mapping or None
        What the engine said of itself when it started (version, packages, processes), written under
        the engine's name.
    attempts : tuple of Attempt
    lmpgran_version, host, started, finished : str or None
    pid : int or None
    template : Mapping or None
        The input template's ``name`` and ``sha256``.
    dump_every, checkpoint_every : int or None
        The run's dump and checkpoint intervals (steps; blocks).
    error : str or None
        The last attempt's error.
    convergence : Mapping or None
        For a run that stops when converged: the target, the T_f error reached, ``cycles_run``, ``blocks``.
    timings : Mapping or None
        ``wall_s``: the engine's wall time over all attempts, in s.
    relaxation, vibration : Mapping or None
        The relaxation (steps, time_s, com_rest_cm, ke_ratio) and the vibration (steps, cycles, blocks,
        block_steps) of a finished run.
    outputs : tuple of str or None
        The files a finished run left.
    ceiling : Mapping or None
        The ceiling check the analysis added.
    stationarity : Mapping or None
        The drift test the analysis added (:mod:`lmpgran.analysis.stationarity`).
    flags : tuple of str
        ``ceiling-bound``, ``drifting``, …
    extra : Mapping
        What the manifest holds that these fields do not name (kept as written).
    schema_version : int
        The schema it was written in (1: before the version was recorded).
    reused : bool
        Returned by a run that found this one finished and did not run it again (never written).
    """

    status: RunState
    run_id: str | None = None
    statepoint: Mapping[str, Any] | None = None
    lmpgran_version: str | None = None
    engine: str | None = None
    template: Mapping[str, Any] | None = None
    host: str | None = None
    pid: int | None = None
    started: str | None = None
    dump_every: int | None = None
    checkpoint_every: int | None = None
    attempts: tuple[Attempt, ...] = ()
    engine_info: Mapping[str, Any] | None = field(default=None, metadata={"json": False})
    convergence: Mapping[str, Any] | None = None
    finished: str | None = None
    error: str | None = None
    timings: Mapping[str, Any] | None = None
    relaxation: Mapping[str, Any] | None = None
    vibration: Mapping[str, Any] | None = None
    outputs: tuple[str, ...] | None = None
    ceiling: Mapping[str, Any] | None = None
    stationarity: Mapping[str, Any] | None = None
    flags: tuple[str, ...] = ()
    extra: Mapping[str, Any] = field(default_factory=dict, metadata={"json": False})
    schema_version: int = SCHEMA_VERSION
    reused: bool = field(default=False, compare=False, metadata={"json": False})

    # ------------------------------------------------------------------ reading and writing

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Manifest:
        """The record of a manifest as written (any schema version so far).

        Raises
        ------
        ValueError
            Its status is not one of :data:`RECORDED`, or its attempts are not a list of objects.
        """
        known = {k: data[k] for k in _fields_of(cls) if k in data}
        known["status"] = _state(data.get("status", RunState.PENDING), "status")
        attempts = data.get("attempts", [])
        if not isinstance(attempts, list) or not all(isinstance(a, Mapping) for a in attempts):
            raise ValueError("attempts is not a list of objects")
        known["attempts"] = tuple(Attempt.from_dict(a) for a in attempts)
        for name in ("outputs", "flags"):
            if isinstance(known.get(name), list):
                known[name] = tuple(known[name])
        known.setdefault("schema_version", 1)
        engine = known.get("engine") or "lammps"
        info = data.get(engine)
        extra = {k: v for k, v in data.items() if k not in known and k != engine}
        return cls(**known, engine_info=info, extra=extra)

    def to_dict(self) -> dict:
        """The JSON-ready manifest, in the current schema version."""
        out: dict[str, Any] = {}
        for name in _fields_of(type(self)):
            value = getattr(self, name)
            if name == "attempts":
                value = [a.to_dict() for a in value] or None
            elif name in ("outputs", "flags") and value is not None:
                value = list(value) or None
            elif name == "schema_version":
                value = SCHEMA_VERSION
            if value is not None or (name in ("dump_every", "checkpoint_every") and self.started is not None):
                out[name] = value  # a run's intervals are written even when None (no dump, no checkpoints)
            if name == "attempts" and self.engine_info is not None:
                out[self.engine or "lammps"] = self.engine_info
        return {**out, **self.extra}

    def to_json(self) -> str:
        """The manifest's JSON text (indented, ending in a newline)."""
        return json.dumps(self.to_dict(), indent=2) + "\n"

    # ------------------------------------------------------------------ new records from this one

    def replace(self, **changes: Any) -> Manifest:
        """A copy of this manifest with some fields changed."""
        return dataclasses.replace(self, **changes)

    def with_attempt(self, **changes: Any) -> Manifest:
        """A copy of this manifest with its last attempt's fields changed."""
        *earlier, last = self.attempts
        return self.replace(attempts=(*earlier, dataclasses.replace(last, **changes)))

    def closed(self, status: RunState, ended: str, error: str | None = None,
               attempt_status: RunState | None = None) -> Manifest:
        """A copy of this manifest with its last attempt ended at ``ended``.

        The run's state ``status``, the attempt's ``attempt_status`` (default ``status``), the error if any (a finished
        or failed run without one loses the last attempt's).
        """
        settled = status != RunState.RUNNING
        manifest = self.with_attempt(ended=ended, status=attempt_status or status,
                                     **({"error": error} if error else {}))
        changes: dict[str, Any] = {"status": status}
        if settled:
            changes["finished"] = ended
        if error or settled:
            changes["error"] = error or None
        return manifest.replace(**changes)

    # ------------------------------------------------------------------ what it says

    @property
    def is_finished(self) -> bool:
        """Whether the run finished."""
        return self.status == RunState.FINISHED

    @property
    def wall_s(self) -> float:
        """Engine wall time over all attempts, in s (nan if not recorded)."""
        return float((self.timings or {}).get("wall_s", float("nan")))
