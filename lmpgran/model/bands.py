"""Height bands of a bed and the velocity bins of their histograms, fixed before a run from its StatePoint.

The velocity distributions are histogrammed live in three bands of whole layers (the layer rule of
:mod:`lmpgran.model.layers`, heights above the floor's mean position):

``floor``    the two layers just above the floor's reach (lower edge ≥ A);
``surface``  the layers ⌈μ0⌉ and ⌈μ0⌉ + 1, which hold the rest surface μ0·D (the Fermi level of a cold bed);
``above``    :data:`ABOVE_LAYERS` layers from ⌈μ0⌉ + 3 up: the dilute, ballistic part.

The bins span ±:data:`HISTOGRAM_SPEEDS` floor peak speeds Γg/ω in :data:`HISTOGRAM_BINS` bins for every
component (a speed fixed before the run: the velocities' own scale is known only after it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Bins of every velocity histogram.
HISTOGRAM_BINS = 400
#: Half-width of the histograms, in floor peak speeds Γg/ω.
HISTOGRAM_SPEEDS = 4.0
#: Layers of the ``above`` band.
ABOVE_LAYERS = 6


@dataclass(frozen=True)
class Band:
    """A band of whole layers.

    Attributes
    ----------
    name : str
    first, last : int
        Its lowest and highest layer index i (layer i holds heights [(i − 1)·D, i·D)).
    """

    name: str
    first: int
    last: int

    def bounds(self, diameter: float) -> tuple[float, float]:
        """(lowest, highest) height of the band in cm."""
        return (self.first - 1) * diameter, self.last * diameter


def bands(amplitude: float, mu0: float, diameter: float) -> tuple[Band, ...]:
    """The three bands of a bed (floor's amplitude A and D in cm, μ0 in layers); see the module docstring."""
    above_floor = math.ceil(amplitude / diameter - 1e-12) + 1
    surface = max(math.ceil(mu0 - 1e-12), 1)
    return (Band("floor", above_floor, above_floor + 1), Band("surface", surface, surface + 1),
            Band("above", surface + 3, surface + 2 + ABOVE_LAYERS))


def histogram_range(gamma: float, gravity: float, omega: float) -> float:
    """Half-width V of the velocity histograms in cm/s: :data:`HISTOGRAM_SPEEDS` · Γg/ω."""
    return HISTOGRAM_SPEEDS * gamma * gravity / omega


def histogram_edges(half_width: float) -> np.ndarray:
    """The bin edges, shape (HISTOGRAM_BINS + 1,), cm/s, from −V to V."""
    return np.linspace(-half_width, half_width, HISTOGRAM_BINS + 1)
