"""Run tables: finished run folders → profiles, fits and one :class:`RunSummary` each → tables.

:func:`analyse_run` reads one run folder; :func:`summarize` makes the per-run table (a
DataFrame only here, where tables are written or printed), :func:`summarize_ensemble` the
per-point one (replicas aggregated by :func:`lmpgran.analysis.ensemble.aggregate`);
:func:`format_table` and :func:`error_legend` print them.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from lmpgran.analysis import confinement, ensemble, fits, kinetic, observables, pooled, profiles, stationarity
from lmpgran.analysis.ensemble import count_range
from lmpgran.analysis.kinetic import BulkTemperature, KineticProfile
from lmpgran.io.runfolder import RunFolder, write_atomic
from lmpgran.model.params import StatePoint
from lmpgran.report.summary import (
    BoltzmannSummary,
    CentreOfMassSummary,
    ComFramesSummary,
    FermiSummary,
    KineticSummary,
    RunSummary,
    StationaritySummary,
    convergence_of,
    eq1a_takeoff_and_plate_mean,
)

logger = logging.getLogger(__name__)

#: Columns printed by :func:`format_table` (all are in the CSV; :func:`summarize` adds any missing as NaN).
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
#: Columns :func:`format_table` adds when some run has them (the kinetic temperature).
KINETIC_COLUMNS = ["T_kin x [cm]", "T_kin z [cm]", "T_kin z/x"]
#: Columns :func:`format_table` adds when some run has them set: the fits' flags and the drift test's.
FLAG_COLUMNS = ["Fermi flags", "Boltzmann flags", "drifting"]
#: Columns :func:`format_table` adds when some point has more than one replica.
ENSEMBLE_COLUMNS = ["replicas", "T_f err within [cm]", "T_f err ratio"]


@dataclass(frozen=True)
class RunAnalysis:
    """One run folder analysed: its profile, fits and summary.

    Attributes
    ----------
    run_dir : Path
    statepoint : StatePoint
    profile : lmpgran.analysis.profiles.Profile
    fermi, boltzmann : lmpgran.analysis.fits.FitResult or None
        None when the fit failed (``fit_error`` says why).
    fit_error : str
    observables : lmpgran.analysis.observables.RunObservables or None
        Centre of mass, Δz, ⟨(Δz)²⟩ with their within-run errors (None when the fits failed).
    ceiling : lmpgran.analysis.confinement.CeilingCheck or None
        Whether the box's ceiling shapes the profile.
    kinetic : lmpgran.analysis.kinetic.KineticProfile or None
        Mean velocity and kinetic temperature per layer (None for runs that recorded no velocities).
    bulk : lmpgran.analysis.kinetic.BulkTemperature or None
        The kinetic temperature of the fluidized layers.
    summary : RunSummary
        The results-table row of the run, typed.
    stationarity : lmpgran.analysis.stationarity.Stationarity or None
        The drift test of its blocks (None when not tested).
    """

    run_dir: Path
    statepoint: StatePoint
    profile: profiles.Profile
    fermi: fits.FitResult | None
    boltzmann: fits.FitResult | None
    fit_error: str
    observables: observables.RunObservables | None
    ceiling: confinement.CeilingCheck | None
    kinetic: KineticProfile | None
    bulk: BulkTemperature | None
    summary: RunSummary
    stationarity: stationarity.Stationarity | None = None


def fit_both(prof: profiles.Profile, label: str = "") -> tuple[fits.FitResult | None, fits.FitResult | None, str]:
    """(Fermi fit, Boltzmann fit, error text) of a profile; a fit that fails is None and the text says why.

    A fit with parameters the profile does not determine (its ``flags``) is logged: one warning line per
    flag, prefixed by ``label`` (the run id or the files).
    """
    fermi = None
    try:
        fermi = fits.fit_fermi(prof)
        boltzmann = fits.fit_boltzmann(prof)
    except fits.FitError as err:
        return fermi, None, str(err)
    for line in (*fermi.warnings, *boltzmann.warnings):
        logger.warning("%s%s", f"{label}: " if label else "", line)
    return fermi, boltzmann, ""


def analyse_run(run_dir: str | Path, reference: str = "mean") -> RunAnalysis:
    """Profile, fits and summary of one finished run folder.

    Parameters
    ----------
    run_dir : str or Path
        A finished lmpgran run folder.
    reference : {"mean", "floor", "lowest"}
        Height reference of the profile (the ceiling check always uses ``"mean"``).

    Returns
    -------
    RunAnalysis
    """
    folder = RunFolder(Path(run_dir))
    sp = folder.statepoint()
    prof = profiles.load_run(folder.path, reference)
    fermi, boltz, error = fit_both(prof, sp.run_id)
    obs = None
    if fermi is not None and boltz is not None and prof.n_blocks >= 3:
        try:
            obs = observables.run_observables(folder.path, reference, prof, fits_done=(fermi, boltz))
        except (fits.FitError, ValueError):
            obs = None
    mean_profile = prof if reference == "mean" else profiles.load_run(folder.path, "mean")
    ceiling = confinement.check_ceiling(mean_profile, sp)
    cycles_run, convergence = convergence_of(folder.manifest())
    takeoff, plate_mean = eq1a_takeoff_and_plate_mean(sp)
    kinetic_profile, bulk = _kinetic(folder.path, reference, prof, fermi)
    drift = stationarity.drift(prof, fermi)
    summary = RunSummary(
        statepoint=sp, blocks=prof.n_blocks, reference=prof.reference, t_f_eq1a_takeoff=takeoff,
        t_f_eq1a_plate_mean=plate_mean, fit_error=error,
        fermi=FermiSummary.of(fermi, sp.mu0 * sp.diameter) if fermi is not None else None,
        boltzmann=BoltzmannSummary.of(boltz) if boltz is not None else None,
        centre_of_mass=CentreOfMassSummary.of(obs) if obs is not None else None,
        com_frames=ComFramesSummary.of(obs) if obs is not None else None,
        ceiling=ceiling, cycles_run=cycles_run, convergence=convergence,
        kinetic=KineticSummary.of(bulk) if bulk is not None else None, stationarity=StationaritySummary.of(drift))
    return RunAnalysis(folder.path, sp, prof, fermi, boltz, error, obs, ceiling, kinetic_profile, bulk, summary, drift)


def _kinetic(run_dir, reference, prof, fermi):
    """(kinetic profile, bulk temperature over the fluidized layers) of a run; (None, None) without velocities."""
    profile = kinetic.load_run(run_dir, reference)
    if profile is None:
        return None, None
    mu, t_f = (fermi.params["mu"], fermi.params["T_f"]) if fermi is not None else (None, None)
    return profile, profile.bulk(kinetic.fluidized_from(mu, t_f, prof.floor_top))


def results_table(rows: Sequence[dict]) -> pd.DataFrame:
    """The per-run table of result rows (:meth:`RunSummary.row`, in their order).

    It has every column of :data:`TABLE_COLUMNS` (NaN where no run has it).
    """
    table = pd.DataFrame(list(rows))
    for col in TABLE_COLUMNS:
        if col not in table:
            table[col] = np.nan
    return table


def analyse_runs(run_dirs: Iterable[str | Path], reference: str = "mean") -> list[RunAnalysis]:
    """:func:`analyse_run` of each folder, sorted by dimension, waveform, N, Ω and Γ (the tables' order)."""
    analyses = [analyse_run(d, reference) for d in run_dirs]
    analyses.sort(key=lambda a: (a.statepoint.dimension, a.statepoint.waveform, a.statepoint.n_particles,
                                 a.statepoint.degeneracy, a.statepoint.columns, a.statepoint.gamma))
    return analyses


def summarize(run_dirs: Iterable[str | Path], reference: str = "mean") -> tuple[pd.DataFrame, list[RunAnalysis]]:
    """Analyse run folders: (table, analyses), sorted by waveform, N, Ω and Γ.

    Returns
    -------
    table : pandas.DataFrame
        One row per run (:meth:`RunSummary.row`), with every column of :data:`TABLE_COLUMNS`.
    analyses : list of RunAnalysis
        In the table's order.
    """
    analyses = analyse_runs(run_dirs, reference)
    return results_table([a.summary.row() for a in analyses]), analyses


def summarize_ensemble(run_dirs: Iterable[str | Path], reference: str = "mean"
                       ) -> tuple[pd.DataFrame, pd.DataFrame, list[RunAnalysis]]:
    """Analyse run folders and aggregate their replicas: (ensemble table, replica table, analyses).

    The ensemble table has one row per state point (:func:`lmpgran.analysis.ensemble.aggregate`: means,
    between-replica errors, within-run errors and their ratio, ``replicas``); the replica table is
    :func:`summarize`'s, one row per run.
    """
    replicas, analyses = summarize(run_dirs, reference)
    return ensemble.aggregate(replicas), replicas, analyses


def per_point(table: pd.DataFrame, analyses: Sequence[RunAnalysis]) -> tuple[pd.DataFrame, list[RunAnalysis]]:
    """A per-run table and its analyses as one row per state point, and the first analysis of each point.

    The replicas of a point are aggregated into its row; the analyses are in the rows' order.
    """
    seen, first = set(), []
    for a in analyses:
        if a.statepoint.point_id not in seen:
            seen.add(a.statepoint.point_id)
            first.append(a)
    return ensemble.aggregate(table), first


def has_replicas(table: pd.DataFrame) -> bool:
    """Whether some point of a per-point table has more than one replica."""
    return "replicas" in table and bool((table["replicas"] > 1).any())


def error_legend(table: pd.DataFrame) -> str:
    """One line saying what the table's error bars are and how many realizations stand behind them."""
    if has_replicas(table):
        k = int(np.median(table["replicas"]))
        return (f"errors: T_f err = standard error of the mean between {count_range(table['replicas'])} replicas "
                "per point; T_f err within = mean within-run error (fit over each run's blocks); "
                "T_f err ratio = between-replica standard deviation / within-run error (its median is "
                f"{pooled.honest_median(k):.2f} for K = {k} when the within-run errors are honest)")
    blocks = table["blocks"] if "blocks" in table else pd.Series(dtype=float)
    return (f"errors: within one run per point (fit over its {count_range(blocks)} blocks); "
            "run with --replicas K for errors between independent realizations")


def format_table(table: pd.DataFrame) -> str:
    """The headline columns as text for a terminal.

    With the engine when not all are LAMMPS, and the replica columns when a point has several.
    """
    columns = list(TABLE_COLUMNS)
    if has_replicas(table):
        at = columns.index("T_f err [cm]") + 1
        columns[at:at] = ENSEMBLE_COLUMNS
    if "engine" in table and set(table["engine"].dropna()) - {"lammps"}:
        columns.insert(1, "engine")
    if "dimension" in table and set(table["dimension"].dropna()) - {2}:
        columns[1:1] = ["dimension", "Omega"]
    columns += [c for c in KINETIC_COLUMNS if c in table and table[c].notna().any()]
    columns += [c for c in FLAG_COLUMNS if c in table and table[c].fillna("").astype(bool).any()]
    return table[columns].to_string(index=False, float_format=lambda v: f"{v:.4g}")


def write_fit_json(analysis: RunAnalysis, path: str | Path) -> None:
    """Write a run's fits as JSON (atomically): run id, reference, both fits and the fit error."""
    payload = {
        "run_id": analysis.statepoint.run_id,
        "reference": analysis.profile.reference,
        "fermi": analysis.fermi.to_dict() if analysis.fermi else None,
        "boltzmann": analysis.boltzmann.to_dict() if analysis.boltzmann else None,
        "fit_error": analysis.fit_error,
    }
    write_atomic(path, json.dumps(payload, indent=2) + "\n")


def headline(outcome: Any) -> str:
    """One line for a completed run: state, Γ, fit headline numbers, wall time."""
    sp = outcome.statepoint
    text = f"{outcome.status:9s} {sp.run_id}  Γ = {sp.gamma:<5g} {sp.waveform:8s}"
    if sp.engine != "lammps":
        text += f" {sp.engine}"
    if not outcome.done:
        return f"{text} {outcome.error}"
    try:
        summary = analyse_run(outcome.run_dir).summary
    except Exception as err:  # noqa: BLE001 - a line of progress must not stop the sweep
        return f"{text} (analysis failed: {err})"
    if (fermi := summary.fermi) is not None:
        text += (f" T_f = {fermi.t_f:.3g} ± {fermi.t_f_err:.2g} cm  μ/(μ0 D) = {fermi.mu_over_mu0d:.3f}"
                 f"  R² = {fermi.r_squared:.3f}" + (f" [{fermi.flags}]" if fermi.flags else ""))
    if (c := summary.convergence) is not None:
        text += (f"  {summary.cycles_run:g} cycles, " + (f"not converged (error {c.t_f_relative_error:.3g} > target "
                 f"{c.target_error:g} at max_cycles)" if c.not_converged else
                 f"converged (error {c.t_f_relative_error:.3g} ≤ {c.target_error:g})"))
    if summary.stationarity is not None and summary.stationarity.drifting:
        text += "  drifting"
    return f"{text}  {outcome.wall_s:.1f} s" if outcome.wall_s else text


def velocity_distributions(analysis: RunAnalysis | None) -> list:
    """The velocity distributions of a run in its height bands.

    See :func:`lmpgran.analysis.velocity.distributions`; [] for a run that recorded none (or for None).
    """
    from lmpgran import engines
    from lmpgran.analysis import velocity

    if analysis is None:
        return []
    sp, folder = analysis.statepoint, RunFolder(analysis.run_dir)
    engine = engines.get(sp.engine)
    histograms, moments = engine.band_histograms(sp, folder), engine.block_moments(sp, folder)
    if histograms is None or moments is None:
        return []
    return velocity.distributions(histograms, moments)
