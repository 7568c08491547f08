"""The kinetic (granular) temperature of a bed, per layer and in bulk, in the units of the Fermi temperature.

A run records per layer and block the mean per sample of the count, Σ v_c and Σ v_c² of each velocity component
c (:class:`~lmpgran.engines.base.BlockMoments`: live from LAMMPS's layer files, from a LIGGGHTS run's sampling
dump, or from any velocity dump through :func:`moments_from_frames`).  From these sums over all blocks, per
layer i:

* the mean velocity ⟨v_c⟩_i = Σ v_c / n_i, cm/s;
* the variance ⟨(v_c − ⟨v_c⟩_i)²⟩_i = Σ v_c² / n_i − ⟨v_c⟩_i², cm²/s² (the mean is the layer's time average);
* the kinetic temperature per component in the units of T_f (a length): T_kin,c / (m g) = ⟨δv_c²⟩ / g, cm.

The *bulk* value over the fluidized layers (layer centres at z ≥ z_min, by default μ − 2 T_f of the Fermi fit
and never below the floor's reach) is the mean of δv_c² over every particle-sample in them, each about its own
layer's mean velocity: (Σ_i Σ v_c² − Σ_i (Σ v_c)²/n_i) / Σ_i n_i over those layers.  The anisotropy is
T_kin,z / T_kin,x (vertical over the first lateral component).

Errors are jackknife errors over the blocks (each estimate recomputed with one block left out), so they are
within-run errors that account for the ratio estimators and for layers some blocks never visit.

The vertical variance holds everything that moves a layer's particles about its *time-averaged* velocity: the
bed's coherent motion with the floor as well as the thermal agitation; the lateral components have no mean
flow, and are the cleaner measure of agitation.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from lmpgran import engines
from lmpgran.engines.base import BlockMoments, moments_per_block
from lmpgran.io.runfolder import RunFolder
from lmpgran.model import layers
from lmpgran.model.params import StatePoint

#: Depth of the fluidized layers below the Fermi level μ, in units of T_f (the Fermi function is 0.88 ρ_c there).
FLUIDIZED_DEPTH = 2.0


def _pooled(counts, first, second):
    """Mean and variance per component and layer from summed moments (NaN where the count is 0).

    counts: (..., L); first, second: (K, ..., L).
    """
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(counts > 0, first / counts, np.nan)
        variance = np.where(counts > 0, second / counts - mean**2, np.nan)
    return mean, variance


def _jackknife(full, leave_one_out):
    """Jackknife error of an estimate from its B leave-one-block-out values (axis 0 of ``leave_one_out``)."""
    b = leave_one_out.shape[0]
    if b < 2:
        return np.full_like(np.asarray(full, dtype=float), np.nan)
    with warnings.catch_warnings():  # layers that only some blocks visit have NaN leave-one-out values
        warnings.simplefilter("ignore", RuntimeWarning)
        centre = np.nanmean(leave_one_out, axis=0)
        spread = np.sqrt((b - 1) / b * np.sum((leave_one_out - centre) ** 2, axis=0))
    return np.where(np.isfinite(np.asarray(full, dtype=float)), spread, np.nan)


@dataclass(frozen=True)
class BulkTemperature:
    """The kinetic temperature of the fluidized layers.

    Attributes
    ----------
    components : tuple of str
        ``("x", "z")`` or ``("x", "y", "z")`` (z vertical).
    t_kin, t_kin_error : ndarray of float64, shape (n_components,)
        ⟨δv_c²⟩/g over the bulk and its jackknife error over blocks, cm.
    anisotropy, anisotropy_error : float
        T_kin,z / T_kin,x and its jackknife error (pure number).
    z_min : float
        Lowest layer centre counted, cm above the reference.
    particles : float
        Mean number of particles per sample in the bulk.
    n_blocks : int
    """

    components: tuple[str, ...]
    t_kin: np.ndarray
    t_kin_error: np.ndarray
    anisotropy: float
    anisotropy_error: float
    z_min: float
    particles: float
    n_blocks: int

    def of(self, component: str) -> tuple[float, float]:
        """(T_kin, its error) of one component in cm; (NaN, NaN) for a component the bed does not have (y in 2D)."""
        if component not in self.components:
            return float("nan"), float("nan")
        k = self.components.index(component)
        return float(self.t_kin[k]), float(self.t_kin_error[k])


@dataclass(frozen=True)
class KineticProfile:
    """Mean velocity and kinetic temperature per layer, with jackknife errors over blocks.

    Attributes
    ----------
    layer : ndarray of int64, shape (n_layers,)
    z : ndarray of float64, shape (n_layers,)
        Layer centres (i − ½)·D, cm.
    components : tuple of str
    count : ndarray of float64, shape (n_layers,)
        Mean number of particles per sample in each layer.
    mean_velocity, mean_velocity_error : ndarray of float64, shape (n_components, n_layers)
        ⟨v_c⟩ per layer and its error, cm/s.
    variance, variance_error : ndarray of float64, shape (n_components, n_layers)
        ⟨(v_c − ⟨v_c⟩)²⟩ per layer and its error, cm²/s².
    gravity : float
        g in cm/s² (T_kin = variance / g).
    moments : lmpgran.engines.base.BlockMoments
        What it was computed from.
    """

    layer: np.ndarray
    z: np.ndarray
    components: tuple[str, ...]
    count: np.ndarray
    mean_velocity: np.ndarray
    mean_velocity_error: np.ndarray
    variance: np.ndarray
    variance_error: np.ndarray
    gravity: float
    moments: BlockMoments

    @property
    def n_blocks(self) -> int:
        """Blocks behind the errors."""
        return self.moments.counts.shape[0]

    @property
    def t_kin(self) -> np.ndarray:
        """⟨δv_c²⟩/g per component and layer, cm (shape (n_components, n_layers))."""
        return self.variance / self.gravity

    @property
    def t_kin_error(self) -> np.ndarray:
        """Error of :attr:`t_kin`, cm."""
        return self.variance_error / self.gravity

    def bulk(self, z_min: float, z_max: float = np.inf) -> BulkTemperature:
        """The kinetic temperature over the layers with centres in [z_min, z_max] (see the module docstring)."""
        m = self.moments
        keep = (self.z >= z_min) & (self.z <= z_max)
        c, f, s = m.counts[:, keep], m.first[:, :, keep], m.second[:, :, keep]
        full = _bulk_variance(c.sum(axis=0), f.sum(axis=1), s.sum(axis=1))
        loo = np.stack([_bulk_variance(c.sum(axis=0) - c[b], f.sum(axis=1) - f[:, b], s.sum(axis=1) - s[:, b])
                        for b in range(c.shape[0])])
        x, z = self.components.index("x"), self.components.index("z")
        with np.errstate(invalid="ignore", divide="ignore"):
            ratio, ratio_loo = full[z] / full[x], loo[:, z] / loo[:, x]
        return BulkTemperature(self.components, full / self.gravity, _jackknife(full, loo) / self.gravity,
                               float(ratio), float(_jackknife(ratio, ratio_loo)), float(z_min),
                               float(c.sum(axis=1).mean()) if c.size else 0.0, int(c.shape[0]))

    def to_frame(self):
        """The profile as a pandas DataFrame, units in the column names (``T_kin z [cm]``, ``<v_z> [cm/s]``, …)."""
        import pandas as pd

        columns = {"layer": self.layer, "z [cm]": self.z, "count": self.count}
        for k, c in enumerate(self.components):
            columns[f"<v_{c}> [cm/s]"] = self.mean_velocity[k]
            columns[f"<v_{c}> err [cm/s]"] = self.mean_velocity_error[k]
            columns[f"T_kin {c} [cm]"] = self.t_kin[k]
            columns[f"T_kin {c} err [cm]"] = self.t_kin_error[k]
        return pd.DataFrame(columns)


def _bulk_variance(counts, first, second):
    """Mean over particle-samples of δv² about each layer's mean: counts (L,), first/second (K, L) → (K,)."""
    used = counts > 0
    total = counts[used].sum()
    if total <= 0:
        return np.full(first.shape[0], np.nan)
    spread = second[:, used].sum(axis=1) - (first[:, used] ** 2 / counts[used]).sum(axis=1)
    return spread / total


