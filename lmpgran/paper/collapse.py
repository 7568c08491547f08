"""The collapse: T_f/D against A/D for the f, g and D sweeps, and whether one smooth curve describes them.

At a fixed Γ the scaling sweeps move the floor's amplitude A = Γg/ω² and the diameter D.  If T_f/D is one
function F(A/D), every sweep samples that one curve over its own window of A/D, and each sweep's "exponent" is
the local slope of F there, carried into the swept variable by how it enters A/D:

- f: A/D ∝ f⁻², so ∂ln T_f/∂ln f = −2 s;
- g: A/D ∝ g, so ∂ln T_f/∂ln g = s;
- D: A/D ∝ D⁻¹ and T_f = D·F, so ∂ln T_f/∂ln D = 1 − s;
- Γ (at fixed f, g, D): A/D ∝ Γ, so ∂ln T_f/∂ln Γ = s,

with s = d ln F/d ln(A/D).  :func:`fit_collapse` fits one polynomial in ln(A/D) to ln(T_f/D) of all the points,
weighted by their errors, and reports its χ²ν; :func:`own_curves` fits each sweep its own polynomial of the same
degree, the baseline a collapse is judged against (a collapse that describes the data as well as separate curves
do has about the same χ²ν).  :func:`local_slopes` gives each sweep's slope of the common curve over its window.

The error of each point is chosen in one place, :func:`point_errors`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from lmpgran.analysis import observables
from lmpgran.analysis.ensemble import count_range
from lmpgran.paper.study import COLLAPSE_GROUPS, COLLAPSE_SETS

if TYPE_CHECKING:
    from matplotlib.figure import Figure

#: How each swept variable v enters the collapse: column → (a, b), A/D ∝ v^a and T_f ∝ v^b·F(A/D), so that the
#: exponent of T_f in v is a·s + b (s the local slope of ln(T_f/D) in ln(A/D)).
EXPONENT_MAP = {"f [Hz]": (-2.0, 0.0), "g [cm/s2]": (1.0, 0.0), "D [cm]": (-1.0, 1.0), "Gamma": (1.0, 0.0)}
#: The polynomial degree in ln(A/D) of the collapse curve.
DEGREE = 3


@dataclass(frozen=True)
class CollapseSet:
    """One sweep's points in the collapse's variables.

    Attributes
    ----------
    stem, label, swept : str
        Preset stem, its label, the swept column (a key of :data:`EXPONENT_MAP`).
    x, y, error : ndarray, shape (n,)
        A/D, T_f/D and the error of T_f/D (pure numbers), sorted by A/D.
    gamma, r, swept_values : ndarray, shape (n,)
        Γ, the paper's criterion R = μ0 D/(Γ A), and the swept variable (in its column's unit).
    error_kind : str
        What the errors are and how many realizations stand behind them (:func:`point_errors`).
    """

    stem: str
    label: str
    swept: str
    x: np.ndarray
    y: np.ndarray
    error: np.ndarray
    gamma: np.ndarray
    r: np.ndarray
    swept_values: np.ndarray
    error_kind: str


@dataclass(frozen=True)
class CurveFit:
    """A polynomial in u = ln(A/D) fitted to ln(T_f/D).

    Attributes
    ----------
    coefficients : ndarray, shape (degree + 1,)
        Highest power first (:func:`numpy.polyval`'s order).
    covariance : ndarray, shape (degree + 1, degree + 1)
        Of the coefficients, from the errors alone (not scaled by χ²ν).
    chi2 : float
    dof : int
        Points minus coefficients.
    """

    coefficients: np.ndarray
    covariance: np.ndarray
    chi2: float
    dof: int

    @property
    def chi2_reduced(self) -> float:
        """χ²/dof (NaN without degrees of freedom)."""
        return self.chi2 / self.dof if self.dof > 0 else float("nan")

    def __call__(self, x) -> np.ndarray:
        """T_f/D of the curve at A/D = ``x``."""
        return np.exp(np.polyval(self.coefficients, np.log(np.asarray(x, dtype=float))))

    def chord_slope(self, lo: float, hi: float) -> tuple[float, float]:
        """Mean slope d ln(T_f/D)/d ln(A/D) of the curve over [lo, hi] (A/D), and its error.

        The error is the coefficients' covariance propagated, inflated by √χ²ν when χ²ν > 1 (as every line fit of
        lmpgran is).
        """
        u_lo, u_hi = np.log(lo), np.log(hi)
        powers = np.arange(self.coefficients.size - 1, -1, -1)
        gradient = (u_hi**powers - u_lo**powers) / (u_hi - u_lo)
        variance = float(gradient @ self.covariance @ gradient) * max(self.chi2_reduced, 1.0)
        return float(gradient @ self.coefficients), float(np.sqrt(variance))


@dataclass(frozen=True)
class LocalSlope:
    """One sweep's exponent as the local slope of the common curve over its window of A/D.

    Attributes
    ----------
    label, swept : str
    window : (float, float)
        The A/D the sweep spans.
    slope, slope_error : float
        Mean d ln(T_f/D)/d ln(A/D) of the common curve over the window, and its error.
    exponent, exponent_error : float
        The slope carried into the swept variable (:data:`EXPONENT_MAP`).
    power_law : LineFit or None
        The sweep's own power-law exponent (a straight line in log–log) with its 95 % interval.
    """

    label: str
    swept: str
    window: tuple[float, float]
    slope: float
    slope_error: float
    exponent: float
    exponent_error: float
    power_law: observables.LineFit | None


#: The error column that weights the collapse, and the within-run one its χ²ν is also given with.
ERROR_COLUMN = "T_f err [cm]"
WITHIN_COLUMN = "T_f err within [cm]"


def point_errors(table: pd.DataFrame, column: str = ERROR_COLUMN) -> tuple[np.ndarray, str]:
    """The error of each point's T_f (cm) that weights the collapse, and what it is.

    Every weighting of the collapse comes from here: by default the results table's ``T_f err [cm]`` (between
    replicas where a point has several, else within its one run); :data:`WITHIN_COLUMN` the mean within-run error.

    Returns
    -------
    (ndarray, str)
        The errors (cm), shape (n,); e.g. ``"between replicas, K = 2"``.
    """
    replicas = table["replicas"] if "replicas" in table else pd.Series([1] * len(table))
    if column not in table:  # one run per point: its error is the within-run one
        column = ERROR_COLUMN
    errors = table[column].to_numpy(dtype=float)
    if column == ERROR_COLUMN and (replicas > 1).any():
        kind = f"between replicas, K = {count_range(replicas)}"
    else:
        kind = f"within one run, mean over K = {count_range(replicas)}" if (replicas > 1).any() else "within one run"
    return errors, kind


def collapse_set(stem: str, table: pd.DataFrame, label: str, swept: str, column: str = ERROR_COLUMN) -> CollapseSet:
    """A sweep's per-point table (lengths in cm) in the collapse's variables; points without a T_f left out.

    ``column``: the error column :func:`point_errors` weights by.
    """
    t = table.dropna(subset=["T_f [cm]"]).sort_values("A/D")
    errors, kind = point_errors(t, column)
    d = t["D [cm]"].to_numpy(dtype=float)
    return CollapseSet(stem, label, swept, t["A/D"].to_numpy(dtype=float), t["T_f [cm]"].to_numpy(dtype=float) / d,
                       errors / d, t["Gamma"].to_numpy(dtype=float), t["R"].to_numpy(dtype=float),
                       t[swept].to_numpy(dtype=float), kind)


def collapse_sets(tables: Mapping[str, pd.DataFrame], column: str = ERROR_COLUMN) -> dict[str, CollapseSet]:
    """The sweeps of :data:`COLLAPSE_SETS` found in ``tables`` ({stem: per-point table}), by stem."""
    return {stem: collapse_set(stem, tables[stem], label, swept, column)
            for stem, (swept, label) in COLLAPSE_SETS.items() if stem in tables and not tables[stem].empty}


def _stacked(sets: Sequence[CollapseSet]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    x, y, e = (np.concatenate([getattr(s, name) for s in sets]) for name in ("x", "y", "error"))
    keep = (x > 0) & (y > 0) & np.isfinite(e) & (e > 0)
    return np.log(x[keep]), np.log(y[keep]), e[keep] / y[keep]


def fit_curve(sets: Sequence[CollapseSet], degree: int = DEGREE) -> CurveFit:
    """One polynomial of ``degree`` in ln(A/D) through ln(T_f/D) of all points of ``sets``, weighted by 1/σ(ln y).

    Raises
    ------
    ValueError
        With fewer usable points than coefficients.
    """
    u, v, sigma = _stacked(sets)
    if u.size < degree + 1:
        raise ValueError(f"{u.size} usable points: a curve of degree {degree} needs at least {degree + 1}")
    coefficients, covariance = np.polyfit(u, v, degree, w=1.0 / sigma, cov="unscaled")
    chi2 = float(np.sum(((v - np.polyval(coefficients, u)) / sigma) ** 2))
    return CurveFit(coefficients, covariance, chi2, int(u.size - degree - 1))


def own_curves(sets: Sequence[CollapseSet], degree: int = DEGREE) -> tuple[float, int]:
    """χ² and degrees of freedom summed over each sweep fitted with its own curve of ``degree`` (the baseline).

    A sweep with too few points for the degree is fitted with the highest degree it allows (at least a line).
    """
    chi2, dof = 0.0, 0
    for s in sets:
        n = _stacked([s])[0].size
        if n < 3:
            continue
        fit = fit_curve([s], min(degree, n - 2))
        chi2, dof = chi2 + fit.chi2, dof + fit.dof
    return chi2, dof


def local_slopes(sets: Sequence[CollapseSet], fit: CurveFit) -> list[LocalSlope]:
    """Each sweep's mean slope of the common curve over the A/D it spans.

    With it, the exponent that slope makes in the sweep's own variable.
    """
    out = []
    for s in sets:
        lo, hi = float(s.x.min()), float(s.x.max())
        slope, error = fit.chord_slope(lo, hi)
        a, b = EXPONENT_MAP[s.swept]
        try:
            scale = _diameter_factor(s)
            power_law = observables.power_law_fit(s.swept_values, s.y * scale, s.error * scale)
        except ValueError:
            power_law = None
        out.append(LocalSlope(s.label, s.swept, (lo, hi), slope, error, a * slope + b, abs(a) * error, power_law))
    return out


def _diameter_factor(s: CollapseSet) -> np.ndarray:
    """D of each point (cm) where D is swept, else 1: T_f = (T_f/D)·D, so the power law is of T_f itself."""
    return s.swept_values if s.swept == "D [cm]" else np.ones_like(s.y)


@dataclass(frozen=True)
class GroupFit:
    """The collapse of one group of sweeps: the common curve, the baseline of separate curves, the local slopes."""

    name: str
    stems: tuple[str, ...]
    points: int
    fit: CurveFit
    own_chi2: float
    own_dof: int
    slopes: list[LocalSlope]

    @property
    def own_chi2_reduced(self) -> float:
        """χ²ν of the sweeps each with its own curve."""
        return self.own_chi2 / self.own_dof if self.own_dof > 0 else float("nan")


def fit_groups(sets: Mapping[str, CollapseSet], groups: Mapping[str, Sequence[str]] = COLLAPSE_GROUPS,
               degree: int = DEGREE) -> list[GroupFit]:
    """The collapse of each group of :data:`COLLAPSE_GROUPS` whose sweeps are all present (and fit)."""
    out = []
    for name, stems in groups.items():
        if not all(stem in sets for stem in stems):
            continue
        members = [sets[stem] for stem in stems]
        try:
            fit = fit_curve(members, degree)
        except ValueError:
            continue
        own_chi2, own_dof = own_curves(members, degree)
        out.append(GroupFit(name, tuple(stems), _stacked(members)[0].size, fit, own_chi2, own_dof,
                            local_slopes(members, fit)))
    return out


def collapse_context(tables: Mapping[str, pd.DataFrame], degree: int = DEGREE) -> dict:
    """The report's collapse values.

    ``collapse_rows`` (per group: points, dof, χ²ν of one curve and of each sweep its own, then both with the within-run
    errors), ``slope_rows`` (per sweep, from the first group), what the errors are (``collapse_errors``,
    ``collapse_within``) and ``collapse_degree``; empty rows without the sweeps.
    """
    sets = collapse_sets(tables)
    groups = fit_groups(sets, degree=degree)
    within = {g.name: g for g in fit_groups(collapse_sets(tables, WITHIN_COLUMN), degree=degree)}
    rows = [[g.name, str(g.points), str(g.fit.dof), f"{g.fit.chi2_reduced:.3g}", f"{g.own_chi2_reduced:.3g}",
             str(g.own_dof), *((f"{w.fit.chi2_reduced:.3g}", f"{w.own_chi2_reduced:.3g}") if (w := within.get(g.name))
                              else ("–", "–"))] for g in groups]
    slopes = []
    if groups:
        for s in groups[0].slopes:
            own = ("–" if s.power_law is None
                   else f"{s.power_law.slope:.3g} [{s.power_law.low:.3g}, {s.power_law.high:.3g}]")
            slopes.append([s.label, f"{s.window[0]:.3g} – {s.window[1]:.3g}", f"{s.slope:.3g} ± {s.slope_error:.2g}",
                           f"{s.exponent:+.3g} ± {s.exponent_error:.2g}", own])
    kinds = sorted({s.error_kind for s in sets.values()})
    within_kinds = sorted({s.error_kind for s in collapse_sets(tables, WITHIN_COLUMN).values()})
    return {"collapse_rows": rows, "slope_rows": slopes, "collapse_group": groups[0].name if groups else None,
            "collapse_errors": "; ".join(kinds) if kinds else "–",
            "collapse_within": "; ".join(within_kinds) if within_kinds else "–", "collapse_degree": degree}


def read_report_tables(report_dir: str | Path, suffix: str = "") -> dict[str, pd.DataFrame]:
    """The per-point tables a report wrote (``<stem><suffix>.csv``) for the sweeps of :data:`COLLAPSE_SETS`."""
    report_dir = Path(report_dir)
    return {stem: pd.read_csv(path) for stem in COLLAPSE_SETS
            if (path := report_dir / f"{stem}{suffix}.csv").is_file()}


def collapse_figure_of(tables: Mapping[str, pd.DataFrame], degree: int = DEGREE) -> Figure | None:
    """The collapse figure (T_f/D against A/D, Γ and R, with the first group's curve), or None.

    None when ``tables`` holds no sweep of :data:`COLLAPSE_SETS`.
    """
    from lmpgran.plot.collapse import collapse_figure

    sets = collapse_sets(tables)
    if not sets:
        return None
    groups = fit_groups(sets, degree=degree)
    curve, label = None, ""
    if groups:
        g = groups[0]
        curve = g.fit
        label = (f"one curve through {g.name} (degree {degree} in ln A/D): "
                 f"χ²ν = {g.fit.chi2_reduced:.3g}, {g.fit.dof} dof")
    kinds = "; ".join(sorted({s.error_kind for s in sets.values()}))
    return collapse_figure(list(sets.values()), curve, label,
                           title=f"The collapse: T_f/D against A/D; error bars {kinds}")
