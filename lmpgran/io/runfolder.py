"""Run folders and sweep folders: the objects that own every file name lmpgran keeps on disk.

A run folder ``<root>/<sweep>/<run-id>/`` (:class:`RunFolder`) holds one StatePoint's
``statepoint.json``, its ``manifest.json`` (a frozen :class:`~lmpgran.io.manifest.Manifest`,
written whole, only by the process holding the folder's lock), the per-run lock, the
checkpoints (:attr:`RunFolder.checkpoints`) and whatever the engine wrote (the engine names
its own inputs, log and raw outputs; it asks the folder for their paths).  It is in one of
four states (:class:`~lmpgran.io.manifest.RunState`), written in the manifest (always through
a temporary file and a rename):

``pending``   the sweep knows the point; nothing has run
``running``   an attempt started (the engine is running, or the process was killed)
``finished``  the outputs are complete; nothing will run it again
``failed``    the engine (or the runner) stopped with an error, recorded in the manifest

Who is running a point is decided by a lock, not by the manifest: ``.lock`` in the
folder, held with ``flock`` by the process that runs it.  The kernel releases the lock
when that process exits for any reason (``kill -9`` included), so a ``running``
manifest whose lock is free is an *interrupted* run, and the next attempt takes the
lock over and resumes from the last checkpoint.  (On NFS, Linux maps ``flock`` onto
POSIX byte-range locks, which the NFS lock manager shares between hosts.)

``checkpoint.json`` names the newest complete restart file, its size and SHA-256 and the
sizes the output files had when it was written; it is replaced atomically after the restart
file is complete, so it never points at a partial one.  ``checkpoint.previous.json`` is the
checkpoint before it, kept with its restart file so that a run whose latest checkpoint is
damaged resumes from that one (:mod:`lmpgran.io.checkpoints`).

A sweep folder ``<root>/<sweep>/`` (:class:`SweepFolder`) holds ``sweep.json`` (the spec
as it last ran and its run ids), one run folder per point, and the tables and figures of its
results.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import functools
import json
import os
import platform
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

from lmpgran.errors import InputError, RunLockedError
from lmpgran.io.checkpoints import Checkpoints
from lmpgran.io.files import FILE_MODE, FOLDER_MODE, make_folder, read_json_object, write_atomic
from lmpgran.io.manifest import RECORDED, Manifest, RunState
from lmpgran.model.params import StatePoint

__all__ = ["CALIBRATION", "FILE_MODE", "FOLDER_MODE", "RECORDED", "Manifest", "RunFolder", "RunState", "SweepFolder",
           "make_folder", "write_atomic"]

#: The record ``lmpgran calibrate`` writes in its folder under the root.
CALIBRATION = "calibration.json"


#: The run folders whose lock this process holds (their absolute paths).
_HELD: set[Path] = set()


def _try_flock(handle):
    try:
        fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as err:
        if err.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
            return False
        raise
    return True


def _parse_holder(text):
    try:
        return json.loads(text) if text.strip() else None
    except ValueError:
        return None


def _looks_like_run_id(name):
    return len(name) == 16 and all(c in "0123456789abcdef" for c in name)


@dataclass(frozen=True)
class RunFolder:
    """One run folder: its paths, manifest, lock and checkpoints.

    Every name of a file lmpgran keeps in a run folder is a constant of this class (the engines name
    their own outputs, and ask the folder for their paths).

    Parameters
    ----------
    path : Path
        The folder (need not exist yet).
    """

    path: Path

    STATEPOINT = "statepoint.json"
    MANIFEST = "manifest.json"
    CHECKPOINT = "checkpoint.json"
    #: The checkpoint before the latest (see :mod:`lmpgran.io.checkpoints`).
    PREVIOUS_CHECKPOINT = "checkpoint.previous.json"
    #: The restart file of a checkpoint, by its vibration step.
    RESTART = "restart.{step}.bin"
    LOCK = ".lock"
    PLAN = ".plan.json"
    #: The runner's word, at a checkpoint of a run that stops when converged: stop (1) or go on (0) (read by every
    #: MPI rank of a LAMMPS run; by LIGGGHTS, which waits for it, as ``STOP_VOTE.<step>``).
    STOP_VOTE = ".stop_vote"
    #: A stop a signal asked for, to an engine run as a child process (LIGGGHTS): ``0`` (written by its input when
    #: the vibration starts), ``1`` once the runner asks it to write a checkpoint at the end of the block under way.
    STOP_REQUEST = ".stop_request"
    #: Centre of mass, floor and lowest particle every sample (written by the engine's input).
    COM = "com.txt"
    #: Relaxation steps and the rest centre of mass z(0) (written by the engine's input).
    RELAX = "relax.txt"
    #: The live layer counts of one height reference (written by a LAMMPS input).
    LAYERS = "layers_{reference}.txt"
    #: The live velocity histogram of one height band and component (written by a LAMMPS input).
    VELOCITIES = "velocities_{band}_{component}.txt"
    #: The profile ``analyze`` writes of a run folder (or of a dump, in the folder it is asked for).
    PROFILE = "profile.csv"
    #: The fits of the profile written beside it.
    FIT = "fit.json"
    #: The figure of a dump's profile and fits (``analyze`` of a dump).
    PROFILE_FIGURE = "profile.png"
    #: The kinetic temperature per layer a sweep writes of a run folder that recorded velocities.
    KINETIC = "kinetic.csv"

    def __post_init__(self):
        object.__setattr__(self, "path", Path(self.path))

    def __fspath__(self):
        return os.fspath(self.path)

    def file(self, name: str) -> Path:
        """The path of a file of this run (an engine's output, by the name the engine gives it)."""
        return self.path / name

    @classmethod
    def restart_name(cls, step: int) -> str:
        """The restart file of vibration step ``step``."""
        return cls.RESTART.format(step=step)

    @property
    def name(self) -> str:
        """The folder's name (the run id, for folders lmpgran made)."""
        return self.path.name

    @functools.cached_property
    def checkpoints(self) -> Checkpoints:
        """The folder's checkpoints (:class:`~lmpgran.io.checkpoints.Checkpoints`).

        The latest and the one before it, their restart files, recording, clearing, falling back.
        """
        return Checkpoints(self.file(self.CHECKPOINT), self.file(self.PREVIOUS_CHECKPOINT), self.RESTART)

    # ------------------------------------------------------------------ the statepoint

    def is_run(self) -> bool:
        """Whether this is an lmpgran run folder (it holds a ``statepoint.json``)."""
        return self.file(self.STATEPOINT).is_file()

    def statepoint(self) -> StatePoint:
        """The StatePoint stored in the folder.

        Raises
        ------
        InputError
            The folder holds no (readable) ``statepoint.json``.
        """
        path = self.file(self.STATEPOINT)
        if not path.is_file():
            raise InputError(self.path, f"not an lmpgran run folder (no {self.STATEPOINT})")
        data = read_json_object(path)
        try:
            return StatePoint.from_dict(data)
        except (ValueError, TypeError) as err:
            raise InputError(path, f"unreadable: {err}") from None

    def write_statepoint(self, sp: StatePoint) -> None:
        """Store the StatePoint (canonical JSON, atomically)."""
        make_folder(self.path)
        write_atomic(self.file(self.STATEPOINT), sp.canonical_json() + "\n")

    # ------------------------------------------------------------------ the manifest

    def _read_manifest(self) -> Manifest:
        """The manifest (InputError naming the file and what is wrong; ``not there`` when there is none)."""
        path = self.file(self.MANIFEST)
        data = read_json_object(path)
        try:
            return Manifest.from_dict(data)
        except (ValueError, TypeError) as err:
            raise InputError(path, str(err)) from None

    def manifest(self) -> Manifest | None:
        """The manifest as a frozen :class:`~lmpgran.io.manifest.Manifest`, or None if there is none.

        None too if it is damaged (see :meth:`record_damage`).
        """
        try:
            return self._read_manifest()
        except InputError:
            return None

    def write_manifest(self, manifest: Manifest) -> None:
        """Replace the manifest whole, atomically; only by the process holding the folder's lock.

        Raises
        ------
        RuntimeError
            This process does not hold the folder's lock.
        """
        if self.path.absolute() not in _HELD:
            raise RuntimeError(f"{self.file(self.MANIFEST)}: written without the folder's lock")
        write_atomic(self.file(self.MANIFEST), manifest.to_json())

    def update_manifest(self, change: Callable[[Manifest], Manifest | None]) -> Manifest | None:
        """Change the manifest under the folder's lock.

        ``change`` gets the manifest and returns the new one (or None: no change); returns what the folder holds after.

        The lock is taken for the change unless this process holds it already.  When another process
        holds it (it is running the point), or the folder holds no manifest, nothing changes.
        """
        if not self.file(self.MANIFEST).exists():
            return None
        if self.path.absolute() in _HELD:
            return self._change_manifest(change)
        try:
            with self.lock():
                return self._change_manifest(change)
        except RunLockedError:
            return self.manifest()

    def _change_manifest(self, change):
        manifest = self.manifest()
        if manifest is None:
            return None
        new = change(manifest)
        if new is None or new == manifest:
            return manifest
        self.write_manifest(new)
        return new

    def is_finished(self, run_id: str | None = None) -> bool:
        """Whether the folder holds a finished run (of ``run_id``, if given)."""
        manifest = self.manifest()
        if manifest is None or not manifest.is_finished:
            return False
        return run_id is None or manifest.run_id == run_id

    def state(self) -> RunState:
        """Where the run stands.

        A state a manifest records, ``INTERRUPTED`` (running, lock free) or ``DAMAGED`` (see :meth:`record_damage`).
        """
        if self.record_damage() is not None:
            return RunState.DAMAGED
        manifest = self.manifest()
        if manifest is None:
            return RunState.PENDING
        if manifest.status == RunState.RUNNING and self.lock_holder() is None:
            return RunState.INTERRUPTED
        return manifest.status

    def record_damage(self, run_id: str | None = None) -> str | None:
        """What is wrong with the records lmpgran keeps in the folder, naming the file; None if nothing is.

        A manifest or statepoint that is there but cannot be read (as JSON, as a manifest: a status
        that is not a state), a statepoint that does not hash to ``run_id`` (by default the folder's
        name, when that is a run id), checkpoints none of which is intact (a record that cannot be
        read, a restart file gone or not of the recorded size and SHA-256; a damaged latest checkpoint
        with an intact one before it is not damage: the run resumes from that one).  The engine's
        outputs are checked by :func:`lmpgran.driver.damage.folder_damage`.
        """
        if self.file(self.MANIFEST).exists():
            try:
                self._read_manifest()
            except InputError as err:
                return str(err)
        if self.file(self.STATEPOINT).exists():
            try:
                sp = self.statepoint()
            except InputError as err:
                return str(err)
            expected = run_id or (self.name if _looks_like_run_id(self.name) else None)
            if expected is not None and sp.run_id != expected:
                return f"{self.file(self.STATEPOINT)}: its StatePoint hashes to {sp.run_id}, not {expected}"
        return self.checkpoints.none_intact()

    def set_aside(self, now: str) -> Path:
        """Move the folder to ``<name>.damaged-<now>`` beside it (never deleted); return where it went."""
        target = self.path.with_name(f"{self.name}.damaged-{now}")
        self.path.rename(target)
        return target

    # ------------------------------------------------------------------ the lock

    @contextlib.contextmanager
    def lock(self, wait: bool = False) -> Iterator[dict]:
        """Hold the folder's lock for the duration of the ``with`` block (the folder is created if needed).

        Parameters
        ----------
        wait : bool
            Block until the lock is free instead of raising.

        Yields
        ------
        dict
            ``stale``: the holder recorded by a process that died holding the lock (or None).

        Raises
        ------
        RunLockedError
            If another process holds the lock and ``wait`` is false.
        """
        make_folder(self.path)
        handle = open(self.file(self.LOCK), "a+")  # noqa: SIM115 - kept open while the lock is held
        try:
            if wait:
                fcntl.flock(handle.fileno(), fcntl.LOCK_EX)
            elif not _try_flock(handle):
                handle.seek(0)
                raise RunLockedError(self.path, _parse_holder(handle.read()))
            handle.seek(0)
            previous = _parse_holder(handle.read())
            handle.seek(0)
            handle.truncate()
            handle.write(json.dumps({"host": platform.node(), "pid": os.getpid()}) + "\n")
            handle.flush()
            _HELD.add(self.path.absolute())
            try:
                yield {"stale": previous}
            finally:
                _HELD.discard(self.path.absolute())
            handle.seek(0)
            handle.truncate()
            handle.flush()
        finally:
            handle.close()  # releases the flock

    def lock_holder(self) -> dict | None:
        """Who holds the lock: a dict (host, pid), or None if it is free."""
        path = self.file(self.LOCK)
        if not path.exists():
            return None
        with open(path) as handle:
            if _try_flock(handle):
                fcntl.flock(handle.fileno(), fcntl.LOCK_UN)
                return None
            return _parse_holder(handle.read()) or {}

    # ------------------------------------------------------------------ the plan and other files

    def write_plan(self, text: str) -> None:
        """Store the plan of the current attempt (for the other MPI ranks)."""
        write_atomic(self.file(self.PLAN), text)

    def read_plan(self) -> str:
        """The plan of the current attempt."""
        return self.file(self.PLAN).read_text()

    def clear_plan(self) -> None:
        """Remove the plan of a finished attempt."""
        self.file(self.PLAN).unlink(missing_ok=True)

    def write_text(self, name: str, text: str) -> Path:
        """Write one file of the folder atomically; return its path."""
        make_folder(self.path)
        write_atomic(self.file(name), text)
        return self.file(name)


@dataclass(frozen=True)
class SweepFolder:
    """One sweep folder: ``sweep.json`` and a run folder per point.

    Parameters
    ----------
    path : Path
    """

    path: Path

    RECORD = "sweep.json"
    #: The sweep's table: one row per state point (replicas aggregated).
    RESULTS = "results.csv"
    #: One row per run.
    REPLICAS = "replicas.csv"
    #: The profiles of every point, with their fits.
    PROFILES = "profiles.png"
    #: The jump heights of a sweep of single-ball jumps.
    JUMP_HEIGHTS = "jump_heights.csv"

    def __post_init__(self):
        object.__setattr__(self, "path", Path(self.path))

    def run(self, run_id: str) -> RunFolder:
        """The run folder of one point."""
        return RunFolder(self.path / run_id)

    def read_record(self) -> dict:
        """The sweep's record (name, base, grid, zip, replicas, run_ids).

        Raises
        ------
        InputError
            No ``sweep.json`` here, or it is damaged.
        """
        path = self.path / self.RECORD
        if not path.exists():
            raise InputError(self.path, f"no {self.RECORD} here: not a sweep folder")
        record = read_json_object(path)
        if not isinstance(record.get("run_ids"), list):
            raise InputError(path, "damaged (no list of run_ids)")
        return record

    def write_record(self, record: dict) -> None:
        """Replace ``sweep.json`` atomically."""
        make_folder(self.path)
        write_atomic(self.path / self.RECORD, json.dumps(record, indent=2) + "\n")

    def runs(self) -> list[RunFolder]:
        """Every run folder in it (holding a manifest), in name order."""
        return [RunFolder(p.parent) for p in sorted(self.path.glob(f"*/{RunFolder.MANIFEST}"))]

    def finished_runs(self) -> list[RunFolder]:
        """Run folders whose manifest says finished, in the order the sweep's spec lists its points.

        Only the points of the sweep's spec as it last ran (the run ids in its ``sweep.json``, in
        the spec's grid order, the replicas of a point together) count: folders left from an
        earlier version of the spec (other parameters, so other run ids) stay on disk but are not
        mixed into its tables.  A folder without a ``sweep.json`` (not written by lmpgran): every
        finished run in it, in name order.
        """
        try:
            order = {run_id: i for i, run_id in enumerate(self.read_record()["run_ids"])}
        except InputError:
            order = None
        runs = [run for run in self.runs() if (order is None or run.name in order) and run.is_finished()]
        return runs if order is None else sorted(runs, key=lambda run: order[run.name])
