"""Run folders and sweep folders: the objects that own every file name lmpgran keeps on disk.

A run folder ``<root>/<sweep>/<run-id>/`` (:class:`RunFolder`) holds one StatePoint's
``statepoint.json``, its ``manifest.json``, the per-run lock, the checkpoint record and
whatever the engine wrote (the engine names its own outputs; it asks the folder for their
paths).  It is in one of four states, written in the manifest (always through a temporary
file and a rename):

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
as it last ran and its run ids) and one run folder per point.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import platform
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from lmpgran.errors import InputError, RunLockedError
from lmpgran.io import checkpoints as _checkpoints
from lmpgran.model.params import StatePoint

PENDING, RUNNING, FINISHED, FAILED = "pending", "running", "finished", "failed"
#: Shown by ``status`` (never written): a ``running`` manifest whose lock is free.
INTERRUPTED = "interrupted"
#: Shown by ``status`` (never written): a file of the folder cannot be read (see :meth:`RunFolder.damage`).
DAMAGED = "damaged"
STATES = (PENDING, RUNNING, FINISHED, FAILED)
#: The record ``lmpgran calibrate`` writes in its folder under the root.
CALIBRATION = "calibration.json"


#: Permissions of what lmpgran writes: nobody but the owner may change it (whatever the umask).
FILE_MODE, FOLDER_MODE = 0o644, 0o755


def make_folder(path) -> Path:
    """Create a folder (and its parents) writable by its owner only."""
    path = Path(path)
    if not path.is_dir():
        path.mkdir(parents=True, exist_ok=True)
        os.chmod(path, FOLDER_MODE)
    return path


def write_atomic(path, text):
    """Write text to ``path`` through a temporary file, fsync and a rename (owner-writable only)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w") as handle:
        os.fchmod(handle.fileno(), FILE_MODE)
        handle.write(text)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(tmp, path)


def _read_json(path):
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None


def _json_problem(path):
    """What is wrong with a JSON file that exists (None if it reads as a JSON object)."""
    try:
        data = json.loads(Path(path).read_text())
    except UnicodeDecodeError:
        return "not text"
    except OSError as err:
        return f"unreadable ({err.strerror})"
    except ValueError as err:
        return f"not JSON ({err})"
    return None if isinstance(data, dict) else "not a JSON object"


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
class Manifest:
    """What a run folder's ``manifest.json`` says, read once (a frozen view; the runner writes dicts).

    Attributes
    ----------
    status : str
        One of :data:`STATES`.
    run_id : str or None
    engine : str
        ``"lammps"`` for manifests written before there were two engines.
    raw : dict
        The whole manifest as written (attempts, versions, timings, relaxation, …).
    """

    status: str
    run_id: str | None
    engine: str
    raw: dict

    @classmethod
    def from_dict(cls, data: dict) -> Manifest:
        """The view of a manifest dict."""
        return cls(status=data.get("status", PENDING), run_id=data.get("run_id"),
                   engine=data.get("engine", "lammps"), raw=data)

    @property
    def finished(self) -> bool:
        """Whether the run finished."""
        return self.status == FINISHED

    @property
    def wall_s(self) -> float:
        """Engine wall time over all attempts, in s (nan if not recorded)."""
        return float(self.raw.get("timings", {}).get("wall_s", float("nan")))

    @property
    def cycles_run(self) -> float | None:
        """Cycles of vibration a run that stops when converged ran (None for fixed-length runs)."""
        done = self.raw.get("convergence")
        return done.get("cycles_run") if done else None

    def get(self, key, default=None):
        """A top-level entry of the manifest as written."""
        return self.raw.get(key, default)


