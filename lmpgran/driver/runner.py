"""One run: a StatePoint → a run folder, through its engine (:mod:`lmpgran.engines`).

The folder ``runs/<sweep>/<run-id>/`` (:class:`lmpgran.io.runfolder.RunFolder`, which names
its files) ends up holding the resolved parameters (the statepoint), the rendered input (which
runs unchanged with the engine's own command), the input of the last resumed attempt if any,
the engine's log, the relaxation record (steps, the rest centre of mass z(0)), the engine's raw
samples (live layer counts per block and the centre-of-mass series for LAMMPS, a sampling dump
for LIGGGHTS), a dump when one was asked for, and the manifest (state, attempts, versions,
timings).

A run holds the folder's lock while it runs.  Every ``checkpoint_every`` blocks (its
:class:`~lmpgran.driver.options.RunOptions`) the engine
writes a restart file and the runner records it with the sizes of the output files (and the
restart file's size and SHA-256; the checkpoint before it is kept too, see
:mod:`lmpgran.io.checkpoints`); an attempt that finds a checkpoint of the same run continues
from it: output files are cut back to the recorded sizes and the rest of the vibration runs
from the restart file.  When the latest checkpoint is damaged and the one before it intact, the
attempt continues from that one (the damaged files moved aside, a warning logged).  Because the
uninterrupted run also starts a new ``run`` (and, for the sine floor, defines its floor anew)
at every block, a resumed run repeats the uninterrupted one bit for bit on one process (tested
for both waveforms; LIGGGHTS repeats it frame for frame up to the checkpoint).  A run stopped by
a signal writes a checkpoint at the block it reached (LAMMPS, on one process or under ``mpiexec``, where
every rank stops at the block rank 0 chose; LIGGGHTS, which ignores the signal, at the end of the block under way
when it comes within a few seconds), else keeps its last one, and is then interrupted.

Under ``mpiexec`` every rank runs the same engine commands; only rank 0 takes the lock and
writes files.  A rank that fails takes every rank with it (``MPI_Abort``), and so does a stop while the bed relaxes;
a stop during the vibration ends every rank at the same block (:attr:`RunInterrupted.every_rank`).
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import errno
import logging
import os
import platform
import time
from pathlib import Path

from lmpgran import __version__, engines
from lmpgran import progress as bars
from lmpgran.driver import damage, signals
from lmpgran.driver.options import CHECKPOINT_EVERY, RunOptions  # noqa: F401 - the default, where runs look for it
from lmpgran.engines.base import Plan, RunHooks
from lmpgran.errors import EngineRunError, RunInterrupted, StorageError
from lmpgran.io import checkpoints, lammps_output
from lmpgran.io.manifest import Attempt, Manifest
from lmpgran.io.runfolder import RunFolder, RunState
from lmpgran.model import geometry
from lmpgran.model.params import StatePoint
from lmpgran.model.runlength import rendered_length, sampling_blocks, satisfies

logger = logging.getLogger(__name__)


def _now():
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


def _same_setup(record, sp, engine, options):
    """Whether a checkpoint was written by this run (same StatePoint, template, dump and checkpoint intervals)."""
    return (record.get("run_id") == sp.run_id and engine.resumes_from(record.get("template_sha256"))
            and options.wrote(record))


def _outputs_reach(folder, record):
    """Whether every output the checkpoint recorded is at least as long as it was then."""
    offsets = record.get("offsets")
    if not isinstance(offsets, dict):
        return False
    for name, size in offsets.items():
        path = folder.file(name)
        if not path.exists() or path.stat().st_size < size:
            return False
    return True


def _usable_checkpoint(folder, sp, engine, options):
    """The checkpoint record to resume from, or None (no checkpoint intact, or one of another setup).

    When the latest checkpoint is damaged and the one before it is usable, the damaged one's files
    are moved aside, the run resumes from the previous one, and a warning says so.

    Returns
    -------
    (dict or None, str or None)
        The record, and the line saying which checkpoint was damaged (None when the latest is used).
    """
    found = folder.checkpoints.found()
    back = checkpoints.falls_back(found)
    chosen = found[1] if back else (found[0] if found and found[0].intact else None)
    if chosen is None or not _same_setup(chosen.record, sp, engine, options) \
            or not _outputs_reach(folder, chosen.record):
        return None, None
    if not back:
        return chosen.record, None
    folder.checkpoints.fall_back(damage.stamp())
    note = f"{sp.run_id}: {damage.what_is_damaged(found)}, resuming from step {chosen.step}"
    logger.warning("%s", note)
    return chosen.record, note


def _cut_outputs_back(folder, record, engine):
    """Truncate output files to a checkpoint's offsets; remove those it did not have yet."""
    for name in engine.outputs:
        if name in record["offsets"]:
            os.truncate(folder.file(name), record["offsets"][name])
        else:
            folder.file(name).unlink(missing_ok=True)


