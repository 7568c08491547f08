"""Whether a run is stationary: T_f and the bed's mean height over the first and second halves of its blocks.

A run's sampling blocks give two series (one value per block): T_f, each block's Fermi parameters
linearised about the whole run's fit (:func:`lmpgran.analysis.fits.block_estimates`, whose mean is the
fitted T_f and whose standard error of the mean is its sandwich error), and ⟨z⟩, the mean height of
the block's profile.  Each series is split into its first and last ⌊B/2⌋ blocks and the halves'
means are compared by Student's t with B − 2 degrees of freedom, their variance from the scatter
of the blocks about the run's least-squares straight line — so a trend does not inflate it — times
(1 + ρ)/(1 − ρ) where the lag-1 autocorrelation ρ of those residuals is positive (blocks of a slowly
relaxing bed are not independent).  A run is **drifting** when either series' two-sided p is
below :data:`DRIFT_LEVEL` (Bonferroni over the two: at most 2 % of stationary runs flagged;
``tests/test_stationarity.py`` measures it, and that a bed compacting or heating over the run is
flagged).  With fewer than :data:`MIN_BLOCKS` blocks there is no test.

This is a plain half-split test rather than equilibration detection (Chodera 2016, ``pymbar.timeseries``):
it needs only the blocks a run already keeps (no per-sample T_f exists), has a known false-alarm rate,
and asks the question the stopping rule needs answered — did the second half differ from the first —
without a new dependency.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

from lmpgran.analysis import fits
from lmpgran.analysis.profiles import Profile

#: Two-sided level per series below which a run is drifting.
DRIFT_LEVEL = 0.01
#: Fewest blocks a run needs for the test (two per half).
MIN_BLOCKS = 4
#: Largest lag-1 autocorrelation the variance is inflated for.
_RHO_MAX = 0.9


@dataclass(frozen=True)
class HalfSplit:
    """The first half of a series against its second.

    Attributes
    ----------
    first, second : float
        Means of the first and the last ⌊B/2⌋ blocks.
    t : float
        (second − first) over its standard error.
    dof : int
        Degrees of freedom of ``t``.
    rho : float
        Lag-1 autocorrelation of the blocks about the run's straight line (the variance inflated by (1 + ρ)/(1 − ρ)
        when > 0).
    p_value : float
        Two-sided.
    """

    first: float
    second: float
    t: float
    dof: int
    rho: float
    p_value: float

    @property
    def drifting(self) -> bool:
        """P below :data:`DRIFT_LEVEL`."""
        return self.p_value < DRIFT_LEVEL


def half_split(series) -> HalfSplit | None:
    """The half-split t-test of one series of block values, shape (B,) (None with fewer than :data:`MIN_BLOCKS`)."""
    x = np.asarray(series, dtype=float)
    x = x[np.isfinite(x)]
    n = x.size // 2
    if n < MIN_BLOCKS // 2:
        return None
    first, second = x[:n], x[-n:]
    index = np.arange(x.size, dtype=float)
    residuals = x - np.polyval(np.polyfit(index, x, 1), index)  # about the run's straight line: white under a trend
    sum_sq = float(np.sum(residuals * residuals))
    dof = x.size - 2
    lag = float(np.sum(residuals[1:] * residuals[:-1]))
    rho = min(lag / sum_sq, _RHO_MAX) if sum_sq > 0 else 0.0
    inflation = (1.0 + rho) / (1.0 - rho) if rho > 0 else 1.0
    difference = float(second.mean() - first.mean())
    error = math.sqrt(sum_sq / dof * inflation * 2.0 / n)
    if error == 0.0:
        t = 0.0 if difference == 0.0 else math.copysign(math.inf, difference)
    else:
        t = difference / error
    return HalfSplit(float(first.mean()), float(second.mean()), t, dof, rho, float(2.0 * stats.t.sf(abs(t), dof)))


@dataclass(frozen=True)
class Stationarity:
    """A run's drift test.

    Attributes
    ----------
    t_f, height : HalfSplit or None
        T_f (from the Fermi fit's block estimates; None without a fit) and the profile's mean height ⟨z⟩.
    blocks : int
        Blocks tested.
    """

    t_f: HalfSplit | None
    height: HalfSplit | None
    blocks: int

    @property
    def tested(self) -> bool:
        """Whether the run had blocks enough for the test."""
        return self.height is not None or self.t_f is not None

    @property
    def drifting(self) -> bool:
        """Either series drifts."""
        return any(s is not None and s.drifting for s in (self.t_f, self.height))

    def describe(self) -> str:
        """One line: which series drift, by how much (``"stationary"`` when none, ``"not tested"`` without blocks)."""
        if not self.tested:
            return f"not tested ({self.blocks} blocks; the drift test needs {MIN_BLOCKS})"
        parts = [f"{name} {s.first:.4g} → {s.second:.4g} cm (t = {s.t:.2g}, p = {s.p_value:.2g})"
                 for name, s in (("T_f", self.t_f), ("<z>", self.height)) if s is not None and s.drifting]
        return "drifting: " + "; ".join(parts) + " over the two halves of the blocks" if parts else "stationary"

    def to_dict(self) -> dict:
        """JSON-ready dict (a run manifest's ``stationarity``): the flag, the blocks and each series' halves."""
        out: dict[str, object] = {"drifting": self.drifting, "blocks": self.blocks}
        for name, s in (("T_f", self.t_f), ("z", self.height)):
            if s is not None:
                out[name] = {"first_cm": s.first, "second_cm": s.second, "t": s.t, "dof": s.dof, "rho": s.rho,
                             "p": s.p_value}
        return out


def block_heights(profile: Profile) -> np.ndarray:
    """Mean height of each block's profile, Σ z·occupancy / Σ occupancy (cm), shape (n_blocks,)."""
    occ = profile.occupancy_blocks
    total = occ.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total > 0, occ @ profile.z / total, np.nan)


def block_t_f(profile: Profile, fit: fits.FitResult | None) -> np.ndarray | None:
    """Each block's T_f linearised about ``fit`` (cm), shape (n_blocks,); None without a fit."""
    if fit is None:
        return None
    try:
        estimates = fits.block_estimates(profile, fit)
    except (fits.FitError, np.linalg.LinAlgError):
        return None
    return estimates[:, list(fit.params).index("T_f")]


def drift(profile: Profile, fit: fits.FitResult | None = None) -> Stationarity:
    """The drift test of a run's profile and its Fermi ``fit`` (see the module docstring)."""
    t_f = block_t_f(profile, fit)
    return Stationarity(half_split(t_f) if t_f is not None else None, half_split(block_heights(profile)),
                        int(profile.n_blocks))
