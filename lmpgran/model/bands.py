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


def histogram_sample(layer: np.ndarray, velocities: np.ndarray, of_bands: tuple[Band, ...],
                     half_width: float) -> np.ndarray:
    """One sample's velocity histograms in each band, binned as LAMMPS's ``fix ave/histo`` bins them.

    Parameters
    ----------
    layer : ndarray of int64, shape (n_particles,)
        Each particle's layer index i (:func:`lmpgran.model.layers.layer_index` of its height above the floor's mean).
    velocities : ndarray of float64, shape (n_components, n_particles)
        Each velocity component, cm/s.
    of_bands : tuple of Band
    half_width : float
        V: the bins span −V … V cm/s in :data:`HISTOGRAM_BINS` equal bins; velocities outside are left out
        (``beyond ignore``), V itself falls in the last bin.

    Returns
    -------
    ndarray of int64, shape (n_bands, n_components, HISTOGRAM_BINS)
    """
    velocities = np.asarray(velocities, dtype=float)
    lo, hi = -half_width, half_width
    bin_inverse = 1.0 / ((hi - lo) / HISTOGRAM_BINS)  # as fix ave/histo computes it, so edges fall alike
    out = np.zeros((len(of_bands), velocities.shape[0], HISTOGRAM_BINS), dtype=np.int64)
    for b, band in enumerate(of_bands):
        inside = (layer >= band.first) & (layer <= band.last)
        for c, values in enumerate(velocities[:, inside]):
            kept = values[(values >= lo) & (values <= hi)]
            index = np.minimum(((kept - lo) * bin_inverse).astype(np.int64), HISTOGRAM_BINS - 1)
            out[b, c] = np.bincount(index, minlength=HISTOGRAM_BINS)
    return out
