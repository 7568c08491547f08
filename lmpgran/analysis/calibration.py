"""Calibration numerics: a target T_f(Γ) per bed, the ensemble response to one contact parameter, the best value
and its interval.  Pure functions of values (no runs; :mod:`lmpgran.driver.calibrate` runs the iterations).

The target
    A :class:`Target` holds T_f (cm) with its error at each Γ of one or more beds (a bed: the StatePoint
    fields that tell it apart, such as ``n_particles``).  :func:`eq1a_target` makes the paper's eq. 1a
    (α = 1, H0 above the take-off point) on given beds; :func:`read_target_table` reads a user's table
    (columns ``Gamma``, ``T_f [cm]``, ``T_f err [cm]``, and optional columns named as StatePoint fields).

The objective
    Least squares on log T_f: r_i = ln(T_f,model,i / T_f,target,i) and S = Σ w_i r_i², with
    w_i = 1/(σ_target,i / T_f,target,i)² when every target point has an error > 0, else w_i = 1 (a theory,
    such as eq. 1a, has none).  The model's own between-replica errors never weight the fit (with two replicas
    they have one degree of freedom each); they enter only the interval.

The interval
    Propagation of the errors through the response's slope at the solution: with u the searched coordinate
    (ln p for damping and stiffness, p for restitution) and s_i = d ln T_f,i / du there (a straight line through
    the evaluated values nearest the best one), the best u moves by δu = −Σ w s ε / Σ w s² when the residuals
    move by ε, so var u = Σ w² s² σ_i² / (Σ w s²)², σ_i² = (σ_model,i/T_model,i)² + (σ_target,i/T_target,i)².
    σ_model is the ensemble's T_f error (between replicas for K ≥ 2, the run's within-run error for K = 1).
    The interval is u ± z·√var (z = 1.96 for 95 %), mapped back to p.  It holds the statistical uncertainty
    of the simulations and of the target, not the misfit of a target the model cannot meet (the residuals per
    bed say that), nor the slope's own uncertainty.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import stats

from lmpgran.errors import InputError, ParameterError
from lmpgran.model import contact, theory
from lmpgran.model.params import StatePoint

log = logging.getLogger(__name__)

#: Columns a target table must have.
GAMMA, T_F, T_F_ERR = "Gamma", "T_f [cm]", "T_f err [cm]"
#: StatePoint fields a target table's bed columns may not name (Γ is the table's own axis; run controls and the
#: replica index are not the bed).
_NOT_BED = {"gamma", "replica", "target_error", "max_cycles"}
#: The beds of the paper's Fig. 3 (sine floor, Ω = 4) and the Γ of the default target.
PAPER_BEDS = ({"n_particles": 100}, {"n_particles": 200})
PAPER_GAMMAS = (2.0, 2.5, 3.0, 3.5, 4.0)
PAPER_BASE = {"columns": 4, "waveform": "sine"}
#: Γ of the impact speed at which ``restitution`` is judged (2Γg/ω, as the stiffness sweep at fixed restitution).
RESTITUTION_GAMMA = 2.5


@dataclass(frozen=True)
class TargetPoint:
    """One target value.

    Attributes
    ----------
    bed : tuple of (str, object)
        The StatePoint fields naming the bed, sorted by name (empty: the base bed).
    gamma : float
        Γ.
    t_f, t_f_err : float
        Target T_f and its one-sigma error in cm (0: exact, a theory).
    """

    bed: tuple
    gamma: float
    t_f: float
    t_f_err: float


@dataclass(frozen=True)
class Target:
    """What the calibration matches: T_f at each Γ of one or more beds.

    Attributes
    ----------
    name : str
        ``"eq1a"`` or the table's file name without its suffix (names the calibration's folder).
    source : str
        Where the values come from, for the record.
    points : tuple of TargetPoint
    """

    name: str
    source: str
    points: tuple

    @property
    def beds(self) -> list[tuple]:
        """The beds in the order they first appear."""
        return list(dict.fromkeys(p.bed for p in self.points))

    @property
    def weighted(self) -> bool:
        """Whether the least squares are weighted by the target's errors (every point has one > 0)."""
        return all(p.t_f_err > 0 for p in self.points)

    def weights(self) -> np.ndarray:
        """w_i, shape (n,): 1/(relative target error)², or ones when some point has no error."""
        if not self.weighted:
            return np.ones(len(self.points))
        return np.array([(p.t_f / p.t_f_err) ** 2 for p in self.points])

    def to_dict(self) -> dict:
        return {"name": self.name, "source": self.source, "weighted": self.weighted,
                "points": [{"bed": dict(p.bed), "Gamma": p.gamma, "T_f_cm": p.t_f, "T_f_err_cm": p.t_f_err}
                           for p in self.points]}


