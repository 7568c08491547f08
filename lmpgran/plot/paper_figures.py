"""The paper's figures 1 and 3–6 and the stiffness figure 7, each a ``Figure`` built without pyplot.

The data they draw is what :mod:`lmpgran.paper` prepares.

Fig. 2 is :func:`lmpgran.plot.profiles_figure` of one Γ sweep.  Every table here is a per-point
results table (pandas, lengths in cm); T_f error bars are its ``T_f err [cm]`` (between replicas
where there are several, else within the run).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from matplotlib.figure import Figure

from lmpgran.model import theory
from lmpgran.model.params import StatePoint
from lmpgran.plot.profiles import EQ1A_REFERENCES, draw_fits

if TYPE_CHECKING:
    import pandas as pd

    from lmpgran.analysis.observables import LineFit


class GammaSet(NamedTuple):
    """One Γ sweep for Fig. 3: its label, per-point table and a StatePoint of it (D, f, g, waveform)."""

    label: str
    table: pd.DataFrame
    statepoint: StatePoint


class ScalingPanel(NamedTuple):
    """One panel of Fig. 4: T_f against ``column`` with its power law.

    ``fit`` and ``table`` are None when the sweep is missing; ``paper`` is the magnitude of the
    exponent the paper measured, ``eq1a`` eq. 1a's exponent.
    """

    label: str
    column: str
    paper: float
    eq1a: float
    fit: LineFit | None
    table: pd.DataFrame | None


class ComSet(NamedTuple):
    """One Γ sweep for Figs. 5 and 6: its per-point table and the slopes C (Δz/T_f²) and K (⟨(Δz)²⟩/T_f³)."""

    label: str
    table: pd.DataFrame
    c_fit: LineFit | None
    k_fit: LineFit | None


class StiffnessSet(NamedTuple):
    """One stiffness sweep for Fig. 7: {mass (g): (its rows sorted by K, power law of T_f in K or None)}."""

    how: str
    diameter: float
    by_mass: Mapping


def figure1(analyses: Sequence) -> Figure:
    """Fig. 1: profiles (log scale) with the Fermi and Boltzmann fits, one marker per run (Γ = 2 and 20).

    For a point with replicas, its first replica: its error bars and fits are within that run.
    """
    fig = Figure(figsize=(7, 5))
    ax = fig.subplots()
    for a, marker in zip(analyses, ("o", "s")):
        p = a.profile
        shown = p.occupancy > 0
        ax.errorbar(p.z[shown] / p.diameter, p.occupancy[shown], yerr=p.error[shown], fmt=marker, ms=4, mfc="none",
                    label=f"Γ = {a.statepoint.gamma:g}")
        draw_fits(ax, (a.fermi, a.boltzmann), p.diameter, lambda f: f"  {f.model} (χ²ν = {f.chi2_reduced:.3g})", lw=1)
    ax.set_yscale("log")
    ax.set_xlabel("height above the floor's mean, z/D")
    ax.set_ylabel("occupancy ρ(z) (particles per layer / Ω)")
    ax.set_title("Fig. 1: N = 100, Ω = 4, sine floor\none run per Γ; error bars within that run", fontsize=11)
    ax.legend(fontsize=8)
    return fig


def figure3(sets: Mapping[str, Sequence[GammaSet]], jump_h0: Callable) -> Figure:
    """Fig. 3: T_f/D against Γ for the sine (a) and triangle (b) sweeps, with eqs. 1a and 1b.

    Parameters
    ----------
    sets : {"sine": [GammaSet, …], "triangle": [...]}
    jump_h0 : callable
        ``jump_h0(waveform, gammas)``: the single-ball MD apex h̄0 (cm) at ``gammas``, NaN where unknown.
    """
    fig = Figure(figsize=(12, 5))
    axes = fig.subplots(1, 2, sharey=True)
    for ax, waveform in zip(axes, ("sine", "triangle")):
        sp0 = None
        for label, t, sp0 in sets.get(waveform, ()):
            ax.errorbar(t["Gamma"], t["T_f [cm]"] / sp0.diameter, yerr=t["T_f err [cm]"] / sp0.diameter, fmt="o",
                        ms=4, capsize=2, label=label)
        if sp0 is not None:
            gg = np.linspace(1.1, 4.1, 200)
            for ref, style in EQ1A_REFERENCES:
                tf = theory.fermi_temperature_eq1a(gg, sp0.diameter, sp0.frequency, sp0.gravity, ref, waveform=waveform)
                ax.plot(gg, tf / sp0.diameter, style, label=f"eq. 1a, α = 1, H0 above {ref.replace('_', ' ')}")
            h_md = jump_h0(waveform, gg)
            if np.isfinite(h_md).any():
                ax.plot(gg, theory.fermi_temperature_eq1b(h_md, sp0.diameter) / sp0.diameter, "-",
                        label="eq. 1b, α = 64/5, single-ball MD h̄0")
        ax.set_xlabel("Γ = Aω²/g")
        ax.set_title(f"Fig. 3{'ab'[waveform == 'triangle']}: {waveform} floor")
        ax.legend(fontsize=7)
    axes[0].set_ylabel("T_f / D")
    return fig


def figure4(panels: Sequence[ScalingPanel]) -> Figure:
    """Fig. 4: T_f against f, g and D (log–log) with the fitted power laws, one panel each."""
    fig = Figure(figsize=(15, 4.5))
    axes = fig.subplots(1, len(panels))
    for letter, ax, panel in zip("abc", axes, panels):
        if panel.fit is not None and panel.table is not None:
            t, fit, column = panel.table, panel.fit, panel.column
            ax.errorbar(t[column], t["T_f [cm]"], yerr=t["T_f err [cm]"], fmt="o", ms=4, capsize=2, label="measured")
            xx = np.geomspace(t[column].min(), t[column].max(), 100)
            ax.plot(xx, np.exp(fit.intercept) * xx**fit.slope, "-",
                    label=f"T ∝ x^{fit.slope:.2f} [{fit.low:.2f}, {fit.high:.2f}]")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(panel.label)
        ax.set_ylabel("T_f (cm)")
        ax.set_title(f"Fig. 4{letter}: paper |m| = {panel.paper:.3g}, eq. 1a {panel.eq1a:+.2g}")
        ax.legend(fontsize=8)
    return fig


def figure5_6(sets: Sequence[ComSet]) -> tuple[Figure, Figure]:
    """Fig. 5: Δz against T_f²; Fig. 6: ⟨(Δz)²⟩ against T_f³, each sweep with its fitted slope."""
    out = []
    for fit_of, ycol, ecol, power, ylabel, number in (
        (lambda s: s.c_fit, "dz [cm]", "dz err [cm]", 2, "Δz = ⟨z⟩ − z(0) (cm)", 5),
        (lambda s: s.k_fit, "dz2 [cm2]", "dz2 err [cm2]", 3, "⟨(Δz)²⟩ (cm²)", 6),
    ):
        fig = Figure(figsize=(7, 5))
        ax = fig.subplots()
        for s in sets:
            x = s.table["T_f [cm]"] ** power
            line = ax.errorbar(x, s.table[ycol], yerr=s.table[ecol], fmt="o", ms=4, capsize=2, label=s.label)
            fit = fit_of(s)
            if fit is not None:
                xx = np.linspace(0, x.max(), 50)
                ax.plot(xx, fit.slope * xx, "-", color=line[0].get_color(), lw=1,
                        label=f"  slope {fit.slope:.3g} [{fit.low:.3g}, {fit.high:.3g}]")
        ax.set_xlabel(f"T_f^{power} (cm^{power})")
        ax.set_ylabel(ylabel)
        ax.set_title(f"Fig. {number}")
        ax.legend(fontsize=7)
        out.append(fig)
    return out[0], out[1]


def figure7(sets: Sequence[StiffnessSet]) -> Figure:
    """Beyond the paper: T_f/D and C = Δz/T_f² against the stiffness K, one line per mass; a row per sweep."""
    fig = Figure(figsize=(12, 4.5 * len(sets)))
    axes = fig.subplots(len(sets), 2, squeeze=False)
    for (ax_t, ax_c), s in zip(axes, sets):
        d = s.diameter
        for mass, (rows, fit) in s.by_mass.items():
            label = f"m = {mass:.4g} g" + (f", T_f ∝ K^{fit.slope:.2f} [{fit.low:.2f}, {fit.high:.2f}]" if fit else "")
            ax_t.errorbar(rows["K [dyn/cm1.5]"], rows["T_f [cm]"] / d, yerr=rows["T_f err [cm]"] / d, fmt="o-", ms=4,
                          capsize=2, label=label)
            ax_c.plot(rows["K [dyn/cm1.5]"], rows["C run [1/cm]"], "o-", ms=4, label=f"m = {mass:.4g} g")
        for ax in (ax_t, ax_c):
            ax.set_xscale("log")
            ax.set_xlabel("Hertz stiffness K (dyn/cm^1.5)")
            ax.legend(fontsize=8)
        ax_t.set_ylabel("T_f / D")
        ax_c.set_ylabel("C = Δz / T_f² (1/cm)")
        ax_t.set_title(f"toward hard spheres {s.how} (Γ = 2.5, N = 100, Ω = 4)", fontsize=10)
        ax_c.set_title(f"centre-of-mass amplitude against K, {s.how}", fontsize=10)
    return fig
