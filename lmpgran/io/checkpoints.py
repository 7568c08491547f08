"""A run folder's checkpoints: the latest and the one before it, each a record and a restart file.

The runner records a checkpoint once the engine has written its restart file complete: the step,
the sizes of the outputs at that step, and the restart file's size and SHA-256 (read back, after an
``fsync``, when it is recorded).  A folder keeps two checkpoints: the latest and the one before it,
and their two restart files; older restart files are deleted once a newer one is recorded.  Each
record is replaced atomically, and the latest record always names a complete restart file.

A checkpoint is *damaged* when its record cannot be read (or is not a checkpoint record), when its
restart file is gone, or when that file's size or SHA-256 is not the recorded one (a record
written before sizes were recorded is checked for its file's presence only).  A run whose latest
checkpoint is damaged resumes from the one before it when that one is intact
(:meth:`Checkpoints.fall_back` moves the damaged record and restart file aside, never deletes
them); with no intact checkpoint the folder is damaged (:meth:`Checkpoints.none_intact`).

:class:`Checkpoints` is a component of :class:`~lmpgran.io.runfolder.RunFolder` (its ``checkpoints``),
which gives it the paths of the two records and the pattern of the restart files' names; it knows
nothing else of the folder.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from lmpgran.errors import InputError
from lmpgran.io.files import make_folder, read_json_object, write_atomic

#: Bytes read at a time when a restart file is hashed.
_HASH_CHUNK = 1 << 20


@dataclass(frozen=True)
class Checkpoint:
    """One checkpoint of a run folder as found on disk.

    Attributes
    ----------
    record_path : Path
        Its record (the latest's or the previous one's).
    record : dict or None
        The record as written; None when it cannot be read as a checkpoint record.
    problem : str or None
        What is wrong with it, naming the file; None when it is intact.
    restart_path : Path or None
        The restart file its record names (None when the record cannot be read).
    """

    record_path: Path
    record: dict | None
    problem: str | None
    restart_path: Path | None = None

    @property
    def intact(self) -> bool:
        """Whether a run can resume from it (record readable, restart file as recorded)."""
        return self.problem is None

    @property
    def step(self) -> int | None:
        """Its vibration step (None when the record cannot be read)."""
        return self.record["step"] if self.record is not None else None

    def name(self) -> str:
        """How it is named in messages: ``checkpoint at step S`` (``the latest checkpoint`` without a record)."""
        return f"checkpoint at step {self.step}" if self.step is not None else "the latest checkpoint"


def _is_step(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


def _load(path: Path) -> tuple[dict | None, str | None]:
    """A record file's content and what is wrong with it, naming the file (one of the two is None)."""
    try:
        data = read_json_object(path)
    except InputError as err:
        return None, str(err)
    if not _is_step(data.get("step")) or not isinstance(data.get("restart"), str):
        return None, f"{path}: not a checkpoint record (no step and restart file)"
    return data, None


