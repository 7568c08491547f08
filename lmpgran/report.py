"""Tables (pandas → CSV) and figures (matplotlib → PNG); the only plotting module.

:func:`summarize` turns finished run folders into one row each: the run's parameters,
its Fermi and Boltzmann fits and the eq. 1a prediction, with units in the column
names.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from lmpgran import fits, profiles, theory

#: Columns printed by :func:`format_table` (all are in the CSV).
TABLE_COLUMNS = [
    "Gamma",
    "A/D",
    "R",
    "T_f [cm]",
    "T_f err [cm]",
    "mu [cm]",
    "mu err [cm]",
    "mu/(mu0 D)",
    "rho_c",
    "R2 Fermi",
    "chi2r Fermi",
    "chi2r Boltzmann",
    "T_f eq1a takeoff [cm]",
    "T_f eq1a plate-mean [cm]",
]


@dataclass(frozen=True)
class RunAnalysis:
    """One run folder analysed: its profile and fits.

    Attributes
    ----------
    run_dir : Path
    statepoint : lmpgran.params.StatePoint
    profile : lmpgran.profiles.Profile
    fermi, boltzmann : lmpgran.fits.FitResult or None
        None when the fit failed (``fit_error`` says why).
    fit_error : str
    """

    run_dir: Path
    statepoint: object
    profile: profiles.Profile
    fermi: fits.FitResult | None
    boltzmann: fits.FitResult | None
    fit_error: str = ""


def analyse_run(run_dir, reference="mean"):
    """Profile and fits of one finished run folder."""
    run_dir = Path(run_dir)
    sp = profiles.load_statepoint(run_dir)
    prof = profiles.load_run(run_dir, reference)
    fermi = boltz = None
    error = ""
    try:
        fermi = fits.fit_fermi(prof)
        boltz = fits.fit_boltzmann(prof)
    except fits.FitError as err:
        error = str(err)
    return RunAnalysis(run_dir, sp, prof, fermi, boltz, error)


def table_row(analysis: RunAnalysis):
    """One results-table row (dict) for an analysed run."""
    sp = analysis.statepoint
    row = {
        "Gamma": sp.gamma,
        "waveform": sp.waveform,
        "N": sp.n_particles,
        "Omega": sp.columns,
        "f [Hz]": sp.frequency,
        "g [cm/s2]": sp.gravity,
        "D [cm]": sp.diameter,
        "A [cm]": sp.amplitude,
        "A/D": sp.amplitude / sp.diameter,
        "R": theory.fermi_criterion(sp.mu0, sp.diameter, sp.gamma, sp.amplitude),
        "mu0 D [cm]": sp.mu0 * sp.diameter,
        "cycles": sp.cycles,
        "blocks": analysis.profile.n_blocks,
        "reference": analysis.profile.reference,
        "T_f eq1a takeoff [cm]": float(theory.fermi_temperature_eq1a(sp.gamma, sp.diameter, sp.frequency, sp.gravity, "takeoff")),
        "T_f eq1a plate-mean [cm]": float(
            theory.fermi_temperature_eq1a(sp.gamma, sp.diameter, sp.frequency, sp.gravity, "plate_mean")
        ),
        "run_id": sp.run_id,
        "fit_error": analysis.fit_error,
    }
    f, b = analysis.fermi, analysis.boltzmann
    if f is not None:
        row.update(
            {
                "T_f [cm]": f.params["T_f"],
                "T_f err [cm]": f.errors["T_f"],
                "mu [cm]": f.params["mu"],
                "mu err [cm]": f.errors["mu"],
                "mu/(mu0 D)": f.params["mu"] / (sp.mu0 * sp.diameter),
                "rho_c": f.params["rho_c"],
                "rho_c err": f.errors["rho_c"],
                "R2 Fermi": f.r_squared,
                "chi2r Fermi": f.chi2_reduced,
            }
        )
    if b is not None:
        row.update({"T_f Boltzmann [cm]": b.params["T_f"], "R2 Boltzmann": b.r_squared, "chi2r Boltzmann": b.chi2_reduced})
    return row


def summarize(run_dirs, reference="mean"):
    """Analyse run folders and return (table, analyses), the table sorted by waveform and Γ.

    Returns
    -------
    table : pandas.DataFrame
        One row per run (see :func:`table_row`).
    analyses : list of RunAnalysis
        In the table's order.
    """
    analyses = [analyse_run(d, reference) for d in run_dirs]
    analyses.sort(key=lambda a: (a.statepoint.waveform, a.statepoint.n_particles, a.statepoint.columns, a.statepoint.gamma))
    table = pd.DataFrame([table_row(a) for a in analyses])
    for col in TABLE_COLUMNS:
        if col not in table:
            table[col] = np.nan
    return table, analyses


def format_table(table: pd.DataFrame):
    """The headline columns as text for a terminal."""
    return table[TABLE_COLUMNS].to_string(index=False, float_format=lambda v: f"{v:.4g}")


def write_fit_json(analysis: RunAnalysis, path):
    """Write a run's fits as JSON."""
    payload = {
        "run_id": analysis.statepoint.run_id,
        "reference": analysis.profile.reference,
        "fermi": analysis.fermi.to_dict() if analysis.fermi else None,
        "boltzmann": analysis.boltzmann.to_dict() if analysis.boltzmann else None,
        "fit_error": analysis.fit_error,
    }
    Path(path).write_text(json.dumps(payload, indent=2) + "\n")