def bed_label(bed: tuple) -> str:
    """``"n_particles=200"`` (``"base bed"`` for an empty one)."""
    return ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in bed) or "base bed"


def eq1a_target(base: Mapping, beds: Sequence[Mapping] = PAPER_BEDS, gammas: Sequence[float] = PAPER_GAMMAS,
                alpha: float = 1.0) -> Target:
    """The paper's eq. 1a (H0 above the take-off point) at each Γ of each bed.

    Parameters
    ----------
    base : mapping
        StatePoint parameters shared by the beds (D, f, g and the waveform set eq. 1a).
    beds : sequence of mapping
        The fields that tell each bed apart.
    gammas : sequence of float
    alpha : float
        Eq. 1a's α (the paper's best fit: 1).
    """
    points = []
    for bed in beds:
        sp = StatePoint.from_dict({**base, **bed})
        for gamma in gammas:
            t_f = float(theory.fermi_temperature_eq1a(gamma, sp.diameter, sp.frequency, sp.gravity, "takeoff",
                                                      alpha, sp.waveform))
            points.append(TargetPoint(tuple(sorted(bed.items())), float(gamma), t_f, 0.0))
    return Target("eq1a", f"eq. 1a, alpha = {alpha:g}, H0 above the take-off point", tuple(points))


def read_target_table(path: str | Path) -> Target:
    """A target from a CSV table: ``Gamma``, ``T_f [cm]``, ``T_f err [cm]`` and optional bed columns.

    Bed columns are named as StatePoint fields (``n_particles``, ``columns``, ``waveform`` …); other columns
    are ignored.

    Raises
    ------
    InputError
        The file cannot be read, lacks a column, holds a value that is not a positive number, or has fewer
        than two values of Γ.
    """
    import pandas as pd

    path = Path(path)
    try:
        table = pd.read_csv(path)
    except (OSError, ValueError) as err:
        raise InputError(path, f"cannot be read as a CSV table ({' '.join(str(err).split())})") from None
    if missing := [c for c in (GAMMA, T_F, T_F_ERR) if c not in table.columns]:
        raise InputError(path, f"has no column {missing[0]!r}; a target table needs {GAMMA!r}, {T_F!r} and {T_F_ERR!r}")
    fields = {f.name for f in dataclasses.fields(StatePoint)} - _NOT_BED
    bed_columns = sorted(c for c in table.columns if c in fields)
    if ignored := [c for c in table.columns if c not in fields and c not in (GAMMA, T_F, T_F_ERR)]:
        log.info("target %s: columns %s are not StatePoint fields; ignored", path, ", ".join(map(str, ignored)))
    values = table[[GAMMA, T_F, T_F_ERR]].apply(pd.to_numeric, errors="coerce")
    bad = ~np.isfinite(values.to_numpy(dtype=float)).all(axis=1) | (values[GAMMA] <= 0) | (values[T_F] <= 0) | (
        values[T_F_ERR] < 0)
    if bad.any():
        row = int(np.flatnonzero(bad.to_numpy())[0])
        raise InputError(path, f"row {row + 1}: Γ and T_f must be positive numbers and the error ≥ 0")
    if values[GAMMA].nunique() < 2:
        raise InputError(path, f"has {values[GAMMA].nunique()} value of Γ; a calibration needs at least two")
    keys = [(tuple(table[c].iloc[i] for c in bed_columns), values[GAMMA].iloc[i]) for i in range(len(table))]
    if len(set(keys)) < len(keys):
        row = next(i for i, k in enumerate(keys) if k in keys[:i])
        raise InputError(path, f"row {row + 1}: the bed and Γ of an earlier row again (one row per bed and Γ)")
    points = tuple(TargetPoint(tuple(sorted((c, _plain(table[c].iloc[i])) for c in bed_columns)),
                               float(values[GAMMA].iloc[i]), float(values[T_F].iloc[i]), float(values[T_F_ERR].iloc[i]))
                   for i in range(len(table)))
    return Target(path.stem, str(path), points)


