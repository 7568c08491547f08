"""Hidden confinement: does the box's reflecting ceiling shape the profile?

A particle that reaches the ceiling is reflected back down, so a ceiling within the bed's reach
cuts the tail of the density profile and piles particles up beneath it.  The check counts the
particles within :data:`REACH_LAYERS` layers below the ceiling in every block of the live profile
(heights above the floor's mean position; the ceiling is ``box_height`` above the floor's rest
position).  The run is *ceiling-bound* when that count is significantly above zero: larger than
twice its block standard error (a single visit in one block is not: its mean equals its standard
error).  A ceiling-bound run's profile and fits are shaped by the box; raise ``box_height``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from lmpgran.analysis.profiles import Profile
from lmpgran.model.params import StatePoint

#: Layers of width D below the ceiling that count as "at the ceiling".
REACH_LAYERS = 2
#: Standard errors above zero that make the count significant.
SIGNIFICANCE = 2.0


@dataclass(frozen=True)
class CeilingCheck:
    """How much of the bed reaches the ceiling.

    Attributes
    ----------
    height : float
        Ceiling height above the floor's mean position, cm.
    particles : float
        Mean number of particles per sample within ``REACH_LAYERS``·D below the ceiling.
    error : float
        Standard error of ``particles`` over the profile's blocks (NaN with one block).
    n_blocks : int
    bound : bool
        ``particles`` > ``SIGNIFICANCE`` · ``error`` (with one block: any particle at all).
    """

    height: float
    particles: float
    error: float
    n_blocks: int
    bound: bool

    def to_dict(self):
        """JSON-ready dict (for the manifest)."""
        return {"height_cm": self.height, "particles": self.particles, "error": self.error,
                "n_blocks": self.n_blocks, "reach_layers": REACH_LAYERS, "bound": self.bound}


def check_ceiling(profile: Profile, statepoint: StatePoint) -> CeilingCheck:
    """The ceiling check of a run's live profile (reference ``"mean"``; see the module docstring)."""
    if profile.reference != "mean":
        raise ValueError(f"reference = {profile.reference!r}: the ceiling check needs the 'mean' profile")
    ceiling = statepoint.box_height - statepoint.floor_mean
    d = profile.diameter
    near = (profile.z + 0.5 * d > ceiling - REACH_LAYERS * d) & (profile.z - 0.5 * d < ceiling)
    per_block = profile.columns * profile.occupancy_blocks[:, near].sum(axis=1)
    k = per_block.size
    mean = float(per_block.mean()) if k else 0.0
    error = float(per_block.std(ddof=1) / math.sqrt(k)) if k > 1 else float("nan")
    bound = mean > 0 and (mean > SIGNIFICANCE * error if k > 1 else True)
    return CeilingCheck(float(ceiling), mean, error, int(k), bool(bound))


def table_columns(check: CeilingCheck | None) -> dict:
    """The check as results-table columns."""
    if check is None:
        return {}
    return {"ceiling [cm]": check.height, "ceiling particles": check.particles,
            "ceiling particles err": check.error, "ceiling-bound": check.bound}

