"""The paper's equations, as pure functions of floats or numpy arrays (cgs units).

Equation numbers follow Quinn & Hong, *Fermi statistics of weakly excited granular
materials in a vibrating bed*.  Nothing here imports another lmpgran module.

Jump heights are returned either in units of ``g/ω²`` (the dimensionless
``H0(Γ)`` of eq. 1a) or in cm (``*_cm`` functions).  Two closed forms are offered
by name, because the paper does not settle which one ``H0`` means:

``"takeoff"``
    apex of a completely inelastic ball above its take-off point,
    ``H0 = (Γ² − 1)/2``;
``"plate_mean"``
    apex above the plate's mean position, ``H0 = (Γ² + 1)/2``.

Both assume one flight per cycle, which holds for Γ ≲ 3.3 only.
"""

from __future__ import annotations

import math

import numpy as np

JUMP_REFERENCES = ("takeoff", "plate_mean")

#: Γ above which the one-flight-per-cycle orbit of a completely inelastic ball
#: on a sine plate is lost; closed-form jump heights are flagged above it.
GAMMA_SINGLE_FLIGHT_MAX = 3.3


def angular_frequency(frequency):
    """ω = 2πf in s⁻¹ for a frequency ``f`` in Hz."""
    return 2.0 * math.pi * frequency


def amplitude(gamma, frequency, gravity):
    """Plate amplitude A = Γ g / ω² in cm.

    Parameters
    ----------
    gamma : float or array
        Dimensionless acceleration Γ = Aω²/g.
    frequency : float
        Vibration frequency f in Hz.
    gravity : float
        g in cm/s².
    """
    omega = angular_frequency(frequency)
    return gamma * gravity / omega**2


def jump_height(gamma, reference="takeoff"):
    """Closed-form jump height H0(Γ) of a completely inelastic ball, in units of g/ω².

    Parameters
    ----------
    gamma : float or array
        Γ ≥ 1 (below 1 the ball never leaves the plate and H0 = 0).
    reference : {"takeoff", "plate_mean"}
        Height measured above the take-off point, or above the plate's mean.
    """
    if reference not in JUMP_REFERENCES:
        raise ValueError(f"reference = {reference!r}: must be one of {JUMP_REFERENCES}")
    g2 = np.asarray(gamma, dtype=float) ** 2
    flying = g2 > 1.0
    if reference == "takeoff":
        h = np.where(flying, (g2 - 1.0) / 2.0, 0.0)
    else:
        h = np.where(flying, (g2 + 1.0) / 2.0, 0.0)
    return float(h) if np.ndim(gamma) == 0 else h


def jump_height_cm(gamma, frequency, gravity, reference="takeoff"):
    """Closed-form jump height in cm: (g/ω²)·H0(Γ); see :func:`jump_height`."""
    omega = angular_frequency(frequency)
    return gravity / omega**2 * jump_height(gamma, reference)


def fermi_temperature_eq1a(gamma, diameter, frequency, gravity, reference="takeoff", alpha=1.0):
    """Eq. (1a): T/mg = (1/π)·sqrt(6·D·(g·H0(Γ)/ω²)/α), in cm.

    Parameters
    ----------
    gamma : float or array
        Γ.
    diameter : float
        D in cm.
    frequency, gravity : float
        f in Hz and g in cm/s².
    reference : {"takeoff", "plate_mean"}
        Which closed-form H0 to use (see module docstring).
    alpha : float
        The paper's fudge factor α (1 for eq. 1a).
    """
    h_cm = jump_height_cm(gamma, frequency, gravity, reference)
    return np.sqrt(6.0 * diameter * h_cm / alpha) / math.pi


def fermi_temperature_eq1b(mean_jump_height_cm, diameter, alpha=64.0 / 5.0):
    """Eq. (1b): T/mg = (1/π)·sqrt(6·D·h̄0/α) with a measured jump height h̄0 in cm."""
    return np.sqrt(6.0 * diameter * np.asarray(mean_jump_height_cm, dtype=float) / alpha) / math.pi


def com_rise_eq2a(t_f, diameter, mu0):
    """Eq. (2a): Δz = z(T) − z(0) = (π²/6)·T_f²/(D·μ0), in cm (T_f in cm)."""
    return math.pi**2 / 6.0 * np.asarray(t_f, dtype=float) ** 2 / (diameter * mu0)


def com_fluctuation_eq2b(t_f, diameter, mu0):
    """Eq. (2b): ⟨(Δz)²⟩ = (π²/3)·(T_f/D)³·D²/μ0², in cm² (T_f in cm)."""
    return math.pi**2 / 3.0 * (np.asarray(t_f, dtype=float) / diameter) ** 3 * diameter**2 / mu0**2


def fermi_criterion(mu0, diameter, gamma, amplitude_cm):
    """The validity criterion R = μ0·D/(Γ·A) (Fermi statistics need R ≫ 1)."""
    return mu0 * diameter / (gamma * amplitude_cm)