def _digest(path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        while chunk := handle.read(_HASH_CHUNK):
            digest.update(chunk)
    return digest.hexdigest()


@functools.lru_cache(maxsize=256)
def _sha256_of(path: str, size: int, mtime_ns: int, inode: int) -> str:
    """The digest of ``path``; size, modification time and inode are there for the cache's key."""
    return _digest(path)


def sha256(path: Path) -> str:
    """SHA-256 (hex) of a file, remembered for as long as its size, modification time and inode stay."""
    stat = os.stat(path)
    return _sha256_of(str(path), stat.st_size, stat.st_mtime_ns, stat.st_ino)


def _restart_problem(record: dict, restart: Path) -> str | None:
    """What is wrong with the restart file a readable record names (None if it is what was recorded)."""
    try:
        size = restart.stat().st_size
    except FileNotFoundError:
        return None  # said by the caller, naming the record
    recorded = record.get("restart_bytes")
    if _is_step(recorded) and size != recorded:
        return f"{restart}: {size} bytes, but {recorded} were recorded"
    if isinstance(record.get("restart_sha256"), str) and sha256(restart) != record["restart_sha256"]:
        return f"{restart}: its SHA-256 is not the one recorded"
    return None


def _fingerprint(path: Path) -> dict:
    """Size and SHA-256 of a complete restart file (read anew, not from the cache).

    The file is first made sure to be on the disk.
    """
    with open(path, "rb") as handle:
        os.fsync(handle.fileno())
    return {"restart_bytes": path.stat().st_size, "restart_sha256": _digest(path)}


def falls_back(checkpoints: list[Checkpoint]) -> bool:
    """Whether these (from :meth:`Checkpoints.found`) make a run resume from the previous checkpoint.

    The latest damaged, the one before it intact.
    """
    return len(checkpoints) == 2 and not checkpoints[0].intact and checkpoints[1].intact


@dataclass(frozen=True)
class Checkpoints:
    """The checkpoints of one run folder: two records and their restart files.

    Parameters
    ----------
    latest : Path
        The latest checkpoint's record.
    previous : Path
        The record of the checkpoint before it.
    restart_pattern : str
        The restart files' names, with ``{step}`` for the vibration step (``restart.{step}.bin``); they lie
        beside the records.
    """

    latest: Path
    previous: Path
    restart_pattern: str

    @property
    def folder(self) -> Path:
        """The folder holding the records and restart files."""
        return self.latest.parent

    def restart_name(self, step: int) -> str:
        """The restart file of vibration step ``step``."""
        return self.restart_pattern.format(step=step)

    def restart_files(self) -> Iterator[tuple[Path, int]]:
        """Every restart file of the folder with its step."""
        for path in self.folder.glob(self.restart_pattern.format(step="*")):
            prefix, _, rest = self.restart_pattern.partition("{step}")
            step = path.name.removeprefix(prefix).removesuffix(rest)
            if step.isdigit() and path.name == self.restart_name(int(step)):
                yield path, int(step)

    # ------------------------------------------------------------------ what is on disk

    def verify(self, record_path: Path) -> Checkpoint:
        """The checkpoint of one record file, checked (see the module docstring)."""
        record, problem = _load(record_path)
        if record is None:
            return Checkpoint(record_path, None, problem)
        expected = self.restart_name(record["step"])
        if record["restart"] != expected:
            return Checkpoint(record_path, record, f"{record_path}: names {record['restart']!r}, not {expected!r}")
        restart = self.folder / expected
        if not restart.is_file():
            return Checkpoint(record_path, record, f"{record_path}: names {expected!r}, which is not there", restart)
        return Checkpoint(record_path, record, _restart_problem(record, restart), restart)

    def found(self) -> list[Checkpoint]:
        """The checkpoints, latest first: none, the latest, or the latest and the one before it.

        A previous record without a latest one (removed by hand) gives a latest checkpoint whose
        record is not there.
        """
        if not self.latest.exists() and not self.previous.exists():
            return []
        return [self.verify(self.latest), *([self.verify(self.previous)] if self.previous.exists() else [])]

    def resumable(self) -> Checkpoint | None:
        """The checkpoint a run resumes from: the latest if intact, else the one before it if intact, else None."""
        return next((c for c in self.found() if c.intact), None)

    def resume_record(self) -> dict | None:
        """The record of the checkpoint a run resumes from (the latest intact one), or None."""
        found = self.resumable()
        return found.record if found is not None else None

    def none_intact(self) -> str | None:
        """What is wrong with the checkpoints when there are some and none is intact to resume from (None otherwise)."""
        checkpoints = self.found()
        if not checkpoints or any(c.intact for c in checkpoints):
            return None
        if len(checkpoints) == 1:
            return checkpoints[0].problem
        return f"{checkpoints[0].problem}; the checkpoint before it: {checkpoints[1].problem}"

    # ------------------------------------------------------------------ changing them

    def _write(self, path: Path, record: dict) -> None:
        make_folder(path.parent)
        write_atomic(path, json.dumps(record, indent=2) + "\n")

    def record(self, entry: dict) -> None:
        """Record a complete checkpoint; the latest one becomes the previous one; delete older restart files.

        Later restart files are kept: an engine running as a child process may have written them
        already while the runner was still reading the line that announced this one.

        Parameters
        ----------
        entry : dict
            At least ``step`` and ``restart`` (the restart file's name); its size and SHA-256 are added.
        """
        restart = self.folder / entry["restart"]
        if restart.is_file():
            entry = {**entry, **_fingerprint(restart)}
        latest, _ = _load(self.latest)
        previous, _ = _load(self.previous)
        if latest is not None and latest["step"] < entry["step"]:
            self._write(self.previous, latest)
            previous = latest
        self._write(self.latest, entry)
        kept = previous["step"] if previous is not None and previous["step"] < entry["step"] else None
        for old, step in self.restart_files():
            if step < entry["step"] and step != kept:
                old.unlink(missing_ok=True)

    def clear(self) -> None:
        """Remove both records and every restart file (not those moved aside)."""
        self.latest.unlink(missing_ok=True)
        self.previous.unlink(missing_ok=True)
        for old, _step in self.restart_files():
            old.unlink(missing_ok=True)

    def fall_back(self, now: str) -> list[Path]:
        """Make the previous checkpoint the latest: move the damaged latest one's restart file and record aside.

        They go to ``<name>.damaged-<now>`` beside them (never deleted).  Call it only when
        :func:`falls_back` says so, holding the folder's lock.

        Returns
        -------
        list of Path
            Where the damaged files went.
        """
        latest, previous = self.verify(self.latest), self.verify(self.previous)
        moved = []
        for path in (latest.restart_path, latest.record_path):  # the restart file first: its record names it
            if path is not None and path.exists() and path != previous.restart_path:
                target = path.with_name(f"{path.name}.damaged-{now}")
                path.rename(target)
                moved.append(target)
        os.replace(self.previous, self.latest)
        return moved
