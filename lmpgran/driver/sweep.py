"""Sweeps: a :class:`~lmpgran.driver.specs.SweepSpec` → run folders, skipping finished runs.

Each StatePoint's folder is ``<root>/<name>/<run-id>/``; the folder is checked writable before
any run starts.  A sweep writes its record (:class:`~lmpgran.io.runfolder.SweepFolder`: the spec
and its run ids, in grid order) and a ``pending`` manifest for every new point, then runs what is
not finished: pending and interrupted points (resuming from their checkpoints), and failed ones
only when asked (``retry_failed``).  A point whose lock another sweep holds is put back at the end
of the queue and finally waited for, so two sweeps over one folder never run a point twice.

Runs execute where the :mod:`~lmpgran.driver.executors` value says: a local pool of worker processes
(:class:`~lmpgran.driver.executors.LocalPool`: one LAMMPS per process, ``OMP_NUM_THREADS=1``; a worker
that dies fails only its point, which is retried once) or a Dask cluster
(:class:`~lmpgran.driver.executors.DaskCluster`); each run with the same
:class:`~lmpgran.driver.options.RunOptions`; a failing run is recorded and the sweep goes on.  SIGINT and
SIGTERM stop it cleanly (:mod:`lmpgran.driver.signals`): running points write a checkpoint at the block they
reached (or keep their last one) and :class:`lmpgran.errors.RunInterrupted` lists them.
"""

from __future__ import annotations

import collections
import concurrent.futures as cf
import contextlib
import dataclasses
import os
import signal
import time
from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path

from lmpgran import progress as bars
from lmpgran.driver import runner, signals
from lmpgran.driver.damage import set_aside_damaged
from lmpgran.driver.executors import DaskCluster, DaskTLS, Executor, LocalPool  # noqa: F401 - where sweeps run
from lmpgran.driver.options import RunOptions
from lmpgran.driver.specs import (  # noqa: F401 - the specs' API, where sweep users look for it
    BUILTIN,
    SweepSpec,
    builtin_spec,
    check_replicas,
    find_spec,
    load_spec,
    parse_spec,
    preset_names,
)
from lmpgran.errors import RunInterrupted, StorageError, WorkerDied
from lmpgran.io import runfolder
from lmpgran.io.runfolder import Manifest, RunFolder, RunState, SweepFolder
from lmpgran.model import runlength
from lmpgran.model.params import ParameterError, StatePoint


class Outcome(StrEnum):
    """How one point of a sweep ended (its text is what the command line prints)."""

    #: Run here from its start.
    FINISHED = "finished"
    #: Finished here, continuing from a checkpoint.
    RESUMED = "resumed"
    #: Found finished, not run again.
    REUSED = "reused"
    #: Its run failed (its error says why).
    FAILED = "failed"
    #: Failed earlier and not retried (``retry_failed`` retries it).
    SKIPPED = "skipped"
    #: Stopped by a signal; it keeps its last checkpoint and resumes on the next sweep.
    INTERRUPTED = "interrupted"

    @property
    def done(self) -> bool:
        """Whether the point's results exist."""
        return self in (Outcome.FINISHED, Outcome.RESUMED, Outcome.REUSED)


class _Setback(StrEnum):
    """What a worker reports instead of an outcome: the sweep decides what follows."""

    #: Another process holds the point's lock: try the others first, then wait for it.
    BUSY = "busy"
    #: The worker process died (a signal): run it once more, from its checkpoint.
    DIED = "died"
    #: The disk refused a write: the point fails and the sweep starts nothing more.
    DISK = "disk"


@dataclass(frozen=True)
class RunOutcome:
    """What happened to one point of a sweep.

    Attributes
    ----------
    statepoint : StatePoint
    run_dir : Path
    status : Outcome
        How it ended (an :class:`Outcome`, equal to its text: ``"finished"``, ``"failed"`` …).
    error : str
    wall_s : float
        Wall time of the run's attempts in s (0 when reused).
    retried_after : str
        Why the point was run a second time ("worker killed by SIGSEGV"), or "".
    set_aside : str
        For a point whose folder was damaged: what was wrong and where the folder went, or "".
    """

    statepoint: StatePoint
    run_dir: Path
    status: Outcome
    error: str = ""
    wall_s: float = 0.0
    retried_after: str = ""
    set_aside: str = ""

    @property
    def done(self) -> bool:
        """Whether the point's results exist."""
        return Outcome(self.status).done


def _run_one(values, run_dir, options, progress):
    """Worker: run one StatePoint (given as a dict) with ``options``; report (status, error, wall_s).

    status is an :class:`Outcome`, or a :class:`_Setback` (``BUSY`` when another process holds the
    point's lock and ``options.wait`` is false).
    """
    sp = StatePoint.from_dict(values)
    bars = progress.for_run(_BAR_LINE, f"{sp.run_id[:8]} Γ={sp.gamma:g}")
    try:
        manifest = runner.run(sp, run_dir, options, bars)
    except runfolder.RunLockedError as err:
        return _Setback.BUSY, str(err), 0.0
    except RunInterrupted as err:
        return Outcome.INTERRUPTED, str(err), 0.0
    except StorageError as err:
        return _Setback.DISK, str(err), 0.0
    except Exception as err:  # noqa: BLE001 - a failing run is recorded; the sweep goes on
        error = str(err) if isinstance(err, runner.EngineRunError) else f"{type(err).__name__}: {err}"
        return Outcome.FAILED, error, 0.0
    if manifest.reused:
        return Outcome.REUSED, "", 0.0
    status = Outcome.RESUMED if manifest.attempts[-1].resumed_from_step else Outcome.FINISHED
    return status, "", manifest.wall_s


