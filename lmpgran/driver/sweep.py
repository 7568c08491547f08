"""Sweep specs (TOML) → StatePoints → run folders, skipping finished runs.

A spec is a base StatePoint plus a grid::

    name = "quickstart"
    [base]
    n_particles = 100
    [grid]
    gamma = [1.2, 1.5, 2.0]

Every combination of the grid's values (outer product, in the order written) is one
StatePoint.  A ``[zip]`` table holds lists of one length that change together (row i of
each, like Python's ``zip``), crossed with the grid: for parameters that are not
independent, such as the damping that keeps the restitution fixed as the stiffness
changes.  Each StatePoint's folder is ``<root>/<name>/<run-id>/``.  The whole spec is validated —
every StatePoint made — and the folder checked writable before any run starts.

A sweep writes its record (:class:`~lmpgran.io.runfolder.SweepFolder`: the spec and its run ids, in grid order) and a
``pending`` manifest for every new point, then runs what is not finished: pending and
interrupted points (resuming from their checkpoints), and failed ones only when asked
(``retry_failed``).  A point whose lock another sweep holds is put back at the end of
the queue and finally waited for, so two sweeps over one folder never run a point
twice.  Runs execute in a local process pool (one LAMMPS per process,
``OMP_NUM_THREADS=1``) or on a Dask cluster; a failing run is recorded and the sweep
goes on.
"""

from __future__ import annotations

import collections
import concurrent.futures as cf
import contextlib
import dataclasses
import itertools
import multiprocessing
import os
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from tqdm import tqdm

from lmpgran.driver import runner
from lmpgran.io import runfolder
from lmpgran.io.runfolder import RunFolder, SweepFolder
from lmpgran.model import runlength
from lmpgran.model.params import ParameterError, StatePoint

BUILTIN = "quickstart"
_SPEC_KEYS = {"name", "base", "grid", "zip", "replicas"}


@dataclass(frozen=True)
class SweepSpec:
    """A named base StatePoint and a grid of values.

    Attributes
    ----------
    name : str
        Sweep name; results go to ``<root>/<name>/``.
    base : dict
        Parameters shared by every point.
    grid : dict of str → list
        Values per swept parameter; every combination is a point.
    zipped : dict of str → list
        Lists of one length varied together (the spec's ``[zip]`` table): row i of every
        list is one set of values, crossed with the grid (the innermost loop).
    replicas : int
        Independent realizations of every point (the spec's top-level ``replicas``, default 1):
        replica indices 0 … replicas − 1, each its own run (see ``StatePoint.replica``).
    """

    name: str
    base: dict = field(default_factory=dict)
    grid: dict = field(default_factory=dict)
    zipped: dict = field(default_factory=dict)
    replicas: int = 1

    def statepoints(self):
        """All StatePoints of the grid times the zipped rows times the replicas (validated), in grid order.

        The replicas of one point are consecutive.
        """
        keys = list(self.grid)
        rows = [dict(zip(self.zipped, row)) for row in zip(*self.zipped.values())] or [{}]
        points = []
        for combo in itertools.product(*(self.grid[k] for k in keys)):
            for row in rows:
                values = {**self.base, **dict(zip(keys, combo)), **row}
                point = StatePoint.from_dict(values)
                points.append(point)
                points.extend(point.replace(replica=point.replica + r) for r in range(1, self.replicas))
        return points

    def with_replicas(self, replicas):
        """The same spec with ``replicas`` realizations per point (validated)."""
        check_replicas(replicas, "--replicas")
        return dataclasses.replace(self, replicas=replicas)


def check_replicas(value, key="replicas"):
    """Refuse a replica count that is not an integer ≥ 1, naming ``key``."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ParameterError(key, value, "must be an integer ≥ 1 (independent runs per state point)")


def parse_spec(data, source="spec"):
    """Validate a parsed TOML mapping and make a SweepSpec.

    Raises
    ------
    ParameterError
        Naming the offending key: unknown top-level key, missing name, a grid entry
        that is not a non-empty list, or any StatePoint parameter error.
    """
    unknown = sorted(set(data) - _SPEC_KEYS)
    if unknown:
        raise ParameterError(unknown[0], data[unknown[0]],
                             f"unknown key in {source}; allowed: name, base, grid, zip, replicas")
    name = data.get("name")
    if not isinstance(name, str) or not name or "/" in name:
        raise ParameterError("name", name, f"{source} needs a sweep name (a string without '/')")
    base, grid, zipped = data.get("base", {}), data.get("grid", {}), data.get("zip", {})
    if not isinstance(base, dict):
        raise ParameterError("base", base, "must be a table of parameters")
    if not isinstance(grid, dict):
        raise ParameterError("grid", grid, "must be a table of lists")
    if not isinstance(zipped, dict):
        raise ParameterError("zip", zipped, "must be a table of lists of one length")
    for table, entries in (("grid", grid), ("zip", zipped)):
        for key, values in entries.items():
            if not isinstance(values, list) or not values:
                raise ParameterError(f"{table}.{key}", values, "must be a non-empty list of values")
    lengths = {len(v) for v in zipped.values()}
    if len(lengths) > 1:
        key = next(k for k, v in zipped.items() if len(v) != len(next(iter(zipped.values()))))
        raise ParameterError(f"zip.{key}", zipped[key], f"every zip list needs the same length; got lengths {sorted(lengths)}")
    both = sorted(set(grid) & set(zipped))
    if both:
        raise ParameterError(f"zip.{both[0]}", zipped[both[0]], "is also in the grid; a parameter goes in one of them")
    replicas = data.get("replicas", 1)
    check_replicas(replicas)
    spec = SweepSpec(name, dict(base), dict(grid), dict(zipped), replicas)
    spec.statepoints()  # validate every point before anything runs
    return spec


def load_spec(path):
    """Read and validate a sweep spec from a TOML file."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as err:
        raise ParameterError("spec", str(path), f"not valid TOML: {err}") from None
    return parse_spec(data, source=str(path))


