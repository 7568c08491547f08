"""The paper's tables and fits: per-point tables of its sweeps and the slopes and exponents the report quotes.

:func:`paper_tables` reads every sweep of :mod:`lmpgran.paper.study` found under a results
root into a per-point table (replicas aggregated) with the paper's own columns added to the
generic results (:data:`PAPER_COLUMNS`: the Fermi fit with μ held at μ0·D, as the paper fits).
The fits below take those tables: ``{stem: (table, analyses)}``.  Every fit across a sweep's points is
weighted by the sweep's pooled errors (:mod:`lmpgran.analysis.pooled`: within-run errors times one
between-replica factor per sweep and observable), never by each point's own between-replica error,
which with two replicas has one degree of freedom.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from lmpgran.analysis import fits, observables, pooled
from lmpgran.io.runfolder import SweepFolder
from lmpgran.model import theory
from lmpgran.paper.study import (
    BEYOND_3D,
    BEYOND_DAMPING,
    BEYOND_STIFFNESS,
    FIG1,
    GAMMA_SETS,
    SCALING_SETS,
    STIFFNESS_SETS,
)
from lmpgran.report.runs import RunAnalysis, analyse_runs, per_point, results_table

#: Per-run columns of the paper's tables beyond the generic results: the Fermi fit with μ = μ0·D
#: (two parameters, like Boltzmann's), its T_f (cm) and reduced χ².
PAPER_COLUMNS = ("T_f Fermi mu0 [cm]", "chi2r Fermi mu0")
#: Where they go in a row: after the last of these columns present (the fits' groups).
_AFTER = ("chi2r Boltzmann", "chi2r Fermi")

#: The paper's tables: preset stem → (per-point table, the first run analysis of each point).
Tables = dict[str, tuple[pd.DataFrame, list[RunAnalysis]]]


def fermi_at_mu0(analysis: RunAnalysis) -> fits.FitResult | None:
    """The Fermi fit of a run's profile with μ held at μ0·D (None when the free fit or this one fails)."""
    if analysis.fermi is None:
        return None
    sp = analysis.statepoint
    try:
        return fits.fit_fermi(analysis.profile, mu=sp.mu0 * sp.diameter)
    except fits.FitError:
        return None


def paper_row(analysis: RunAnalysis) -> dict:
    """A run's results-table row with :data:`PAPER_COLUMNS` (when the μ0 fit worked) after its fits' columns."""
    row = analysis.summary.row()
    fit = fermi_at_mu0(analysis)
    if fit is None:
        return row
    anchor = next(c for c in _AFTER if c in row)
    out = {}
    for column, value in row.items():
        out[column] = value
        if column == anchor:
            out.update(zip(PAPER_COLUMNS, (fit.params["T_f"], fit.chi2_reduced)))
    return out


def sweep_table(run_dirs) -> tuple[pd.DataFrame, list[RunAnalysis]]:
    """One paper sweep's finished runs as (per-point table with :data:`PAPER_COLUMNS`, first analysis per point)."""
    analyses = analyse_runs(run_dirs)
    table = results_table([paper_row(a) for a in analyses])
    for column in PAPER_COLUMNS:
        if column not in table:
            table[column] = np.nan
    return per_point(table, analyses)


def paper_tables(root: str | Path, suffix: str = "") -> Tables:
    """Results tables of the paper's sweeps found under ``root`` (``suffix`` "_quick" for the quick ones).

    Returns
    -------
    dict of str to (pandas.DataFrame, list of RunAnalysis)
        Keyed by preset stem; sweeps with no finished run are absent.
    """
    out = {}
    for stem in [FIG1, *GAMMA_SETS, *SCALING_SETS, *STIFFNESS_SETS, BEYOND_DAMPING, BEYOND_3D]:
        runs = SweepFolder(Path(root) / f"{stem}{suffix}").finished_runs()
        if runs:
            out[stem] = sweep_table(runs)
    return out


def jump_h0(jump_table: pd.DataFrame | None, waveform: str, gammas,
            column: str = "h0 max above mean [cm]") -> np.ndarray:
    """Measured single-ball apex h̄0 (cm) at ``gammas``, interpolated in Γ; NaN without a table (or the column).

    ``column``: the run's largest apex (the paper's h̄0, the default) or ``h0 mean cycle apex above mean [cm]``.
    """
    if jump_table is None:
        return np.full(len(gammas), np.nan)
    t = jump_table[jump_table["waveform"] == waveform].sort_values("Gamma")
    if t.empty or column not in t:
        return np.full(len(gammas), np.nan)
    return np.interp(gammas, t["Gamma"], t[column], left=np.nan, right=np.nan)


def weighted(table: pd.DataFrame, error_column: str) -> dict:
    """``y_error`` and ``error_dof`` of a fit of ``table``'s observable: its pooled errors (keyword arguments)."""
    errors, dispersion = pooled.pooled_errors(table, error_column)
    return {"y_error": errors, "error_dof": dispersion.dof}


