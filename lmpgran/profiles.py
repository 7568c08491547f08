"""Density profiles: occupancy per layer of width D, time-averaged, with block error bars.

Layer i (i = …, 0, 1, 2, …) holds disc centres at heights h ∈ [(i − 1)·D, i·D) above
the floor reference, and is reported at z_i = (i − ½)·D.  The occupancy of a layer is
its count / Ω / number of samples, so a still square-lattice bed has occupancy 1 in
each of its μ0 layers.  Error bars are standard errors of the block means
(blocks of many vibration cycles, long compared with the correlation time).

Height references (``reference``):

``"mean"``    the floor's mean position (default; A above rest for a sine floor)
``"floor"``   the floor's instantaneous position
``"lowest"``  the lowest particle, whose centre is put at height D/2
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lmpgran import lammps_output
from lmpgran.params import StatePoint

REFERENCES = ("mean", "floor", "lowest")


@dataclass(frozen=True)
class Profile:
    """A time-averaged occupancy profile.

    Attributes
    ----------
    layer : ndarray of int64, shape (n_layers,)
        Layer index i.
    z : ndarray of float64, shape (n_layers,)
        Layer centre height z_i = (i − ½)·D in cm.
    occupancy : ndarray of float64, shape (n_layers,)
        Mean count per layer / Ω per sample.
    error : ndarray of float64, shape (n_layers,)
        Standard error of ``occupancy`` from the block means.
    occupancy_blocks : ndarray of float64, shape (n_blocks, n_layers)
        Occupancy of each block.
    diameter : float
        Layer width D in cm.
    columns : int
        Ω.
    samples_per_block : int
        Samples averaged in each block.
    reference : str
        Height reference (see module docstring).
    floor_top : float
        Highest position the floor reaches above the reference, in cm (A for the
        ``mean`` reference, 0 for ``floor`` and ``lowest``).  Layers below it are
        partly swept by the floor itself, and fits leave them out.
    """

    layer: np.ndarray
    z: np.ndarray
    occupancy: np.ndarray
    error: np.ndarray
    occupancy_blocks: np.ndarray
    diameter: float
    columns: int
    samples_per_block: int
    reference: str
    floor_top: float = 0.0

    @property
    def n_blocks(self):
        """Number of blocks averaged."""
        return self.occupancy_blocks.shape[0]

    @property
    def particles(self):
        """Mean number of particles counted per sample (Ω·Σ occupancy)."""
        return float(self.columns * self.occupancy.sum())

    def to_frame(self):
        """The profile as a pandas DataFrame with units in the column names."""
        import pandas as pd

        return pd.DataFrame(
            {
                "layer": self.layer,
                "z [cm]": self.z,
                "z/D": self.z / self.diameter,
                "occupancy": self.occupancy,
                "occupancy err": self.error,
            }
        )


def from_blocks(counts_blocks, layer, diameter, columns, samples_per_block, reference="mean", floor_top=0.0):
    """Build a Profile from mean counts per sample in each block.

    Parameters
    ----------
    counts_blocks : array_like, shape (n_blocks, n_layers)
        Mean number of particles per sample in each layer, per block.
    layer : array_like of int, shape (n_layers,)
        Layer index i of each column.
    diameter : float
        D in cm.
    columns : int
        Ω.
    samples_per_block : int
    reference : str
    floor_top : float
        Highest floor position above the reference in cm (see :class:`Profile`).

    Returns
    -------
    Profile
    """
    counts_blocks = np.asarray(counts_blocks, dtype=float)
    if counts_blocks.ndim != 2 or counts_blocks.shape[0] < 1:
        raise ValueError(f"counts_blocks: expected shape (n_blocks ≥ 1, n_layers), got {counts_blocks.shape}")
    layer = np.asarray(layer, dtype=np.int64)
    occ_blocks = counts_blocks / columns
    mean = occ_blocks.mean(axis=0)
    n_blocks = occ_blocks.shape[0]
    err = occ_blocks.std(axis=0, ddof=1) / np.sqrt(n_blocks) if n_blocks > 1 else np.zeros_like(mean)
    return Profile(layer, (layer - 0.5) * diameter, mean, err, occ_blocks, float(diameter), int(columns),
                   int(samples_per_block), reference, float(floor_top))


def from_heights(height_samples, diameter, columns, samples_per_block, reference="mean", layer_range=None,
                 floor_top=0.0):
    """Build a Profile from per-sample particle heights (e.g. frames of a dump).

    Parameters
    ----------
    height_samples : sequence of ndarray
        One 1-D array of disc-centre heights (cm, above the reference) per sample;
        the number of particles may change between samples.
    diameter : float
        Layer width D in cm.
    columns : int
        Ω.
    samples_per_block : int
        Consecutive samples per block; a trailing incomplete block is dropped.
    reference : str
    layer_range : (int, int) or None
        Lowest and highest layer index to keep; None → from the data.
    floor_top : float
        Highest floor position above the reference in cm (see :class:`Profile`).

    Returns
    -------
    Profile
    """
    layers = [np.floor(np.asarray(h, dtype=float) / diameter).astype(np.int64) + 1 for h in height_samples]
    if not layers:
        raise ValueError("height_samples: no samples")
    lo, hi = layer_range or (min(int(a.min()) for a in layers if a.size), max(int(a.max()) for a in layers if a.size))
    n_blocks = len(layers) // samples_per_block
    if n_blocks < 1:
        raise ValueError(f"samples_per_block = {samples_per_block}: more than the {len(layers)} samples")
    counts = np.zeros((n_blocks, hi - lo + 1))
    for k in range(n_blocks):
        for a in layers[k * samples_per_block : (k + 1) * samples_per_block]:
            a = a[(a >= lo) & (a <= hi)]
            counts[k] += np.bincount(a - lo, minlength=hi - lo + 1)
    counts /= samples_per_block
    return from_blocks(counts, np.arange(lo, hi + 1), diameter, columns, samples_per_block, reference, floor_top)


def load_statepoint(run_dir):
    """The StatePoint stored in a run folder's ``statepoint.json``."""
    return StatePoint.from_json((Path(run_dir) / "statepoint.json").read_text())


