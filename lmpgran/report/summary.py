"""One run's results as a typed, frozen record: :class:`RunSummary`.

The results tables (``results.csv``, ``replicas.csv``, the paper's CSVs) are made from these
records and nowhere else: :meth:`RunSummary.row` is the one place that spells a per-run column
name.  Code that reads a result reads an attribute (``summary.fermi.t_f``), so a renamed field
is an :class:`AttributeError` on the first run, not a silent NaN in a table hours later.

Lengths are in cm, like every length of a run folder; the column names carry the units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from lmpgran.analysis import confinement, stationarity
from lmpgran.analysis.fits import FitResult
from lmpgran.analysis.kinetic import BulkTemperature
from lmpgran.analysis.observables import RunObservables
from lmpgran.io.runfolder import Manifest
from lmpgran.model import theory
from lmpgran.model.params import StatePoint


def _row(record, columns) -> dict:
    """``{column: record.field}`` for ``columns`` = ((field, column), …)."""
    return {column: getattr(record, name) for name, column in columns}


@dataclass(frozen=True)
class FermiSummary:
    """The Fermi fit ρ(z) = ρ_c / (1 + exp((z − μ)/T_f)) of a run's profile.

    Attributes
    ----------
    t_f, t_f_err : float
        Fermi temperature T_f and its within-run error (cm).
    mu, mu_err : float
        Fermi level μ and its error (cm).
    mu_over_mu0d : float
        μ / (μ0·D), 1 for the ideal step (pure number).
    rho_c, rho_c_err : float
        Close-packed occupancy ρ_c and its error (particles per layer / Ω).
    r_squared, chi2_reduced : float
        R² and reduced χ² of the fit.
    flags : str
        Why some parameters are not determined (:mod:`lmpgran.analysis.identification`; their errors are NaN),
        ``"; "``-separated; "" when all are.
    """

    t_f: float
    t_f_err: float
    mu: float
    mu_err: float
    mu_over_mu0d: float
    rho_c: float
    rho_c_err: float
    r_squared: float
    chi2_reduced: float
    flags: str = ""

    COLUMNS = (("t_f", "T_f [cm]"), ("t_f_err", "T_f err [cm]"), ("mu", "mu [cm]"), ("mu_err", "mu err [cm]"),
               ("mu_over_mu0d", "mu/(mu0 D)"), ("rho_c", "rho_c"), ("rho_c_err", "rho_c err"),
               ("r_squared", "R2 Fermi"), ("chi2_reduced", "chi2r Fermi"), ("flags", "Fermi flags"))

    @classmethod
    def of(cls, fit: FitResult, mu0_d: float) -> FermiSummary:
        """From a Fermi :class:`~lmpgran.analysis.fits.FitResult` and μ0·D (cm)."""
        p, e = fit.params, fit.errors
        return cls(p["T_f"], e["T_f"], p["mu"], e["mu"], p["mu"] / mu0_d, p["rho_c"], e["rho_c"], fit.r_squared,
                   fit.chi2_reduced, "; ".join(fit.flags))


@dataclass(frozen=True)
class BoltzmannSummary:
    """The Boltzmann fit ρ(z) = ρ_0 exp(−z/T_f) of a run's profile.

    Attributes
    ----------
    t_f : float
        Its temperature (cm).
    r_squared, chi2_reduced : float
    flags : str
        As :class:`FermiSummary`'s.
    """

    t_f: float
    r_squared: float
    chi2_reduced: float
    flags: str = ""

    COLUMNS = (("t_f", "T_f Boltzmann [cm]"), ("r_squared", "R2 Boltzmann"), ("chi2_reduced", "chi2r Boltzmann"),
               ("flags", "Boltzmann flags"))

    @classmethod
    def of(cls, fit: FitResult) -> BoltzmannSummary:
        """From a Boltzmann :class:`~lmpgran.analysis.fits.FitResult`."""
        return cls(fit.params["T_f"], fit.r_squared, fit.chi2_reduced, "; ".join(fit.flags))


@dataclass(frozen=True)
class CentreOfMassSummary:
    """The centre of mass of a run with blocking errors, and eqs. 2a/2b from its T_f.

    Attributes
    ----------
    z, z_err : float
        ⟨z⟩ above the floor's mean and its error (cm).
    z_inefficiency : float
        Statistical inefficiency of the z series (samples per independent one).
    z_rest : float
        z(0), the still bed's centre of mass (cm).
    dz, dz_err : float
        Δz = ⟨z⟩ − z(0) and its error (cm).
    dz2, dz2_err : float
        ⟨(Δz)²⟩ and its error (cm²).
    dz_eq2a : float
        Eq. 2a's Δz from the fitted T_f (cm).
    dz2_eq2b : float
        Eq. 2b's ⟨(Δz)²⟩ from the fitted T_f (cm²).
    better_fit : str
        ``"fermi"`` or ``"boltzmann"``, by reduced χ².
    """

    z: float
    z_err: float
    z_inefficiency: float
    z_rest: float
    dz: float
    dz_err: float
    dz2: float
    dz2_err: float
    dz_eq2a: float
    dz2_eq2b: float
    better_fit: str

    COLUMNS = (("z", "z [cm]"), ("z_err", "z err [cm]"), ("z_inefficiency", "z inefficiency"), ("z_rest", "z(0) [cm]"),
               ("dz", "dz [cm]"), ("dz_err", "dz err [cm]"), ("dz2", "dz2 [cm2]"), ("dz2_err", "dz2 err [cm2]"),
               ("dz_eq2a", "dz eq2a [cm]"), ("dz2_eq2b", "dz2 eq2b [cm2]"), ("better_fit", "better fit"))

    @classmethod
    def of(cls, obs: RunObservables) -> CentreOfMassSummary:
        """From :class:`~lmpgran.analysis.observables.RunObservables`."""
        return cls(obs.z_mean.value, obs.z_mean.error, obs.z_mean.inefficiency, obs.z_rest, obs.delta_z.value,
                   obs.delta_z.error, obs.delta_z2.value, obs.delta_z2.error, obs.delta_z_eq2a, obs.delta_z2_eq2b,
                   obs.better_fit)


@dataclass(frozen=True)
class ComFramesSummary:
    """Δz and ⟨(Δz)²⟩ in the bed's own frames (:data:`lmpgran.analysis.observables.COM_FRAMES`).

    The frames are above the lowest particle (``lowest``) and at phase 0 of each cycle (``strobe``); NaN where the
    run did not record one.

    Attributes
    ----------
    dz_lowest, dz_lowest_err, dz_strobe, dz_strobe_err : float
        Δz and its blocking error (cm).
    dz2_lowest, dz2_lowest_err, dz2_strobe, dz2_strobe_err : float
        ⟨(Δz)²⟩ and its blocking error (cm²).
    """

    dz_lowest: float
    dz_lowest_err: float
    dz2_lowest: float
    dz2_lowest_err: float
    dz_strobe: float
    dz_strobe_err: float
    dz2_strobe: float
    dz2_strobe_err: float

    COLUMNS = tuple((f"{q}_{frame}{e}", f"{q} {frame}{' err' if e else ''} [{unit}]") for frame in ("lowest", "strobe")
                    for q, unit in (("dz", "cm"), ("dz2", "cm2")) for e in ("", "_err"))

    @classmethod
    def of(cls, obs: RunObservables) -> ComFramesSummary | None:
        """From :class:`~lmpgran.analysis.observables.RunObservables` (None when it has no frame)."""
        if not obs.frames:
            return None
        nan = float("nan")
        values = []
        for frame in ("lowest", "strobe"):
            moments = obs.frames.get(frame)
            for estimate in (moments if moments is not None else (None, None)):
                values += [nan, nan] if estimate is None else [estimate.value, estimate.error]
        return cls(*values)


@dataclass(frozen=True)
class KineticSummary:
    """The kinetic temperature of a run's fluidized layers, in the units of T_f (:mod:`lmpgran.analysis.kinetic`).

    Attributes
    ----------
    t_kin_x, t_kin_x_err, t_kin_y, t_kin_y_err, t_kin_z, t_kin_z_err : float
        ⟨δv_c²⟩/g per component over the bulk and its jackknife error over blocks (cm; y is NaN in 2D, z vertical).
    anisotropy, anisotropy_err : float
        T_kin z / T_kin x and its error.
    bulk_from : float
        Lowest layer centre of the bulk, cm above the floor's mean (μ − 2 T_f, not below the floor's reach).
    bulk_particles : float
        Mean number of particles per sample in the bulk.
    """

    t_kin_x: float
    t_kin_x_err: float
    t_kin_y: float
    t_kin_y_err: float
    t_kin_z: float
    t_kin_z_err: float
    anisotropy: float
    anisotropy_err: float
    bulk_from: float
    bulk_particles: float

    COLUMNS = (("t_kin_x", "T_kin x [cm]"), ("t_kin_x_err", "T_kin x err [cm]"), ("t_kin_y", "T_kin y [cm]"),
               ("t_kin_y_err", "T_kin y err [cm]"), ("t_kin_z", "T_kin z [cm]"), ("t_kin_z_err", "T_kin z err [cm]"),
               ("anisotropy", "T_kin z/x"), ("anisotropy_err", "T_kin z/x err"), ("bulk_from", "T_kin from z [cm]"),
               ("bulk_particles", "T_kin particles"))

    @classmethod
    def of(cls, bulk: BulkTemperature) -> KineticSummary:
        """From a :class:`~lmpgran.analysis.kinetic.BulkTemperature`."""
        return cls(*bulk.of("x"), *bulk.of("y"), *bulk.of("z"), bulk.anisotropy, bulk.anisotropy_error, bulk.z_min,
                   bulk.particles)


@dataclass(frozen=True)
class ConvergenceSummary:
    """How a run that stops when converged ended (from its manifest's ``convergence``).

    Attributes
    ----------
    target_error : float
        The relative T_f error it ran for.
    t_f_relative_error : float
        The relative T_f error it reached.
    not_converged : bool
        It stopped at ``max_cycles`` before reaching the target.
    """

    target_error: float
    t_f_relative_error: float
    not_converged: bool

    COLUMNS = (("target_error", "target error"), ("t_f_relative_error", "T_f relative err"),
               ("not_converged", "not converged"))


@dataclass(frozen=True)
class StationaritySummary:
    """A run's drift test (:mod:`lmpgran.analysis.stationarity`): its two halves of blocks compared.

    Attributes
    ----------
    drifting : bool
        T_f or ⟨z⟩ differs between the halves (p below the test's level); False when not tested.
    t_f_t, z_t : float
        The halves' difference over its error, for T_f and for the profile's mean height (NaN when not tested).
    """

    drifting: bool
    t_f_t: float
    z_t: float

    COLUMNS = (("drifting", "drifting"), ("t_f_t", "drift T_f t"), ("z_t", "drift z t"))

    @classmethod
    def of(cls, test: stationarity.Stationarity) -> StationaritySummary:
        """From a :class:`~lmpgran.analysis.stationarity.Stationarity`."""
        return cls(bool(test.drifting), *(s.t if s is not None else math.nan for s in (test.t_f, test.height)))


@dataclass(frozen=True)
class RunSummary:
    """One finished run's parameters and results: a row of the results table.

    Attributes
    ----------
    statepoint : StatePoint
        The run's parameters (Γ, D in cm, f in Hz, g in cm/s², m in g, K in dyn/cm^1.5, γ_n in 1/s, …).
    blocks : int
        Blocks of the profile behind the errors.
    reference : str
        Height reference of the profile (``"mean"``, ``"floor"``, ``"lowest"``).
    t_f_eq1a_takeoff, t_f_eq1a_plate_mean : float
        Eq. 1a's T_f for the run's waveform, H0 above the take-off point or the plate's mean (cm).
    fit_error : str
        Why a fit failed ("" when both worked).
    fermi : FermiSummary or None
    boltzmann : BoltzmannSummary or None
    centre_of_mass : CentreOfMassSummary or None
        None when the fits failed or the profile has fewer than 3 blocks.
    ceiling : lmpgran.analysis.confinement.CeilingCheck or None
    cycles_run : float or None
        Cycles of vibration the run did (from its manifest; None if not recorded).
    convergence : ConvergenceSummary or None
        For runs that stop when converged.
    kinetic : KineticSummary or None
        The bulk kinetic temperature (None for runs that recorded no velocities).
    com_frames : ComFramesSummary or None
        The centre of mass in the bed's own frames.
    stationarity : StationaritySummary or None
        The drift test (None when the profile was not tested).
    """

    statepoint: StatePoint
    blocks: int
    reference: str
    t_f_eq1a_takeoff: float
    t_f_eq1a_plate_mean: float
    fit_error: str = ""
    fermi: FermiSummary | None = None
    boltzmann: BoltzmannSummary | None = None
    centre_of_mass: CentreOfMassSummary | None = None
    ceiling: confinement.CeilingCheck | None = None
    cycles_run: float | None = None
    convergence: ConvergenceSummary | None = None
    kinetic: KineticSummary | None = None
    com_frames: ComFramesSummary | None = None
    stationarity: StationaritySummary | None = None

    @property
    def amplitude_over_diameter(self) -> float:
        """A/D (pure number)."""
        return self.statepoint.amplitude / self.statepoint.diameter

    @property
    def fermi_criterion(self) -> float:
        """R = μ0·D/(Γ·A), the paper's validity criterion (≫ 1 for Fermi statistics)."""
        sp = self.statepoint
        return theory.fermi_criterion(sp.mu0, sp.diameter, sp.gamma, sp.amplitude)

    def row(self) -> dict:
        """The results-table row: ``{column name: value}``, units in the names.

        Groups that are None (a failed fit, no centre of mass, a fixed-length run) leave their
        columns out, so a table of runs that all lack them has no such columns.
        """
        sp = self.statepoint
        row = {"Gamma": sp.gamma, "engine": sp.engine, "waveform": sp.waveform, "dimension": sp.dimension,
               "lateral": sp.lateral, "N": sp.n_particles, "Omega": sp.degeneracy,
               "sites": " x ".join(map(str, sp.geometry.sites)), "f [Hz]": sp.frequency, "g [cm/s2]": sp.gravity,
               "D [cm]": sp.diameter,
               "m [g]": sp.mass, "K [dyn/cm1.5]": sp.stiffness, "gamma_n [1/s]": sp.damping, "A [cm]": sp.amplitude,
               "A/D": self.amplitude_over_diameter, "R": self.fermi_criterion, "mu0 D [cm]": sp.mu0 * sp.diameter,
               "cycles": sp.cycles, "blocks": self.blocks, "reference": self.reference,
               "T_f eq1a takeoff [cm]": self.t_f_eq1a_takeoff, "T_f eq1a plate-mean [cm]": self.t_f_eq1a_plate_mean,
               "run_id": sp.run_id, "point_id": sp.point_id, "replica": sp.replica, "seed": sp.run_seed,
               "fit_error": self.fit_error}
        row.update(confinement.table_columns(self.ceiling))
        if self.cycles_run is not None:
            row["cycles run"] = self.cycles_run
        for group in (self.convergence, self.stationarity, self.fermi, self.boltzmann, self.centre_of_mass,
                      self.com_frames, self.kinetic):
            if group is not None:
                row.update(_row(group, group.COLUMNS))
        return row


def eq1a_takeoff_and_plate_mean(sp: StatePoint) -> tuple[float, float]:
    """Eq. 1a's T_f (cm) of a state point for its own waveform: (H0 above take-off, above the plate's mean)."""
    return tuple(float(theory.fermi_temperature_eq1a(sp.gamma, sp.diameter, sp.frequency, sp.gravity, ref,
                                                     waveform=sp.waveform)) for ref in ("takeoff", "plate_mean"))


def convergence_of(manifest: Manifest | None) -> tuple[float | None, ConvergenceSummary | None]:
    """(cycles run, how it converged) from a run's manifest; (None, None) when it records neither."""
    if manifest is None:
        return None, None
    cycles = (manifest.vibration or {}).get("cycles")
    done = manifest.convergence
    summary = (ConvergenceSummary(done["target_error"], done["relative_error"], not done["converged"])
               if done else None)
    return (float(cycles) if cycles is not None else None), summary


def _check_columns():
    """Every field of every group has its column (run at import: a missing one fails at once)."""
    for group in (FermiSummary, BoltzmannSummary, CentreOfMassSummary, ComFramesSummary, ConvergenceSummary,
                  KineticSummary, StationaritySummary):
        if [f.name for f in fields(group)] != [name for name, _column in group.COLUMNS]:
            raise TypeError(f"{group.__name__}.COLUMNS does not name every field in order")


_check_columns()