@dataclass(frozen=True)
class RunFolder:
    """One run folder: its paths, manifest, lock and checkpoints.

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
    #: The profile ``analyze`` writes of a run folder.
    PROFILE = "profile.csv"
    #: The kinetic temperature per layer a sweep writes of a run folder that recorded velocities.
    KINETIC = "kinetic.csv"

    def __post_init__(self):
        object.__setattr__(self, "path", Path(self.path))

    def __fspath__(self):
        return os.fspath(self.path)

    def file(self, name: str) -> Path:
        """The path of a file of this run (an engine's output, by the name the engine gives it)."""
        return self.path / name

    @staticmethod
    def restart_name(step: int) -> str:
        """The restart file of vibration step ``step``."""
        return f"restart.{step}.bin"

    @property
    def name(self) -> str:
        """The folder's name (the run id, for folders lmpgran made)."""
        return self.path.name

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
        try:
            return StatePoint.from_json(path.read_text())
        except (OSError, ValueError, TypeError) as err:
            raise InputError(path, f"unreadable: {err}") from None

    def write_statepoint(self, sp: StatePoint) -> None:
        """Store the StatePoint (canonical JSON, atomically)."""
        make_folder(self.path)
        write_atomic(self.file(self.STATEPOINT), sp.canonical_json() + "\n")

    # ------------------------------------------------------------------ the manifest

    def read_manifest(self) -> dict | None:
        """The manifest as a dict, or None if there is none (or it is unreadable)."""
        return _read_json(self.file(self.MANIFEST))

    def manifest(self) -> Manifest | None:
        """The manifest as a frozen :class:`Manifest`, or None."""
        data = self.read_manifest()
        return Manifest.from_dict(data) if isinstance(data, dict) else None

    def write_manifest(self, manifest: dict) -> None:
        """Replace the manifest atomically."""
        if manifest.get("status") not in STATES:
            raise ValueError(f"manifest status {manifest.get('status')!r} is not one of {STATES}")
        write_atomic(self.file(self.MANIFEST), json.dumps(manifest, indent=2) + "\n")

    def is_finished(self, run_id: str | None = None) -> bool:
        """Whether the folder holds a finished run (of ``run_id``, if given)."""
        manifest = self.read_manifest()
        if not manifest or manifest.get("status") != FINISHED:
            return False
        return run_id is None or manifest.get("run_id") == run_id

    def state(self) -> str:
        """One of :data:`STATES`, :data:`INTERRUPTED` (running, lock free) or :data:`DAMAGED` (see :meth:`damage`)."""
        if self.damage() is not None:
            return DAMAGED
        manifest = self.read_manifest()
        if manifest is None:
            return PENDING
        status = manifest.get("status", PENDING)
        if status == RUNNING and self.lock_holder() is None:
            return INTERRUPTED
        return status

    def damage(self, run_id: str | None = None) -> str | None:
        """What is wrong with the folder's own files, naming the file; None if nothing is.

        A manifest or statepoint that is there but cannot be read as JSON, a manifest whose status
        is not a state, a statepoint that does not hash to ``run_id`` (by default the folder's name,
        when that is a run id), checkpoints none of which is intact (a record that cannot be read,
        a restart file gone or not of the recorded size and SHA-256; a damaged latest checkpoint
        with an intact one before it is not damage: the run resumes from that one).  The engine's
        outputs are checked by :func:`lmpgran.driver.damage.damage`.
        """
        for name in (self.MANIFEST, self.STATEPOINT):
            if self.file(name).exists() and (problem := _json_problem(self.file(name))):
                return f"{self.file(name)}: {problem}"
        manifest = self.read_manifest()
        if manifest is not None and manifest.get("status") not in STATES:
            return f"{self.file(self.MANIFEST)}: status {manifest.get('status')!r} is not one of {', '.join(STATES)}"
        if self.file(self.STATEPOINT).exists():
            try:
                sp = self.statepoint()
            except InputError as err:
                return str(err)
            expected = run_id or (self.name if _looks_like_run_id(self.name) else None)
            if expected is not None and sp.run_id != expected:
                return f"{self.file(self.STATEPOINT)}: its StatePoint hashes to {sp.run_id}, not {expected}"
        return _checkpoints.damage(self)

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
            yield {"stale": previous}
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

    # ------------------------------------------------------------------ checkpoints and the plan

    def checkpoints(self) -> list[_checkpoints.Checkpoint]:
        """The latest checkpoint and the one before it, as far as they exist, each checked."""
        return _checkpoints.found(self)

    def read_checkpoint(self) -> dict | None:
        """The record of the checkpoint a run resumes from (the latest intact one), or None."""
        found = _checkpoints.resumable(self)
        return found.record if found is not None else None

    def write_checkpoint(self, record: dict) -> None:
        """Record a complete checkpoint (:func:`lmpgran.io.checkpoints.record`: its restart file's size and
        SHA-256 added, the latest kept as the previous one, older restart files deleted)."""
        _checkpoints.record(self, record)

    def fall_back_checkpoint(self, now: str) -> list[Path]:
        """Resume from the previous checkpoint: the damaged latest one's files moved aside to
        ``<name>.damaged-<now>``; returns where they went (:func:`lmpgran.io.checkpoints.fall_back`)."""
        return _checkpoints.fall_back(self, now)

    def clear_checkpoints(self) -> None:
        """Remove both checkpoint records and every restart file (not those moved aside)."""
        _checkpoints.clear(self)

    def restart_files(self) -> Iterator[tuple[Path, int]]:
        """Every ``restart.STEP.bin`` of the folder with its step."""
        for path in self.path.glob("restart.*.bin"):
            step = path.name.split(".")[1]
            if step.isdigit() and path.name == self.restart_name(int(step)):
                yield path, int(step)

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

    def __post_init__(self):
        object.__setattr__(self, "path", Path(self.path))

    def run(self, run_id: str) -> RunFolder:
        """The run folder of one point."""
        return RunFolder(self.path / run_id)

    def has_record(self) -> bool:
        """Whether the folder holds a ``sweep.json``."""
        return (self.path / self.RECORD).is_file()

    def read_record(self) -> dict:
        """The sweep's record (name, base, grid, zip, replicas, run_ids).

        Raises
        ------
        InputError
            No ``sweep.json`` here, or it is damaged.
        """
        path = self.path / self.RECORD
        try:
            record = json.loads(path.read_text())
        except FileNotFoundError:
            raise InputError(self.path, f"no {self.RECORD} here: not a sweep folder") from None
        except (OSError, ValueError) as err:
            raise InputError(path, f"damaged ({err})") from None
        if not isinstance(record, dict) or not isinstance(record.get("run_ids"), list):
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
