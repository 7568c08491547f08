"""Error bars that hold with few replicas: one over-dispersion factor per sweep, pooled over its points.

With K replicas a point's between-replica standard deviation s_K has K − 1 degrees of freedom:
one, with two replicas.  A fit weighted by such errors puts most of its weight on the points whose
replicas happened to agree.  The pooled model instead takes every point's between-replica variance
to be its within-run variance (the fit's error over the run's blocks, known to a few per cent)
times **one factor φ per sweep**, estimated from all the sweep's points together:

    φ̂ = Σ_i (K_i − 1)·(s_i / w_i)² / Σ_i (K_i − 1),      ν = Σ_i (K_i − 1) degrees of freedom,

with w_i the point's mean within-run error.  The pooled standard error of a point's mean is then
w_i·√(φ̂ / K_i): its *relative* size comes from the within-run error, its *scale* from all the
replicas of the sweep.  Under honest within-run errors φ = 1, and ν·φ̂ is χ² with ν degrees of
freedom; :func:`honesty` tests that.  With one replica per point there is nothing to pool: the
errors are the within-run ones (φ = 1, ν = 0).

A fit weighted by pooled errors (:func:`lmpgran.analysis.observables.power_law_fit` and friends,
``error_dof=ν``) knows its error scale to ν degrees of freedom, and its own residuals (n − p of
them) say the same again if the model holds: its parameter errors are scaled by the two pooled,
(ν·1 + (n − p)·χ²_ν)/(ν + n − p), and its 95 % interval is Student t's with ν + n − p degrees of
freedom — exact for Gaussian scatter about a true model, and wider where the points scatter about
the model more than their errors allow.  ``docs/errors.py`` measures the coverage of this rule and of
weighting each point by its own between-replica error on synthetic sweeps (table in docs/errors.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import stats

from lmpgran.analysis.ensemble import ratio_column, within_column

#: Two-sided level below which a sweep's scatter is called inconsistent with honest within-run errors.
HONEST_LEVEL = 0.05


@dataclass(frozen=True)
class Dispersion:
    """One sweep's between-replica variance over within-run variance, pooled over its points.

    Attributes
    ----------
    factor : float
        φ̂ (1 when nothing could be pooled).
    dof : int
        ν = Σ (K_i − 1) over the points that have a ratio (0: none).
    points : int
        Points pooled.
    """

    factor: float
    dof: int
    points: int

    @property
    def pooled(self) -> bool:
        """Whether φ̂ was estimated from replicas (ν ≥ 1)."""
        return self.dof >= 1

    def errors(self, within, replicas) -> np.ndarray:
        """Pooled standard errors of the points' means: within·√(φ̂/K), shape of ``within``."""
        w = np.asarray(within, dtype=float)
        k = np.maximum(np.asarray(replicas, dtype=float), 1.0)
        return w * math.sqrt(self.factor) / np.sqrt(k)

    def interval(self, level: float = 0.95) -> tuple[float, float]:
        """``level`` interval of φ from ν·φ̂/φ ~ χ²_ν ((nan, nan) when ν = 0)."""
        if not self.pooled:
            return (math.nan, math.nan)
        tail = 0.5 * (1.0 - level)
        return (self.dof * self.factor / float(stats.chi2.ppf(1.0 - tail, self.dof)),
                self.dof * self.factor / float(stats.chi2.ppf(tail, self.dof)))


def pool(ratios, replicas) -> Dispersion:
    """φ̂ and ν from the points' ratios s_i/w_i and replica counts K_i (points with K < 2 or no ratio left out).

    Parameters
    ----------
    ratios : array_like, shape (n,)
        Between-replica standard deviation over mean within-run error, per point.
    replicas : array_like, shape (n,)
        K_i per point.
    """
    r, k = np.asarray(ratios, dtype=float), np.asarray(replicas, dtype=float)
    ok = np.isfinite(r) & np.isfinite(k) & (k >= 2)
    if not ok.any():
        return Dispersion(1.0, 0, 0)
    dof = k[ok] - 1.0
    return Dispersion(float(np.sum(dof * r[ok] ** 2) / np.sum(dof)), int(np.sum(dof)), int(ok.sum()))


def sweep_dispersion(table: pd.DataFrame, error_column: str = "T_f err [cm]") -> Dispersion:
    """:func:`pool` over a per-point table's ``<Q> err ratio`` and ``replicas`` columns."""
    ratio = ratio_column(error_column)
    if ratio not in table or "replicas" not in table:
        return Dispersion(1.0, 0, 0)
    return pool(table[ratio].to_numpy(float), table["replicas"].to_numpy(float))


def pooled_errors(table: pd.DataFrame, error_column: str = "T_f err [cm]") -> tuple[np.ndarray, Dispersion]:
    """The pooled standard errors of a per-point table's observable, and the sweep's :class:`Dispersion`.

    Points with replicas get w_i·√(φ̂/K_i) (``<Q> err within`` is w_i); a table without replicas
    (no ``<Q> err within`` column, or ν = 0) keeps its within-run errors ``error_column``.

    Returns
    -------
    errors : numpy.ndarray, shape (len(table),)
    dispersion : Dispersion
    """
    dispersion = sweep_dispersion(table, error_column)
    within = within_column(error_column)
    if not dispersion.pooled or within not in table:
        return table[error_column].to_numpy(float), Dispersion(1.0, 0, 0)
    return dispersion.errors(table[within].to_numpy(float), table["replicas"].to_numpy(float)), dispersion


def honest_median(replicas: int) -> float:
    """Median of s_K/σ over K replicas when σ is the honest error of one: √(median χ²_{K−1} / (K − 1)).

    ≈ 0.674 for K = 2, 0.833 for K = 3, → 1 as K grows; NaN for K < 2.
    """
    if replicas < 2:
        return math.nan
    dof = replicas - 1
    return math.sqrt(float(stats.chi2.median(dof)) / dof)


@dataclass(frozen=True)
class Honesty:
    """Whether a sweep's between-replica scatter is what honest within-run errors give.

    Attributes
    ----------
    dispersion : Dispersion
    p_value : float
        Two-sided, of ν·φ̂ against χ²_ν (NaN when ν = 0).
    consistent : bool or None
        p ≥ :data:`HONEST_LEVEL` (None when ν = 0).
    """

    dispersion: Dispersion
    p_value: float
    consistent: bool | None

    @property
    def verdict(self) -> str:
        """``"consistent"``, ``"within-run errors too small"``, ``"… too large"`` or ``"–"`` (no replicas)."""
        if self.consistent is None:
            return "–"
        if self.consistent:
            return "consistent"
        return "within-run errors too small" if self.dispersion.factor > 1 else "within-run errors too large"


def honesty(dispersion: Dispersion) -> Honesty:
    """The two-sided χ² test of φ = 1 for a sweep's pooled factor."""
    if not dispersion.pooled:
        return Honesty(dispersion, math.nan, None)
    statistic = dispersion.dof * dispersion.factor
    lower = float(stats.chi2.cdf(statistic, dispersion.dof))
    p = min(1.0, 2.0 * min(lower, 1.0 - lower))
    return Honesty(dispersion, p, p >= HONEST_LEVEL)
