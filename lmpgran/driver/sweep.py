"""Sweeps: a :class:`~lmpgran.driver.specs.SweepSpec` → run folders, skipping finished runs.

Each StatePoint's folder is ``<root>/<name>/<run-id>/``; the folder is checked writable before
any run starts.  A sweep writes its record (:class:`~lmpgran.io.runfolder.SweepFolder`: the spec
and its run ids, in grid order) and a ``pending`` manifest for every new point, then runs what is
not finished: pending and interrupted points (resuming from their checkpoints), and failed ones
only when asked (``retry_failed``).  A point whose lock another sweep holds is put back at the end
of the queue and finally waited for, so two sweeps over one folder never run a point twice.

Runs execute in a local pool of worker processes (:class:`~lmpgran.driver.pool.WorkerPool`: one
LAMMPS per process, ``OMP_NUM_THREADS=1``; a worker that dies fails only its point, which is
retried once) or on a Dask cluster; a failing run is recorded and the sweep goes on.  SIGINT and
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
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path

from tqdm import tqdm

from lmpgran.driver import runner, signals
from lmpgran.driver.damage import set_aside_damaged
from lmpgran.driver.pool import WorkerPool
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
    """What happened to one point of a sweep (the value is the word the sweep's summary prints)."""

    FINISHED = "finished"
    #: Finished here, continuing from a checkpoint.
    RESUMED = "resumed"
    #: Found finished: not run again.
    REUSED = "reused"
    FAILED = "failed"
    #: Failed earlier and not retried.
    SKIPPED = "skipped"
    #: Stopped by a signal (it keeps its last checkpoint).
    INTERRUPTED = "interrupted"
    #: A worker's word, never a point's outcome: another process holds the point's lock.
    BUSY = "busy"
    #: A worker's word: the disk is full (the point fails, the sweep stops starting points).
    DISK = "disk"
    #: A worker's word: the worker died (the point runs once more, then fails).
    DIED = "died"

    @property
    def done(self) -> bool:
        """Whether the point's results exist."""
        return self in (Outcome.FINISHED, Outcome.RESUMED, Outcome.REUSED)


@dataclass(frozen=True)
class RunOutcome:
    """What happened to one point of a sweep.

    Attributes
    ----------
    statepoint : StatePoint
    run_dir : Path
    status : Outcome
        Finished, resumed, reused, failed, skipped or interrupted (see :class:`Outcome`).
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
    def done(self):
        """Whether the point's results exist."""
        return Outcome(self.status).done


def _run_one(values, run_dir, dump_every, checkpoint_every, wait, run_bars):
    """Worker: run one StatePoint (given as a dict); report (status, error, wall_s).

    status is ``busy`` when another process holds the point's lock (and ``wait`` is false).
    """
    sp = StatePoint.from_dict(values)
    try:
        manifest = runner.run(sp, run_dir, dump_every=dump_every, progress=run_bars, checkpoint_every=checkpoint_every,
                              reuse=True, wait=wait, position=_BAR_LINE, label=f"{sp.run_id[:8]} Γ={sp.gamma:g}")
    except runfolder.RunLockedError as err:
        return Outcome.BUSY, str(err), 0.0
    except RunInterrupted as err:
        return Outcome.INTERRUPTED, str(err), 0.0
    except StorageError as err:
        return Outcome.DISK, str(err), 0.0
    except Exception as err:  # noqa: BLE001 - a failing run is recorded; the sweep goes on
        return Outcome.FAILED, f"{type(err).__name__}: {err}" if not isinstance(err, runner.EngineRunError) else str(err), 0.0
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


def check_writable(folder):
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


def load_sweep_record(sweep_dir):
    """The record of a sweep folder as a dict (name, base, grid, run_ids); InputError if there is none."""
    return SweepFolder(sweep_dir).read_record()


@dataclass(frozen=True)
class DaskTLS:
    """Certificates for a ``tls://`` Dask scheduler (paths to PEM files).

    Attributes
    ----------
    ca_file : str
        The certificate authority that signed the scheduler's and workers' certificates.
    cert, key : str
        This client's certificate and its private key.
    """

    ca_file: str
    cert: str
    key: str

    def security(self):
        """The ``distributed.Security`` of these certificates (encryption required)."""
        import distributed

        for name, path in (("tls-ca-file", self.ca_file), ("tls-cert", self.cert), ("tls-key", self.key)):
            if not Path(path).is_file():
                raise ParameterError(name, path, "no such file")
        return distributed.Security(tls_ca_file=self.ca_file, tls_client_cert=self.cert, tls_client_key=self.key,
                                    require_encryption=True)


def _connect(distributed, address, tls):
    """A Client of a running scheduler; one line naming the address when it cannot be reached."""
    if address.startswith("tls://"):
        security = tls.security() if tls else distributed.Security()  # else: the certificates of the Dask config
    elif tls is not None:
        raise ParameterError("dask", address, "certificates were given: the address must be tls://HOST:PORT")
    else:
        security = None  # plain tcp:// has no authentication: for trusted networks only
    try:
        return distributed.Client(address, security=security, timeout="15s")
    except (OSError, TimeoutError, ValueError, TypeError) as err:
        raise ParameterError("dask", address, f"cannot connect: {' '.join(str(err).split())[:300]}") from None


@contextlib.contextmanager
def open_executor(workers, dask=None, tls=None):
    """A concurrent.futures executor: a local pool of worker processes, or a Dask cluster's.

    Parameters
    ----------
    workers : int
        Worker processes (local pool, or the LocalCluster's workers).
    dask : None, "local" or str
        None: the local :class:`~lmpgran.driver.pool.WorkerPool`; ``"local"``: start a
        ``distributed.LocalCluster`` (TCP on 127.0.0.1, one thread per worker); otherwise the
        address of a running Dask scheduler whose workers have lmpgran installed: ``tls://host:port``
        (with ``tls``, or the certificates of the Dask config), or ``tcp://host:port`` on a trusted
        network only (no authentication: whoever reaches the port can run code on the workers).
    tls : DaskTLS or None
        Certificates for a ``tls://`` scheduler.

    Yields
    ------
    concurrent.futures.Executor
    """
    if dask is None:
        pool = WorkerPool(workers, initializer=_init_worker)
        try:
            yield pool
        finally:
            pool.shutdown(wait=not signals.requested(), cancel_futures=True)
        return
    try:
        import distributed
    except ImportError:
        raise ParameterError("dask", dask, "needs dask.distributed: pip install 'lmpgran[dask]'") from None
    with contextlib.ExitStack() as stack:
        if dask == "local":
            cluster = stack.enter_context(distributed.LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True, protocol="tcp", host="127.0.0.1",
                dashboard_address=":0", env={"OMP_NUM_THREADS": "1"}))
            client = stack.enter_context(distributed.Client(cluster))
        else:
            client = stack.enter_context(_connect(distributed, dask, tls))
        yield client.get_executor(pure=False)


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


