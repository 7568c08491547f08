"""The collapse figure: T_f/D against A/D, Γ and R for the scaling sweeps, with the common curve.

Each set drawn is any object with ``label`` and arrays ``x`` (A/D), ``y`` (T_f/D), ``error`` (of T_f/D), ``gamma``
and ``r`` (the paper's criterion R = μ0 D/(Γ A)), shape (n,) each — :class:`lmpgran.paper.collapse.CollapseSet`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

#: The panels: attribute of a set → axis label.
AXES = (("x", "A/D"), ("gamma", "Γ = Aω²/g"), ("r", "R = μ0 D/(Γ A)"))


def draw_collapse(ax: Axes, sets: Sequence, attribute: str = "x", curve: Callable | None = None,
                  curve_label: str = "") -> Axes:
    """T_f/D (log) against one variable of the sets (log, Γ linear), each set its own marker.

    ``curve`` is drawn over the A/D range.

    Parameters
    ----------
    ax : matplotlib Axes
    sets : sequence
        The sweeps (see the module).
    attribute : str
        ``"x"`` (A/D), ``"gamma"`` or ``"r"``.
    curve : callable or None
        ``curve(A/D) → T_f/D``; drawn only against A/D.
    curve_label : str
    """
    for s, marker in zip(sets, "osD^v<>"):
        ax.errorbar(getattr(s, attribute), s.y, yerr=s.error, fmt=marker, ms=4, mfc="none", capsize=2, label=s.label)
    if curve is not None and attribute == "x" and sets:
        xs = np.concatenate([s.x for s in sets])
        xx = np.geomspace(xs.min(), xs.max(), 200)
        ax.plot(xx, curve(xx), "k-", lw=1, label=curve_label)
    if attribute != "gamma":
        ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(dict(AXES)[attribute])
    ax.set_ylabel("T_f / D")
    return ax


def collapse_figure(sets: Sequence, curve: Callable | None = None, curve_label: str = "",
                    title: str = "") -> Figure:
    """Three panels: T_f/D against A/D (with the common curve), against Γ and against R."""
    fig = Figure(figsize=(15, 4.8))
    axes = fig.subplots(1, len(AXES), sharey=True)
    for ax, (attribute, _label) in zip(axes, AXES):
        draw_collapse(ax, sets, attribute, curve, curve_label)
    if sets:
        axes[0].legend(fontsize=7)
    if title:
        fig.suptitle(title, fontsize=11)
    return fig
