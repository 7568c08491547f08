"""Sweep specs (TOML) → StatePoints → run folders, skipping finished runs.

A spec is a base StatePoint plus a grid::

    name = "quickstart"
    [base]
    n_particles = 100
    [grid]
    gamma = [1.2, 1.5, 2.0]

Every combination of the grid's values (outer product, in the order written) is one
StatePoint; its folder is ``<root>/<name>/<run-id>/``.  The whole spec is validated —
every StatePoint made — before any run starts.  Runs execute in a local process pool
(one LAMMPS per process, ``OMP_NUM_THREADS=1``); a failing run is recorded and the
sweep goes on.
"""

from __future__ import annotations

import concurrent.futures as cf
import itertools
import multiprocessing
import os
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from tqdm.auto import tqdm

from lmpgran import runner
from lmpgran.params import ParameterError, StatePoint

BUILTIN = "quickstart"
_SPEC_KEYS = {"name", "base", "grid"}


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
        Values per swept parameter.
    """

    name: str
    base: dict = field(default_factory=dict)
    grid: dict = field(default_factory=dict)

    def statepoints(self):
        """All StatePoints of the grid (validated), in grid order."""
        keys = list(self.grid)
        points = []
        for combo in itertools.product(*(self.grid[k] for k in keys)):
            values = dict(self.base)
            values.update(zip(keys, combo))
            points.append(StatePoint.from_dict(values))
        return points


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
        raise ParameterError(unknown[0], data[unknown[0]], f"unknown key in {source}; allowed: name, base, grid")
    name = data.get("name")
    if not isinstance(name, str) or not name or "/" in name:
        raise ParameterError("name", name, f"{source} needs a sweep name (a string without '/')")
    base, grid = data.get("base", {}), data.get("grid", {})
    if not isinstance(base, dict):
        raise ParameterError("base", base, "must be a table of parameters")
    if not isinstance(grid, dict):
        raise ParameterError("grid", grid, "must be a table of lists")
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise ParameterError(f"grid.{key}", values, "must be a non-empty list of values")
    spec = SweepSpec(name, dict(base), dict(grid))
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
    status : {"finished", "reused", "failed"}
    error : str
    wall_s : float
        Wall time of the run in s (0 when reused).
    """

    statepoint: StatePoint
    run_dir: Path
    status: str
    error: str = ""
    wall_s: float = 0.0


def _run_one(values, run_dir, dump_every):
    """Worker: run one StatePoint (given as a dict) and report (status, error, wall_s)."""
    sp = StatePoint.from_dict(values)
    try:
        manifest = runner.run(sp, run_dir, dump_every=dump_every, progress=False)
    except runner.LammpsRunError as err:
        return "failed", str(err), 0.0
    return "finished", "", manifest["timings"]["wall_s"]


def _init_worker():
    os.environ["OMP_NUM_THREADS"] = "1"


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


def run_sweep(spec: SweepSpec, root="runs", workers=None, progress=True, dump_every=None):
    """Run every point of a sweep that is not finished yet.

    Parameters
    ----------
    spec : SweepSpec
    root : str or Path
        Results go to ``root/spec.name/<run-id>/``.
    workers : int or None
        Worker processes (default: one per core, at most one per pending run).
    progress : bool
        Show an overall progress bar.
    dump_every : int or None
        Also write dumps (see :func:`lmpgran.runner.run`).

    Returns
    -------
    list of RunOutcome
        In grid order.
    """
    points = spec.statepoints()
    sweep_dir = Path(root) / spec.name
    check_writable(sweep_dir)
    outcomes = {}
    pending = []
    for sp in points:
        run_dir = sweep_dir / sp.run_id
        if runner.is_finished(run_dir, sp):
            outcomes[sp.run_id] = RunOutcome(sp, run_dir, "reused")
        elif sp.run_id not in {p.run_id for p in pending}:
            pending.append(sp)
    workers = workers or os.cpu_count() or 1
    workers = max(1, min(workers, len(pending) or 1))
    bar = tqdm(total=len(points), initial=len(outcomes), unit="run", desc=spec.name, disable=not progress)
    if pending:
        context = multiprocessing.get_context("spawn")
        with cf.ProcessPoolExecutor(max_workers=workers, mp_context=context, initializer=_init_worker) as pool:
            futures = {pool.submit(_run_one, sp.to_dict(), str(sweep_dir / sp.run_id), dump_every): sp for sp in pending}
            failed = 0
            for future in cf.as_completed(futures):
                sp = futures[future]
                try:
                    status, error, wall = future.result()
                except Exception as err:  # noqa: BLE001 - a worker that died must not stop the sweep
                    status, error, wall = "failed", f"{type(err).__name__}: {err}", 0.0
                failed += status == "failed"
                outcomes[sp.run_id] = RunOutcome(sp, sweep_dir / sp.run_id, status, error, wall)
                bar.set_postfix(failed=failed)
                bar.update(1)
    bar.close()
    return [outcomes[sp.run_id] for sp in points]
