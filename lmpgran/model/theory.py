"""The paper's equations, as pure functions of floats or numpy arrays (cgs units).

Equation numbers follow Quinn & Hong, *Fermi statistics of weakly excited granular
materials in a vibrating bed*.  What depends on the floor's motion is its
:class:`~lmpgran.model.waveforms.Waveform`'s; nothing else of lmpgran is imported here.

Jump heights are returned either in units of ``g/ω²`` (the dimensionless
``H0(Γ)`` of eq. 1a) or in cm (``*_cm`` functions).  Two closed forms are offered
by name, because the paper does not settle which one ``H0`` means:

``"takeoff"``
    apex of a completely inelastic ball above its take-off point,
    ``H0 = (Γ² − 1)/2``;
``"plate_mean"``
    apex above the plate's mean position, ``H0 = (Γ² + 1)/2``.

Both assume one flight per cycle, which holds for Γ ≲ 3.3 only.  For a triangle plate
(constant speed 2Γ/π in units of g/ω, reversing at the turning points) the ball leaves at
the top with the plate's upward speed: ``H0 = 2Γ²/π²`` above the take-off point and
``Γ + 2Γ²/π²`` above the plate's mean.  :func:`integrated_jump` integrates the ball's motion
over many cycles instead, which stays right where the one-flight-per-cycle orbit is lost.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lmpgran.model import waveforms
from lmpgran.model.waveforms import JUMP_REFERENCES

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


def amplitude_over_diameter(gamma, diameter, frequency, gravity):
    """A/D = Γ g / (ω² D), the plate amplitude in particle diameters."""
    return amplitude(gamma, frequency, gravity) / diameter


def jump_height(gamma, reference="takeoff", waveform="sine"):
    """Closed-form jump height H0(Γ) of a completely inelastic ball, in units of g/ω².

    Parameters
    ----------
    gamma : float or array
        Γ (below 1 a ball on a sine plate never leaves it and H0 = 0).
    reference : {"takeoff", "plate_mean"}
        Height measured above the take-off point, or above the plate's mean.
    waveform : {"sine", "triangle"}
        The plate's motion (:data:`lmpgran.model.waveforms.WAVEFORMS`).  Sine: take-off where
        Γ sin φ = 1 with speed sqrt(Γ² − 1), so (Γ² ∓ 1)/2.  Triangle: take-off at the top (height Γ)
        with speed 2Γ/π, so 2Γ²/π² (+ Γ).
    """
    if reference not in JUMP_REFERENCES:
        raise ValueError(f"reference = {reference!r}: must be one of {JUMP_REFERENCES}")
    h = waveforms.waveform(waveform).jump_height(gamma, reference)
    return float(h) if np.ndim(gamma) == 0 else h


@dataclass(frozen=True)
class JumpApexes:
    """Apexes of a completely inelastic ball on a vibrating plate, from integrating its motion.

    Heights are in units of g/ω² (multiply by g/ω² for cm).

    Attributes
    ----------
    gamma : float
    waveform : str
    max_above_mean, mean_above_mean : float
        Largest and mean apex above the plate's mean position.
    max_above_takeoff, mean_above_takeoff : float
        Largest and mean rise above the point of take-off.
    flights_per_cycle : float
        Flights per plate cycle (1 on the one-flight-per-cycle orbit).
    flights : int
        Flights counted (after the transient).
    """

    gamma: float
    waveform: str
    max_above_mean: float
    mean_above_mean: float
    max_above_takeoff: float
    mean_above_takeoff: float
    flights_per_cycle: float
    flights: int


def _landing(tau0, z0, v0, gamma, plate: waveforms.Waveform, step=2e-3):
    """Phase at which a ball thrown at τ0 from z0 with speed v0 meets the plate again."""
    from scipy.optimize import brentq

    def gap(s):
        return z0 + v0 * s - 0.5 * s * s - plate.plate(tau0 + s, gamma)[0]

    horizon = v0 + math.sqrt(v0 * v0 + 2 * (z0 + gamma)) + 1.0  # by then it is below the plate's lowest point
    s = np.arange(step, horizon + step, step)
    g = gap(s)
    below = np.flatnonzero(g <= 0.0)
    if below.size == 0:
        raise RuntimeError(f"no landing found for Γ = {gamma}")
    k = below[0]
    lo = s[k - 1] if k > 0 else 0.5 * step
    return tau0 + brentq(gap, lo, s[k], xtol=1e-13)


def integrated_jump(gamma, waveform="sine", flights=400, transient=100):
    """Apexes of a completely inelastic ball on a sine or triangle plate, by integrating its motion.

    The ball rides the plate until the plate accelerates downward faster than g (sine:
    Γ sin φ > 1; triangle: at the top), flies freely, and sticks where it lands (taking the
    plate's velocity); if the plate is then accelerating downward faster than g it leaves at
    once.  Flight by flight, exactly (the landing is a root of the gap between parabola and
    plate).  Below Γ ≈ 3.3 (sine) this gives the closed forms of :func:`jump_height`; above,
    the orbit has several flights per cycle or flights longer than a cycle, and the largest
    and mean apex differ.

    Parameters
    ----------
    gamma : float
        Γ = Aω²/g.
    waveform : {"sine", "triangle"}
    flights : int
        Flights counted.
    transient : int
        Flights left out first.

    Returns
    -------
    JumpApexes
    """
    plate = waveforms.waveform(waveform)
    if plate.never_leaves(gamma):
        return JumpApexes(float(gamma), waveform, 0.0, 0.0, 0.0, 0.0, 0.0, 0)
    tau = plate.next_takeoff(0.0, gamma)
    first, apex_mean, apex_rise = None, [], []
    for n in range(transient + flights):
        if n == transient:
            first = tau
        z0 = float(plate.plate(tau, gamma)[0])
        v0 = plate.takeoff_speed(tau, gamma)
        rise = 0.5 * v0 * v0 if v0 > 0 else 0.0
        if n >= transient:
            apex_mean.append(z0 + rise)
            apex_rise.append(rise)
        landed = _landing(tau, z0, v0, gamma, plate)
        tau = plate.next_takeoff(landed, gamma)
    cycles = (tau - first) / (2 * math.pi)
    return JumpApexes(float(gamma), waveform, float(max(apex_mean)), float(np.mean(apex_mean)), float(max(apex_rise)),
                      float(np.mean(apex_rise)), flights / cycles, flights)


def jump_height_cm(gamma, frequency, gravity, reference="takeoff", waveform="sine"):
    """Closed-form jump height in cm: (g/ω²)·H0(Γ); see :func:`jump_height`."""
    omega = angular_frequency(frequency)
    return gravity / omega**2 * jump_height(gamma, reference, waveform)


def fermi_temperature_eq1a(gamma, diameter, frequency, gravity, reference="takeoff", alpha=1.0, waveform="sine"):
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
    waveform : {"sine", "triangle"}
        The floor's motion, which sets H0(Γ).
    """
    h_cm = jump_height_cm(gamma, frequency, gravity, reference, waveform)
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


def fermi_centre_of_mass(mu, t_f):
    """Centre of mass of a Fermi profile ρ(z) ∝ 1/(1 + exp((z − μ)/T_f)) over z ≥ 0, in cm.

    The paper's check of eq. 2a (section III.3): Δz computed from the Fermi profile itself,
    with a constant μ or with each run's fitted μ.  Closed form with the dilogarithm,
    ∫z f dz = −T² Li₂(−e^{μ/T}) and ∫f dz = T ln(1 + e^{μ/T}); at T_f = 0 it is μ/2.
    """
    from scipy.integrate import quad

    mu, t_f = float(mu), float(t_f)
    if t_f <= 0:
        return 0.5 * mu
    upper = max(mu, 0.0) + 60.0 * t_f  # beyond, the occupancy is below e⁻⁶⁰

    def occupancy(z):
        return 0.5 * (1.0 - math.tanh(0.5 * (z - mu) / t_f))  # = 1/(1 + e^{(z−μ)/T}), overflow-free

    points = [mu] if 0.0 < mu < upper else None
    mass = quad(occupancy, 0.0, upper, points=points, limit=200)[0]
    moment = quad(lambda z: z * occupancy(z), 0.0, upper, points=points, limit=200)[0]
    return moment / mass if mass > 0 else t_f  # μ far below the floor: a Boltzmann tail, mean height T_f