def _render(sp, engine, options, resume_step=None):
    return engine.render(rendered_length(sp), dump_every=options.dump_every, checkpoint_every=options.checkpoint_every,
                         resume_step=resume_step, checkpoint_at_end=sp.converges, converging=sp.converges)


def _prepare(sp, folder, engine, options):
    """Rank 0: decide fresh start or resume, set files up.

    Return the plan and the line saying which damaged checkpoint was passed over (or None).
    """
    record, note = _usable_checkpoint(folder, sp, engine, options) if options.resume else (None, None)
    for name, text in engine.companion_files(sp).items():
        folder.write_text(name, text)
    if record is None:
        folder.checkpoints.clear()
        text = _render(sp, engine, options)
        folder.write_text(engine.input_name, text)
        for name in (*engine.outputs, RunFolder.RELAX, engine.log_name):
            folder.file(name).unlink(missing_ok=True)
        return Plan(text, 0), None
    _cut_outputs_back(folder, record, engine)
    text = _render(sp, engine, options, resume_step=record["step"])
    logger.debug("run %s: resuming from vibration step %d", sp.run_id, record["step"])
    folder.write_text(engine.resume_name, text)
    return Plan(text, record["step"]), note


def _new_manifest(sp, engine, previous, plan, options, note=None) -> Manifest:
    attempts = previous.attempts if previous is not None and previous.run_id == sp.run_id else ()
    attempt = Attempt(started=_now(), host=platform.node(), pid=os.getpid(), resumed_from_step=plan.resume_step,
                      checkpoint_damaged=note)
    return Manifest(status=RunState.RUNNING, run_id=sp.run_id, statepoint=sp.to_dict(), lmpgran_version=__version__,
                    engine=sp.engine, template={"name": engine.template, "sha256": engine.template_hash()},
                    host=platform.node(), pid=os.getpid(), started=(attempts or (attempt,))[0].started,
                    dump_every=options.dump_every, checkpoint_every=options.checkpoint_every,
                    attempts=(*attempts, attempt))


