"""Beyond the paper: the Fermi temperature against the kinetic temperature, and the velocity distributions.

In 2D and 3D: the tables and fits of the report's section on them.

The sweeps are :data:`lmpgran.paper.study.KINETIC_SETS` (the paper's N = 100 sine Γ sweep and the 3D sweep
``beyond_3d_n400_w4``): per point T_f (Fermi fit), the bulk kinetic temperatures T_kin x and T_kin z
(⟨δv²⟩/g over the fluidized layers, :mod:`lmpgran.analysis.kinetic`) and their ratios.  The factor
k = T_f / T_kin of a sweep is the weighted mean of its points' ratios; whether it depends on Γ is the slope of the
ratio against Γ (with its 95 % interval); whether it depends on the dimension is the difference of the two
sweeps' factors in units of its error.  Ratio errors combine the two errors as if independent; the factor and its
slope are weighted by the sweep's pooled errors (:mod:`lmpgran.analysis.pooled`), the per-point table shows each
point's own.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from lmpgran.analysis import observables, pooled
from lmpgran.paper.study import BEYOND_3D, KINETIC_SETS
from lmpgran.paper.tables import Tables
from lmpgran.report.runs import RunAnalysis, velocity_distributions

#: The components the factor is measured for: lateral x, vertical z.
COMPONENTS = ("x", "z")
#: The Γ whose velocity distributions the report shows band by band (the nearest point of each sweep).
DISTRIBUTION_GAMMA = 2.5


@dataclass(frozen=True)
class Factor:
    """k = T_f / T_kin of one sweep and component.

    Attributes
    ----------
    mean, error : float
        Mean of the points' ratios weighted by pooled errors, and its error
        (:func:`lmpgran.analysis.observables.weighted_mean`).
    chi2_reduced : float
        Of the ratios about their mean (≫ 1: not one factor).
    slope : lmpgran.analysis.observables.LineFit or None
        The ratio against Γ (its 95 % interval excludes 0: the factor depends on Γ).
    n : int
        Points used.
    """

    mean: float
    error: float
    chi2_reduced: float
    slope: observables.LineFit | None
    n: int


def ratios(table: pd.DataFrame, component: str, weights: str = "table") -> tuple[np.ndarray, np.ndarray]:
    """T_f / T_kin of each point and its error (NaN where a point has no T_kin).

    ``weights``: ``"table"`` combines the table's errors (between replicas, or within the run with one);
    ``"pooled"`` the sweep's pooled errors of T_f and T_kin (:mod:`lmpgran.analysis.pooled`).
    """
    t_f = table["T_f [cm]"].to_numpy(float)
    name = f"T_kin {component} [cm]"
    if name not in table:
        return np.full(len(table), np.nan), np.full(len(table), np.nan)
    t_k = table[name].to_numpy(float)
    if weights == "pooled":
        e_f, e_k = (pooled.pooled_errors(table, c)[0] for c in ("T_f err [cm]", f"T_kin {component} err [cm]"))
    else:
        e_f, e_k = table["T_f err [cm]"].to_numpy(float), table[f"T_kin {component} err [cm]"].to_numpy(float)
    r = t_f / t_k
    return r, np.abs(r) * np.sqrt((e_f / t_f) ** 2 + (e_k / t_k) ** 2)


def _ratio_dof(table: pd.DataFrame, component: str) -> int:
    """Degrees of freedom of the pooled ratio errors' scale: the fewer of T_f's and T_kin's."""
    return min(pooled.sweep_dispersion(table, c).dof for c in ("T_f err [cm]", f"T_kin {component} err [cm]"))


def factor(table: pd.DataFrame, component: str) -> Factor | None:
    """The factor k of one sweep's table, weighted by pooled errors.

    None with fewer than two points that have both temperatures.
    """
    r, e = ratios(table, component, weights="pooled")
    ok = np.isfinite(r) & np.isfinite(e) & (e > 0)
    if np.count_nonzero(ok) < 2:
        return None
    dof = _ratio_dof(table, component)
    mean = observables.weighted_mean(r[ok], e[ok], error_dof=dof)
    try:
        slope = observables.line_fit(table["Gamma"].to_numpy(float)[ok], r[ok], e[ok], error_dof=dof)
    except ValueError:
        slope = None
    return Factor(mean.mean, mean.error, mean.chi2_reduced, slope, mean.n)


def _pm(value, error, digits=3):
    if not np.isfinite(value):
        return "–"
    return f"{value:.{digits}g} ± {error:.2g}" if np.isfinite(error) else f"{value:.{digits}g}"