def run_sweep(spec: SweepSpec, root="runs", workers=None, progress=True, dump_every=None,
              checkpoint_every=runner.CHECKPOINT_EVERY, dask=None, retry_failed=False, run_bars=False, tls=None,
              on_outcome=None):
    """Run every point of a sweep that is not finished yet.

    Parameters
    ----------
    spec : SweepSpec
    root : str or Path
        Results go to ``root/spec.name/<run-id>/``.
    workers : int or None
        Worker processes (default: one per core, at most one per run to do).
    progress : bool
        Show an overall progress bar (runs done / total, failures, ETA).
    dump_every : int or None
        Also write dumps (see :func:`lmpgran.driver.runner.run`); None: the spec's ``dump_every``.
    checkpoint_every : int or None
        Blocks between checkpoints of each run.
    dask : None, "local" or str
        Executor (see :func:`open_executor`).
    tls : DaskTLS or None
        Certificates for a ``tls://`` scheduler.
    retry_failed : bool
        Run only the points that failed before (default: run the pending and
        interrupted ones, and leave failed ones as they are).
    run_bars : bool
        Also show a progress bar per run (local pool only).
    on_outcome : callable or None
        Called with each RunOutcome as it completes (in the calling process).

    Returns
    -------
    list of RunOutcome
        In grid order; points left alone by ``retry_failed`` are absent.
    """
    points = spec.statepoints()
    dump_every = spec.dump_every if dump_every is None else dump_every
    sweep_dir = Path(root) / spec.name
    check_writable(sweep_dir)
    moved = {run_id: f"{problem}; moved to {where}" for run_id, where, problem in
             set_aside_damaged(sweep_dir, dict.fromkeys(sp.run_id for sp in points))}
    _record_sweep(spec, points, sweep_dir)
    outcomes, todo = _select(points, sweep_dir, retry_failed)
    workers = workers or os.cpu_count() or 1
    workers = max(1, min(workers, len(todo) or 1))
    total = len(outcomes) + len(todo)
    bar = tqdm(total=total, initial=len(outcomes), unit="run", desc=spec.name, disable=not progress)
    failed = sum(o.status == Outcome.SKIPPED for o in outcomes.values())
    if failed:
        bar.set_postfix(failed=failed)
    executors = []
    with signals.stopping(on_second=lambda signum: [getattr(e, "kill_busy", lambda: None)() for e in executors]):
        if todo:
            with open_executor(workers, dask, tls) as executor:
                executors.append(executor)
                for outcome in _schedule(executor, todo, sweep_dir, workers, dump_every, checkpoint_every,
                                         run_bars and not dask):
                    if outcome.statepoint.run_id in moved:
                        outcome = dataclasses.replace(outcome, set_aside=moved[outcome.statepoint.run_id])
                    outcomes[outcome.statepoint.run_id] = outcome
                    failed += outcome.status == Outcome.FAILED
                    bar.set_postfix(failed=failed)
                    bar.update(outcome.status != Outcome.INTERRUPTED)
                    if on_outcome:
                        on_outcome(outcome)
        bar.close()
    if signals.by_signal():
        raise RunInterrupted(signals.requested(), f"sweep {spec.name!r} stopped by "
                             f"{signal.Signals(signals.requested()).name}",
                             [o for o in outcomes.values() if o.status == Outcome.INTERRUPTED])
    return [outcomes[sp.run_id] for sp in points if sp.run_id in outcomes]


