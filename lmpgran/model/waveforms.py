"""The floor's motions, as registered strategies: one :class:`Waveform` per value of ``StatePoint.waveform``.

A waveform holds everything that depends on how the floor moves:

* the floor of a run: its position, velocity and acceleration at phase ωt (0 at the start of the
  vibration, the floor at its rest position), its mean, and where a floor moved by the midpoint
  rule is after some steps;
* the paper's theory: the plate in the units of eq. 1a (heights in g/ω², speeds in g/ω, the phase
  τ counted from the plate's mean), where a ball riding it takes off, with what speed, and the
  closed-form jump height H0(Γ);
* what the input templates need, as data: the floor's position and velocity as formulas of the
  engines' variable language, whether the motion is ``A − A·cos ωt`` (an engine may then use its
  own oscillating wall), and a line describing it.

======== ============================================================ =========================
name     floor (cm above its rest position, phase φ = ωt)             H0 above take-off
======== ============================================================ =========================
sine     A − A·cos φ (mean A)                                         (Γ² − 1)/2
triangle A·(2/π)·asin(sin φ): speed 4Af, turning at ±A (mean 0)       2Γ²/π²
======== ============================================================ =========================

A new waveform is a subclass of :class:`Waveform` and a line in :data:`WAVEFORMS`.
"""

from __future__ import annotations

import abc
import math
from typing import ClassVar

import numpy as np

#: Heights H0 can be measured from: the take-off point, or the plate's mean position.
JUMP_REFERENCES = ("takeoff", "plate_mean")


class Waveform(abc.ABC):
    """One motion of the floor (a stateless strategy; see the module docstring).

    Class attributes
    ----------------
    name : str
        The ``StatePoint.waveform`` value.
    harmonic : bool
        Whether the floor moves as A − A·cos ωt (an engine may use its own oscillating wall).
    description : str
        The motion in a line, as the inputs' comments print it.
    """

    name: ClassVar[str]
    harmonic: ClassVar[bool] = False
    description: ClassVar[str]

    # -- the floor of a run (cm, s; phase φ = ωt from the start of the vibration) ------------------
    @abc.abstractmethod
    def position(self, amplitude: float, phase):
        """Floor height in cm above its rest position at phase φ = ωt (float or array, like ``phase``)."""

    @abc.abstractmethod
    def velocity(self, amplitude: float, omega: float, phase):
        """Floor velocity in cm/s at phase φ = ωt (ω in s⁻¹)."""

    @abc.abstractmethod
    def acceleration(self, amplitude: float, omega: float, phase):
        """Floor acceleration in cm/s² at phase φ = ωt (ω in s⁻¹)."""

    @abc.abstractmethod
    def mean_position(self, amplitude: float) -> float:
        """The floor's mean height in cm above its rest position."""

    def midpoint_displacement(self, amplitude: float, frequency: float, timestep: float, steps: int) -> float:
        """Where a floor moved by v((k + ½)·dt)·dt at step k is after ``steps`` steps, in cm above its rest position
        (f in Hz, dt in s).

        The default sums the steps (in chunks); a waveform may give the sum in closed form.
        """
        omega = 2.0 * math.pi * frequency
        total, chunk = 0.0, 10_000_000
        for start in range(0, steps, chunk):
            k = np.arange(start, min(steps, start + chunk), dtype=np.float64)
            total += float(np.sum(self.velocity(amplitude, omega, omega * (k + 0.5) * timestep))) * timestep
        return total

    # -- the theory (heights in g/ω², speeds in g/ω, τ from the plate's mean) --------------------
    @abc.abstractmethod
    def plate(self, tau, gamma):
        """The plate's position and velocity at phase τ, in units of g/ω² and g/ω: ``(z, v)``."""

    @abc.abstractmethod
    def next_takeoff(self, tau: float, gamma: float) -> float:
        """Earliest phase ≥ τ at which a completely inelastic ball riding the plate leaves it."""

    def takeoff_speed(self, tau: float, gamma: float) -> float:
        """The ball's upward speed (g/ω) as it leaves the plate at phase τ: the plate's, by default."""
        return float(self.plate(tau, gamma)[1])

    def never_leaves(self, gamma: float) -> bool:
        """Whether a ball on the plate never takes off at this Γ."""
        return False

    @abc.abstractmethod
    def jump_height(self, gamma, reference: str):
        """Closed-form H0(Γ) of a completely inelastic ball (one flight per cycle), in units of g/ω².

        Parameters
        ----------
        gamma : float or ndarray
        reference : {"takeoff", "plate_mean"}
            Above the take-off point, or above the plate's mean position.
        """

    # -- what the input templates need ---------------------------------------------------------------
    @abc.abstractmethod
    def position_formula(self, amplitude: float, period: float) -> str:
        """The floor's height (cm above rest) as an equal-style variable of the engines' input language, of
        ``step`` and ``dt``.
        """

    @abc.abstractmethod
    def velocity_formula(self, amplitude: float, frequency: float, time: str) -> str:
        """The floor's velocity (cm/s) at the time ``time`` (an expression of the input language, in s)."""