def from_moments(moments: BlockMoments, diameter: float, gravity: float) -> KineticProfile:
    """A :class:`KineticProfile` from block moments (D in cm for the layer heights, g in cm/s²)."""
    c, f, s = moments.counts, moments.first, moments.second
    if c.ndim != 2 or f.shape != (len(moments.components), *c.shape) or s.shape != f.shape:
        raise ValueError(f"moments: counts {c.shape}, first {f.shape}, second {s.shape} do not match "
                         f"{len(moments.components)} components")
    mean, variance = _pooled(c.sum(axis=0), f.sum(axis=1), s.sum(axis=1))
    loo = [_pooled(c.sum(axis=0) - c[b], f.sum(axis=1) - f[:, b], s.sum(axis=1) - s[:, b]) for b in range(c.shape[0])]
    mean_loo = np.stack([m for m, _v in loo])
    var_loo = np.stack([v for _m, v in loo])
    layer = np.asarray(moments.layer, dtype=np.int64)
    return KineticProfile(layer, (layer - 0.5) * diameter, tuple(moments.components), c.mean(axis=0), mean,
                          _jackknife(mean, mean_loo), variance, _jackknife(variance, var_loo), float(gravity),
                          moments)


def fluidized_from(mu: float | None, t_f: float | None, floor_top: float) -> float:
    """Lowest layer centre of the fluidized layers, cm.

    μ − :data:`FLUIDIZED_DEPTH`·T_f, not below the floor's reach ``floor_top``; ``floor_top`` itself without a Fermi
    fit.
    """
    if mu is None or t_f is None or not np.isfinite(mu) or not np.isfinite(t_f):
        return float(floor_top)
    return float(max(mu - FLUIDIZED_DEPTH * t_f, floor_top))