def _plain(value):
    """A table cell as a plain Python value (numpy scalars → int/float/str)."""
    return value.item() if hasattr(value, "item") else value


# -- the parameters -----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Parameter:
    """A contact parameter calibrate can search.

    Attributes
    ----------
    name : str
        As the user names it (``--parameter``).
    fields : tuple of str
        The StatePoint fields it sets (the bed options may not give them).
    unit : str
    log_scale : bool
        Searched in ln p (positive quantities spanning decades) rather than in p.
    physical : tuple of float
        Open interval of physical values.
    default_bounds : tuple of float
    alternatives : str
        Which parameters would have to move when no value of this one meets the target.
    """

    name: str
    fields: tuple
    unit: str
    log_scale: bool
    physical: tuple
    default_bounds: tuple
    alternatives: str

    def to_search(self, value: float) -> float:
        """The searched coordinate u of a value p."""
        return math.log(value) if self.log_scale else value

    def from_search(self, u: float) -> float:
        """The value p of a searched coordinate u, to 4 significant digits (run ids stay readable and stable)."""
        value = math.exp(u) if self.log_scale else u
        return float(f"{value:.4g}")

    def check_bounds(self, bounds: Sequence[float]) -> tuple[float, float]:
        """The bounds as (low, high), refused by name when reversed or not physical."""
        lo, hi = (float(b) for b in bounds)
        if not (math.isfinite(lo) and math.isfinite(hi)) or lo >= hi:
            raise ParameterError("bounds", f"{lo:g} {hi:g}", "give LO HI with LO < HI")
        low, high = self.physical
        if not (low < lo and hi < high):
            raise ParameterError("bounds", f"{lo:g} {hi:g}", f"{self.name} must lie in ({low:g}, {high:g}) {self.unit}")
        return lo, hi

    def set(self, base: Mapping, value: float) -> dict:
        """The StatePoint fields this parameter sets to ``value`` on the bed ``base``."""
        if self.name != "restitution":
            return {self.fields[0]: value}
        sp = StatePoint.from_dict(dict(base))
        speed = contact.reference_impact_speed(RESTITUTION_GAMMA, sp.frequency, sp.gravity, sp.diameter)
        return {"damping": float(f"{contact.damping_for_restitution(sp.contact, sp.mass / 2, speed, value):.5g}")}


PARAMETERS = {p.name: p for p in (
    Parameter("damping", ("damping",), "1/s", True, (0.0, math.inf), (250.0, 5000.0), "stiffness or friction"),
    Parameter("stiffness", ("stiffness",), "dyn/cm^1.5 (hertz) or dyn/cm (hooke)", True, (0.0, math.inf),
              (3e5, 3e7), "damping or friction"),
    Parameter("restitution", ("damping",), "(particle pair, head-on at 2Γg/ω, Γ = 2.5)", False, (0.0, 1.0),
              (0.3, 0.95), "stiffness or friction"),
)}


def parameter(name: str) -> Parameter:
    """The :class:`Parameter` called ``name``; ParameterError naming the known ones otherwise."""
    if name not in PARAMETERS:
        raise ParameterError("parameter", name, f"unknown; known: {', '.join(PARAMETERS)}")
    return PARAMETERS[name]


# -- the response and the fit -------------------------------------------------------------------------------
@dataclass(frozen=True)
class Response:
    """The ensemble T_f at every target point for one value of the parameter.

    Attributes
    ----------
    value : float
        p.
    t_f, t_f_err : ndarray, shape (n,)
        Ensemble mean T_f and its error in cm, per target point (NaN where no fit).
    replicas : ndarray of int, shape (n,)
        Replicas behind each mean.
    error_kind : str
        What ``t_f_err`` is (between replicas, or within one run).
    run_ids : tuple of str
    sweep_dir : str
    """

    value: float
    t_f: np.ndarray
    t_f_err: np.ndarray
    replicas: np.ndarray
    error_kind: str
    run_ids: tuple
    sweep_dir: str


