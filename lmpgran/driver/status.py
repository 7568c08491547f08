"""Where every point of a sweep stands: one frozen :class:`PointStatus` per run id of its record."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from lmpgran.driver.damage import fallback_note, folder_damage
from lmpgran.errors import LmpgranError
from lmpgran.io.runfolder import Manifest, RunState, SweepFolder


@dataclass(frozen=True)
class PointStatus:
    """One point of a sweep.

    Attributes
    ----------
    run_id : str
    state : RunState
        Where the point stands (a recorded state, ``interrupted`` or ``damaged``).
    swept : str
        The swept parameters' values (``gamma=2.0 replica=1``).
    detail : str
        What is wrong with a damaged folder (naming the file), the error of a failed run, the checkpoint of an
        interrupted one, timings of a finished one; and for a folder whose latest checkpoint is damaged while the
        one before it is intact, which one is damaged (naming the file) and the step the point resumes from.
    """

    run_id: str
    state: RunState
    swept: str
    detail: str


def _detail(folder, state, manifest, problem):
    if problem is not None:
        return problem
    note = fallback_note(folder)  # the latest checkpoint damaged, the one before it intact
    if state in (RunState.RUNNING, RunState.INTERRUPTED):
        return _running_detail(folder, state, manifest, note)
    detail = _settled_detail(state, manifest)
    return f"{detail}; {note}" if detail and note else detail or note or ""


def _running_detail(folder, state, manifest, note):
    if note is None:
        checkpoint = folder.checkpoints.resume_record()
        note = f"checkpoint at cycle {checkpoint['cycles']:g}" if checkpoint else "no checkpoint yet"
    detail = note
    if state == RunState.RUNNING:
        holder = folder.lock_holder() or {}
        detail += f", pid {holder.get('pid')} on {holder.get('host')}"
    elif manifest is not None and (error := manifest.error):
        detail += f" (last attempt: {error})"
    return detail


def _settled_detail(state, manifest: Manifest | None):
    if manifest is None:
        return ""
    if state == RunState.FAILED:
        return manifest.error or ""
    if state != RunState.FINISHED:
        return ""
    detail = f"{(manifest.timings or {}).get('wall_s', 0):.1f} s, {len(manifest.attempts)} attempt(s)"
    if done := manifest.convergence:
        detail += (f", {done['cycles_run']:g} cycles, T_f error {done['relative_error']:.3g} "
                   + ("≤" if done["converged"] else "> (not converged)") + f" target {done['target_error']:g}")
    for flag in ("ceiling-bound", "drifting"):
        if flag in manifest.flags or (flag == "drifting" and (done or {}).get("drifting")):
            detail += f", {flag}"
    return detail


def _statepoint_values(folder):
    """The parameters from the folder's statepoint when its manifest cannot tell them."""
    try:
        return folder.statepoint().to_dict()
    except LmpgranError:
        return {}


def sweep_status(sweep_dir: str | Path) -> tuple[dict, list[PointStatus]]:
    """The sweep's record and the status of each of its points, in the record's order.

    Raises
    ------
    lmpgran.errors.InputError
        Not a sweep folder, or its record is damaged.
    """
    sweep = SweepFolder(sweep_dir)
    record = sweep.read_record()
    points = []
    for run_id in record["run_ids"]:
        folder = sweep.run(run_id)
        problem = folder_damage(folder, run_id)
        state = RunState.DAMAGED if problem else folder.state()
        manifest = folder.manifest()
        values = (manifest.statepoint if manifest is not None else None) or _statepoint_values(folder)
        swept = " ".join(f"{k}={values.get(k)!r}" for k in [*record.get("grid", {}), *record.get("zip", {})])
        if values.get("replica"):
            swept += f" replica={values['replica']}"
        points.append(PointStatus(run_id, state, swept, _detail(folder, state, manifest, problem)))
    return record, points