def load_run(run_dir, reference="mean"):
    """The live-accumulated profile of a run folder (``layers_<reference>.txt``).

    Parameters
    ----------
    run_dir : str or Path
    reference : {"mean", "floor", "lowest"}

    Returns
    -------
    Profile
    """
    if reference not in REFERENCES:
        raise ValueError(f"reference = {reference!r}: must be one of {', '.join(REFERENCES)}")
    sp = load_statepoint(run_dir)
    blocks = lammps_output.read_ave_chunk(Path(run_dir) / f"layers_{reference}.txt")
    layer = np.arange(1, blocks.counts.shape[1] + 1) - sp.layers_below
    floor_top = sp.amplitude if reference == "mean" else 0.0
    counts = blocks.values[:, :, 0]  # v_one with norm none: mean count per sample, full precision
    return from_blocks(counts, layer, sp.diameter, sp.columns, sp.block_steps // sp.sample_every, reference,
                       floor_top)


@dataclass(frozen=True)
class CentreOfMass:
    """Centre-of-mass series of a run, heights above the floor's mean position.

    Attributes
    ----------
    steps : ndarray of int64, shape (n_samples,)
        Timesteps since the vibration started.
    z : ndarray of float64, shape (n_samples,)
        Centre of mass in cm above the floor's mean.
    z_rest : float
        z(0): the still bed's centre of mass in cm above the floor's rest position.
    floor : ndarray of float64, shape (n_samples,)
        Floor position in cm (0 = rest).
    """

    steps: np.ndarray
    z: np.ndarray
    z_rest: float
    floor: np.ndarray


def load_com(run_dir, skip_transient=True):
    """The centre-of-mass series of a run folder (``com.txt``, ``relax.txt``).

    Parameters
    ----------
    run_dir : str or Path
    skip_transient : bool
        Drop samples taken during the transient (the file starts after it anyway).
    """
    run_dir = Path(run_dir)
    sp = load_statepoint(run_dir)
    steps, values, _names = lammps_output.read_ave_time(run_dir / "com.txt")
    if skip_transient:
        keep = steps > sp.transient_blocks * sp.block_steps
        steps, values = steps[keep], values[keep]
    relax = lammps_output.read_key_values(run_dir / "relax.txt")
    return CentreOfMass(steps, values[:, 0] - sp.floor_mean, float(relax["com_rest"]), values[:, 1])