def run(sp: StatePoint, run_dir: str | Path, options: RunOptions | None = None,
        progress: bars.Progress | bool = True) -> Manifest | dict:
    """Run one StatePoint and leave a finished (or failed) run folder.

    Parameters
    ----------
    sp : StatePoint
    run_dir : str or Path
        Folder of this run (created if needed).
    options : RunOptions or None
        Dumps, checkpoints, resuming, reusing a finished run, waiting for a lock
        (:class:`~lmpgran.driver.options.RunOptions`; default ``RunOptions()``).
    progress : Progress or bool
        A progress bar over vibration cycles (:class:`lmpgran.progress.Progress`; its ``label``
        defaults to Γ and the waveform).

    Returns
    -------
    Manifest or dict
        The final manifest (``reused`` true when ``options.reuse`` found the run finished; on MPI ranks other
        than 0, what the engine's :meth:`~lmpgran.engines.base.Engine.follow` returns).

    Raises
    ------
    lmpgran.errors.RunLockedError
        Another process is running this folder.
    lmpgran.errors.EngineUnavailableError
        The engine is not installed (raised before the folder is touched).
    lmpgran.errors.EngineRunError
        The engine stopped with an error (RelaxationError if the bed never came to rest);
        the manifest then says ``failed``.
    """
    folder = RunFolder(Path(run_dir).resolve())
    engine = engines.check(sp)  # what only this engine needs of sp, before the folder is touched
    options = (options or RunOptions()).for_point(sp)
    progress = bars.Progress.of(progress)
    engine.check_available()
    if not engine.under_launcher():
        return _lead(sp, folder, engine, options, progress)
    try:  # under mpiexec a rank that fails takes every rank with it: none may wait for it forever
        if engine.launcher_rank() != 0:
            return engine.follow(sp, folder)
        return _lead(sp, folder, engine, options, progress)
    except RunInterrupted as err:
        if not err.every_rank:  # stopped alone (while the bed relaxed): the other ranks would wait for rank 0
            logger.error("%s (MPI rank %d: every rank stops with it)", err, engine.launcher_rank())
            engine.abort_launch(err.exit_status)
        raise
    except Exception as err:
        logger.error("error on MPI rank %d: %s", engine.launcher_rank(), " ".join(str(err).split()))
        engine.abort_launch(getattr(err, "exit_status", 1))
        raise


def _lead(sp, folder, engine, options, progress):
    """Rank 0 (or the only process): lock the folder, reuse a finished run or run an attempt."""
    with folder.lock(wait=options.wait):
        previous = folder.manifest()
        if options.reuse and folder.is_finished(sp.run_id) and satisfies(previous, sp):
            logger.debug("run %s: finished already, reused", sp.run_id)
            return previous.replace(reused=True)
        try:
            return _attempt(sp, folder, engine, previous, options, _progress_bar(sp, progress))
        except OSError as err:  # the disk refused a write before or after the engine ran
            if err.errno in StorageError.ERRNOS:
                raise StorageError(err, where=folder.path) from None
            raise


def _attempt(sp, folder, engine, previous, options, bar):
    """One attempt, holding the lock: set the folder up, run the engine, record how it ended."""
    folder.write_statepoint(sp)
    plan, note = _prepare(sp, folder, engine, options)
    folder.write_plan(plan.to_json())
    manifest = _new_manifest(sp, engine, previous, plan, options, note)
    folder.write_manifest(manifest)
    bar.n = bar.initial = round(plan.resume_step / sp.steps_per_cycle)
    try:
        wall_s = _execute(sp, folder, engine, plan, options, bar)
    except EngineRunError as engine_failure:
        failure = engine_failure  # an engine writing to a full disk fails in its own words, or not at all:
        if _disk_full(folder):
            failure = StorageError(OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(folder.path)))
        _record_failure(folder, manifest, failure)
        raise failure from None
    except OSError as err:
        if err.errno not in StorageError.ERRNOS:
            raise
        failure = StorageError(err, where=folder.path)
        _record_failure(folder, manifest, failure)
        raise failure from None
    except RunInterrupted:  # still running on disk: with its lock free it shows as interrupted, and resumes
        folder.write_manifest(_latest(folder, manifest).closed(RunState.RUNNING, _now(),
                                                               attempt_status=RunState.INTERRUPTED))
        raise
    manifest = _finish_manifest(sp, folder, _latest(folder, manifest).with_attempt(wall_s=wall_s)
                                .closed(RunState.FINISHED, _now()))
    folder.write_manifest(manifest)
    if not sp.converges:  # a run that converges keeps its last restart file: it may be extended later
        folder.checkpoints.clear()
    folder.clear_plan()
    return manifest


def _latest(folder, manifest):
    """The manifest as the attempt last wrote it (the engine's own record and the convergence are added while it runs)."""
    return folder.manifest() or manifest


#: Below this many free bytes a folder's file system counts as full.
_FULL_BYTES = 256 * 1024