#: Seconds a stopping sweep waits for its running points to stop (then kills what is left).
STOP_GRACE_S = 8.0


def _schedule(executor, todo, sweep_dir, workers, dump_every, checkpoint_every, run_bars):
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
            future = executor.submit(_run_one, sp.to_dict(), str(sweep_dir / sp.run_id), dump_every,
                                     checkpoint_every, wait, run_bars)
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
            if status == Outcome.DIED and sp.run_id not in retried and not signals.requested():
                retried[sp.run_id] = error  # once more, from its checkpoint
                waiting.appendleft((sp, False))
                continue
            if status == Outcome.DIED:
                status = Outcome.INTERRUPTED if signals.requested() else _record_death(sweep_dir / sp.run_id, error)
            if status == Outcome.DISK:  # the disk is shared: start nothing more, let the running points stop
                status = Outcome.FAILED
                signals.request(signal.SIGTERM, by_signal=False)
            if status == Outcome.BUSY:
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
    """(status, error, wall_s) of a finished task; status ``died`` when its worker died."""
    try:
        return future.result()
    except WorkerDied as err:
        return Outcome.DIED, str(err), 0.0
    except Exception as err:  # noqa: BLE001 - a worker that died must not stop the sweep
        return Outcome.FAILED, f"{type(err).__name__}: {err}", 0.0
