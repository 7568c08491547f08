"""Damaged run folders: found, named, and moved aside — never reported as finished, never deleted.

:func:`damage` says what is wrong with a run folder: its own files (:meth:`RunFolder.damage
<lmpgran.io.runfolder.RunFolder.damage>`: manifest, statepoint, checkpoint record, restart file) and,
for a run its manifest calls finished, the engine's outputs (layer and centre-of-mass files cut
mid-line, a sampling dump short of frames).  A sweep moves each damaged folder of its points to
``<run-id>.damaged-<UTC time>/`` and runs the point anew.
"""

from __future__ import annotations

import datetime as _dt
from collections.abc import Iterable
from pathlib import Path

from lmpgran import engines
from lmpgran.errors import EngineRunError, LmpgranError
from lmpgran.io import runfolder
from lmpgran.io.runfolder import RunFolder
from lmpgran.model.runlength import sampling_blocks


def damage(folder: RunFolder, run_id: str | None = None) -> str | None:
    """What is wrong with a run folder, naming the file; None if nothing is."""
    if (problem := folder.damage(run_id)) is not None:
        return problem
    manifest = folder.read_manifest()
    if not manifest or manifest.get("status") != runfolder.FINISHED:
        return None
    try:
        sp = folder.statepoint()
        engines.get(sp.engine).check_outputs(sp, folder, sampling_blocks(sp, manifest))
    except (LmpgranError, OSError, ValueError) as err:
        what = err.engine_message if isinstance(err, EngineRunError) else str(err)
        return f"finished, but its outputs are not complete: {' '.join(what.split())}"
    return None


def set_aside_damaged(sweep_dir: str | Path, run_ids: Iterable[str]) -> list[tuple[str, Path, str]]:
    """Move the damaged folders among ``run_ids`` aside; return (run id, where it went, what was wrong)."""
    now = _dt.datetime.now(_dt.UTC).strftime("%Y%m%dT%H%M%SZ")
    moved = []
    for run_id in run_ids:
        folder = RunFolder(Path(sweep_dir) / run_id)
        if folder.path.is_dir() and folder.lock_holder() is None and (problem := damage(folder, run_id)):
            moved.append((run_id, folder.set_aside(now), problem))
    return moved
