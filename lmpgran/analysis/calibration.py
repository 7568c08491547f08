"""Calibration numerics.

A target T_f(Γ) per bed, the ensemble response to one contact parameter, the best value and its interval.  Pure
functions of values (no runs; :mod:`lmpgran.driver.calibrate` runs the iterations).

The target
    A :class:`Target` holds T_f (cm) with its error at each Γ of one or more beds (a bed: the StatePoint
    fields that tell it apart, such as ``n_particles``).  :func:`eq1a_target` makes the paper's eq. 1a
    (α = 1, H0 above the take-off point) on given beds; :func:`read_target_table` reads a user's table
    (columns ``Gamma``, ``T_f [cm]``, ``T_f err [cm]``, and optional columns named as StatePoint fields).

The objective
    Least squares on log T_f: r_i = ln(T_f,model,i / T_f,target,i) and S = Σ w_i r_i², with
    w_i = 1/(σ_target,i / T_f,target,i)² when every target point has an error > 0, else w_i = 1 (a theory,
    such as eq. 1a, has none).  The model's own between-replica errors never weight the fit (with two replicas
    they have one degree of freedom each); they enter only the interval, averaged over the evaluations.

The value and its interval
    The search (:mod:`lmpgran.driver.calibrate`) finds the evaluation of least S; straight lines
    ln T_f,i = a_i + s_i·(u − u0) are fitted through the evaluations within a half-width of it (u: ln p for
    damping and stiffness, p for restitution; unweighted: the ensembles' errors, of one degree of freedom each
    with two replicas, never weight a fit), and the value
    is the least squares of those lines, u* = u0 − Σ w s (a − ln T*) / Σ w s² (:func:`estimate`).  Its interval
    is propagation of the errors through the slope: var u* = Σ w² s² (var a + σ_T*²/T*²) / (Σ w s²)², u* ± z·√var
    (z = 1.96 for 95 %), mapped back to p.  The evaluations' errors are pooled (:class:`ErrorModel`): the
    variance of an ensemble mean is φ·σ_within²/K, with σ_within its replicas' mean within-run error and one
    factor φ = mean (s_K/σ_within)² over every point of every evaluation, so the one-degree-of-freedom
    between-replica errors of two replicas are never used alone; var a is what the lines make of them.  The interval holds
    the statistical uncertainty of the simulations and of the target — not the misfit of a target the model
    cannot meet (the residuals per bed say that), nor the lines' curvature or slope uncertainty.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

from lmpgran.analysis.calibration_parameters import PARAMETERS, Parameter, parameter  # noqa: F401 - where users look
from lmpgran.analysis.calibration_targets import (  # noqa: F401 - where users look
    PAPER_BASE,
    PAPER_BEDS,
    PAPER_GAMMAS,
    Target,
    TargetPoint,
    bed_label,
    eq1a_target,
    read_target_table,
)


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
    t_f_err_within : ndarray, shape (n,)
        The replicas' mean within-run error of T_f in cm.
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
    t_f_err_within: np.ndarray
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


@dataclass(frozen=True)
class ErrorModel:
    """The model's errors, pooled over every evaluation: between-replica variance = φ × within-run variance.

    With two replicas each between-replica error has one degree of freedom; the factor φ, estimated from all
    the calibration's points, has as many as there are points (K − 1 each).

    Attributes
    ----------
    factor : float
        φ = mean of (s_K / within-run error)² over the points with K ≥ 2 (1 when every point has one replica).
    points : int
        Points behind φ.
    replicas : int
        The fewest replicas of a point.
    """

    factor: float
    points: int
    replicas: int

    def relative_variance(self, response: Response) -> np.ndarray:
        """Variance of ln T_f of each ensemble mean, shape (n,): φ·within²/K over T_f²."""
        return self.factor * (response.t_f_err_within / response.t_f) ** 2 / np.maximum(response.replicas, 1)

    def describe(self) -> str:
        if not self.points:
            return "within one run (K = 1)"
        return (f"pooled: between-replica variance = {self.factor:.3g} × within-run variance, the factor from "
                f"{self.points} points of K ≥ {self.replicas} replicas")


def error_model(responses: Sequence[Response]) -> ErrorModel:
    """φ from every evaluation's points with two replicas or more (see :class:`ErrorModel`)."""
    ratios = [(r.t_f_err[i] * math.sqrt(r.replicas[i]) / r.t_f_err_within[i]) ** 2
              for r in responses for i in range(len(r.t_f)) if r.replicas[i] >= 2 and r.t_f_err_within[i] > 0
              and math.isfinite(r.t_f_err[i])]
    if not ratios:
        return ErrorModel(1.0, 0, 1)
    return ErrorModel(float(np.mean(ratios)), len(ratios), int(min(int(k) for r in responses for k in r.replicas)))