def preset_names():
    """Names of the sweep specs shipped with lmpgran (``runs/*.toml``)."""
    return sorted(f.name[:-5] for f in resources.files("lmpgran.presets").iterdir() if f.name.endswith(".toml"))


def find_spec(name_or_path):
    """A spec from a TOML file, or a shipped preset by name (``paper_fig1_quick``)."""
    if name_or_path is None:
        return builtin_spec()
    if Path(name_or_path).exists() or name_or_path.endswith(".toml"):
        if not Path(name_or_path).exists():
            raise ParameterError("spec", name_or_path, "no such file")
        return load_spec(name_or_path)
    if name_or_path in preset_names():
        return builtin_spec(name_or_path)
    raise ParameterError("spec", name_or_path, f"neither a file nor a preset; presets: {', '.join(preset_names())}")


def builtin_spec(name=BUILTIN):
    """A spec shipped with lmpgran (``runs/<name>.toml`` of the source tree)."""
    text = (resources.files("lmpgran.presets") / f"{name}.toml").read_text()
    return parse_spec(tomllib.loads(text), source=f"built-in {name}")


@dataclass(frozen=True)
class RunOutcome:
    """What happened to one point of a sweep.

    Attributes
    ----------
    statepoint : StatePoint
    run_dir : Path
    status : {"finished", "resumed", "reused", "failed", "skipped"}
        ``resumed``: finished here, continuing from a checkpoint; ``skipped``: failed
        earlier and not retried.
    error : str
    wall_s : float
        Wall time of the run's attempts in s (0 when reused).
    """

    statepoint: StatePoint
    run_dir: Path
    status: str
    error: str = ""
    wall_s: float = 0.0

    @property
    def done(self):
        """Whether the point's results exist."""
        return self.status in ("finished", "resumed", "reused")


def _run_one(values, run_dir, dump_every, checkpoint_every, wait, run_bars):
    """Worker: run one StatePoint (given as a dict); report (status, error, wall_s).

    status is ``busy`` when another process holds the point's lock (and ``wait`` is false).
    """
    sp = StatePoint.from_dict(values)
    try:
        manifest = runner.run(sp, run_dir, dump_every=dump_every, progress=run_bars, checkpoint_every=checkpoint_every,
                              reuse=True, wait=wait, position=_BAR_LINE, label=f"{sp.run_id[:8]} Γ={sp.gamma:g}")
    except runfolder.RunLockedError as err:
        return "busy", str(err), 0.0
    except Exception as err:  # noqa: BLE001 - a failing run is recorded; the sweep goes on
        return "failed", f"{type(err).__name__}: {err}" if not isinstance(err, runner.EngineRunError) else str(err), 0.0
    if manifest.get("reused"):
        return "reused", "", 0.0
    status = "resumed" if manifest["attempts"][-1]["resumed_from_step"] else "finished"
    return status, "", manifest["timings"]["wall_s"]


#: Line of this worker's per-run progress bar, below the overall bar (set in each pool worker).
_BAR_LINE = None


def _init_worker(lines):
    """Pool worker start: one OpenMP thread, and a line of its own for per-run bars."""
    global _BAR_LINE
    os.environ["OMP_NUM_THREADS"] = "1"
    _BAR_LINE = lines.get()


def check_writable(folder):
    """Create ``folder`` if needed and make sure files can be written there."""
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / f".write-test-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    except OSError as err:
        raise ParameterError("root", str(folder), f"folder is not writable: {err.strerror}") from None


def _record_sweep(spec, points, sweep_dir):
    """Write the sweep's record and a pending manifest for every point that has none."""
    sweep = SweepFolder(sweep_dir)
    sweep.write_record({"name": spec.name, "base": spec.base, "grid": spec.grid, "zip": spec.zipped,
                        "replicas": spec.replicas, "run_ids": [sp.run_id for sp in points]})
    for sp in points:
        folder = sweep.run(sp.run_id)
        if folder.read_manifest() is not None:
            continue
        with contextlib.suppress(runfolder.RunLockedError), folder.lock():
            if folder.read_manifest() is None:
                folder.write_statepoint(sp)
                folder.write_manifest({"status": runfolder.PENDING, "run_id": sp.run_id, "statepoint": sp.to_dict()})