def _disk_full(folder):
    try:
        stats = os.statvfs(folder.path)
    except OSError:
        return False
    return stats.f_bavail * stats.f_frsize < _FULL_BYTES


def _record_failure(folder, manifest, failure):
    """Mark the attempt failed; on a full disk the previous manifest stays, whole (it is replaced atomically).

    A run the disk stopped is not the point's failure: it stays *running* on disk (with its lock free,
    interrupted), so the next sweep resumes it once there is space.
    """
    status = RunState.RUNNING if isinstance(failure, StorageError) else RunState.FAILED
    with contextlib.suppress(OSError):
        folder.write_manifest(_latest(folder, manifest).closed(status, _now(), error=str(failure),
                                                               attempt_status=RunState.FAILED))


def _execute(sp, folder, engine, plan, options, bar):
    """Rank 0: run the plan through the engine, recording checkpoints and progress; check its outputs.

    Returns the engine's wall time, in s.
    """
    base_steps = vibration_steps(sp)
    rendered_total = vibration_steps(rendered_length(sp))

    def stop_asked(step):
        if checkpoint_here_on_stop(sp, engine, step, options.checkpoint_every, rendered_total):
            return True  # the engine writes a checkpoint here (or at the end of the block under way), whose hook
        signals.check(f"run {sp.run_id}")  # then stops the run; else a stop ends it here, keeping its last one
        return False

    def progress(step):
        if getattr(bar, "postfix", None):
            bar.set_postfix_str("", refresh=False)
        bar.n = round(step / sp.steps_per_cycle)
        bar.refresh()
        return stop_asked(step)

    def relaxing(step, ke_ratio):
        bar.set_postfix_str(relaxation_progress(sp, step, ke_ratio))
        signals.check(f"run {sp.run_id}")

    def checkpoint(step):
        _record_checkpoint(sp, folder, engine, step, options)
        signals.check(f"run {sp.run_id}")
        if not sp.converges or step < base_steps:
            return False
        return _converged_at(sp, folder, step)

    def started(info):
        folder.update_manifest(lambda manifest: manifest.replace(engine_info=info))
        if (note := decomposition_note(sp, info.get("processes", 1))) is not None:
            logger.warning("%s", note)

    t_start = time.perf_counter()
    try:
        engine.execute(sp, folder, plan, RunHooks(progress=progress, checkpoint=checkpoint, started=started,
                                                   relaxing=relaxing, stop_asked=stop_asked,
                                                   interrupted=lambda: signals.check(f"run {sp.run_id}")))
    finally:
        bar.close()
    wall_s = time.perf_counter() - t_start
    engine.check_outputs(sp, folder, sampling_blocks(sp, folder.manifest()))
    return wall_s


def checkpoint_here_on_stop(sp: StatePoint, engine, step: int, checkpoint_every: int | None, total: int) -> bool:
    """Whether a run stopped by a signal at vibration ``step`` writes a checkpoint there.

    When its engine can (LAMMPS, under ``mpiexec`` too, where rank 0's word after every block is every rank's; LIGGGHTS
    at the end of the block under way), it checkpoints at all, ``step`` ends a block before the end of the run, and the
    stop came from a signal (a stop lmpgran asks for itself, on a full disk, writes nothing more).
    """
    return (signals.by_signal() and engine.checkpoints_on_stop
            and checkpoint_every is not None and 0 < step < total and step % sp.block_steps == 0)


def decomposition_note(sp: StatePoint, ranks: int) -> str | None:
    """A warning when ``ranks`` MPI ranks cut the bed into slabs narrower than
    :data:`~lmpgran.model.geometry.MIN_COLUMNS_PER_RANK` columns (None when they do not, or on one rank).
    """
    width = sp.geometry.columns_per_rank(ranks)
    if ranks < 2 or width >= geometry.MIN_COLUMNS_PER_RANK:
        return None
    return (f"run {sp.run_id}: {ranks} MPI ranks cut its {' x '.join(map(str, sp.geometry.sites))} columns into slabs "
            f"of {width:g} columns; below {geometry.MIN_COLUMNS_PER_RANK} the particles a slab copies from its "
            f"neighbours cost about what the extra ranks save: run it on fewer ranks, and small beds side by side "
            f"(sweep --workers)")