def residual_variance(target: Target, response: Response, errors: ErrorModel) -> np.ndarray:
    """σ_i² of r_i: the model's (pooled) and the target's relative errors in quadrature, shape (n,)."""
    t = np.array([(p.t_f, p.t_f_err) for p in target.points])
    return errors.relative_variance(response) + (t[:, 1] / t[:, 0]) ** 2


@dataclass(frozen=True)
class LocalFit:
    """Straight lines ln T_f,i = a_i + s_i·(u − u0) through the evaluations near the best value.

    Attributes
    ----------
    centre : float
        u0, the mean u of the evaluations used (so a_i and s_i are nearly uncorrelated).
    intercept, slope : ndarray, shape (n,)
        a_i and s_i = d ln T_f,i / du per target point.
    intercept_var : ndarray, shape (n,)
        var a_i = Σ_j σ_ij² / m² from the m evaluations' relative errors σ_ij.
    values : tuple of float
        The values p of the evaluations used.
    """

    centre: float
    intercept: np.ndarray
    slope: np.ndarray
    intercept_var: np.ndarray
    values: tuple


def local_fit(responses: Sequence[Response], par: Parameter, centre: float, half_width: float,
              errors: ErrorModel) -> LocalFit:
    """Lines through every evaluation within ``half_width`` of u = ``centre`` (at least two values needed).

    Parameters
    ----------
    responses : sequence of Response
    par : Parameter
    centre, half_width : float
        In the searched coordinate u.
    errors : ErrorModel
    """
    near = sorted((r for r in responses if abs(par.to_search(r.value) - centre) <= half_width * 1.01),  # values are rounded
                  key=lambda r: r.value)
    if len({r.value for r in near}) < 2:
        raise ValueError("a local fit needs evaluations at two values or more")
    u = np.array([par.to_search(r.value) for r in near])
    y = np.log(np.array([r.t_f for r in near]))  # (m, n)
    var = np.array([errors.relative_variance(r) for r in near])  # (m, n)
    u0 = float(u.mean())
    x = u - u0
    slope = (x[:, None] * y).sum(0) / (x**2).sum()
    intercept = y.mean(0)  # at u0 = the mean u: var a = Σ σ² / m², uncorrelated with the slope
    return LocalFit(u0, intercept, slope, var.sum(0) / len(near) ** 2, tuple(r.value for r in near))


def estimate(target: Target, fit: LocalFit, level: float = 0.95) -> tuple[float, float, float]:
    """The least-squares u of the local lines and its ``level`` interval in u (module docstring).

    u* = u0 − Σ w s (a − ln T*) / Σ w s²;  var u* = Σ w² s² (var a + σ_T*²/T*²) / (Σ w s²)².

    Returns
    -------
    (u, low, high) : float
        NaN for all three when the response is flat.
    """
    w = target.weights()
    t = np.array([(p.t_f, p.t_f_err) for p in target.points])
    curvature = float(np.sum(w * fit.slope**2))
    if not np.isfinite(curvature) or curvature <= 0:
        return math.nan, math.nan, math.nan
    u = fit.centre - float(np.sum(w * fit.slope * (fit.intercept - np.log(t[:, 0])))) / curvature
    sigma = math.sqrt(float(np.sum(w**2 * fit.slope**2 * (fit.intercept_var + (t[:, 1] / t[:, 0]) ** 2)))) / curvature
    z = float(stats.norm.ppf(0.5 + level / 2))
    return u, u - z * sigma, u + z * sigma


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


def bed_residuals(target: Target, response: Response, tolerance: float, errors: ErrorModel) -> list[BedResidual]:
    """Per bed: the weighted mean log residual, its error, and whether it meets the target within ``tolerance``."""
    r, var, w = log_residuals(target, response), residual_variance(target, response, errors), target.weights()
    out = []
    for bed in target.beds:
        m = np.array([p.bed == bed for p in target.points])
        mean = float(np.sum(w[m] * r[m]) / np.sum(w[m]))
        error = float(np.sqrt(np.sum(w[m] ** 2 * var[m])) / np.sum(w[m]))
        out.append(BedResidual(bed, mean, error, bool(abs(mean) <= max(tolerance, 2.0 * error))))
    return out


