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

import numpy as np

from lmpgran import engines
from lmpgran.io import lammps_output
from lmpgran.io.runfolder import RunFolder
from lmpgran.model import layers
from lmpgran.model.params import StatePoint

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
    height_samples : iterable of ndarray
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
    counter = LayerCounter(diameter)
    for h in height_samples:
        counter.add(h)
    if counter.n_samples == 0:
        raise ValueError("height_samples: no samples")
    if counter.n_samples < samples_per_block:
        raise ValueError(f"samples_per_block = {samples_per_block}: more than the {counter.n_samples} samples")
    prof = counter.profile(columns, samples_per_block, reference=reference, floor_top=floor_top)
    if layer_range is None:
        return prof
    lo, hi = layer_range
    keep = np.arange(lo, hi + 1)
    blocks = np.zeros((prof.n_blocks, keep.size))
    inside = (prof.layer >= lo) & (prof.layer <= hi)
    blocks[:, prof.layer[inside] - lo] = prof.occupancy_blocks[:, inside] * columns
    return from_blocks(blocks, keep, diameter, columns, samples_per_block, reference, floor_top)


def load_statepoint(run_dir) -> StatePoint:
    """The StatePoint stored in a run folder (raises InputError if it is not one)."""
    return RunFolder(run_dir).statepoint()


def load_run(run_dir, reference: str = "mean") -> Profile:
    """The profile a run accumulated (its engine's layer counts per block).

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
    folder = RunFolder(run_dir)
    sp = folder.statepoint()
    blocks = engines.get(sp.engine).block_counts(sp, folder, reference)
    floor_top = sp.amplitude if reference == "mean" else 0.0
    return from_blocks(blocks.counts, blocks.layer, sp.diameter, sp.degeneracy, sp.block_steps // sp.sample_every,
                       reference, floor_top)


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
    lowest : ndarray of float64, shape (n_samples,), or None
        Centre of the lowest particle in cm above the floor's mean (None where the run did not record it).
    """

    steps: np.ndarray
    z: np.ndarray
    z_rest: float
    floor: np.ndarray
    lowest: np.ndarray | None = None


def load_com(run_dir, skip_transient=True):
    """The centre-of-mass series of a run folder (its engine's samples and the relaxation record).

    Parameters
    ----------
    run_dir : str or Path
    skip_transient : bool
        Drop samples taken during the transient (the file starts after it anyway).
    """
    folder = RunFolder(run_dir)
    sp = folder.statepoint()
    samples = engines.get(sp.engine).com_samples(sp, folder)
    steps, com_y, floor_y, lowest_y = samples.steps, samples.com_y, samples.floor_y, samples.lowest_y
    if skip_transient:
        keep = steps > sp.transient_blocks * sp.block_steps
        steps, com_y, floor_y = steps[keep], com_y[keep], floor_y[keep]
        lowest_y = None if lowest_y is None else lowest_y[keep]
    relax = lammps_output.read_key_values(folder.file(RunFolder.RELAX))
    lowest = None if lowest_y is None else lowest_y - sp.floor_mean
    return CentreOfMass(steps, com_y - sp.floor_mean, float(relax["com_rest"]), floor_y, lowest)


# --------------------------------------------------------------------------- profiles from frames


@dataclass(frozen=True)
class FloorSeries:
    """The floor's position over time, interpolated linearly in timestep.

    Attributes
    ----------
    steps : ndarray of int64, shape (n,)
        Timesteps, increasing.
    positions : ndarray of float64, shape (n,)
        Floor position (lab coordinate along the vertical axis) at each step.
    """

    steps: np.ndarray
    positions: np.ndarray

    def at(self, step):
        """Floor position at ``step``; a step outside the series is an error, not an extrapolation."""
        if not self.steps[0] <= step <= self.steps[-1]:
            raise ValueError(f"floor series: step {step} is outside its range {self.steps[0]}…{self.steps[-1]}")
        return float(np.interp(step, self.steps, self.positions))


def load_floor_series(path, column=1):
    """A :class:`FloorSeries` from a text file: timestep in column 0, floor position in ``column``.

    Lines starting with ``#`` are comments (LAMMPS ``fix ave/time`` files load as they are;
    an lmpgran run's centre-of-mass file has the floor in column 2).
    """
    table = np.loadtxt(path, comments="#", ndmin=2)
    if table.shape[1] <= column:
        raise ValueError(f"floor series {path}: column {column} asked for, the file has {table.shape[1]}")
    order = np.argsort(table[:, 0], kind="stable")
    return FloorSeries(table[order, 0].astype(np.int64), table[order, column].astype(float))


def heights_above(positions, floor, layer_width, step=None):
    """Heights of particle centres above a floor reference.

    Parameters
    ----------
    positions : ndarray of float64, shape (n,)
        Lab coordinates along the vertical axis.
    floor : float, "lowest" or FloorSeries
        A fixed floor position; ``"lowest"``: the lowest centre is put at height
        ``layer_width / 2`` (it rests on the floor); a series: the floor at ``step``.
    layer_width : float
    step : int or None
        Timestep of the sample (needed for a series).

    Returns
    -------
    ndarray of float64, shape (n,)
    """
    if isinstance(floor, str):
        if floor != "lowest":
            raise ValueError(f"floor = {floor!r}: a number, 'lowest' or a FloorSeries")
        return positions - positions.min() + 0.5 * layer_width if positions.size else positions
    if isinstance(floor, FloorSeries):
        return positions - floor.at(step)
    return positions - float(floor)


