"""The layers of a bed: which layer a height falls in, the one binning rule every path uses.

Layer i (i = …, 0, 1, 2, …) holds particle centres at heights h ∈ [(i − 1)·D, i·D) above a
floor reference and is reported at z_i = (i − ½)·D.  The LAMMPS input bins live with the
same rule (:func:`lammps_chunk_formula` writes it as a LAMMPS variable), a LIGGGHTS run's
sampling dump is binned with :func:`count_in_window` and :func:`moments_in_window` (its velocities), and dumps of any origin with
:func:`layer_index` (through :class:`lmpgran.analysis.profiles.LayerCounter`).
"""

from __future__ import annotations

import numpy as np


def layer_index(heights: np.ndarray, width: float) -> np.ndarray:
    """The layer i of each height: i = ⌊h / D⌋ + 1.

    Parameters
    ----------
    heights : ndarray of float64, shape (n,)
        Heights above the floor reference, in cm (or any length unit of ``width``).
    width : float
        Layer width D, same unit.

    Returns
    -------
    ndarray of int64, shape (n,)
    """
    return np.floor(np.asarray(heights, dtype=float) / width).astype(np.int64) + 1


def count_in_window(heights: np.ndarray, width: float, layers_below: int, n_layers: int) -> np.ndarray:
    """Counts per layer in a fixed window of layers, as the live LAMMPS profile keeps them.

    The window holds layers ``1 - layers_below`` … ``n_layers - layers_below`` (chunk c =
    i + ``layers_below`` runs from 1 to ``n_layers``); heights outside it are not counted.

    Parameters
    ----------
    heights : ndarray of float64, shape (n,)
    width : float
        Layer width D.
    layers_below : int
        Layers kept below layer 1 (the floor's sweep).
    n_layers : int
        Layers in the window.

    Returns
    -------
    ndarray of int64, shape (n_layers,)
    """
    chunk = layer_index(heights, width) + layers_below
    inside = (chunk >= 1) & (chunk <= n_layers)
    return np.bincount(chunk[inside] - 1, minlength=n_layers)


def moments_in_window(heights: np.ndarray, velocities: np.ndarray, width: float, layers_below: int,
                      n_layers: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Counts and velocity sums per layer in the window of :func:`count_in_window` (one sample).

    What the live LAMMPS layer files accumulate per sample: the count, Σ v_c and Σ v_c² of each component
    c over the particles whose height falls in the layer.

    Parameters
    ----------
    heights : ndarray of float64, shape (n,)
        Heights above the floor reference, cm.
    velocities : ndarray of float64, shape (n_components, n)
        Velocity components, cm/s.
    width : float
        Layer width D, cm.
    layers_below, n_layers : int
        The window (see :func:`count_in_window`).

    Returns
    -------
    counts : ndarray of float64, shape (n_layers,)
    first : ndarray of float64, shape (n_components, n_layers)
        Σ v_c per layer.
    second : ndarray of float64, shape (n_components, n_layers)
        Σ v_c² per layer.
    """
    velocities = np.atleast_2d(np.asarray(velocities, dtype=float))
    chunk = layer_index(heights, width) + layers_below
    inside = (chunk >= 1) & (chunk <= n_layers)
    index = chunk[inside] - 1
    v = velocities[:, inside]
    counts = np.bincount(index, minlength=n_layers).astype(float)
    first = np.stack([np.bincount(index, weights=vc, minlength=n_layers) for vc in v])
    second = np.stack([np.bincount(index, weights=vc * vc, minlength=n_layers) for vc in v])
    return counts, first, second


def window_layers(layers_below: int, n_layers: int) -> np.ndarray:
    """The layer indices i of the window's chunks 1 … ``n_layers`` (shape (n_layers,), int64)."""
    return np.arange(1, n_layers + 1, dtype=np.int64) - layers_below


def lammps_chunk_formula(height_variable: str, width: float, layers_below: int) -> str:
    """The same rule as a LAMMPS atom-style formula giving the chunk id c = i + ``layers_below``.

    >>> lammps_chunk_formula("v_h_mean", 0.5, 3)
    'floor(v_h_mean/0.5)+4'
    """
    return f"floor({height_variable}/{width})+{layers_below + 1}"
