"""Fermi and Boltzmann fits of a density profile, with uncertainties and fit quality.

Fermi:      ρ(z) = ρ_c / (1 + exp((z − μ)/T_f))       (T_f = T/mg, a length in cm)
Boltzmann:  ρ(z) = ρ_0 · exp(−z/T_f)

Both are weighted least squares (``scipy.optimize.curve_fit``) over the layers above
the floor's reach (lower edge ≥ ``Profile.floor_top``: layers the floor sweeps through
are partly filled by the floor itself) up to one layer above the highest occupied one, weighted by the block standard
errors (a floor of half the smallest non-zero error keeps empty layers finite).
Parameter errors come from the covariance, scaled by sqrt(χ²_ν) when χ²_ν > 1 (the
model, not the noise, limits the fit then).  Quality of fit: R² (unweighted) and the
reduced χ²_ν.  Starting values come from the data: ρ_c from the plateau, μ from the
half-height crossing, T_f from the 25 %–75 % width.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
from scipy.optimize import OptimizeWarning, curve_fit

from lmpgran.profiles import Profile


class FitError(RuntimeError):
    """A fit did not converge or the profile has too few points."""


@dataclass(frozen=True)
class FitResult:
    """Outcome of one fit.

    Attributes
    ----------
    model : {"fermi", "boltzmann"}
    params : dict of str → float
        Fermi: ``rho_c``, ``mu`` (cm), ``T_f`` (cm); Boltzmann: ``rho_0``, ``T_f`` (cm).
    errors : dict of str → float
        One-sigma uncertainties of ``params``.
    r_squared : float
        1 − SS_res/SS_tot over the fitted layers (unweighted).
    chi2_reduced : float
        Σ((ρ − model)/σ)² / (n − p).
    n_points : int
        Layers fitted.
    z_range : tuple of float
        Lowest and highest fitted z in cm.
    """

    model: str
    params: dict
    errors: dict
    r_squared: float
    chi2_reduced: float
    n_points: int
    z_range: tuple

    def predict(self, z):
        """Model occupancy at heights ``z`` (cm)."""
        z = np.asarray(z, dtype=float)
        if self.model == "fermi":
            return fermi(z, self.params["rho_c"], self.params["mu"], self.params["T_f"])
        return boltzmann(z, self.params["rho_0"], self.params["T_f"])

    def to_dict(self):
        """JSON-ready dict."""
        return {
            "model": self.model,
            "params": dict(self.params),
            "errors": dict(self.errors),
            "r_squared": self.r_squared,
            "chi2_reduced": self.chi2_reduced,
            "n_points": self.n_points,
            "z_range_cm": list(self.z_range),
        }


def fermi(z, rho_c, mu, t_f):
    """ρ_c / (1 + exp((z − μ)/T_f)), overflow-safe."""
    x = np.clip((np.asarray(z, dtype=float) - mu) / t_f, -700.0, 700.0)
    return rho_c / (1.0 + np.exp(x))


def boltzmann(z, rho_0, t_f):
    """ρ_0 · exp(−z/T_f), overflow-safe."""
    return rho_0 * np.exp(np.clip(-np.asarray(z, dtype=float) / t_f, -700.0, 700.0))


def fit_window(profile: Profile):
    """Boolean mask of the layers a fit uses: lower edge ≥ floor_top, up to one above the highest occupied."""
    occupied = np.nonzero(profile.occupancy > 0)[0]
    if occupied.size == 0:
        raise FitError("profile is empty: no layer is occupied")
    top = min(occupied[-1] + 1, profile.z.size - 1)
    lower_edge = profile.z - 0.5 * profile.diameter
    clear = lower_edge >= max(profile.floor_top, 0.0) - 1e-9 * profile.diameter
    mask = clear & (np.arange(profile.z.size) <= top)
    if mask.sum() < 4:
        raise FitError(f"only {int(mask.sum())} layers above the floor: too few to fit")
    return mask


def _sigma(profile: Profile, mask):
    """Error bars for the fit: the block errors, floored at one particle in all samples.

    A layer with the same count in every block (a crystalline layer at low Γ) has a block error
    of zero, or of rounding noise (1e-17) in the live files; either would give it an infinite
    weight.  The mean occupancy is counted in steps of 1 / (Ω · samples), so no error bar is
    taken smaller than that step.
    """
    err = profile.error[mask]
    quantum = 1.0 / (profile.columns * profile.samples_per_block * max(profile.n_blocks, 1))
    return np.maximum(err, quantum)


def _crossing(z, rho, level):
    """Highest z where ρ falls through ``level`` (linear interpolation)."""
    above = np.nonzero(rho >= level)[0]
    if above.size == 0:
        return float(z[0])
    i = above[-1]
    if i + 1 >= z.size:
        return float(z[i])
    r0, r1 = rho[i], rho[i + 1]
    frac = (r0 - level) / (r0 - r1) if r0 != r1 else 0.0
    return float(z[i] + frac * (z[i + 1] - z[i]))


def fermi_start(z, rho, diameter):
    """Starting values (ρ_c, μ, T_f) read off the data."""
    rho_c = float(np.mean(np.sort(rho)[-3:]))
    mu = _crossing(z, rho, 0.5 * rho_c)
    width = _crossing(z, rho, 0.25 * rho_c) - _crossing(z, rho, 0.75 * rho_c)
    t_f = max(width / (2.0 * math.log(3.0)), 0.05 * diameter)
    return rho_c, mu, t_f


def _quality(rho, model, sigma, n_params):
    resid = rho - model
    ss_tot = float(np.sum((rho - rho.mean()) ** 2))
    r2 = 1.0 - float(np.sum(resid**2)) / ss_tot if ss_tot > 0 else float("nan")
    dof = max(rho.size - n_params, 1)
    return r2, float(np.sum((resid / sigma) ** 2) / dof)


def _fit(func, z, rho, sigma, p0, bounds):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OptimizeWarning)
        try:
            popt, pcov = curve_fit(func, z, rho, p0=p0, sigma=sigma, absolute_sigma=True, bounds=bounds, maxfev=20000)
        except (RuntimeError, ValueError) as err:
            raise FitError(f"{func.__name__} fit failed: {err}") from None
    return popt, pcov


def _result(model, names, popt, pcov, z, rho, sigma, n_params=None):
    fitted = (fermi if model == "fermi" else boltzmann)(z, *popt)
    r2, chi2 = _quality(rho, fitted, sigma, n_params or len(popt))
    scale = math.sqrt(chi2) if chi2 > 1 else 1.0
    errs = np.sqrt(np.clip(np.diag(pcov), 0, None)) * scale
    return FitResult(
        model,
        {n: float(v) for n, v in zip(names, popt)},
        {n: float(e) for n, e in zip(names, errs)},
        r2,
        chi2,
        int(z.size),
        (float(z.min()), float(z.max())),
    )


def fit_fermi(profile: Profile, mu=None) -> FitResult:
    """Fit ρ_c/(1 + exp((z − μ)/T_f)) to a profile; see the module docstring.

    Parameters
    ----------
    mu : float or None
        None: μ is fitted (three parameters).  A number (cm): μ is held there and only ρ_c
        and T_f are fitted, as the paper fits with μ = μ0·D; ``params["mu"]`` is then that
        number with error 0, and χ²_ν counts two parameters.
    """
    mask = fit_window(profile)
    z, rho, sigma = profile.z[mask], profile.occupancy[mask], _sigma(profile, mask)
    p0 = fermi_start(z, rho, profile.diameter)
    if mu is not None:
        def fermi_at_mu(z, rho_c, t_f):
            return fermi(z, rho_c, mu, t_f)

        popt, pcov = _fit(fermi_at_mu, z, rho, sigma, (p0[0], p0[2]), ([0.0, 1e-4 * profile.diameter], [np.inf, np.inf]))
        full_cov = np.zeros((3, 3))
        full_cov[np.ix_([0, 2], [0, 2])] = pcov  # μ is held: no variance
        return _result("fermi", ("rho_c", "mu", "T_f"), (popt[0], mu, popt[1]), full_cov, z, rho, sigma, n_params=2)
    # μ may go far below the fitted layers, so that the fit can reach its Boltzmann limit (μ → −∞ with
    # ρ_c·exp(μ/T_f) fixed) on a dilute profile: 20 times the fitted height range below them.
    mu_low = z.min() - max(10 * profile.diameter, 20 * (z.max() - z.min()))
    bounds = ([0.0, mu_low, 1e-4 * profile.diameter], [np.inf, z.max() + 10 * profile.diameter, np.inf])
    popt, pcov = _fit(fermi, z, rho, sigma, p0, bounds)
    return _result("fermi", ("rho_c", "mu", "T_f"), popt, pcov, z, rho, sigma)


def fit_boltzmann(profile: Profile) -> FitResult:
    """Fit ρ_0·exp(−z/T_f) to a profile over the same layers as :func:`fit_fermi`."""
    mask = fit_window(profile)
    z, rho, sigma = profile.z[mask], profile.occupancy[mask], _sigma(profile, mask)
    positive = rho > 0
    if positive.sum() >= 2:
        slope, intercept = np.polyfit(z[positive], np.log(rho[positive]), 1)
        t0 = -1.0 / slope if slope < 0 else float(z.max())
        p0 = (math.exp(intercept), max(t0, 0.05 * profile.diameter))
    else:
        p0 = (float(rho.max()) or 1.0, profile.diameter)
    popt, pcov = _fit(boltzmann, z, rho, sigma, p0, ([0.0, 1e-4 * profile.diameter], [np.inf, np.inf]))
    return _result("boltzmann", ("rho_0", "T_f"), popt, pcov, z, rho, sigma)
