"""Observables of a run with error bars that account for autocorrelation.

Two estimators, both documented here because the paper gives its numbers without saying how:

*Blocking* (Flyvbjerg & Petersen, J. Chem. Phys. 91, 461 (1989)) for means of a time series:
the series is averaged in pairs again and again; at each level the standard error of the mean
is computed as if the block means were independent.  It grows with the block length until the
blocks are longer than the correlation time and then levels off.  lmpgran takes the largest
estimate over the levels that still have at least ``MIN_BLOCKS`` blocks, a conservative reading
of the plateau, and reports the statistical inefficiency s = (error / naive error)² (the number
of samples per independent one).

Fitted quantities (μ, T_f) carry the fit's own robust errors over the profile's blocks
(:mod:`lmpgran.analysis.fits`, the linearised jackknife).  :func:`jackknife_fit`, the jackknife itself
(the profile refitted with each block left out in turn), is kept as a cross-check of them.  The
blocks are many vibration cycles long, longer than the bed's correlation time, so they are close
to independent; how far one run's errors can be trusted is measured over replicas
(:mod:`lmpgran.analysis.ensemble`).

Heights are those of :mod:`lmpgran.analysis.profiles`: the centre of mass above the floor's mean
position while vibrating, and ``z(0)`` above its rest position (the bed at rest), so
Δz = ⟨z⟩ − z(0) is the expansion of the bed relative to the floor it stands on.  The same moments in the bed's
own frames (:data:`COM_FRAMES`): above its lowest particle (which moves with the bed, not with the floor), and
stroboscopically, from the one sample per cycle nearest a fixed phase of the floor's motion.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from lmpgran.analysis import fits, profiles
from lmpgran.model import theory

#: Fewest blocks a blocking level may have and still count.
MIN_BLOCKS = 16


@dataclass(frozen=True)
class Estimate:
    """A value with its one-sigma error.

    Attributes
    ----------
    value, error : float
    inefficiency : float
        Statistical inefficiency s (samples per independent sample; 1 for uncorrelated data),
        NaN for jackknife estimates.
    method : str
        ``"blocking"``, ``"jackknife"``, ``"sandwich"`` (a fit's robust error) or ``"derived"``.
    """

    value: float
    error: float
    inefficiency: float = float("nan")
    method: str = "blocking"


def blocking(series, min_blocks=MIN_BLOCKS):
    """Mean of a correlated series and its error by blocking.

    Parameters
    ----------
    series : array_like, shape (n,)
    min_blocks : int
        Levels with fewer blocks are not used.

    Returns
    -------
    Estimate

    Raises
    ------
    ValueError
        With fewer than ``2·min_blocks`` samples.
    """
    x = np.asarray(series, dtype=float)
    if x.size < 2 * min_blocks:
        raise ValueError(f"series of {x.size} samples: blocking needs at least {2 * min_blocks}")
    naive = x.std(ddof=1) / np.sqrt(x.size)
    errors = []
    blocks = x
    while blocks.size >= min_blocks:
        errors.append(blocks.std(ddof=1) / np.sqrt(blocks.size))
        n = blocks.size // 2 * 2
        blocks = 0.5 * (blocks[0:n:2] + blocks[1:n:2])
    error = float(max(errors))
    return Estimate(float(x.mean()), error, float((error / naive) ** 2) if naive > 0 else 1.0, "blocking")


def jackknife_fit(profile: profiles.Profile, model="fermi"):
    """Jackknife errors of a fit's parameters over the profile's blocks.

    Parameters
    ----------
    profile : lmpgran.analysis.profiles.Profile
        With at least 3 blocks.
    model : {"fermi", "boltzmann"}

    Returns
    -------
    (FitResult, dict of str to Estimate)
        The fit to all blocks, and its parameters (``mu``, ``T_f``, ``rho_c`` or ``rho_0``)
        with jackknife errors.
    """
    fit = fits.fit_fermi if model == "fermi" else fits.fit_boltzmann
    full = fit(profile)
    k = profile.n_blocks
    if k < 3:
        raise ValueError(f"profile has {k} blocks: the jackknife needs at least 3")
    counts = profile.occupancy_blocks * profile.columns
    leave_one_out = []
    for j in range(k):
        rest = np.delete(counts, j, axis=0)
        sub = profiles.from_blocks(rest, profile.layer, profile.diameter, profile.columns, profile.samples_per_block,
                                   profile.reference, profile.floor_top)
        leave_one_out.append(fit(sub).params)
    out = {}
    for name, value in full.params.items():
        values = np.array([p[name] for p in leave_one_out])
        error = np.sqrt((k - 1) / k * np.sum((values - values.mean()) ** 2))
        out[name] = Estimate(float(value), float(error), method="jackknife")
    return full, out


@dataclass(frozen=True)
class RunObservables:
    """The observables of one run, each with its error.

    Attributes
    ----------
    z_mean : Estimate
        ⟨z⟩, centre of mass above the floor's mean (cm).
    z_rest : float
        z(0), the still bed's centre of mass above the floor's rest position (cm).
    delta_z : Estimate
        Δz = ⟨z⟩ − z(0) (cm).
    delta_z2 : Estimate
        ⟨(Δz)²⟩, the variance of the centre of mass (cm²).
    mu, t_f : Estimate
        Fermi fit μ and T_f (cm), with the fit's errors over the profile's blocks.
    t_f_boltzmann : Estimate
    chi2_fermi, chi2_boltzmann : float
        Reduced χ² of the two fits; the smaller says which describes the profile better.
    delta_z_eq2a, delta_z2_eq2b : float
        Eqs. 2a and 2b from the fitted T_f (cm, cm²).
    frames : dict of str to (Estimate, Estimate)
        Δz (cm) and ⟨(Δz)²⟩ (cm²) in each frame of :data:`COM_FRAMES` the run's samples allow
        (:func:`com_in_frames`).
    """

    z_mean: Estimate
    z_rest: float
    delta_z: Estimate
    delta_z2: Estimate
    mu: Estimate
    t_f: Estimate
    t_f_boltzmann: Estimate
    chi2_fermi: float
    chi2_boltzmann: float
    delta_z_eq2a: float
    delta_z2_eq2b: float
    frames: Mapping[str, tuple[Estimate, Estimate]] = field(default_factory=dict)

    @property
    def better_fit(self):
        """``"fermi"`` or ``"boltzmann"``, by reduced χ²."""
        return "fermi" if self.chi2_fermi <= self.chi2_boltzmann else "boltzmann"


def centre_of_mass(com: profiles.CentreOfMass):
    """⟨z⟩, Δz and ⟨(Δz)²⟩ of a centre-of-mass series, with blocking errors.

    Returns
    -------
    (z_mean, delta_z, delta_z2) : Estimates
    """
    z_mean = blocking(com.z)
    delta_z = Estimate(z_mean.value - com.z_rest, z_mean.error, z_mean.inefficiency, "blocking")
    squared = (com.z - com.z.mean()) ** 2
    var = blocking(squared)
    n = com.z.size
    delta_z2 = Estimate(var.value * n / (n - 1), var.error * n / (n - 1), var.inefficiency, "blocking")
    return z_mean, delta_z, delta_z2


def _moments(z: np.ndarray, z_rest: float) -> tuple[Estimate, Estimate]:
    """Δz = ⟨z⟩ − z_rest and ⟨(Δz)²⟩ of a series, with blocking errors."""
    _mean, delta_z, delta_z2 = centre_of_mass(profiles.CentreOfMass(np.empty(0), z, z_rest, np.empty(0)))
    return delta_z, delta_z2


def lowest_frame(com: profiles.CentreOfMass, sp) -> tuple[np.ndarray, float] | None:
    """The centre of mass above the lowest particle's centre, and its still value z(0) − D/2 (the still bed's lowest
    particle rests on the floor; its contact's compression under the bed, well below 10⁻³ D, is left out).
    """
    if com.lowest is None:
        return None
    return com.z - com.lowest, com.z_rest - sp.radius


def stroboscopic_frame(com: profiles.CentreOfMass, sp, phase: float = 0.0) -> tuple[np.ndarray, float] | None:
    """The centre of mass above the floor's mean at one phase of each cycle (the sample nearest ``phase``, in
    cycles, within half a sampling interval; phase 0: the cycle's start), and z(0).
    """
    period = sp.steps_per_cycle
    offset = (com.steps - phase * period) % period
    distance = np.minimum(offset, period - offset)
    at = distance <= 0.5 * sp.sample_every
    return (com.z[at], com.z_rest) if at.any() else None


#: The bed's own frames of the centre of mass: name → series (cm) and its still value, or None if not recorded.
COM_FRAMES: dict[str, Callable] = {"lowest": lowest_frame, "strobe": stroboscopic_frame}


def com_in_frames(com: profiles.CentreOfMass, sp) -> dict[str, tuple[Estimate, Estimate]]:
    """Δz (cm) and ⟨(Δz)²⟩ (cm²) with blocking errors in each frame of :data:`COM_FRAMES` whose series the run
    recorded and is long enough for blocking (``2·MIN_BLOCKS`` samples).
    """
    out = {}
    for name, frame in COM_FRAMES.items():
        series = frame(com, sp)
        if series is not None and series[0].size >= 2 * MIN_BLOCKS:
            out[name] = _moments(*series)
    return out


def temperature_check(c_fit: LineFit, k_fit: LineFit, mu0: float) -> tuple[float, float]:
    """μ0·K / (2C), and its error.

    1 when ⟨(Δz)²⟩·μ0 = T_f²·dΔz/dT_f holds for Δz = C·T_f² and ⟨(Δz)²⟩ = K·T_f³ (T_f behaving as a temperature: the
    fluctuation equals the response).

    Parameters
    ----------
    c_fit, k_fit : LineFit
        Slopes through the origin of Δz against T_f² (1/cm) and of ⟨(Δz)²⟩ against T_f³ (1/cm).
    mu0 : float
        Layers of the bed at rest.
    """
    ratio = mu0 * k_fit.slope / (2 * c_fit.slope)
    return ratio, abs(ratio) * float(np.hypot(k_fit.slope_error / k_fit.slope, c_fit.slope_error / c_fit.slope))


def _estimates(fit: fits.FitResult):
    return {name: Estimate(value, fit.errors[name], method="sandwich") for name, value in fit.params.items()}


def run_observables(run_dir, reference="mean", profile=None, fits_done=None):
    """All observables of a finished run folder (``profile``: its profile, if already loaded;
    ``fits_done``: its (Fermi, Boltzmann) fits, if already made).

    Raises
    ------
    lmpgran.analysis.fits.FitError
        When the profile cannot be fitted.
    """
    sp = profiles.load_statepoint(run_dir)
    prof = profile if profile is not None else profiles.load_run(run_dir, reference)
    com = profiles.load_com(run_dir)
    z_mean, delta_z, delta_z2 = centre_of_mass(com)
    fermi_fit, boltz_fit = fits_done or (fits.fit_fermi(prof), fits.fit_boltzmann(prof))
    fermi, boltz = _estimates(fermi_fit), _estimates(boltz_fit)
    t_f = fermi["T_f"].value
    return RunObservables(z_mean, com.z_rest, delta_z, delta_z2, fermi["mu"], fermi["T_f"], boltz["T_f"],
                          fermi_fit.chi2_reduced, boltz_fit.chi2_reduced,
                          float(theory.com_rise_eq2a(t_f, sp.diameter, sp.mu0)),
                          float(theory.com_fluctuation_eq2b(t_f, sp.diameter, sp.mu0)), com_in_frames(com, sp))


@dataclass(frozen=True)
class LineFit:
    """A straight-line fit with a 95 % interval on its slope.

    Attributes
    ----------
    slope, slope_error : float
        Slope and its standard error.
    low, high : float
        95 % interval of the slope (Student t with n − p degrees of freedom).
    intercept : float
        0 for a fit through the origin.
    n : int
        Points used.
    """

    slope: float
    slope_error: float
    low: float
    high: float
    intercept: float
    n: int


def _t95(dof):
    from scipy.stats import t

    return float(t.ppf(0.975, max(dof, 1)))


def _scale(chi2, dof, sigma_given, error_dof):
    """(variance scale, its degrees of freedom) of a weighted fit's parameter errors.

    No errors: the residual scatter (n − p). Errors known up to the fit's own scatter (``error_dof``
    None or < 1): at least 1, the residual scatter where larger (n − p either way). Pooled errors whose
    scale has ``error_dof`` = ν degrees of freedom (:mod:`lmpgran.analysis.pooled`): the scale pooled
    with the fit's residuals, (ν + (n − p)·χ²_ν)/(ν + n − p), with ν + n − p degrees of freedom.
    """
    if not sigma_given:
        return chi2, dof
    if error_dof is None or error_dof < 1:
        return max(chi2, 1.0), dof
    return (error_dof + dof * chi2) / (error_dof + dof), error_dof + dof


def _line(x, y, sigma, through_origin, error_dof=None):
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    w = np.ones_like(x) if sigma is None else 1.0 / np.asarray(sigma, dtype=float) ** 2
    keep = np.isfinite(x) & np.isfinite(y) & np.isfinite(w) & (w > 0)
    x, y, w = x[keep], y[keep], w[keep]
    p = 1 if through_origin else 2
    if x.size < p + 1:
        raise ValueError(f"{x.size} usable points: a line fit needs at least {p + 1}")
    if through_origin:
        slope = float(np.sum(w * x * y) / np.sum(w * x * x))
        intercept = 0.0
        resid = y - slope * x
        cov = 1.0 / np.sum(w * x * x)
    else:
        design = np.stack([x, np.ones_like(x)], axis=1)
        a = design.T @ (w[:, None] * design)
        slope, intercept = np.linalg.solve(a, design.T @ (w * y))
        resid = y - slope * x - intercept
        cov = np.linalg.inv(a)[0, 0]
    dof = x.size - p
    chi2 = float(np.sum(w * resid**2) / dof)
    scale, scale_dof = _scale(chi2, dof, sigma is not None, error_dof)
    error = float(np.sqrt(cov * scale))
    half = _t95(scale_dof) * error
    return LineFit(float(slope), error, float(slope - half), float(slope + half), float(intercept), int(x.size))


def power_law_fit(x, y, y_error=None, error_dof=None):
    """Exponent m of y ∝ x^m: a weighted line through (log x, log y), with its 95 % interval.

    ``y_error`` (absolute) becomes the error of log y, y_error / y.  Points with y ≤ 0 are left out.
    ``error_dof``: the degrees of freedom of ``y_error``'s common scale when they are pooled errors
    (:mod:`lmpgran.analysis.pooled`; None: errors trusted only up to the fit's own scatter).
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    ok = (x > 0) & (y > 0)
    sigma = None if y_error is None else (np.asarray(y_error, dtype=float) / np.where(y > 0, y, np.nan))[ok]
    return _line(np.log(x[ok]), np.log(y[ok]), sigma, through_origin=False, error_dof=error_dof)


def slope_through_origin(x, y, y_error=None, error_dof=None):
    """Slope C of y = C·x (e.g. Δz against T_f²), weighted by ``y_error``, with its 95 % interval
    (``error_dof`` as in :func:`power_law_fit`).
    """
    return _line(x, y, y_error, through_origin=True, error_dof=error_dof)


def line_fit(x, y, y_error=None, error_dof=None):
    """Slope and intercept of y = C·x + b, weighted by ``y_error``, with the 95 % interval of C
    (``error_dof`` as in :func:`power_law_fit`).

    For Δz against T_f² when the bed's T → 0 state is not the still bed it started from (a bed
    that compacts while it is shaken): the intercept b absorbs the offset of z(0).
    """
    return _line(x, y, y_error, through_origin=False, error_dof=error_dof)


@dataclass(frozen=True)
class MeanFit:
    """A weighted mean with a 95 % interval (e.g. one factor T_f / T_kin over a sweep's points).

    Attributes
    ----------
    mean, error : float
        The weighted mean and its standard error (scaled as :func:`power_law_fit`'s slope is).
    low, high : float
        95 % interval.
    chi2_reduced : float
        Of the points about the mean, with the errors given (≫ 1: not one value).
    n : int
        Points used.
    """

    mean: float
    error: float
    low: float
    high: float
    chi2_reduced: float
    n: int


def weighted_mean(y, y_error, error_dof=None) -> MeanFit:
    """Mean of ``y`` weighted by 1/``y_error``², with its 95 % interval (``error_dof`` as in :func:`power_law_fit`).

    Raises
    ------
    ValueError
        With fewer than two usable points.
    """
    y, e = np.asarray(y, dtype=float), np.asarray(y_error, dtype=float)
    ok = np.isfinite(y) & np.isfinite(e) & (e > 0)
    if np.count_nonzero(ok) < 2:
        raise ValueError(f"{int(np.count_nonzero(ok))} usable points: a weighted mean needs at least 2")
    w = 1.0 / e[ok] ** 2
    mean = float(np.sum(w * y[ok]) / np.sum(w))
    dof = int(np.count_nonzero(ok)) - 1
    chi2 = float(np.sum(w * (y[ok] - mean) ** 2) / dof)
    scale, scale_dof = _scale(chi2, dof, True, error_dof)
    error = float(math.sqrt(scale / np.sum(w)))
    half = _t95(scale_dof) * error
    return MeanFit(mean, error, mean - half, mean + half, chi2, dof + 1)
