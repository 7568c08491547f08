"""Profiles sampled from a known Fermi function: the ground truth for testing estimators.

Each of the Ω states of layer i (height z_i = (i − ½)·D) is occupied independently with
probability p_i = ρ_c / (1 + exp((z_i − μ)/T_f)) — Fermi–Dirac statistics of the paper's
levels, exactly — so a dense layer is sub-Poissonian (a full layer hardly fluctuates) and a
dilute one Poissonian.  As in a live run, samples are correlated: each configuration is held for
``hold`` consecutive samples before a new, independent one is drawn.  A block of
``samples_per_block`` samples therefore holds ``samples_per_block / hold`` independent
configurations, and its mean count per layer is Binomial(Ω · configurations, p_i) / configurations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lmpgran.analysis import profiles


@dataclass(frozen=True)
class FermiTruth:
    """The Fermi function a synthetic profile is drawn from.

    Attributes
    ----------
    rho_c : float
        Occupancy of the full layers, 0 < ρ_c ≤ 1.
    mu : float
        Fermi level μ in cm.
    t_f : float
        T_f in cm.
    diameter : float
        Layer width D in cm.
    columns : int
        Ω, states per layer.
    """

    rho_c: float
    mu: float
    t_f: float
    diameter: float = 0.2
    columns: int = 4

    def __post_init__(self):
        if not 0.0 < self.rho_c <= 1.0:
            raise ValueError(f"rho_c = {self.rho_c}: must be in (0, 1] (an occupation probability)")
        if self.t_f <= 0 or self.diameter <= 0 or self.columns < 1:
            raise ValueError("t_f and diameter must be > 0 and columns ≥ 1")

    def layers(self, reach=20.0):
        """Layer indices 1 … n covering μ + ``reach``·T_f (and at least 8 layers)."""
        top = max(8, int(np.ceil((self.mu + reach * self.t_f) / self.diameter)) + 1)
        return np.arange(1, top + 1)

    def occupancy(self, layer):
        """p_i at the centres of the given layers."""
        z = (np.asarray(layer) - 0.5) * self.diameter
        return self.rho_c / (1.0 + np.exp(np.clip((z - self.mu) / self.t_f, -700.0, 700.0)))

    @property
    def particles(self):
        """Mean number of particles, Ω·Σ p_i."""
        return float(self.columns * self.occupancy(self.layers()).sum())


def sample_profile(truth: FermiTruth, rng: np.random.Generator, n_blocks=13, samples_per_block=450, hold=30):
    """One profile drawn from ``truth`` (module docstring).

    Parameters
    ----------
    truth : FermiTruth
    rng : numpy.random.Generator
    n_blocks : int
        Blocks of the profile.
    samples_per_block : int
        Samples per block; a multiple of ``hold``.
    hold : int
        Consecutive samples that share one configuration (the correlation of a live run's samples).

    Returns
    -------
    lmpgran.analysis.profiles.Profile
        Reference ``"floor"`` (heights from the floor, nothing swept by it).
    """
    if samples_per_block % hold:
        raise ValueError(f"samples_per_block = {samples_per_block}: must be a multiple of hold = {hold}")
    layer = truth.layers()
    configurations = samples_per_block // hold
    draws = rng.binomial(truth.columns * configurations, truth.occupancy(layer), size=(n_blocks, layer.size))
    return profiles.from_blocks(draws / configurations, layer, truth.diameter, truth.columns, samples_per_block,
                                reference="floor", floor_top=0.0)


def sample_changing_profile(truths, rng: np.random.Generator, samples_per_block=450, hold=30):
    """A profile whose block b is drawn from ``truths[b]``: a run that drifts (a bed heating, or compacting).

    Parameters
    ----------
    truths : sequence of FermiTruth, length n_blocks
        The same D and Ω for all; the layers cover the highest of them.
    rng, samples_per_block, hold
        As in :func:`sample_profile`.

    Returns
    -------
    lmpgran.analysis.profiles.Profile
    """
    if samples_per_block % hold:
        raise ValueError(f"samples_per_block = {samples_per_block}: must be a multiple of hold = {hold}")
    layer = max((t.layers() for t in truths), key=len)
    configurations = samples_per_block // hold
    draws = np.stack([rng.binomial(t.columns * configurations, t.occupancy(layer)) for t in truths])
    first = truths[0]
    return profiles.from_blocks(draws / configurations, layer, first.diameter, first.columns, samples_per_block,
                                reference="floor", floor_top=0.0)