def load_sweep_record(sweep_dir):
    """The record of a sweep folder as a dict (name, base, grid, run_ids); InputError if there is none."""
    return SweepFolder(sweep_dir).read_record()


@contextlib.contextmanager
def open_executor(workers, dask=None):
    """A concurrent.futures executor: a local spawn process pool, or a Dask cluster's.

    Parameters
    ----------
    workers : int
        Worker processes (local pool, or the LocalCluster's workers).
    dask : None, "local" or str
        None: local process pool; ``"local"``: start a ``distributed.LocalCluster``
        (TCP on 127.0.0.1, one thread per worker); otherwise the address of a running
        Dask scheduler (``tcp://host:port``), whose workers must have lmpgran installed.

    Yields
    ------
    concurrent.futures.Executor
    """
    if dask is None:
        context = multiprocessing.get_context("spawn")
        lines = context.Queue()
        for line in range(1, workers + 1):
            lines.put(line)
        with cf.ProcessPoolExecutor(max_workers=workers, mp_context=context, initializer=_init_worker,
                                    initargs=(lines,)) as pool:
            yield pool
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
            client = stack.enter_context(distributed.Client(dask))
        yield client.get_executor(pure=False)


def _select(points, sweep_dir, retry_failed):
    """Split points into outcomes known without running and the StatePoints to run."""
    known, todo, seen = {}, [], set()
    for sp in points:
        run_dir = sweep_dir / sp.run_id
        now = RunFolder(run_dir).state()
        if (now == runfolder.FINISHED and RunFolder(run_dir).is_finished(sp.run_id)
                and runlength.satisfies(RunFolder(run_dir).read_manifest(), sp)):
            known[sp.run_id] = RunOutcome(sp, run_dir, "reused")
        elif now == runfolder.FAILED and not retry_failed:
            error = (RunFolder(run_dir).read_manifest() or {}).get("error", "")
            known[sp.run_id] = RunOutcome(sp, run_dir, "skipped", error)
        elif retry_failed and now != runfolder.FAILED:
            continue  # only failed points are retried
        elif sp.run_id not in seen:
            todo.append(sp)
            seen.add(sp.run_id)
    return known, todo


def run_sweep(spec: SweepSpec, root="runs", workers=None, progress=True, dump_every=None,
              checkpoint_every=runner.CHECKPOINT_EVERY, dask=None, retry_failed=False, run_bars=False,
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
        Also write dumps (see :func:`lmpgran.driver.runner.run`).
    checkpoint_every : int or None
        Blocks between checkpoints of each run.
    dask : None, "local" or str
        Executor (see :func:`open_executor`).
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
    sweep_dir = Path(root) / spec.name
    check_writable(sweep_dir)
    _record_sweep(spec, points, sweep_dir)
    outcomes, todo = _select(points, sweep_dir, retry_failed)
    workers = workers or os.cpu_count() or 1
    workers = max(1, min(workers, len(todo) or 1))
    total = len(outcomes) + len(todo)
    bar = tqdm(total=total, initial=len(outcomes), unit="run", desc=spec.name, disable=not progress)
    failed = sum(o.status == "skipped" for o in outcomes.values())
    if failed:
        bar.set_postfix(failed=failed)
    if todo:
        with open_executor(workers, dask) as executor:
            for outcome in _schedule(executor, todo, sweep_dir, workers, dump_every, checkpoint_every, run_bars and not dask):
                outcomes[outcome.statepoint.run_id] = outcome
                failed += outcome.status == "failed"
                bar.set_postfix(failed=failed)
                bar.update(1)
                if on_outcome:
                    on_outcome(outcome)
    bar.close()
    return [outcomes[sp.run_id] for sp in points if sp.run_id in outcomes]


def _schedule(executor, todo, sweep_dir, workers, dump_every, checkpoint_every, run_bars):
    """Run StatePoints on an executor, at most ``workers`` at a time; yield RunOutcomes as they complete.

    A point another process holds goes to the back of the queue; once only such points
    are left, they are waited for.
    """
    queue = collections.deque((sp, False) for sp in todo)
    running = {}
    while queue or running:
        while queue and len(running) < workers:
            sp, wait = queue.popleft()
            future = executor.submit(_run_one, sp.to_dict(), str(sweep_dir / sp.run_id), dump_every,
                                     checkpoint_every, wait, run_bars)
            running[future] = sp
        finished, _ = cf.wait(running, return_when=cf.FIRST_COMPLETED)
        for future in finished:
            sp = running.pop(future)
            try:
                status, error, wall = future.result()
            except Exception as err:  # noqa: BLE001 - a worker that died must not stop the sweep
                status, error, wall = "failed", f"{type(err).__name__}: {err}", 0.0
            if status == "busy":
                # someone else runs it: try the others first, then wait for it
                queue.append((sp, not any(not w for _, w in queue)))
                continue
            yield RunOutcome(sp, sweep_dir / sp.run_id, status, error, wall)