def plot_profiles(analyses, path, title=None):
    """PNG: occupancy against z/D for each run with its Fermi fit, and T_f against Γ.

    Parameters
    ----------
    analyses : list of RunAnalysis
    path : str or Path
        Output PNG.
    title : str or None
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, ax_t) = plt.subplots(1, 2, figsize=(12, 5), gridspec_kw={"width_ratios": [3, 2]})
    colours = plt.cm.viridis(np.linspace(0.0, 0.9, max(len(analyses), 1)))
    for colour, a in zip(colours, analyses):
        p, sp = a.profile, a.statepoint
        shown = p.occupancy > 0
        ax.errorbar(p.z[shown] / p.diameter, p.occupancy[shown], yerr=p.error[shown], fmt="o", ms=3, color=colour,
                    label=f"Γ = {sp.gamma:g}")
        if a.fermi is not None:
            zz = np.linspace(a.fermi.z_range[0], a.fermi.z_range[1] + 2 * p.diameter, 300)
            ax.plot(zz / p.diameter, a.fermi.predict(zz), "-", color=colour, lw=1)
    ax.set_xlabel("height above the floor's mean, z/D")
    ax.set_ylabel("occupancy ρ(z) (particles per layer / Ω)")
    ax.set_title("density profiles; lines: Fermi fits")
    ax.legend(fontsize=8)

    gam = np.array([a.statepoint.gamma for a in analyses])
    tf = np.array([a.fermi.params["T_f"] if a.fermi else np.nan for a in analyses])
    tf_err = np.array([a.fermi.errors["T_f"] if a.fermi else np.nan for a in analyses])
    d = analyses[0].statepoint.diameter if analyses else 1.0
    ax_t.errorbar(gam, tf / d, yerr=tf_err / d, fmt="o", color="k", label="measured (Fermi fit)")
    if analyses:
        sp0 = analyses[0].statepoint
        gg = np.linspace(max(1.0, gam.min() * 0.9), gam.max() * 1.05, 200)
        for ref, style in (("takeoff", "--"), ("plate_mean", ":")):
            pred = theory.fermi_temperature_eq1a(gg, sp0.diameter, sp0.frequency, sp0.gravity, ref)
            ax_t.plot(gg, pred / d, style, label=f"eq. 1a, H0 above {ref.replace('_', ' ')}")
    ax_t.set_xlabel("Γ = Aω²/g")
    ax_t.set_ylabel("T_f / D")
    ax_t.set_title("Fermi temperature")
    ax_t.legend(fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
