"""Whether a fit's parameters are determined by the profile it was fitted to: flags, and what each means.

A maximum-likelihood fit always returns numbers; these checks say when some of them are not
measurements.  Each flag (:class:`FitFlag`) names the parameters it leaves undetermined; their errors
become NaN (never a printed ±0), the flags go into ``fit.json``, the tables (``Fermi flags``,
``Boltzmann flags``) and one warning line each.

``boltzmann-limit``   Fermi with μ more than :data:`BOLTZMANN_REACH` T_f below the lowest fitted layer:
                      over the data ρ_c/(1 + e^{(z−μ)/T_f}) = ρ_c·e^{μ/T_f}·e^{−z/T_f} to within
                      e^{−5} = 0.7 %, so only T_f and the product ρ_c·e^{μ/T_f} are determined —
                      the profile is a Boltzmann one (a dilute gas), μ and ρ_c are not.
``beyond-data``       a decay length T_f longer than the fitted layers' height range: the profile is
                      flat over the data, T_f (and with Fermi μ, ρ_c) not determined.
``below-resolution``  T_f below :data:`RESOLUTION` of a layer width: the profile is a step between two
                      layers, and every T_f that small fits it alike.
``mu-above-data``     Fermi with μ above the highest fitted layer: the profile never falls off.
``zero-error``        a zero (below 1e-9 of its value) or non-finite error of a fitted parameter no other
                      flag explains: the fit failed to measure it.
"""

from __future__ import annotations

import math
from enum import Enum

#: μ this many T_f below the lowest fitted layer: the Boltzmann limit.
BOLTZMANN_REACH = 5.0
#: T_f below this fraction of the layer width: not resolved.
RESOLUTION = 0.1
#: An error below this fraction of its value is zero (numerically).
_ZERO = 1e-9


class FitFlag(str, Enum):
    """A reason some parameters of a fit are not determined (the value is the flag's name in tables and JSON)."""

    BOLTZMANN_LIMIT = "boltzmann-limit"
    BEYOND_DATA = "beyond-data"
    BELOW_RESOLUTION = "below-resolution"
    MU_ABOVE_DATA = "mu-above-data"
    ZERO_ERROR = "zero-error"


def diagnose(model: str, params: dict, errors: dict, z_range: tuple, diameter: float,
             held: tuple = ()) -> dict[FitFlag, tuple[str, ...]]:
    """The flags of one fit and the parameters each leaves undetermined.

    Parameters
    ----------
    model : {"fermi", "boltzmann"}
    params, errors : dict of str to float
        The fit's values and one-sigma errors (cm for lengths).
    z_range : (float, float)
        Lowest and highest fitted layer heights, cm.
    diameter : float
        Layer width, cm.
    held : tuple of str
        Parameters held fixed (not checked for their error).

    Returns
    -------
    dict of FitFlag to tuple of str
        In the order of :class:`FitFlag`; empty when every parameter is determined.
    """
    t_f = params["T_f"]
    low, high = z_range
    free = tuple(name for name in params if name not in held)
    found: dict[FitFlag, tuple[str, ...]] = {}
    if model == "fermi" and "mu" not in held and (low - params["mu"]) > BOLTZMANN_REACH * t_f:
        found[FitFlag.BOLTZMANN_LIMIT] = ("rho_c", "mu")
    if t_f > high - low:
        found[FitFlag.BEYOND_DATA] = free
    if t_f < RESOLUTION * diameter:
        found[FitFlag.BELOW_RESOLUTION] = ("T_f",)
    if model == "fermi" and "mu" not in held and params["mu"] > high:
        found[FitFlag.MU_ABOVE_DATA] = ("mu",)
    explained = {name for names in found.values() for name in names}
    zero = tuple(name for name in free if name not in explained
                 and not (math.isfinite(errors[name]) and errors[name] > _ZERO * abs(params[name])))
    if zero:
        found[FitFlag.ZERO_ERROR] = zero
    return found


def describe(flag: FitFlag, names: tuple, model: str, params: dict, z_range: tuple, diameter: float) -> str:
    """One line saying what ``flag`` (leaving ``names`` undetermined) means for this fit, with its numbers
    (lengths in the profile's unit).
    """
    t_f, (low, high) = params["T_f"], z_range
    name = model.capitalize()
    if flag is FitFlag.BOLTZMANN_LIMIT:
        product = params["rho_c"] * math.exp(max(min(params["mu"] / t_f, 700.0), -700.0))
        return (f"{name} fit at its Boltzmann limit: μ = {params['mu']:.4g} lies {(low - params['mu']) / t_f:.3g} T_f "
                f"below the data, so only T_f = {t_f:.4g} and ρ_c·e^(μ/T_f) = {product:.4g} are determined, "
                "not μ or ρ_c (a dilute, Boltzmann profile)")
    if flag is FitFlag.BEYOND_DATA:
        return (f"{name} fit failed: its decay length T_f = {t_f:.4g} exceeds the data's height range "
                f"{high - low:.4g} (a flat profile): T_f is not determined")
    if flag is FitFlag.BELOW_RESOLUTION:
        return (f"{name} fit failed: T_f = {t_f:.4g} is below {RESOLUTION:g} of the layer width {diameter:.4g} "
                "(a step between two layers): T_f is not resolved")
    if flag is FitFlag.MU_ABOVE_DATA:
        return (f"{name} fit failed: μ = {params['mu']:.4g} lies above the highest fitted layer {high:.4g} "
                "(the profile never falls off): μ is not determined")
    return (f"{name} fit failed: the error of {', '.join(names)} came out zero or not finite, so "
            f"{'it is' if len(names) == 1 else 'they are'} not determined")