class Sine(Waveform):
    """The floor at A − A·cos ωt: lowest (its rest position) at t = 0, mean A."""

    name = "sine"
    harmonic = True
    description = "y = A - A cos(omega t), lowest (= rest position) at t = 0, mean A"

    def position(self, amplitude, phase):
        return amplitude - amplitude * np.cos(phase)

    def velocity(self, amplitude, omega, phase):
        return amplitude * omega * np.sin(phase)

    def acceleration(self, amplitude, omega, phase):
        return amplitude * omega**2 * np.cos(phase)

    def mean_position(self, amplitude):
        return amplitude

    def midpoint_displacement(self, amplitude, frequency, timestep, steps):
        """A·(1 − cos nθ)·(θ/2)/sin(θ/2), θ = ω·dt: the sum in closed form (A − A·cos ωt to a relative 1e-7)."""
        theta = 2.0 * math.pi * frequency * timestep
        return amplitude * (1.0 - math.cos(steps * theta)) * (theta / 2.0) / math.sin(theta / 2.0)

    def plate(self, tau, gamma):
        return gamma * np.sin(tau), gamma * np.cos(tau)

    def next_takeoff(self, tau, gamma):
        """Where Γ sin φ > 1: the plate accelerates downward faster than g."""
        start = math.asin(1.0 / gamma)
        if gamma * math.sin(tau) > 1.0:
            return tau
        return start + 2 * math.pi * math.ceil((tau - start) / (2 * math.pi) - 1e-12)

    def never_leaves(self, gamma):
        return gamma <= 1.0

    def jump_height(self, gamma, reference):
        """Take-off where Γ sin φ = 1 with speed sqrt(Γ² − 1): (Γ² ∓ 1)/2; 0 for Γ ≤ 1."""
        g2 = np.asarray(gamma, dtype=float) ** 2
        return np.where(g2 > 1.0, (g2 - 1.0) / 2.0 if reference == "takeoff" else (g2 + 1.0) / 2.0, 0.0)

    def position_formula(self, amplitude, period):
        return f"{amplitude}-{amplitude}*cos(2*PI*step*dt/{period})"

    def velocity_formula(self, amplitude, frequency, time):
        omega = 2.0 * math.pi * frequency
        return f"{amplitude * omega}*sin({omega}*{time})"


class Triangle(Waveform):
    """A triangle wave of amplitude A about the rest position: speed 4Af, turning at ±A."""

    name = "triangle"
    description = "a triangle wave of amplitude A about the rest position, speed 4 A f"

    def position(self, amplitude, phase):
        return amplitude * (2.0 / math.pi) * np.arcsin(np.sin(phase))

    def velocity(self, amplitude, omega, phase):
        return amplitude * omega * (2.0 / math.pi) * np.sign(np.cos(phase))

    def acceleration(self, amplitude, omega, phase):
        """0: the speed is constant between the turns (where the acceleration is a Dirac pulse)."""
        return np.zeros_like(np.asarray(phase, dtype=float))

    def mean_position(self, amplitude):
        return 0.0

    def midpoint_displacement(self, amplitude, frequency, timestep, steps):
        """The steps moving up less those moving down, times 4Af·dt (exact in integers)."""
        omega = 2.0 * math.pi * frequency
        total, chunk = 0, 10_000_000
        for start in range(0, steps, chunk):
            k = np.arange(start, min(steps, start + chunk), dtype=np.float64)
            up = np.cos(omega * (k + 0.5) * timestep) > 0
            total += 2 * int(np.count_nonzero(up)) - k.size
        return 4.0 * amplitude * frequency * timestep * total

    def plate(self, tau, gamma):
        return gamma * (2 / math.pi) * np.arcsin(np.sin(tau)), gamma * (2 / math.pi) * np.sign(np.cos(tau))

    def next_takeoff(self, tau, gamma):
        """At the top (phase π/2): the only place the plate's acceleration is below −g (it is −∞ there)."""
        start = 0.5 * math.pi
        return start + 2 * math.pi * math.ceil((tau - start) / (2 * math.pi) - 1e-12)

    def takeoff_speed(self, tau, gamma):
        """Leaving the top, the ball keeps the upward speed 2Γ/π the plate had."""
        if abs(math.cos(tau)) < 1e-9:
            return gamma * 2 / math.pi
        return super().takeoff_speed(tau, gamma)

    def jump_height(self, gamma, reference):
        """Take-off at the top (height Γ) with speed 2Γ/π: 2Γ²/π² above it, Γ + 2Γ²/π² above the mean."""
        gam = np.asarray(gamma, dtype=float)
        rise = 2.0 * gam**2 / math.pi**2
        return rise if reference == "takeoff" else rise + gam

    def position_formula(self, amplitude, period):
        return f"{amplitude}*(2/PI)*asin(sin(2*PI*step*dt/{period}))"

    def velocity_formula(self, amplitude, frequency, time):
        omega = 2.0 * math.pi * frequency
        return f"{4 * amplitude * frequency}*(2*(cos({omega}*{time})>0)-1)"


#: Waveform name → its strategy, in the order the help lists them (the first is the default).
WAVEFORMS: dict[str, Waveform] = {w.name: w for w in (Sine(), Triangle())}


def waveform(name: str) -> Waveform:
    """The waveform called ``name``.

    Raises
    ------
    ValueError
        For a name not in :data:`WAVEFORMS` (a StatePoint refuses those as a ParameterError first).
    """
    try:
        return WAVEFORMS[name]
    except KeyError:
        raise ValueError(f"waveform = {name!r}: must be one of {', '.join(WAVEFORMS)}") from None