def scaling_fits(tables: Tables) -> dict:
    """Exponents of T_f against f, g and D with 95 % intervals: {stem: (LineFit, table)}."""
    out = {}
    for stem, (column, _paper, _theory, _label) in SCALING_SETS.items():
        if stem in tables:
            t = tables[stem][0].dropna(subset=["T_f [cm]"])
            try:
                out[stem] = (observables.power_law_fit(t[column], t["T_f [cm]"], **weighted(t, "T_f err [cm]")), t)
            except ValueError:
                continue
    return out


def com_fits(tables: Tables) -> dict:
    """Per Γ set: slope C of Δz against T_f² and of ⟨(Δz)²⟩ against T_f³, and the log–log exponents.

    Returns
    -------
    dict of str to dict
        Per stem: ``table``, ``statepoint``, the LineFits (or None) ``C``, ``C free z0``, ``K``,
        ``dz exponent``, ``dz2 exponent``, and :func:`mu_sensitivity`'s entries.
    """
    out = {}
    for stem in GAMMA_SETS:
        if stem not in tables or not {"T_f [cm]", "dz [cm]", "dz2 [cm2]"} <= set(tables[stem][0]):
            continue  # no run of the set has observables (too few blocks, or the fits failed)
        t = tables[stem][0].dropna(subset=["T_f [cm]", "dz [cm]", "dz2 [cm2]"])
        row = {"table": t, "statepoint": tables[stem][1][0].statepoint}
        dz, dz2 = weighted(t, "dz err [cm]"), weighted(t, "dz2 err [cm2]")
        for key, fn, args, kwargs in (
            ("C", observables.slope_through_origin, (t["T_f [cm]"] ** 2, t["dz [cm]"]), dz),
            ("C free z0", observables.line_fit, (t["T_f [cm]"] ** 2, t["dz [cm]"]), dz),
            ("K", observables.slope_through_origin, (t["T_f [cm]"] ** 3, t["dz2 [cm2]"]), dz2),
            ("dz exponent", observables.power_law_fit, (t["T_f [cm]"], t["dz [cm]"]), dz),
            ("dz2 exponent", observables.power_law_fit, (t["T_f [cm]"], t["dz2 [cm2]"]), dz2),
        ):
            try:
                row[key] = fn(*args, **kwargs)
            except ValueError:
                row[key] = None
        row.update(mu_sensitivity(t))
        out[stem] = row
    return out


def mu_sensitivity(t: pd.DataFrame) -> dict:
    """The paper's check of C (section III.3): Δz of the fitted Fermi profiles themselves.

    Centre of mass of ρ(z) = ρ_c/(1 + e^{(z−μ)/T_f}) for each run's T_f, minus that of the step
    at the sweep's mean μ, against T_f²: with the mean μ for every run (``C const mu``, which is
    eq. 2a's π²/(6μ)) and with each run's fitted μ (``C fitted mu``).  The difference is how much
    of the measured C a few per cent of drift in μ explains.  ``mu range [cm]``: the fitted μ's.
    """
    t = t.dropna(subset=["T_f [cm]", "mu [cm]"])
    if len(t) < 2:
        return {"C const mu": None, "C fitted mu": None, "mu range [cm]": (np.nan, np.nan)}
    mu_bar = float(t["mu [cm]"].mean())
    tf2 = t["T_f [cm]"] ** 2
    const = [theory.fermi_centre_of_mass(mu_bar, tf) - 0.5 * mu_bar for tf in t["T_f [cm]"]]
    fitted = [theory.fermi_centre_of_mass(mu, tf) - 0.5 * mu_bar for mu, tf in zip(t["mu [cm]"], t["T_f [cm]"])]
    return {"C const mu": observables.slope_through_origin(tf2, const),
            "C fitted mu": observables.slope_through_origin(tf2, fitted),
            "mu range [cm]": (float(t["mu [cm]"].min()), float(t["mu [cm]"].max()))}


def stiffness_fits(tables: Tables, stem: str = BEYOND_STIFFNESS) -> dict:
    """Per mass: a stiffness sweep's rows (with ``C run [1/cm]`` = Δz/T_f²) and the exponent of T_f in K.

    Returns
    -------
    dict of float to (pandas.DataFrame, LineFit or None)
        Keyed by the mass (g); rows sorted by K. Empty when the sweep or its observables are missing.
    """
    if stem not in tables or not {"T_f [cm]", "dz [cm]"} <= set(tables[stem][0]):
        return {}
    t = tables[stem][0].copy()
    t["C run [1/cm]"] = t["dz [cm]"] / t["T_f [cm]"] ** 2
    errors, dispersion = pooled.pooled_errors(t, "T_f err [cm]")  # one factor for the whole sweep
    t["T_f err pooled [cm]"] = errors
    out = {}
    for mass, rows in t.groupby("m [g]"):
        rows = rows.sort_values("K [dyn/cm1.5]")
        try:
            fit = observables.power_law_fit(rows["K [dyn/cm1.5]"], rows["T_f [cm]"], rows["T_f err pooled [cm]"],
                                            error_dof=dispersion.dof)
        except ValueError:
            fit = None
        out[float(mass)] = (rows, fit)
    return out