class LayerCounter:
    """Counts of particle centres per layer of width D, one row per sample.

    Layer i holds heights in [(i − 1)·D, i·D), as in the live profile.  Memory: one small
    integer vector per sample (the layers occupied), never the positions.

    Parameters
    ----------
    layer_width : float
        D, in the length unit of the heights.
    """

    def __init__(self, layer_width):
        if not layer_width > 0:
            raise ValueError(f"layer_width = {layer_width}: must be positive")
        self.layer_width = float(layer_width)
        self._samples = []  # (lowest layer, counts) per sample

    @property
    def n_samples(self):
        """Samples added."""
        return len(self._samples)

    def add(self, heights) -> None:
        """Count one sample's heights (ndarray, shape (n,))."""
        heights = np.asarray(heights, dtype=float)
        if not np.all(np.isfinite(heights)):
            bad = np.count_nonzero(~np.isfinite(heights))
            raise ValueError(f"heights: {bad} of {heights.size} particles' heights are not finite (nan or inf "
                             + ("positions, or a floor that is not finite: with floor='lowest' one nan position "
                                "spoils them all)" if bad == heights.size else "positions in the dump)"))
        layer = layers.layer_index(heights, self.layer_width)
        lo = int(layer.min()) if layer.size else 1
        self._samples.append((lo, np.bincount(layer - lo).astype(np.int32)))

    def counts(self):
        """(layer indices, counts per sample), shapes (n_layers,) and (n_samples, n_layers).

        The layers run from the lowest occupied one to one above the highest (empty: the fits
        use it to see where the bed ends).
        """
        if not self._samples:
            raise ValueError("no samples: nothing was counted (all frames skipped?)")
        lo = min(s[0] for s in self._samples)
        hi = max(s[0] + s[1].size - 1 for s in self._samples) + 1  # and the empty layer above the top
        table = np.zeros((len(self._samples), max(hi - lo + 1, 1)), dtype=np.int32)
        for k, (first, c) in enumerate(self._samples):
            table[k, first - lo:first - lo + c.size] = c
        return np.arange(lo, lo + table.shape[1]), table

    def profile(self, columns, samples_per_block=None, blocks=None, reference="floor", floor_top=0.0):
        """The time-averaged :class:`Profile` with block error bars.

        Parameters
        ----------
        columns : int
            Ω (occupancy = count / Ω).
        samples_per_block : int or None
            Consecutive samples per block; a trailing incomplete block is dropped.
        blocks : int or None
            Alternatively, the number of equal blocks (default 10 when neither is given,
            or fewer if there are fewer samples).
        reference : str
            Name of the height reference, for the record.
        floor_top : float
            Highest floor position above the reference (fits leave the layers below it out).
        """
        layer, table = self.counts()
        n = table.shape[0]
        if samples_per_block is None:
            samples_per_block = max(1, n // min(blocks or 10, n))
        if samples_per_block < 1 or samples_per_block > n:
            raise ValueError(f"samples_per_block = {samples_per_block}: must be between 1 and the {n} samples")
        n_blocks = n // samples_per_block
        used = table[: n_blocks * samples_per_block].reshape(n_blocks, samples_per_block, -1)
        return from_blocks(used.mean(axis=1), layer, self.layer_width, columns, samples_per_block, reference,
                           floor_top)


@dataclass(frozen=True)
class FramesRead:
    """What a profile from frames was built from.

    Attributes
    ----------
    frames_read, frames_used : int
        Frames seen, and frames counted after the skipped transient.
    first_step, last_step : int or None
        Timesteps of the first and last frame counted.
    atoms_min, atoms_max : int
        Fewest and most particles in a counted frame.
    """

    frames_read: int
    frames_used: int
    first_step: int | None
    last_step: int | None
    atoms_min: int
    atoms_max: int


def count_heights(frames, axis, layer_width, floor, skip_frames=0, skip_steps=None, unwrap=False):
    """Count the particle heights of frames into a :class:`LayerCounter`.

    Parameters
    ----------
    frames : iterable of lmpgran.io.dump.Frame (or anything with ``step`` and ``position(axis)``)
    axis : {"x", "y", "z"}
        The vertical axis.
    layer_width : float
    floor : float, "lowest" or FloorSeries
        See :func:`heights_above`.
    skip_frames : int
        Leading frames left out (transient).
    skip_steps : int or None
        Also leave out frames with ``step <= skip_steps``.
    unwrap : bool
        Use unwrapped positions (for a vertical axis that is periodic).

    Returns
    -------
    (LayerCounter, FramesRead)
    """
    counter = LayerCounter(layer_width)
    read = 0
    first = last = None
    atoms_min, atoms_max = None, 0
    for frame in frames:
        read += 1
        if read <= skip_frames or (skip_steps is not None and frame.step <= skip_steps):
            continue
        counter.add(heights_above(frame.position(axis, unwrap=unwrap), floor, layer_width, frame.step))
        first = frame.step if first is None else first
        last = frame.step
        atoms_min = frame.n_atoms if atoms_min is None else min(atoms_min, frame.n_atoms)
        atoms_max = max(atoms_max, frame.n_atoms)
    return counter, FramesRead(read, counter.n_samples, first, last, atoms_min or 0, atoms_max)
