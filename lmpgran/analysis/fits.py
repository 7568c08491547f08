"""Fermi and Boltzmann fits of a density profile, with uncertainties and fit quality.

Fermi:      ρ(z) = ρ_c / (1 + exp((z − μ)/T_f))       (T_f = T/mg, a length in cm)
Boltzmann:  ρ(z) = ρ_0 · exp(−z/T_f)

**Estimator.**  The occupancies are counts (per Ω and per sample), so the fit is the Poisson
maximum likelihood (equivalently quasi-likelihood, or iterated Pearson least squares whose
variances come from the *model*, McCullagh & Nelder, *Generalized Linear Models*, ch. 9):
it solves Σ_i (y_i − m_i) ∂log m_i/∂θ = 0.  A layer the model expects to be empty has a model
variance as small as its model value, so its residual weighs as little as it should: an empty
layer above the surface does not pin the tail to zero (the bias of a least-squares fit whose
error bars come from the data, where an empty layer has an error bar of zero).  The estimate
does not depend on the overall scale of the variances, so no dispersion is needed for it.

**Errors.**  The counts of a run are neither Poisson nor independent: dense layers are
sub-Poissonian (a crystalline layer hardly changes), dilute ones correlated over many samples,
and layers anticorrelated with each other.  The parameter covariance is therefore the robust
("sandwich") one, A⁻¹ B A⁻¹, with A = Σ_i m_i g_i g_iᵀ (g_i = ∂log m_i/∂θ) and B the covariance
of the score Σ_i (y_i − m_i) g_i measured over the profile's blocks — the linearised jackknife
over blocks.  It holds whatever the variance of the counts and however the layers are
correlated, as long as the blocks are longer than the correlation time; with a single block it
falls back to Poisson counts of independent samples (``error_method`` says which).

**Fit quality.**  χ²_ν is Σ (y_i − m_i)² / σ_i² / (n − p).  Where a layer holds many particles
σ_i² is its block variance of the mean (at least the square of one particle in all samples, the
resolution of a mean count: a crystalline layer never changes).  In the sparse layers (mean occupancy below half the
highest) the block variance is unreliable — zero in a layer no particle visited — so there σ_i²
is at least the Poisson variance of the model, φ·m_i/(Ω·S) (S samples in all), scaled by the
statistical inefficiency φ of those layers' counts measured over the blocks (samples per
independent one).  The same rule serves every model fitted to one profile, so χ²_ν of two
models compare.
R² is unweighted.

The fit uses the layers above the floor's reach (lower edge ≥ ``Profile.floor_top``: layers the
floor sweeps through are partly filled by the floor itself) up to one layer above the highest
occupied one.  Starting values come from the data: ρ_c from the plateau, μ from the half-height
crossing, T_f from the 25 %–75 % width.  The estimator's bias and coverage on profiles sampled
from known Fermi functions are in ``docs/estimator.md`` (``python docs/estimator.py``).

**Identification.**  Every fit is checked for parameters the profile does not determine
(:mod:`lmpgran.analysis.identification`: the Boltzmann limit of Fermi, a decay length beyond the data or
below a layer, μ above the data, a zero error); such parameters' errors are NaN and the fit's ``flags``
and ``warnings`` say why.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from lmpgran.analysis import identification
from lmpgran.analysis.profiles import Profile
from lmpgran.errors import FitError

#: Smallest model occupancy evaluated (keeps logarithms finite far in a tail).
_TINY = 1e-300


@dataclass(frozen=True)
class FitResult:
    """Outcome of one fit.

    Attributes
    ----------
    model : {"fermi", "boltzmann"}
    params : dict of str → float
        Fermi: ``rho_c``, ``mu`` (cm), ``T_f`` (cm); Boltzmann: ``rho_0``, ``T_f`` (cm).
    errors : dict of str → float
        One-sigma uncertainties of ``params`` within this run (see ``error_method``).
    r_squared : float
        1 − SS_res/SS_tot over the fitted layers (unweighted).
    chi2_reduced : float
        χ² per degree of freedom: block variances, floored in sparse layers (module docstring).
    n_points : int
        Layers fitted.
    z_range : tuple of float
        Lowest and highest fitted z in cm.
    error_method : str
        ``"sandwich over K blocks"`` (the robust covariance from the blocks' scores) or
        ``"poisson"`` (one block: independent Poisson samples assumed).
    n_blocks : int
        Blocks behind the errors.
    dispersion : float
        φ, block variance of the sparse layers' counts over their Poisson variance: the number of
        samples per independent one (1 with one block).
    flags : tuple of str
        :class:`~lmpgran.analysis.identification.FitFlag` values: why some parameters are not determined
        (their ``errors`` are then NaN); empty when all are.
    warnings : tuple of str
        One line per flag, saying what it means for this fit.
    held : tuple of str
        Parameters held fixed (μ of a held-μ Fermi fit).
    """

    model: str
    params: dict
    errors: dict
    r_squared: float
    chi2_reduced: float
    n_points: int
    z_range: tuple
    error_method: str = "sandwich"
    n_blocks: int = 1
    dispersion: float = 1.0
    flags: tuple = ()
    warnings: tuple = ()
    held: tuple = ()

    @property
    def identified(self) -> bool:
        """Whether every parameter is determined (no flag)."""
        return not self.flags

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
            "errors": {name: (e if math.isfinite(e) else None) for name, e in self.errors.items()},  # null: not determined
            "error_method": self.error_method,
            "n_blocks": self.n_blocks,
            "dispersion": self.dispersion,
            "r_squared": self.r_squared,
            "chi2_reduced": self.chi2_reduced,
            "n_points": self.n_points,
            "z_range_cm": list(self.z_range),
            "flags": list(self.flags),
            "warnings": list(self.warnings),
            "held": list(self.held),
        }


def fermi(z, rho_c, mu, t_f):
    """ρ_c / (1 + exp((z − μ)/T_f)), overflow-safe."""
    x = np.clip((np.asarray(z, dtype=float) - mu) / t_f, -700.0, 700.0)
    return rho_c / (1.0 + np.exp(x))


def boltzmann(z, rho_0, t_f):
    """ρ_0 · exp(−z/T_f), overflow-safe."""
    return rho_0 * np.exp(np.clip(-np.asarray(z, dtype=float) / t_f, -700.0, 700.0))


def _fermi_log_gradient(z, rho_c, mu, t_f):
    """∂log m/∂(ρ_c, μ, T_f) of the Fermi model, shape (n, 3); finite however deep the tail."""
    x = (z - mu) / t_f
    upper = 0.5 * (1.0 + np.tanh(0.5 * np.clip(x, -700.0, 700.0)))  # 1 − f/ρ_c, the empty fraction
    return np.stack([np.full_like(z, 1.0 / rho_c), upper / t_f, upper * x / t_f], axis=1)


def _boltzmann_log_gradient(z, rho_0, t_f):
    """∂log m/∂(ρ_0, T_f) of the Boltzmann model, shape (n, 2)."""
    return np.stack([np.full_like(z, 1.0 / rho_0), z / t_f**2], axis=1)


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


@dataclass(frozen=True)
class _Data:
    """The fitted layers of a profile: heights, mean occupancies and block occupancies."""

    z: np.ndarray
    y: np.ndarray
    blocks: np.ndarray
    samples: int
    columns: int

    @classmethod
    def of(cls, profile: Profile):
        mask = fit_window(profile)
        samples = profile.samples_per_block * max(profile.n_blocks, 1)
        return cls(profile.z[mask], profile.occupancy[mask], profile.occupancy_blocks[:, mask], samples, profile.columns)

    @property
    def n_blocks(self):
        return self.blocks.shape[0]

    def sparse(self):
        """Layers holding at most half the highest mean occupancy (Poisson-like counts)."""
        return self.y <= 0.5 * self.y.max()

    def block_variance(self):
        """Variance of each layer's mean occupancy from the block spread (zeros with one block)."""
        if self.n_blocks < 2:
            return np.zeros_like(self.y)
        return self.blocks.var(axis=0, ddof=1) / self.n_blocks

    def dispersion(self):
        """φ: block variance of the sparse layers' mean occupancies over their Poisson variance, pooled."""
        if self.n_blocks < 2:
            return 1.0
        layers = self.sparse() & (self.y > 0)
        if not layers.any():
            layers = self.y > 0
        poisson = self.y[layers].sum() / (self.columns * self.samples)
        return float(self.block_variance()[layers].sum() / poisson) if poisson > 0 else 1.0


def _deviance_residuals(y, m):
    """Signed square roots of the Poisson deviance terms 2·(y·log(y/m) − (y − m))."""
    with np.errstate(divide="ignore", invalid="ignore"):
        term = np.where(y > 0, y * np.log(np.where(y > 0, y, 1.0) / m), 0.0) - (y - m)
    return np.sign(y - m) * np.sqrt(np.clip(2.0 * term, 0.0, None))


def _maximise_likelihood(model: Callable, data: _Data, p0, bounds, name):
    """Poisson maximum likelihood of ``model(z, *θ)`` (the deviance minimised), within ``bounds``."""
    lo, hi = (np.asarray(b, dtype=float) for b in bounds)
    start = np.clip(np.asarray(p0, dtype=float), lo + 1e-12 * np.maximum(np.abs(lo), 1.0),
                    np.where(np.isfinite(hi), hi * (1 - 1e-12), np.inf))
    scale = math.sqrt(data.columns * data.samples)  # residuals in units of counts

    def residuals(theta):
        return scale * _deviance_residuals(data.y, np.maximum(model(data.z, *theta), _TINY))

    try:
        solution = least_squares(residuals, start, bounds=(lo, hi), x_scale="jac", method="trf", max_nfev=5000,
                                 xtol=1e-12, ftol=1e-12, gtol=1e-12)
    except (ValueError, np.linalg.LinAlgError) as err:
        raise FitError(f"{name} fit failed: {err}") from None
    if not np.all(np.isfinite(solution.x)) or solution.status <= 0:
        raise FitError(f"{name} fit failed: {solution.message}")
    return solution.x


def _covariance(data: _Data, m, gradient):
    """Sandwich covariance A⁻¹ B A⁻¹ of the parameters (module docstring), and its method's name."""
    fisher = gradient.T @ (m[:, None] * gradient)  # A, per unit variance scale
    try:
        bread = np.linalg.pinv(fisher, rcond=1e-13)
    except np.linalg.LinAlgError as err:
        raise FitError(f"parameter covariance failed: {err}") from None
    k = data.n_blocks
    if k < 2:
        return bread / (data.columns * data.samples), "poisson"
    scores = (data.blocks - data.y) @ gradient  # (K, p): each block's score about the mean
    meat = scores.T @ scores / ((k - 1) * k)
    return bread @ meat @ bread, f"sandwich over {k} blocks"


def _chi2_reduced(data: _Data, m, n_params, dispersion):
    """χ²_ν with block variances, floored by φ·m/(Ω·S) in the sparse layers (module docstring)."""
    resolution = 1.0 / (data.columns * data.samples)  # one particle in all samples
    poisson = dispersion * np.maximum(m, _TINY) * resolution
    dense = np.maximum(data.block_variance(), resolution**2)  # a layer that never changed: its resolution
    variance = np.where(data.sparse(), np.maximum(data.block_variance(), poisson), dense)
    dof = max(data.y.size - n_params, 1)
    return float(np.sum((data.y - m) ** 2 / variance) / dof)


def _r_squared(y, m):
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    return 1.0 - float(np.sum((y - m) ** 2)) / ss_tot if ss_tot > 0 else float("nan")


def _result(model_name, names, theta, cov, data: _Data, m, n_params, method, diameter, held=()):
    errors = dict(zip(names, (float(e) for e in np.sqrt(np.clip(np.diag(cov), 0.0, None)))))
    params = {n: float(v) for n, v in zip(names, theta)}
    z_range = (float(data.z.min()), float(data.z.max()))
    found = identification.diagnose(model_name, params, errors, z_range, diameter, held)
    for undetermined in found.values():
        errors.update(dict.fromkeys(undetermined, math.nan))
    warnings = tuple(identification.describe(flag, found[flag], model_name, params, z_range, diameter) for flag in found)
    return FitResult(model_name, params, errors, _r_squared(data.y, m), _chi2_reduced(data, m, n_params, data.dispersion()),
                     int(data.z.size), z_range, method, int(data.n_blocks), data.dispersion(),
                     tuple(flag.value for flag in found), warnings, tuple(held))


def fit_fermi(profile: Profile, mu: float | None = None) -> FitResult:
    """Fit ρ_c/(1 + exp((z − μ)/T_f)) to a profile; see the module docstring.

    Parameters
    ----------
    profile : lmpgran.analysis.profiles.Profile
    mu : float or None
        None: μ is fitted (three parameters).  A number (cm): μ is held there and only ρ_c
        and T_f are fitted, as the paper fits with μ = μ0·D; ``params["mu"]`` is then that
        number with error 0, and χ²_ν counts two parameters.

    Returns
    -------
    FitResult

    Raises
    ------
    FitError
        Too few layers above the floor, an empty profile, or no convergence.
    """
    data = _Data.of(profile)
    rho_c0, mu0, t0 = fermi_start(data.z, data.y, profile.diameter)
    t_low = 1e-4 * profile.diameter
    if mu is not None:
        def fermi_at_mu(z, rho_c, t_f):
            return fermi(z, rho_c, mu, t_f)

        rho_c, t_f = _maximise_likelihood(fermi_at_mu, data, (rho_c0, t0), ([1e-12, t_low], [np.inf, np.inf]), "fermi")
        theta = np.array([rho_c, mu, t_f])
        gradient = _fermi_log_gradient(data.z, *theta)[:, [0, 2]]
        m = fermi(data.z, *theta)
        cov2, method = _covariance(data, m, gradient)
        cov = np.zeros((3, 3))
        cov[np.ix_([0, 2], [0, 2])] = cov2  # μ is held: no variance
        return _result("fermi", ("rho_c", "mu", "T_f"), theta, cov, data, m, 2, method, profile.diameter, ("mu",))
    # μ may go far below the fitted layers, so that the fit can reach its Boltzmann limit (μ → −∞ with
    # ρ_c·exp(μ/T_f) fixed) on a dilute profile: 20 times the fitted height range below them.
    span = data.z.max() - data.z.min()
    mu_low = data.z.min() - max(10 * profile.diameter, 20 * span)
    bounds = ([1e-12, mu_low, t_low], [np.inf, data.z.max() + 10 * profile.diameter, np.inf])
    theta = _maximise_likelihood(fermi, data, (rho_c0, mu0, t0), bounds, "fermi")
    m = fermi(data.z, *theta)
    cov, method = _covariance(data, m, _fermi_log_gradient(data.z, *theta))
    return _result("fermi", ("rho_c", "mu", "T_f"), theta, cov, data, m, 3, method, profile.diameter)


def fit_boltzmann(profile: Profile) -> FitResult:
    """Fit ρ_0·exp(−z/T_f) to a profile over the same layers as :func:`fit_fermi`, by the same estimator."""
    data = _Data.of(profile)
    positive = data.y > 0
    if positive.sum() >= 2:
        slope, intercept = np.polyfit(data.z[positive], np.log(data.y[positive]), 1)
        t0 = -1.0 / slope if slope < 0 else float(data.z.max())
        p0 = (math.exp(min(intercept, 700.0)), max(t0, 0.05 * profile.diameter))
    else:
        p0 = (float(data.y.max()) or 1.0, profile.diameter)
    theta = _maximise_likelihood(boltzmann, data, p0, ([1e-300, 1e-4 * profile.diameter], [np.inf, np.inf]),
                                 "boltzmann")
    m = boltzmann(data.z, *theta)
    cov, method = _covariance(data, m, _boltzmann_log_gradient(data.z, *theta))
    return _result("boltzmann", ("rho_0", "T_f"), theta, cov, data, m, 2, method, profile.diameter)


def block_estimates(profile: Profile, fit: FitResult) -> np.ndarray:
    """Each block's parameters linearised about the fit: θ̂ + A⁻¹·s_b, shape (n_blocks, p) in ``fit.params`` order.

    s_b is block b's score about the mean profile and A the Fisher matrix (module docstring): the
    values the fit would give on block b alone, to first order.  Their mean is θ̂ and the standard
    error of that mean is the sandwich error, so a series of them over the run's blocks carries the
    run's drift (:mod:`lmpgran.analysis.stationarity`).
    A parameter held fixed (μ of a held-μ fit) stays at its value.
    """
    data = _Data.of(profile)
    theta = np.array(list(fit.params.values()), dtype=float)
    if fit.model == "fermi":
        gradient = _fermi_log_gradient(data.z, *theta)
    else:
        gradient = _boltzmann_log_gradient(data.z, *theta)
    free = np.array([name not in fit.held for name in fit.params])
    g = gradient[:, free]
    m = np.maximum(fit.predict(data.z), _TINY)
    fisher = g.T @ (m[:, None] * g)
    scores = (data.blocks - data.y) @ g  # (K, p_free)
    out = np.tile(theta, (data.n_blocks, 1))
    out[:, free] += scores @ np.linalg.pinv(fisher, rcond=1e-13).T
    return out