def log_residuals(target: Target, response: Response) -> np.ndarray:
    """r_i = ln(T_f,model / T_f,target), shape (n,)."""
    return np.log(response.t_f / np.array([p.t_f for p in target.points]))


def objective(target: Target, response: Response) -> float:
    """S = Σ w r² (inf when some target point has no model T_f)."""
    r = log_residuals(target, response)
    return float(np.sum(target.weights() * r**2)) if np.isfinite(r).all() else math.inf


def residual_variance(target: Target, response: Response) -> np.ndarray:
    """σ_i² of r_i: the model's and the target's relative errors in quadrature, shape (n,)."""
    t = np.array([(p.t_f, p.t_f_err) for p in target.points])
    return (response.t_f_err / response.t_f) ** 2 + (t[:, 1] / t[:, 0]) ** 2


def slopes(responses: Sequence[Response], best: Response, par: Parameter) -> np.ndarray:
    """d ln T_f / du at the best value, per target point, shape (n,): a line through the best evaluation and
    its nearest evaluated neighbour on each side."""
    ordered = sorted(responses, key=lambda r: r.value)
    k = next(i for i, r in enumerate(ordered) if r.value == best.value)
    near = ordered[max(0, k - 1): k + 2]
    if len(near) < 2:
        return np.full(len(best.t_f), np.nan)
    u = np.array([par.to_search(r.value) for r in near])
    y = np.log(np.array([r.t_f for r in near]))  # (m, n)
    return np.polyfit(u, y, 1)[0]


@dataclass(frozen=True)
class BedResidual:
    """How one bed meets the target at the best value.

    Attributes
    ----------
    bed : tuple
    mean, error : float
        Weighted mean of its log residuals ln(T_f,model/T_f,target) and that mean's error (the residuals'
        errors propagated).
    meets : bool
        |mean| ≤ max(tolerance, 2·error).
    """

    bed: tuple
    mean: float
    error: float
    meets: bool


def bed_residuals(target: Target, response: Response, tolerance: float) -> list[BedResidual]:
    """Per bed: the weighted mean log residual, its error, and whether it meets the target within ``tolerance``."""
    r, var, w = log_residuals(target, response), residual_variance(target, response), target.weights()
    out = []
    for bed in target.beds:
        m = np.array([p.bed == bed for p in target.points])
        mean = float(np.sum(w[m] * r[m]) / np.sum(w[m]))
        error = float(np.sqrt(np.sum(w[m] ** 2 * var[m])) / np.sum(w[m]))
        out.append(BedResidual(bed, mean, error, bool(abs(mean) <= max(tolerance, 2.0 * error))))
    return out


def interval(target: Target, best: Response, slope: np.ndarray, par: Parameter, level: float = 0.95
             ) -> tuple[float, float]:
    """The ``level`` interval of the best value by propagation through the slope (module docstring);
    (NaN, NaN) when the response is flat there."""
    w, var = target.weights(), residual_variance(target, best)
    curvature = float(np.sum(w * slope**2))
    if not np.isfinite(curvature) or curvature <= 0:
        return math.nan, math.nan
    sigma_u = math.sqrt(float(np.sum(w**2 * slope**2 * var))) / curvature
    z = float(stats.norm.ppf(0.5 + level / 2))
    u = par.to_search(best.value)
    lo, hi = u - z * sigma_u, u + z * sigma_u
    back = (math.exp if par.log_scale else float)
    return float(back(lo)), float(back(hi))


