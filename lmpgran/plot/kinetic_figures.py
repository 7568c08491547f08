"""Figures of the kinetic temperature and the velocity distributions (built as ``Figure``s, without pyplot).

``tkin_figure``           T_f against the bulk T_kin x and T_kin z of each sweep, with T_f = k·T_kin
``tkin_profiles_figure``  T_kin x(z) and T_kin z(z) per Γ of each sweep, the Fermi level marked
``velocity_figure``       f(c) in each band, lateral and vertical, against the Gaussian and exp(−c^{3/2})

The inputs are per-point results tables (columns ``T_f [cm]``, ``T_kin x [cm]`` …) and run analyses (duck-typed:
``statepoint``, ``kinetic``, ``fermi``), and :class:`lmpgran.analysis.velocity.Distribution` lists.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure

from lmpgran.analysis import velocity

if TYPE_CHECKING:
    import pandas as pd

_MARKERS = ("o", "s", "^", "D")


def tkin_figure(sets: Mapping[str, pd.DataFrame], factors: Mapping | None = None) -> Figure:
    """T_f against T_kin x (left) and T_kin z (right), one marker per sweep.

    Parameters
    ----------
    sets : mapping of str to pandas.DataFrame
        Label → per-point table.
    factors : mapping or None
        ``{(label, component): k}``: draws T_f = k·T_kin.
    """
    fig = Figure(figsize=(10, 4.2))
    axes = fig.subplots(1, 2)
    for ax, component in zip(axes, ("x", "z")):
        top = 0.0
        for (label, table), marker in zip(sets.items(), _MARKERS):
            name = f"T_kin {component} [cm]"
            if name not in table:
                continue
            ax.errorbar(table[name], table["T_f [cm]"], xerr=table[f"T_kin {component} err [cm]"],
                        yerr=table["T_f err [cm]"], fmt=marker, capsize=2, label=label)
            top = max(top, float(np.nanmax(table[name])))
            k = (factors or {}).get((label, component))
            if k is not None and top > 0:
                xx = np.linspace(0, top * 1.1, 10)
                ax.plot(xx, k * xx, "--", lw=1, label=f"T_f = {k:.3g} T_kin {component}")
        ax.set_xlabel(f"bulk T_kin {component} = ⟨δv_{component}²⟩/g (cm)")
        ax.set_ylabel("T_f, Fermi fit (cm)")
        ax.set_title(f"T_f against the {'lateral' if component == 'x' else 'vertical'} kinetic temperature")
        ax.legend(fontsize=7)
    return fig


def tkin_profiles_figure(sets: Mapping[str, Sequence]) -> Figure:
    """T_kin(z) of each run of each sweep: one row per sweep, lateral (left) and vertical (right), z in D."""
    fig = Figure(figsize=(10, 3.8 * max(len(sets), 1)))
    axes = np.atleast_2d(fig.subplots(max(len(sets), 1), 2))
    for row, (label, analyses) in zip(axes, sets.items()):
        for ax, component in zip(row, ("x", "z")):
            for a in analyses:
                kin = a.kinetic
                if kin is None:
                    continue
                k = kin.components.index(component)
                filled = kin.count > 0.05 * kin.count.max()
                d = a.statepoint.diameter
                line = ax.errorbar(kin.z[filled] / d, kin.t_kin[k, filled], yerr=kin.t_kin_error[k, filled],
                                   fmt=".-", ms=3, lw=0.8, capsize=1, label=f"Γ = {a.statepoint.gamma:g}")
                if a.fermi is not None:
                    ax.axvline(a.fermi.params["mu"] / d, color=line[0].get_color(), lw=0.6, ls=":")
            ax.set_yscale("log")
            ax.set_xlabel("z / D (dotted: the Fermi level μ)")
            ax.set_ylabel(f"T_kin {component} = ⟨δv_{component}²⟩/g (cm)")
            ax.set_title(f"{label}: {'lateral' if component == 'x' else 'vertical'} (one run per point)")
            ax.legend(fontsize=6, ncol=2)
    return fig


def velocity_figure(sets: Mapping[str, Sequence]) -> Figure:
    """f(c) per band (columns) for the lateral and the vertical component (rows), one line per sweep.

    On a log scale, with the unit-variance Gaussian and exp(−c^{3/2}) densities.
    """
    names = ("floor", "surface", "above")
    fig = Figure(figsize=(12, 7))
    axes = fig.subplots(2, len(names))
    cc = np.linspace(-6, 6, 400)
    for i, component in enumerate(("x", "z")):
        for j, band in enumerate(names):
            ax = axes[i, j]
            for (label, found), marker in zip(sets.items(), _MARKERS):
                for d in found:
                    if d.band.name == band and d.component == component:
                        keep = d.pdf > 0
                        ax.plot(d.c[keep], d.pdf[keep], marker, ms=2, label=f"{label} (κ = {d.kurtosis:.2g})")
            ax.plot(cc, velocity.gaussian(cc), "k-", lw=0.8, label="Gaussian")
            ax.plot(cc, velocity.stretched(cc, 1.5), "k--", lw=0.8, label="exp(−c^{3/2})")
            ax.set_yscale("log")
            ax.set_ylim(1e-5, 10)
            ax.set_xlim(-6, 6)
            ax.set_xlabel(f"c = δv_{component} / ⟨δv_{component}²⟩^½")
            ax.set_ylabel("f(c)")
            ax.set_title(f"{band} band, {'lateral' if component == 'x' else 'vertical'}")
            ax.legend(fontsize=6)
    return fig