#: Line of this worker's per-run progress bar, below the overall bar (set in each pool worker).
_BAR_LINE = None


def _init_worker(slot):
    """Pool worker start: one OpenMP thread, and a line of its own for per-run bars (below the sweep's)."""
    global _BAR_LINE
    os.environ["OMP_NUM_THREADS"] = "1"
    _BAR_LINE = slot + 1


def check_writable(folder) -> None:
    """Create ``folder`` if needed and make sure files can be written there."""
    folder = Path(folder)
    try:
        runfolder.make_folder(folder)
        probe = folder / f".write-test-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    except OSError as err:
        raise ParameterError("root", str(folder), f"folder is not writable: {err.strerror}") from None


def _record_sweep(spec, points, sweep_dir):
    """Write the sweep's record and a pending manifest for every point that has none."""
    sweep = SweepFolder(sweep_dir)
    sweep.write_record({"name": spec.name, "base": spec.base, "grid": spec.grid, "zip": spec.zipped,
                        "replicas": spec.replicas, "run_ids": [sp.run_id for sp in points],
                        **({"dump_every": spec.dump_every} if spec.dump_every else {})})
    for sp in points:
        folder = sweep.run(sp.run_id)
        if folder.manifest() is not None:
            continue
        with contextlib.suppress(runfolder.RunLockedError), folder.lock():
            if folder.manifest() is None:
                folder.write_statepoint(sp)
                folder.write_manifest(Manifest(RunState.PENDING, run_id=sp.run_id, statepoint=sp.to_dict()))


def _select(points, sweep_dir, retry_failed):
    """Split points into outcomes known without running and the StatePoints to run."""
    known, todo, seen = {}, [], set()
    for sp in points:
        run_dir = sweep_dir / sp.run_id
        now = RunFolder(run_dir).state()
        if (now == RunState.FINISHED and RunFolder(run_dir).is_finished(sp.run_id)
                and runlength.satisfies(RunFolder(run_dir).manifest(), sp)):
            known[sp.run_id] = RunOutcome(sp, run_dir, Outcome.REUSED)
        elif now == RunState.FAILED and not retry_failed:
            error = getattr(RunFolder(run_dir).manifest(), "error", None) or ""
            known[sp.run_id] = RunOutcome(sp, run_dir, Outcome.SKIPPED, error)
        elif retry_failed and now != RunState.FAILED:
            continue  # only failed points are retried
        elif sp.run_id not in seen:
            todo.append(sp)
            seen.add(sp.run_id)
    return known, todo


def run_sweep(spec: SweepSpec, root: str | Path = "runs", options: RunOptions | None = None,
              executor: Executor | None = None, *, progress: bars.Progress | bool = True, retry_failed: bool = False,
              on_outcome: Callable[[RunOutcome], None] | None = None) -> list[RunOutcome]:
    """Run every point of a sweep that is not finished yet.

    Parameters
    ----------
    spec : SweepSpec
    root : str or Path
        Results go to ``root/spec.name/<run-id>/``.
    options : RunOptions or None
        How each run is run (:class:`~lmpgran.driver.options.RunOptions`; its ``dump_every`` None: the
        spec's ``dump_every``).  A sweep always reuses finished runs and resumes interrupted ones.
    executor : LocalPool, DaskCluster or None
        Where the runs execute (default ``LocalPool()``: one worker process per core, at most one per run).
    progress : Progress or bool
        An overall progress bar (runs done / total, failures, ETA); with ``Progress(run_bars=True)``
        also one bar per run (local pool only).
    retry_failed : bool
        Run only the points that failed before (default: run the pending and
        interrupted ones, and leave failed ones as they are).
    on_outcome : callable or None
        Called with each RunOutcome as it completes (in the calling process).

    Returns
    -------
    list of RunOutcome
        In grid order; points left alone by ``retry_failed`` are absent.
    """
    options = (options or RunOptions()).replace(reuse=True, wait=False)
    if options.dump_every is None:
        options = options.replace(dump_every=spec.dump_every)
    executor = executor or LocalPool()
    progress = bars.Progress.of(progress)
    if not executor.shows_run_bars:  # a cluster's workers do not write to this terminal
        progress = dataclasses.replace(progress, run_bars=False)
    points = spec.statepoints()
    sweep_dir = Path(root) / spec.name
    check_writable(sweep_dir)
    moved = {run_id: f"{problem}; moved to {where}" for run_id, where, problem in
             set_aside_damaged(sweep_dir, dict.fromkeys(sp.run_id for sp in points))}
    _record_sweep(spec, points, sweep_dir)
    outcomes, todo = _select(points, sweep_dir, retry_failed)
    bar = bars.bar(progress, total=len(outcomes) + len(todo), initial=len(outcomes), unit="run", desc=spec.name)
    failed = sum(o.status == Outcome.SKIPPED for o in outcomes.values())
    if failed:
        bar.set_postfix(failed=failed)
    executors: list[cf.Executor] = []

    def kill_busy(signum: int) -> None:  # a second signal: the pool's busy workers at once
        for pool in executors:
            getattr(pool, "kill_busy", lambda: None)()

    with signals.stopping(on_second=kill_busy):
        if todo:
            with executor.open(len(todo), initializer=_init_worker) as running:
                executors.append(running)
                for outcome in _schedule(running, todo, sweep_dir, executor.width(len(todo)), options, progress):
                    if outcome.statepoint.run_id in moved:
                        outcome = dataclasses.replace(outcome, set_aside=moved[outcome.statepoint.run_id])
                    outcomes[outcome.statepoint.run_id] = outcome
                    failed += outcome.status == Outcome.FAILED
                    bar.set_postfix(failed=failed)
                    bar.update(outcome.status != Outcome.INTERRUPTED)
                    if on_outcome:
                        on_outcome(outcome)
        bar.close()
    if signals.by_signal() and (signum := signals.requested()) is not None:
        raise RunInterrupted(signum, f"sweep {spec.name!r} stopped by {signal.Signals(signum).name}",
                             [o for o in outcomes.values() if o.status == Outcome.INTERRUPTED])
    return [outcomes[sp.run_id] for sp in points if sp.run_id in outcomes]


