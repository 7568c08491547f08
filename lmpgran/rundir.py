"""Run folders: the manifest's state, the per-run lock, and the checkpoint record.

A run folder ``<root>/<sweep>/<run-id>/`` is in one of four states, written in
``manifest.json`` (always through a temporary file and a rename):

``pending``   the sweep knows the point; nothing has run
``running``   an attempt started (LAMMPS is running, or the process was killed)
``finished``  the outputs are complete; nothing will run it again
``failed``    LAMMPS (or the runner) stopped with an error, recorded in the manifest

Who is running a point is decided by a lock, not by the manifest: ``.lock`` in the
folder, held with ``flock`` by the process that runs it.  The kernel releases the lock
when that process exits for any reason (``kill -9`` included), so a ``running``
manifest whose lock is free is an *interrupted* run, and the next attempt takes the
lock over and resumes from the last checkpoint.  (On NFS, Linux maps ``flock`` onto
POSIX byte-range locks, which the NFS lock manager shares between hosts.)

``checkpoint.json`` names the newest complete LAMMPS restart file and the sizes the
output files had when it was written; it is replaced atomically after the restart
file is complete, so it never points at a partial one.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import platform
from pathlib import Path

MANIFEST = "manifest.json"
CHECKPOINT = "checkpoint.json"
LOCK = ".lock"
PENDING, RUNNING, FINISHED, FAILED = "pending", "running", "finished", "failed"
#: Shown by ``status`` (never written): a ``running`` manifest whose lock is free.
INTERRUPTED = "interrupted"
STATES = (PENDING, RUNNING, FINISHED, FAILED)


class RunLockedError(RuntimeError):
    """Another process holds the run folder's lock.

    Attributes
    ----------
    run_dir : Path
    holder : dict
        What the holder wrote into the lock file (host, pid), possibly empty.
    """

    def __init__(self, run_dir, holder):
        self.run_dir = Path(run_dir)
        self.holder = holder or {}
        who = f"pid {self.holder.get('pid')} on {self.holder.get('host')}" if self.holder else "another process"
        super().__init__(f"{self.run_dir} is being run by {who}")


def write_atomic(path, text):
    """Write text to ``path`` through a temporary file, fsync and a rename."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w") as handle:
        handle.write(text)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(tmp, path)


def _read_json(path):
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None


def read_manifest(run_dir):
    """The manifest of a run folder as a dict, or None if there is none (or it is unreadable)."""
    return _read_json(Path(run_dir) / MANIFEST)


def write_manifest(run_dir, manifest):
    """Replace the manifest of a run folder atomically."""
    if manifest.get("status") not in STATES:
        raise ValueError(f"manifest status {manifest.get('status')!r} is not one of {STATES}")
    write_atomic(Path(run_dir) / MANIFEST, json.dumps(manifest, indent=2) + "\n")


def is_finished(run_dir, run_id=None):
    """Whether a run folder holds a finished run (of ``run_id``, if given)."""
    manifest = read_manifest(run_dir)
    if not manifest or manifest.get("status") != FINISHED:
        return False
    return run_id is None or manifest.get("run_id") == run_id


def _try_flock(handle):
    try:
        fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as err:
        if err.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
            return False
        raise
    return True


@contextlib.contextmanager
def run_lock(run_dir, wait=False):
    """Hold the run folder's lock for the duration of the ``with`` block.

    Parameters
    ----------
    run_dir : str or Path
        Created if needed.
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
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    path = run_dir / LOCK
    handle = open(path, "a+")  # noqa: SIM115 - kept open while the lock is held
    try:
        if wait:
            fcntl.flock(handle.fileno(), fcntl.LOCK_EX)
        elif not _try_flock(handle):
            handle.seek(0)
            raise RunLockedError(run_dir, _parse_holder(handle.read()))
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


def _parse_holder(text):
    try:
        return json.loads(text) if text.strip() else None
    except ValueError:
        return None


def lock_holder(run_dir):
    """Who holds the run folder's lock: a dict (host, pid), or None if it is free."""
    path = Path(run_dir) / LOCK
    if not path.exists():
        return None
    with open(path) as handle:
        if _try_flock(handle):
            fcntl.flock(handle.fileno(), fcntl.LOCK_UN)
            return None
        return _parse_holder(handle.read()) or {}


def state(run_dir):
    """The state of a run folder: one of STATES, or INTERRUPTED (running, lock free)."""
    manifest = read_manifest(run_dir)
    if manifest is None:
        return PENDING
    status = manifest.get("status", PENDING)
    if status == RUNNING and lock_holder(run_dir) is None:
        return INTERRUPTED
    return status


def read_checkpoint(run_dir):
    """The checkpoint record of a run folder, or None when there is none (or its restart file is gone)."""
    record = _read_json(Path(run_dir) / CHECKPOINT)
    if not record or not (Path(run_dir) / record.get("restart", "")).is_file():
        return None
    return record


def write_checkpoint(run_dir, record):
    """Record a complete checkpoint, then delete the restart files of earlier steps.

    Later ones are kept: a LIGGGHTS child process may have written them already while
    the runner was still reading the screen line of this one.
    """
    run_dir = Path(run_dir)
    write_atomic(run_dir / CHECKPOINT, json.dumps(record, indent=2) + "\n")
    for old in run_dir.glob("restart.*.bin"):
        step = old.name.split(".")[1]
        if step.isdigit() and int(step) < record["step"]:
            old.unlink(missing_ok=True)


def clear_checkpoints(run_dir):
    """Remove the checkpoint record and every restart file of a run folder."""
    run_dir = Path(run_dir)
    (run_dir / CHECKPOINT).unlink(missing_ok=True)
    for old in run_dir.glob("restart.*.bin"):
        old.unlink(missing_ok=True)