@dataclass(frozen=True)
class Calibration:
    """The outcome of a calibration.

    Attributes
    ----------
    parameter : Parameter
    target : Target
    value : float
        The calibrated value: the least-squares value of the local lines (:func:`search_result`), evaluated.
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
        Whether the least-squares value lies at or beyond a bound (``value`` is then the bound).
    tolerance : float
        The relative T_f misfit a bed may keep and still meet the target (as a log residual).
    evaluations : tuple of Response
        Every value evaluated, in the order the search asked for them.
    errors : ErrorModel
        The model's errors behind the interval and the beds' errors.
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
    errors: ErrorModel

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
                 "T_f_err_cm": float(self.best.t_f_err[i]), "T_f_err_kind": self.best.error_kind,
                 "T_f_err_pooled_cm": float(self.best.t_f[i] * math.sqrt(self.errors.relative_variance(self.best)[i])),
                 "replicas": int(self.best.replicas[i]),
                 "target_T_f_cm": p.t_f, "target_T_f_err_cm": p.t_f_err, "ratio": float(math.exp(r[i])),
                 "log_residual": float(r[i])} for i, p in enumerate(self.target.points)]

    def to_dict(self) -> dict:
        """The record written as ``calibration.json``."""
        return {
            "parameter": self.parameter.name, "unit": self.parameter.unit,
            "value": self.value, "interval": list(self.interval), "level": self.level,
            "interval_method": "propagation of the ensemble and target errors through the response's slope at the "
                               "best value (lmpgran.analysis.calibration)",
            "model_error": self.errors.describe(), "error_factor": self.errors.factor, "bounds": list(self.bounds), "met": self.met,
            "at_bound": self.at_bound, "tolerance": self.tolerance, "verdict": self.verdict,
            "residuals": self.residual_rows(),
            "beds": [{"bed": dict(b.bed), "mean_log_residual": b.mean, "error": b.error, "meets": b.meets}
                     for b in self.beds],
            "target": self.target.to_dict(),
            "evaluations": [{"value": r.value, "objective": objective(self.target, r), "sweep_dir": r.sweep_dir,
                             "run_ids": list(r.run_ids)} for r in self.evaluations],
            "runs": sorted({i for r in self.evaluations for i in r.run_ids}),
        }


def search_result(target: Target, par: Parameter, responses: Sequence[Response], bounds: tuple, centre: float,
                  half_width: float, level: float = 0.95) -> tuple[float, tuple[float, float], bool, LocalFit]:
    """The calibrated value from the evaluations.

    The local lines around ``centre`` (the search's best value), their least-squares value and its interval.

    Parameters
    ----------
    target : Target
    par : Parameter
    responses : sequence of Response
        Every evaluation; at least two within ``half_width`` of ``centre``.
    bounds : (float, float)
    centre : float
        p at the centre of the lines (the evaluation of least S the search found, with one evaluation
        ``half_width`` either side of it).
    half_width : float
        In u: the evaluations within this of ``centre`` make the lines.
    level : float

    Returns
    -------
    value : float
        p, to 4 significant digits, within the bounds.
    interval : (float, float)
        In p (NaN when the response is flat there).
    at_bound : bool
        Whether the least-squares value lies at or beyond a bound (then ``value`` is that bound).
    fit : LocalFit
    """
    fit = local_fit(responses, par, par.to_search(centre), half_width, error_model(responses))
    u, lo, hi = estimate(target, fit, level)
    u_lo, u_hi = (par.to_search(b) for b in bounds)
    if not math.isfinite(u):
        u = par.to_search(centre)
    at_bound = not u_lo < u < u_hi
    value = par.from_search(min(max(u, u_lo), u_hi))
    back = math.exp if par.log_scale else float
    return value, (back(lo), back(hi)) if math.isfinite(lo) else (math.nan, math.nan), at_bound, fit


def conclude(target: Target, par: Parameter, responses: Sequence[Response], final: Response, interval: tuple,
             bounds: tuple, at_bound: bool, tolerance: float, level: float = 0.95) -> Calibration:
    """The calibration: the value evaluated last (:func:`search_result`'s), its interval, the residuals per bed.

    Parameters
    ----------
    target : Target
    par : Parameter
    responses : sequence of Response
        Every evaluation, in the order made.
    final : Response
        The ensembles at the calibrated value.
    interval : (float, float)
    bounds : (float, float)
    at_bound : bool
    tolerance : float
        Relative misfit in T_f a bed may keep and meet the target.
    level : float
        Confidence level of the interval.
    """
    errors = error_model(responses)
    beds = tuple(bed_residuals(target, final, tolerance, errors))
    return Calibration(par, target, final.value, tuple(interval), level, tuple(bounds), final, beds,
                       all(b.meets for b in beds), bool(at_bound), tolerance, tuple(responses), errors)