def load_run(run_dir, reference: str = "mean") -> KineticProfile | None:
    """The kinetic profile a run recorded (its engine's block moments); None when it recorded no velocities."""
    folder = RunFolder(run_dir)
    sp = folder.statepoint()
    moments = engines.get(sp.engine).block_moments(sp, folder, reference)
    return None if moments is None else from_moments(moments, sp.diameter, sp.gravity)


def moments_from_frames(frames, sp: StatePoint, samples_per_block: int | None = None) -> BlockMoments:
    """The block moments of a bed's velocity dump, binned as the live LAMMPS profile bins them (floor's mean
    reference, the run's layer window, frames after the transient).

    Parameters
    ----------
    frames : iterable of lmpgran.io.dump.Frame
        With positions along the bed's vertical and its velocity columns (``vx``, ``vy`` [, ``vz``]).
    sp : StatePoint
        The run's parameters.
    samples_per_block : int or None
        Frames per block; default the run's block length at one frame per ``sample_every`` steps.

    Returns
    -------
    BlockMoments
    """
    space = sp.geometry.space
    per_block = samples_per_block or sp.block_steps // sp.sample_every
    transient = sp.transient_blocks * sp.block_steps
    samples = []
    for frame in frames:
        if frame.step <= transient:
            continue
        heights = frame.position(space.vertical) - sp.floor_mean
        velocities = np.stack([frame[f"v{axis}"] for _name, axis in space.components])
        samples.append(layers.moments_in_window(heights, velocities, sp.diameter, sp.layers_below, sp.n_layers))
    return moments_per_block(samples, per_block, tuple(name for name, _axis in space.components),
                             layers.window_layers(sp.layers_below, sp.n_layers))