def relaxation_progress(sp: StatePoint, step: int, ke_ratio: float) -> str:
    """What the progress bar says while the bed relaxes: the kinetic energy against the threshold.

    >>> relaxation_progress(StatePoint(), 5000, 3.2e-6)
    'relaxing: KE 3.2e-06 → 1e-08 m g D per particle, 5,000 of ≤ 168,000 steps'
    """
    return (f"relaxing: KE {ke_ratio:.2g} → {sp.relax_threshold:.2g} m g D per particle, "
            f"{step:,} of ≤ {sp.relax_max_steps:,} steps")


def _record_checkpoint(sp, folder, engine, step, options):
    """Record the checkpoint of vibration step ``step`` (its restart file's size and SHA-256 are added)."""
    folder.checkpoints.record({
        "run_id": sp.run_id,
        "step": step,
        "cycles": step / sp.steps_per_cycle,
        "restart": RunFolder.restart_name(step),
        "offsets": engine.output_offsets(folder, step),
        "template_sha256": engine.template_hash(),
        "dump_every": options.dump_every,
        "checkpoint_every": options.checkpoint_every,
        "written": _now(),
    })


def vibration_steps(sp: StatePoint, blocks: int | None = None) -> int:
    """Steps of vibration of ``sp``'s transient and ``blocks`` sampling blocks (default ``sp.n_blocks``).

    >>> sp = StatePoint(cycles=30, transient_cycles=10, block_cycles=5)
    >>> vibration_steps(sp) == 30 * sp.steps_per_cycle, vibration_steps(sp, blocks=1) == 15 * sp.steps_per_cycle
    (True, True)
    """
    return (sp.transient_blocks + (sp.n_blocks if blocks is None else blocks)) * sp.block_steps


def _progress_bar(sp, progress):
    return bars.bar(progress, total=round(vibration_steps(sp) / sp.steps_per_cycle), unit="cycle",
                    desc=f"Γ={sp.gamma:g} {sp.waveform}", leave=False)


def _converged_at(sp, folder, step):
    """Record the T_f error after the block ending at vibration ``step``; whether the run may stop there."""
    from lmpgran.analysis import convergence  # the stopping rule is the analysis's; imported only by runs that converge

    now = convergence.progress(folder.path)
    cycles_run = step / sp.steps_per_cycle
    at_cap = step >= vibration_steps(rendered_length(sp))
    reached = {"target_error": sp.target_error, "max_cycles": sp.max_cycles, "cycles_run": round(cycles_run, 6),
               "steps": step, "converged": now.reached(sp.target_error), **now.to_dict()}
    folder.update_manifest(lambda manifest: manifest.replace(convergence=reached))
    return now.reached(sp.target_error) or at_cap


def _finish_manifest(sp, folder, manifest) -> Manifest:
    relax = lammps_output.read_key_values(folder.file(RunFolder.RELAX))
    blocks = sampling_blocks(sp, manifest)
    return manifest.replace(
        timings={"wall_s": sum(a.wall_s or 0.0 for a in manifest.attempts)},
        relaxation={
            "steps": int(relax["relax_steps"]),
            "time_s": relax["relax_steps"] * sp.timestep,
            "com_rest_cm": relax["com_rest"],
            "ke_ratio": relax["ke_ratio"],
        },
        vibration={
            "steps": vibration_steps(sp, blocks),
            "cycles": vibration_steps(sp, blocks) / sp.steps_per_cycle,
            "blocks": blocks,
            "block_steps": sp.block_steps,
        },
        outputs=tuple(sorted(p.name for p in folder.path.iterdir() if not p.name.startswith(".") and p.is_file())),
    )
