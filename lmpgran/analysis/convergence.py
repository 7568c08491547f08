"""When a run that should converge may stop: the within-run relative error of T_f after each block.

A StatePoint with ``target_error`` runs its ``cycles`` and then goes on block by block; after every
block the Fermi fit of the live profile so far gives T_f and its within-run error
(:mod:`lmpgran.analysis.fits`), and the run stops at the first block where error/T_f ≤ ``target_error``
and the blocks so far are not drifting (:mod:`lmpgran.analysis.stationarity`: T_f and the mean height
of the first half of the blocks against the second), or at ``max_cycles`` (recorded as not converged).
A drifting run never stops early: its error bar is not yet the error of a stationary state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from lmpgran.analysis import fits, profiles, stationarity


@dataclass(frozen=True)
class Progress:
    """The T_f error of a run after some blocks.

    Attributes
    ----------
    blocks : int
        Sampling blocks so far.
    t_f, error : float
        Fermi T_f and its within-run error, cm (NaN when the fit fails).
    relative : float
        error / T_f (inf when the fit fails).
    drifting : bool
        The blocks so far fail the drift test (:func:`lmpgran.analysis.stationarity.drift`).
    """

    blocks: int
    t_f: float
    error: float
    relative: float
    drifting: bool = False

    def reached(self, target):
        """Whether the run may stop: the relative error at or below ``target`` and the run not drifting."""
        return self.relative <= target and not self.drifting

    def to_dict(self):
        return {"blocks": self.blocks, "T_f_cm": self.t_f, "T_f_err_cm": self.error, "relative_error": self.relative,
                "drifting": self.drifting}


def progress(run_dir, blocks=None) -> Progress:
    """T_f error of a run folder's live profile (its first ``blocks`` blocks, default all)."""
    return profile_progress(profiles.load_run(Path(run_dir), "mean"), blocks)


def profile_progress(profile, blocks=None) -> Progress:
    """T_f error of a :class:`~lmpgran.analysis.profiles.Profile` from its first ``blocks`` blocks (default all).

    What :func:`progress` judges a run by (the stopping rule's input; ``docs/stopping.py`` tests the rule with it).
    """
    if blocks is not None:
        profile = profiles.from_blocks(profile.occupancy_blocks[:blocks] * profile.columns, profile.layer,
                                       profile.diameter, profile.columns, profile.samples_per_block,
                                       profile.reference, profile.floor_top)
    try:
        fit = fits.fit_fermi(profile)
    except fits.FitError:
        return Progress(profile.n_blocks, math.nan, math.nan, math.inf)
    t_f, err = fit.params["T_f"], fit.errors["T_f"]
    return Progress(profile.n_blocks, t_f, err, err / t_f if t_f > 0 and profile.n_blocks >= 2 else math.inf,
                    stationarity.drift(profile, fit).drifting)
