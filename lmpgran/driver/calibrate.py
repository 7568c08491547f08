"""Calibration runs: the value of one contact parameter for which the ensemble T_f matches a target.

Each value the search asks for is one sweep (every target point × ``replicas``) in its own folder
``<root>/calibration-<parameter>-<target>-<hash>/<parameter>-<value>/``, run by the sweep machinery: a value
asked for again, or a calibration run again, reuses its finished runs by run id and resumes the unfinished
ones.  The search is ``scipy.optimize.minimize_scalar`` (bounded Brent) of the least squares on ln T_f over
the target (:mod:`lmpgran.analysis.calibration`), in ln p for damping and stiffness; then one value a flank
either side of its best, the local lines' least-squares value and its interval
(:func:`lmpgran.analysis.calibration.search_result`), and that value evaluated last.  Values are rounded to
4 significant digits, so the same sequence of values (and run ids) comes back on a rerun.  The record,
``calibration.json``, goes in the calibration's folder.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import optimize

from lmpgran.analysis import calibration, convergence, ensemble
from lmpgran.analysis.calibration import Calibration, Parameter, Response, Target
from lmpgran.driver import sweep
from lmpgran.driver.specs import SweepSpec
from lmpgran.errors import LmpgranError, ParameterError
from lmpgran.io import runfolder

log = logging.getLogger(__name__)

#: Replicas per point unless asked otherwise (the between-replica error needs two).
DEFAULT_REPLICAS = 2
#: A bed meets the target when its mean T_f misfit is within this fraction (or within twice its error).
DEFAULT_TOLERANCE = 0.05
#: S for a value where some point has no T_f (its Fermi fit failed): worse than any measured one.
_NO_FIT = 1e12


class CalibrationRunError(LmpgranError, RuntimeError):
    """Runs a calibration needs failed: the search cannot go on (exit 1)."""

    exit_status = 1


@dataclass(frozen=True)
class CalibrationPlan:
    """Everything a calibration runs, validated before the first run.

    Attributes
    ----------
    target : Target
    parameter : Parameter
    bounds : (float, float)
    base : dict
        StatePoint parameters of every run but the target's bed fields, Γ and the parameter.
    replicas : int
    folder : Path
        The calibration's folder under the root.
    """

    target: Target
    parameter: Parameter
    bounds: tuple
    base: dict
    replicas: int
    folder: Path

    def rows(self, value: float) -> list[dict]:
        """The StatePoint fields of each target point at ``value``: its bed, Γ, and what the parameter sets."""
        return [{**dict(p.bed), "gamma": p.gamma, **self.parameter.set({**self.base, **dict(p.bed)}, value)}
                for p in self.target.points]

    def spec(self, value: float) -> SweepSpec:
        """The sweep of every target point at ``value`` (its name names the value's folder)."""
        rows = self.rows(value)
        zipped = {key: [row[key] for row in rows] for key in rows[0]}
        name = f"{self.parameter.name}-{value:.4g}".replace("+", "")
        return SweepSpec(name, dict(self.base), {}, zipped, self.replicas)


def make_target(target: str, base: Mapping, given: Mapping) -> Target:
    """``"eq1a"`` (on the paper's beds N = 100 and 200, or the one bed ``--n-particles`` gives) or a table."""
    if target == "eq1a":
        beds = [{}] if "n_particles" in given else calibration.PAPER_BEDS
        return calibration.eq1a_target({**base, **given}, beds)
    return calibration.read_target_table(target)


def plan(target: Target, parameter: str, bounds: Sequence[float] | None, base: Mapping, given: Mapping,
         replicas: int = DEFAULT_REPLICAS, root: str | Path = "runs") -> CalibrationPlan:
    """Check a calibration and lay it out; every StatePoint it may run is validated at both bounds.

    Parameters
    ----------
    target : Target
    parameter : str
        ``damping``, ``stiffness`` or ``restitution``.
    bounds : (float, float) or None
        The search's interval (None: the parameter's default).
    base : mapping
        The bed's parameters from defaults and a spec (the target's bed fields override them).
    given : mapping
        The bed's parameters given as options: they may not contradict the target's beds, nor set Γ or the
        calibrated parameter.
    replicas : int
    root : str or Path

    Raises
    ------
    ParameterError
        Naming what is wrong.
    """
    par = calibration.parameter(parameter)
    lo, hi = par.check_bounds(par.default_bounds if bounds is None else bounds)
    sweep.check_replicas(replicas, "--replicas")
    for name in ("gamma", *par.fields):
        if name in given:
            raise ParameterError(name.replace("_", "-"), given[name], "is set by calibrate "
                                 f"({'the target gives Γ' if name == 'gamma' else f'it calibrates {par.name}'})")
    _check_beds(target, given)
    bed_fields = {k for p in target.points for k, _ in p.bed}
    merged = {k: v for k, v in {**calibration.PAPER_BASE, **base, **given}.items()
              if k not in bed_fields and k not in ("gamma", *par.fields)}
    tag = hashlib.sha256(json.dumps([par.name, target.to_dict(), merged], sort_keys=True, default=str).encode())
    name = re.sub(r"[^A-Za-z0-9_.-]", "_", target.name)
    folder = Path(root) / f"calibration-{par.name}-{name}-{tag.hexdigest()[:8]}"
    result = CalibrationPlan(target, par, (lo, hi), merged, replicas, folder)
    for value in (lo, hi):
        try:
            result.spec(value).statepoints()
        except ValueError as err:  # restitution: a contact that cannot reach it
            if isinstance(err, ParameterError):
                raise
            raise ParameterError("bounds", f"{lo:g} {hi:g}", str(err)) from None
    return result


def _check_beds(target: Target, given: Mapping) -> None:
    """Refuse an option that contradicts a bed the target names."""
    for point in target.points:
        for name, value in point.bed:
            if name in given and given[name] != value:
                raise ParameterError(name.replace("_", "-"), given[name],
                                     f"contradicts the target, whose bed has {name} = {value}")


def run_points(spec: SweepSpec, folder: Path, workers: int | None, progress: bool) -> list[sweep.RunOutcome]:
    """Run one value's sweep (the one call of the sweep machinery)."""
    return sweep.run_sweep(spec, folder, executor=sweep.LocalPool(workers), progress=progress)


def evaluate(plan: CalibrationPlan, value: float, workers: int | None = None, progress: bool = True) -> Response:
    """The ensemble T_f at every target point for ``value``, running (or reusing) its runs."""
    spec = plan.spec(value)
    outcomes = run_points(spec, plan.folder, workers, progress)
    if failed := [o for o in outcomes if not o.done]:
        raise CalibrationRunError(f"{len(failed)} of the {len(outcomes)} runs at {plan.parameter.name} = {value:g} "
                                  f"failed (first: {failed[0].statepoint.run_id}: {failed[0].error}); "
                                  f"see lmpgran status {plan.folder / spec.name}")
    by_point: dict[str, list] = {}
    for outcome in outcomes:
        by_point.setdefault(outcome.statepoint.point_id, []).append(outcome.run_dir)
    points = spec.statepoints()[:: plan.replicas]
    stats = [_ensemble(by_point[sp.point_id]) for sp in points]
    kind = (f"between replicas (K = {plan.replicas})" if plan.replicas > 1 else "within one run (K = 1)")
    return Response(value, np.array([s["mean"] for s in stats]), np.array([s["error"] for s in stats]),
                    np.array([s["within"] for s in stats]), np.array([s["n"] for s in stats]), kind, tuple(o.statepoint.run_id for o in outcomes),
                    str(plan.folder / spec.name))


def _ensemble(run_dirs: Sequence[Path]) -> dict:
    """Mean T_f and its error over one point's replicas (their live profiles' Fermi fits)."""
    fits = [convergence.progress(d) for d in run_dirs]
    return ensemble.between_replicas([f.t_f for f in fits], [f.error for f in fits])


def calibrate(plan: CalibrationPlan, workers: int | None = None, progress: bool = True,
              tolerance: float = DEFAULT_TOLERANCE, level: float = 0.95) -> Calibration:
    """Search the plan's bounds for the value, evaluate it, and write ``calibration.json`` in the plan's folder.

    The search: bounded Brent on S(u) (the parameter's ``tolerance`` in u), then an evaluation a ``flank`` on
    either side of the best one (inside the bounds), the local lines through the evaluations within a flank of
    it and their least-squares value (:func:`lmpgran.analysis.calibration.search_result`), evaluated last.

    Parameters
    ----------
    plan : CalibrationPlan
    workers : int or None
        Worker processes per value's sweep.
    progress : bool
        Progress bars of the sweeps.
    tolerance : float
        Relative T_f misfit a bed may keep and meet the target.
    level : float
        Confidence level of the interval.

    Returns
    -------
    Calibration
    """
    par, responses = plan.parameter, {}

    def response(value: float) -> Response:
        if value not in responses:
            responses[value] = evaluate(plan, value, workers, progress)
            log.info("%s = %g: S = %.4g", par.name, value, calibration.objective(plan.target, responses[value]))
        return responses[value]

    def misfit(u: float) -> float:
        s = calibration.objective(plan.target, response(par.from_search(u)))
        return s if math.isfinite(s) else _NO_FIT

    u_lo, u_hi = (par.to_search(b) for b in plan.bounds)
    optimize.minimize_scalar(misfit, bounds=(u_lo, u_hi), method="bounded", options={"xatol": par.tolerance})
    best = min(responses.values(), key=lambda r: calibration.objective(plan.target, r))
    u_best = par.to_search(best.value)
    for u in (u_best - par.flank, u_best + par.flank):
        response(par.from_search(min(max(u, u_lo), u_hi)))
    value, interval, at_bound, fit = calibration.search_result(plan.target, par, list(responses.values()),
                                                               plan.bounds, best.value, par.flank, level)
    final = response(value)
    result = calibration.conclude(plan.target, par, list(responses.values()), final, interval, plan.bounds,
                                  at_bound, tolerance, level)
    record = {**result.to_dict(), "sets": par.set(plan.base, result.value), "base": plan.base,
              "replicas": plan.replicas, "local_fit_values": list(fit.values), "folder": str(plan.folder)}
    runfolder.write_atomic(plan.folder / runfolder.CALIBRATION, json.dumps(_finite(record), indent=2, default=_plain)
                           + "\n")
    log.info("%s", result.verdict)
    return result


def _plain(value):
    """Numpy values in the record as plain JSON."""
    return value.item() if hasattr(value, "item") else str(value)


def _finite(value):
    """The record with NaN and infinities as null (strict JSON)."""
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