#: Seconds a stopping sweep waits for its running points to stop (then kills what is left).
STOP_GRACE_S = 8.0


def _schedule(executor, todo, sweep_dir, workers, options, progress):
    """Run StatePoints on an executor, at most ``workers`` at a time; yield RunOutcomes as they complete.

    A point another process holds goes to the back of the queue; once only such points
    are left, they are waited for.  A point whose worker died is run once more (it resumes
    from its checkpoint); if its worker dies again it fails with the signal named.  Once a
    stop is requested nothing new starts, and the running points are given
    :data:`STOP_GRACE_S` to stop.
    """
    waiting = collections.deque((sp, False) for sp in todo)
    running, retried, stop_since = {}, {}, None
    while waiting or running:
        while waiting and len(running) < workers and not signals.requested():
            sp, wait = waiting.popleft()
            future = executor.submit(_run_one, sp.to_dict(), str(sweep_dir / sp.run_id), options.replace(wait=wait),
                                     progress)
            running[future] = sp
        if signals.requested():
            waiting.clear()
            stop_since = stop_since or _forward_stop(executor)
            if time.monotonic() - stop_since > STOP_GRACE_S:
                if not hasattr(executor, "kill_busy"):  # a Dask cluster: its workers stop with it
                    yield from (RunOutcome(sp, sweep_dir / sp.run_id, Outcome.INTERRUPTED, "stopped") for sp in running.values())
                    return
                executor.kill_busy()
        if not running:
            break
        finished, _ = cf.wait(running, timeout=0.25, return_when=cf.FIRST_COMPLETED)
        for future in finished:
            sp = running.pop(future)
            status, error, wall = _result(future)
            if status == _Setback.DIED and sp.run_id not in retried and not signals.requested():
                retried[sp.run_id] = error  # once more, from its checkpoint
                waiting.appendleft((sp, False))
                continue
            if status == _Setback.DIED:
                status = Outcome.INTERRUPTED if signals.requested() else _record_death(sweep_dir / sp.run_id, error)
            if status == _Setback.DISK:  # the disk is shared: start nothing more, let the running points stop
                status = Outcome.FAILED
                signals.request(signal.SIGTERM, by_signal=False)
            if status == _Setback.BUSY:
                # someone else runs it: try the others first, then wait for it
                waiting.append((sp, not any(not w for _, w in waiting)))
                continue
            yield RunOutcome(sp, sweep_dir / sp.run_id, status, error, wall, retried_after=retried.get(sp.run_id, ""))


def _record_death(run_dir, error):
    """A point whose worker died twice: failed, with the signal named in its manifest."""
    RunFolder(run_dir).update_manifest(lambda manifest: manifest.replace(status=RunState.FAILED, error=error))
    return Outcome.FAILED


def _forward_stop(executor):
    """Pass a stop on to the executor's workers; return when it was asked."""
    if hasattr(executor, "stop"):
        executor.stop(signals.requested())
    return time.monotonic()


def _result(future):
    """(status, error, wall_s) of a finished task; status ``_Setback.DIED`` when its worker died."""
    try:
        return future.result()
    except WorkerDied as err:
        return _Setback.DIED, str(err), 0.0
    except Exception as err:  # noqa: BLE001 - a worker that died must not stop the sweep
        return Outcome.FAILED, f"{type(err).__name__}: {err}", 0.0