def ratio_rows(tables: Tables) -> list:
    """Per point of each kinetic sweep: Γ, T_f, T_kin x, T_kin z, both ratios and the anisotropy (formatted)."""
    rows = []
    for stem, label in KINETIC_SETS.items():
        if stem not in tables or "T_kin x [cm]" not in tables[stem][0]:
            continue
        t = tables[stem][0]
        rx, ex = ratios(t, "x")
        rz, ez = ratios(t, "z")
        for k, (_, r) in enumerate(t.iterrows()):
            rows.append([label, f"{r['Gamma']:g}", _pm(r["T_f [cm]"], r["T_f err [cm]"]),
                         _pm(r["T_kin x [cm]"], r["T_kin x err [cm]"]), _pm(r["T_kin z [cm]"], r["T_kin z err [cm]"]),
                         _pm(rx[k], ex[k]), _pm(rz[k], ez[k]), _pm(r["T_kin z/x"], r["T_kin z/x err"])])
    return rows


def factor_rows(tables: Tables) -> tuple[list, list]:
    """(per sweep and component: k, χ²ν, slope against Γ; per component: the 3D factor against the 2D one)."""
    found, rows = {}, []
    for stem, label in KINETIC_SETS.items():
        if stem not in tables:
            continue
        for component in COMPONENTS:
            f = factor(tables[stem][0], component)
            if f is None:
                continue
            found[(stem, component)] = f
            slope = "–" if f.slope is None else f"{f.slope.slope:.3g} [{f.slope.low:.3g}, {f.slope.high:.3g}]"
            depends = "–" if f.slope is None else ("yes" if f.slope.low > 0 or f.slope.high < 0 else "no")
            rows.append([label, f"T_f / T_kin {component}", _pm(f.mean, f.error), f"{f.chi2_reduced:.3g}", slope,
                         depends, str(f.n)])
    stems = list(KINETIC_SETS)
    dimension = []
    for component in COMPONENTS:
        a, b = found.get((stems[0], component)), found.get((stems[1], component))
        if a is not None and b is not None:
            diff, err = b.mean - a.mean, math.hypot(a.error, b.error)
            dimension.append([f"T_f / T_kin {component}", _pm(a.mean, a.error), _pm(b.mean, b.error),
                              f"{b.mean / a.mean:.3g}", f"{diff / err:+.2g}"])
    return rows, dimension


def fermi_boltzmann_rows(tables: Tables, stem: str = BEYOND_3D) -> list:
    """The 3D sweep per point: T_f, eq. 1a (take-off), μ/(μ0 D), ρ_c, χ²ν of Fermi and Boltzmann, the better fit."""
    if stem not in tables:
        return []
    rows = []
    for _, r in tables[stem][0].iterrows():
        chi_f, chi_b = r.get("chi2r Fermi", np.nan), r.get("chi2r Boltzmann", np.nan)
        better = "–" if not (np.isfinite(chi_f) and np.isfinite(chi_b)) else "Fermi" if chi_f <= chi_b else "Boltzmann"
        rows.append([f"{r['Gamma']:g}", _pm(r["T_f [cm]"], r["T_f err [cm]"]), f"{r['T_f eq1a takeoff [cm]']:.3g}",
                     f"{r['T_f eq1a plate-mean [cm]']:.3g}", f"{r['mu/(mu0 D)']:.3f}", f"{r['rho_c']:.3f}",
                     f"{chi_f:.3g}", f"{chi_b:.3g}", better])
    return rows


def nearest(analyses: Sequence[RunAnalysis], gamma: float = DISTRIBUTION_GAMMA) -> RunAnalysis | None:
    """The analysis of the point whose Γ is nearest ``gamma`` (None for none)."""
    return min(analyses, key=lambda a: abs(a.statepoint.gamma - gamma)) if analyses else None


def distribution_rows(tables: Tables) -> list:
    """Per kinetic sweep, at the Γ nearest :data:`DISTRIBUTION_GAMMA`, the shape of its velocity distributions.

    Each band and component's kurtosis, tail weight and tail exponent (formatted).
    """
    rows = []
    for stem, label in KINETIC_SETS.items():
        if stem not in tables:
            continue
        analysis = nearest(tables[stem][1])
        if analysis is None:
            continue
        for d in velocity_distributions(analysis):
            rows.append([label, f"{analysis.statepoint.gamma:g}", d.band.name, d.component, f"{d.velocities:.3g}",
                         _pm(d.kurtosis, d.kurtosis_error), _pm(d.tail_ratio, d.tail_ratio_error),
                         _pm(d.tail_exponent, d.tail_exponent_error),
                         f"{d.variance_histogram / d.sigma**2:.4f}"])
    return rows


def kinetic_context(tables: Tables) -> dict:
    """The values of the report's kinetic section (empty rows where its sweeps are missing)."""
    factors, dimension = factor_rows(tables)
    return {"kinetic_rows": ratio_rows(tables), "factor_rows": factors, "dimension_rows": dimension,
            "fermi3d_rows": fermi_boltzmann_rows(tables), "distribution_rows": distribution_rows(tables),
            "distribution_gamma": DISTRIBUTION_GAMMA}