@dataclass(frozen=True)
class Calibration:
    """The outcome of a calibration.

    Attributes
    ----------
    parameter : Parameter
    target : Target
    value : float
        The best value found (the evaluated one of least S).
    interval : tuple of float
        Its ``level`` interval (low, high), by propagation through the slope (module docstring).
    level : float
    bounds : tuple of float
    best : Response
        The ensembles at ``value``.
    beds : tuple of BedResidual
    met : bool
        Whether every bed meets the target within ``tolerance`` at ``value``.
    at_bound : bool
        Whether ``value`` lies at one of the bounds (within the search's tolerance): the best value may lie beyond.
    tolerance : float
        The relative T_f misfit a bed may keep and still meet the target (as a log residual).
    evaluations : tuple of Response
        Every value evaluated, in the order the search asked for them.
    """

    parameter: Parameter
    target: Target
    value: float
    interval: tuple
    level: float
    bounds: tuple
    best: Response
    beds: tuple
    met: bool
    at_bound: bool
    tolerance: float
    evaluations: tuple

    @property
    def verdict(self) -> str:
        """One sentence: met, or why not and what would have to move instead."""
        p = self.parameter.name
        if self.met:
            return f"{p} = {self.value:.4g} meets the target on every bed within {self.tolerance:.0%} in T_f"
        off = "; ".join(f"{bed_label(b.bed)}: T_f {math.expm1(b.mean):+.0%} (± {b.error:.1%})"
                        for b in self.beds if not b.meets)
        where = " at the bound of the search" if self.at_bound else ""
        return (f"no {p} within [{self.bounds[0]:g}, {self.bounds[1]:g}] meets the target: at the best value "
                f"{self.value:.4g}{where}, {off}; {self.parameter.alternatives} would have to move instead")

    def residual_rows(self) -> list[dict]:
        """One row per target point: the bed, Γ, model and target T_f with their errors, the log residual."""
        r = log_residuals(self.target, self.best)
        return [{"bed": dict(p.bed), "Gamma": p.gamma, "T_f_cm": float(self.best.t_f[i]),
                 "T_f_err_cm": float(self.best.t_f_err[i]), "replicas": int(self.best.replicas[i]),
                 "target_T_f_cm": p.t_f, "target_T_f_err_cm": p.t_f_err, "ratio": float(math.exp(r[i])),
                 "log_residual": float(r[i])} for i, p in enumerate(self.target.points)]

    def to_dict(self) -> dict:
        """The record written as ``calibration.json``."""
        return {
            "parameter": self.parameter.name, "unit": self.parameter.unit,
            "value": self.value, "interval": list(self.interval), "level": self.level,
            "interval_method": "propagation of the ensemble and target errors through the response's slope at the "
                               "best value (lmpgran.analysis.calibration)",
            "model_error": self.best.error_kind, "bounds": list(self.bounds), "met": self.met,
            "at_bound": self.at_bound, "tolerance": self.tolerance, "verdict": self.verdict,
            "residuals": self.residual_rows(),
            "beds": [{"bed": dict(b.bed), "mean_log_residual": b.mean, "error": b.error, "meets": b.meets}
                     for b in self.beds],
            "target": self.target.to_dict(),
            "evaluations": [{"value": r.value, "objective": objective(self.target, r), "sweep_dir": r.sweep_dir,
                             "run_ids": list(r.run_ids)} for r in self.evaluations],
            "runs": sorted({i for r in self.evaluations for i in r.run_ids}),
        }


def conclude(target: Target, par: Parameter, responses: Sequence[Response], bounds: tuple, tolerance: float,
             search_tolerance: float, level: float = 0.95) -> Calibration:
    """The calibration from every evaluated response: the best one, its interval, the residuals per bed.

    Parameters
    ----------
    target : Target
    par : Parameter
    responses : sequence of Response
        Every evaluation, in the order made.
    bounds : (float, float)
    tolerance : float
        Relative misfit in T_f a bed may keep and meet the target.
    search_tolerance : float
        The search's tolerance in u: a best value this close to a bound is at the bound.
    level : float
        Confidence level of the interval.
    """
    best = min(responses, key=lambda r: objective(target, r))
    beds = tuple(bed_residuals(target, best, tolerance))
    u = par.to_search(best.value)
    at_bound = min(abs(u - par.to_search(b)) for b in bounds) <= 2 * search_tolerance
    low, high = interval(target, best, slopes(responses, best, par), par, level)
    return Calibration(par, target, best.value, (low, high), level, tuple(bounds), best, beds,
                       all(b.meets for b in beds), bool(at_bound), tolerance, tuple(responses))
