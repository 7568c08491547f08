"""Profiles with their fits, T_f against Γ with eq. 1a, and writing a figure as PNG.

The functions take duck-typed analyses: a run's (:class:`lmpgran.report.RunAnalysis`, with
``profile``, ``statepoint``, ``fermi``) or a dump's (:class:`lmpgran.report.DumpAnalysis`).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from lmpgran.analysis.ensemble import count_range
from lmpgran.model import theory
from lmpgran.model.params import StatePoint

if TYPE_CHECKING:
    import numpy.typing as npt
    import pandas as pd

#: The two closed-form jump heights eq. 1a is drawn with, and their line styles.
EQ1A_REFERENCES = (("takeoff", "--"), ("plate_mean", ":"))


def save_figure(fig: Figure, path: str | Path, dpi: int = 120) -> Path:
    """Lay the figure out and write it as PNG, under a temporary name renamed into place.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : str or Path
        The PNG to write.
    dpi : int

    Returns
    -------
    Path
    """
    path = Path(path)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp.png")
    fig.tight_layout()
    fig.savefig(tmp, dpi=dpi, format="png")
    os.replace(tmp, path)
    return path


def draw_fits(ax: Axes, fits_: Sequence, diameter: float, label: Callable, **style: Any) -> Axes:
    """The Fermi (solid) and Boltzmann (dashed) fits over their range plus two layers.

    Parameters
    ----------
    ax : Axes
        Drawn on, x in z/D.
    fits_ : (FitResult or None, FitResult or None)
        The Fermi and the Boltzmann fit (None: not drawn).
    diameter : float
        D, in the fits' length unit.
    label : callable
        ``label(fit)`` names each line.
    """
    for fit, line in zip(fits_, ("-", "--")):
        if fit is not None:
            zz = np.linspace(fit.z_range[0], fit.z_range[1] + 2 * diameter, 300)
            ax.plot(zz / diameter, fit.predict(zz), line, label=label(fit), **style)
    return ax


def eq1a_curve(statepoint: StatePoint, gammas: npt.ArrayLike, reference: str = "takeoff") -> np.ndarray:
    """Eq. 1a's T_f (cm) at ``gammas`` for a state point's D, f, g and *its waveform*: the curve ``profiles.png`` draws.

    Parameters
    ----------
    statepoint : StatePoint
    gammas : array_like, shape (n,)
        Γ values.
    reference : {"takeoff", "plate_mean"}

    Returns
    -------
    ndarray, shape (n,)
    """
    sp = statepoint
    return np.asarray(theory.fermi_temperature_eq1a(np.asarray(gammas, dtype=float), sp.diameter, sp.frequency,
                                                    sp.gravity, reference, waveform=sp.waveform))


def _first_of_each_point(analyses):
    seen, first = set(), []
    for a in analyses:
        if a.statepoint.point_id not in seen:
            seen.add(a.statepoint.point_id)
            first.append(a)
    return first


def _with_replicas(table: pd.DataFrame | None) -> bool:
    return table is not None and "replicas" in table and bool((table["replicas"] > 1).any())


def draw_profiles(ax: Axes, analyses: Sequence) -> Axes:
    """Occupancy against z/D of each run (error bars) with its Fermi fit, coloured along viridis.

    Parameters
    ----------
    ax : Axes
    analyses : sequence of RunAnalysis
    """
    colours = matplotlib.colormaps["viridis"](np.linspace(0.0, 0.9, max(len(analyses), 1)))
    mixed = len({a.statepoint.engine for a in analyses}) > 1
    for colour, a in zip(colours, analyses):
        p, sp = a.profile, a.statepoint
        shown = p.occupancy > 0
        ax.errorbar(p.z[shown] / p.diameter, p.occupancy[shown], yerr=p.error[shown], fmt="o", ms=3, color=colour,
                    label=f"Γ = {sp.gamma:g}" + (f", {sp.engine}" if mixed else ""))
        if a.fermi is not None:
            zz = np.linspace(a.fermi.z_range[0], a.fermi.z_range[1] + 2 * p.diameter, 300)
            ax.plot(zz / p.diameter, a.fermi.predict(zz), "-", color=colour, lw=1)
    ax.set_xlabel("height above the floor's mean, z/D")
    ax.set_ylabel("occupancy ρ(z) (particles per layer / Ω)")
    ax.set_title("density profiles of one run per point (error bars within it); lines: Fermi fits")
    ax.legend(fontsize=8)
    return ax


def draw_temperatures(ax: Axes, analyses: Sequence, table: pd.DataFrame | None = None) -> Axes:
    """T_f/D against Γ (one marker per engine) with eq. 1a for the runs' waveform (:func:`eq1a_curve`).

    Parameters
    ----------
    ax : Axes
    analyses : sequence of RunAnalysis
        One per point when ``table`` has replicas (see :func:`profiles_figure`).
    table : pandas.DataFrame or None
        A per-point table with replicas: T_f is its mean with the between-replica error.
    """
    engines = sorted({a.statepoint.engine for a in analyses})
    mixed = len(engines) > 1
    if table is not None and _with_replicas(table):
        gam, tf, tf_err = (table[c].to_numpy() for c in ("Gamma", "T_f [cm]", "T_f err [cm]"))
        measured = f"measured: mean of {count_range(table['replicas'])} replicas ± between-replica error"
    else:
        gam = np.array([a.statepoint.gamma for a in analyses])
        tf = np.array([a.fermi.params["T_f"] if a.fermi else np.nan for a in analyses])
        tf_err = np.array([a.fermi.errors["T_f"] if a.fermi else np.nan for a in analyses])
        measured = "measured (Fermi fit, error within the run)"
    d = analyses[0].statepoint.diameter if analyses else 1.0
    for engine, marker in zip(engines, "osD^"):
        mine = np.array([a.statepoint.engine == engine for a in analyses], dtype=bool)
        ax.errorbar(gam[mine], tf[mine] / d, yerr=tf_err[mine] / d, fmt=marker, color="k",
                    mfc="none" if marker != "o" else "k", label=measured + (f", {engine}" if mixed else ""))
    if analyses:
        gg = np.linspace(max(1.0, gam.min() * 0.9), gam.max() * 1.05, 200)
        for ref, style in EQ1A_REFERENCES:
            ax.plot(gg, eq1a_curve(analyses[0].statepoint, gg, ref) / d, style,
                    label=f"eq. 1a, H0 above {ref.replace('_', ' ')}")
    ax.set_xlabel("Γ = Aω²/g")
    ax.set_ylabel("T_f / D")
    ax.set_title("Fermi temperature")
    low, high = ax.get_ylim()
    ax.set_ylim(low, high + 0.3 * (high - low))  # room above the points for the legend
    ax.legend(fontsize=8, loc="upper left")
    return ax


def profiles_figure(analyses: Sequence, title: str | None = None, table: pd.DataFrame | None = None) -> Figure:
    """``profiles.png``: occupancy against z/D of each run with its Fermi fit, and T_f against Γ.

    Parameters
    ----------
    analyses : sequence of RunAnalysis
    title : str or None
    table : pandas.DataFrame or None
        The per-point table of :func:`lmpgran.report.summarize_ensemble` (in the order the points first
        appear in ``analyses``): with replicas, one profile per point (its first replica) and T_f with
        the between-replica errors.

    Returns
    -------
    matplotlib.figure.Figure
        With two Axes: the profiles and the temperatures.
    """
    if _with_replicas(table):
        analyses = _first_of_each_point(analyses)
    fig = Figure(figsize=(12, 5))
    ax, ax_t = fig.subplots(1, 2, gridspec_kw={"width_ratios": [3, 2]})
    draw_profiles(ax, analyses)
    draw_temperatures(ax_t, analyses, table)
    if title:
        fig.suptitle(title)
    return fig


def draw_dump_profile(ax: Axes, analysis: Any) -> Axes:
    """A dump's occupancy against z/D with error bars, its Fermi and Boltzmann fits drawn.

    Parameters
    ----------
    ax : Axes
    analysis : DumpAnalysis
    """
    p = analysis.profile
    shown = p.occupancy > 0
    ax.errorbar(p.z[shown] / p.diameter, p.occupancy[shown], yerr=p.error[shown], fmt="o", ms=3, color="k",
                label=f"{analysis.frames.frames_used} frames")
    draw_fits(ax, (analysis.fermi, analysis.boltzmann), p.diameter,
              lambda f: f"{f.model}: T_f = {f.params['T_f'] / p.diameter:.3g} D, χ²ν = {f.chi2_reduced:.3g}")
    ax.set_xlabel(f"height above the floor ({p.reference}), z/D   (D = {p.diameter:.4g} {analysis.unit_tag})")
    ax.set_ylabel(f"occupancy ρ(z) (particles per layer / Ω, Ω = {p.columns})")
    ax.set_title(Path(analysis.sources[0]).name + (f" … ({len(analysis.sources)} files)"
                                                   if len(analysis.sources) > 1 else ""))
    ax.legend(fontsize=8)
    return ax


def dump_profile_figure(analysis: Any) -> Figure:
    """``profile.png`` of a dump analysis (:func:`draw_dump_profile` on a 7 × 5 in figure)."""
    fig = Figure(figsize=(7, 5))
    draw_dump_profile(fig.subplots(), analysis)
    return fig
