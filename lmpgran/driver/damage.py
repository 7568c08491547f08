"""Damaged run folders: found, named, and moved aside — never reported as finished, never deleted.

:func:`folder_damage` says what is wrong with a run folder: its own records (:meth:`RunFolder.record_damage
<lmpgran.io.runfolder.RunFolder.record_damage>`: manifest, statepoint, checkpoint record, restart file) and,
for a run its manifest calls finished, the engine's outputs (layer and centre-of-mass files cut
mid-line, a sampling dump short of frames).  A sweep moves each damaged folder of its points to
``<run-id>.damaged-<UTC time>/`` and runs the point anew.

A damaged latest checkpoint with an intact one before it does not damage the folder: the run
resumes from the previous checkpoint (the runner moves the damaged restart file and record aside,
to ``<name>.damaged-<UTC time>`` in the folder), and :func:`what_is_damaged` says so.
"""

from __future__ import annotations

import datetime as _dt
from collections.abc import Iterable
from pathlib import Path

from lmpgran import engines
from lmpgran.errors import EngineRunError, LmpgranError
from lmpgran.io.checkpoints import Checkpoint, falls_back
from lmpgran.io.runfolder import RunFolder
from lmpgran.model.runlength import finished_blocks


def stamp() -> str:
    """The UTC time in the names of what is moved aside (``20250101T120000Z``)."""
    return _dt.datetime.now(_dt.UTC).strftime("%Y%m%dT%H%M%SZ")


def what_is_damaged(checkpoints: list[Checkpoint]) -> str:
    """Which checkpoint is damaged and how (``checkpoint at step S damaged (<the file>: <what>)``), for a folder
    whose latest checkpoint is damaged (``checkpoints`` as :meth:`Checkpoints.found
    <lmpgran.io.checkpoints.Checkpoints.found>` gives them).
    """
    latest = checkpoints[0]
    return f"{latest.name()} damaged ({latest.problem})"


def fallback_note(folder: RunFolder) -> str | None:
    """For a folder whose run will resume from the previous checkpoint because the latest is damaged.

    Which one is damaged and which one it resumes from; else None.
    """
    found = folder.checkpoints.found()
    if not falls_back(found):
        return None
    return f"{what_is_damaged(found)}; resumes from step {found[1].step} (cycle {found[1].record.get('cycles', 0):g})"


def folder_damage(folder: RunFolder, run_id: str | None = None) -> str | None:
    """What is wrong with a run folder (its records, and a finished run's outputs), naming the file; None if nothing is."""
    if (problem := folder.record_damage(run_id)) is not None:
        return problem
    manifest = folder.manifest()
    if manifest is None or not manifest.is_finished:
        return None
    try:
        sp = folder.statepoint()
        engines.get(sp.engine).check_outputs(sp, folder, finished_blocks(sp, manifest))
    except (LmpgranError, OSError, ValueError) as err:
        what = err.engine_message if isinstance(err, EngineRunError) else str(err)
        return f"finished, but its outputs are not complete: {' '.join(what.split())}"
    return None


def set_aside_damaged(sweep_dir: str | Path, run_ids: Iterable[str]) -> list[tuple[str, Path, str]]:
    """Move the damaged folders among ``run_ids`` aside; return (run id, where it went, what was wrong)."""
    now = stamp()
    moved = []
    for run_id in run_ids:
        folder = RunFolder(Path(sweep_dir) / run_id)
        if folder.path.is_dir() and folder.lock_holder() is None and (problem := folder_damage(folder, run_id)):
            moved.append((run_id, folder.set_aside(now), problem))
    return moved
