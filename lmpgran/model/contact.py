"""Contact models → LAMMPS ``pair_style granular`` coefficients, contact time, restitution.

Two models are offered, the same law for particle–particle and particle–wall
contacts (only the effective mass and radius differ):

``hertz`` (the paper's)
    F_n = K·δ^{3/2} − γ_n·m_eff·v_n, with K in dyn/cm^{3/2}.  LAMMPS writes the Hertz
    spring as k_N·a·δ with contact radius a = sqrt(R_eff·δ), so k_N = K/sqrt(R_eff):
    R_eff = R/2 between two equal discs, R_eff = R against a flat wall.
``hooke``
    F_n = K·δ − γ_n·m_eff·v_n, with K in dyn/cm (k_N = K).

In both, ``damping mass_velocity`` gives the damping coefficient η_n = γ_n·m_eff and
the tangential force is ``linear_nohistory``: F_t = −min(μ·F_n, x_γt·η_n·|v_t|), the
Coulomb-capped viscous friction of the paper's code.  Effective masses are m/2 between
equal discs and m against a wall (walls are infinitely heavy), so the same
coefficients give a different restitution against the floor than between discs.

The contact time t_c and normal restitution e of a head-on collision follow from
``m_eff·δ'' = −F_el(δ) − γ_n·m_eff·δ'`` with δ(0) = 0, δ'(0) = v, ending when δ returns
to 0 (LAMMPS does not clip attractive damping forces by default, so neither do we).
For ``hooke`` both have closed forms; for ``hertz`` the elastic contact time has one
(t_c = 2.9432·δ_max/v, δ_max = (5·m_eff·v²/(4K))^{2/5}) and the damped collision is
integrated numerically.  Hertzian contacts are velocity dependent: t_c ∝ v^{−1/5}.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

MODELS = ("hertz", "hooke")

#: Default normal stiffness K per model (hertz: dyn/cm^{3/2}; hooke: dyn/cm).
DEFAULT_STIFFNESS = {"hertz": 1.0e6, "hooke": 1.0e5}

#: Number of timesteps per contact time used when the timestep is chosen automatically.
STEPS_PER_CONTACT = 50
#: Fewest timesteps per contact time accepted from a user (dt ≤ t_c/20).
MIN_STEPS_PER_CONTACT = 20

_HERTZ_TC_FACTOR = 2.943_275_5  # t_c·v/δ_max for an undamped Hertz contact


@dataclass(frozen=True)
class Collision:
    """Outcome of one head-on collision.

    Attributes
    ----------
    contact_time : float
        Duration of the contact t_c in s.
    restitution : float
        Normal coefficient of restitution e = −v_out/v_in.
    max_overlap : float
        Largest overlap δ_max in cm.
    impact_speed : float
        Normal approach speed v in cm/s.
    effective_mass : float
        m_eff in g.
    """

    contact_time: float
    restitution: float
    max_overlap: float
    impact_speed: float
    effective_mass: float


@dataclass(frozen=True)
class ContactModel:
    """One granular contact law, used for particle pairs and walls alike.

    Parameters
    ----------
    name : {"hertz", "hooke"}
        Normal force law (see module docstring).
    stiffness : float
        K: dyn/cm^{3/2} for ``hertz``, dyn/cm for ``hooke``.
    damping : float
        γ_n in s⁻¹ (normal damping force γ_n·m_eff·v_n).
    tangential_damping_ratio : float
        x_γt = γ_t/γ_n, dimensionless.
    friction : float
        Coulomb coefficient μ capping the tangential force.
    """

    name: str
    stiffness: float
    damping: float
    tangential_damping_ratio: float
    friction: float

    # -- LAMMPS coefficients ---------------------------------------------------------
    def lammps_normal_stiffness(self, effective_radius):
        """k_N for LAMMPS: K/sqrt(R_eff) for hertz (R_eff in cm), K for hooke."""
        if self.name == "hertz":
            return self.stiffness / math.sqrt(effective_radius)
        return self.stiffness

    def lammps_coeffs(self, effective_radius):
        """The ``pair_coeff``/``fix wall/gran granular`` arguments for one contact kind.

        Parameters
        ----------
        effective_radius : float
            R_eff in cm: R/2 for two equal discs, R for a disc against a flat wall.

        Returns
        -------
        str
            e.g. ``"hertz 4.47e+06 500 damping mass_velocity tangential linear_nohistory 0.5 0.5"``.
        """
        k_n = self.lammps_normal_stiffness(effective_radius)
        return (
            f"{self.name} {k_n!r} {self.damping!r} damping mass_velocity "
            f"tangential linear_nohistory {self.tangential_damping_ratio!r} {self.friction!r}"
        )

    def static_friction_coeffs(self, effective_radius, load):
        """:meth:`lammps_coeffs` with Coulomb friction on a tangential spring (``linear_history``), which holds
        shear at rest: the relaxation's contact when a run asks for ``relax_friction = "static"``.

        Parameters
        ----------
        effective_radius : float
            R_eff in cm.
        load : float
            A typical normal force in dyn (the weight on the bottom layer): the spring is k_t = (2/7)·dF_el/dδ
            at the overlap where the elastic force equals it (the ratio of a Hookean contact's tangential to
            normal stiffness), softer than the normal contact, so the timestep that resolves that resolves it.

        Returns
        -------
        str
            e.g. ``"hertz 4.47e+06 500 damping mass_velocity tangential linear_history 1.5e+04 0.5 0.5"``.
        """
        if self.name == "hertz":
            overlap = (load / self.stiffness) ** (2.0 / 3.0)
            normal_stiffness = 1.5 * self.stiffness * math.sqrt(overlap)
        else:
            normal_stiffness = self.stiffness
        k_t = 2.0 / 7.0 * normal_stiffness
        normal = self.lammps_coeffs(effective_radius).split(" tangential ")[0]
        return f"{normal} tangential linear_history {k_t!r} {self.tangential_damping_ratio!r} {self.friction!r}"

    # -- collision properties --------------------------------------------------------
    def elastic_force(self, overlap):
        """Elastic normal force in dyn for an overlap δ ≥ 0 in cm."""
        overlap = np.maximum(overlap, 0.0)
        return self.stiffness * overlap**1.5 if self.name == "hertz" else self.stiffness * overlap

    def collision(self, effective_mass, impact_speed):
        """Contact time, restitution and largest overlap of a head-on collision.

        Parameters
        ----------
        effective_mass : float
            m_eff in g (m/2 for two equal discs, m against a wall).
        impact_speed : float
            Normal approach speed v > 0 in cm/s.

        Returns
        -------
        Collision
        """
        if self.name == "hooke":
            return self._hooke_collision(effective_mass, impact_speed)
        return self._integrated_collision(effective_mass, impact_speed)

    def elastic_contact_time(self, effective_mass, impact_speed):
        """Contact time in s without damping (closed form for both models)."""
        if self.name == "hooke":
            return math.pi * math.sqrt(effective_mass / self.stiffness)
        delta_max = (5.0 * effective_mass * impact_speed**2 / (4.0 * self.stiffness)) ** 0.4
        return _HERTZ_TC_FACTOR * delta_max / impact_speed

    def _hooke_collision(self, m_eff, v):
        omega0_sq = self.stiffness / m_eff
        beta = self.damping / 2.0
        if beta**2 >= omega0_sq:
            raise ValueError(
                f"damping = {self.damping!r} s⁻¹: overdamped for stiffness {self.stiffness!r} "
                f"and m_eff {m_eff!r} g (needs γ_n < 2·sqrt(K/m_eff) = {2 * math.sqrt(omega0_sq):.4g})"
            )
        omega = math.sqrt(omega0_sq - beta**2)
        t_c = math.pi / omega
        e = math.exp(-beta * t_c)
        # δ(t) = (v/ω)·exp(−βt)·sin(ωt); its maximum is where tan(ωt) = ω/β.
        t_max = math.atan2(omega, beta) / omega
        delta_max = v / omega * math.exp(-beta * t_max) * math.sin(omega * t_max)
        return Collision(t_c, e, delta_max, v, m_eff)

    def _integrated_collision(self, m_eff, v):
        t_scale = self.elastic_contact_time(m_eff, v)

        def rhs(_t, y):
            delta, rate = y
            return [rate, -self.elastic_force(delta) / m_eff - self.damping * rate]

        def separated(_t, y):
            return y[0]

        separated.terminal = True
        separated.direction = -1.0
        sol = solve_ivp(
            rhs,
            (0.0, 50.0 * t_scale),
            [0.0, v],
            events=separated,
            rtol=1e-10,
            atol=[1e-12 * v * t_scale, 1e-12 * v],
            max_step=t_scale / 200.0,
            dense_output=False,
        )
        if not sol.t_events[0].size:
            raise ValueError(
                f"damping = {self.damping!r} s⁻¹: the discs never separate (overdamped contact)"
            )
        t_c = float(sol.t_events[0][0])
        v_out = -float(sol.y_events[0][0][1])
        return Collision(t_c, v_out / v, float(np.max(sol.y[0])), v, m_eff)


def reference_impact_speed(gamma, frequency, gravity, diameter):
    """Collision speed at which the contact time (and so the timestep) is judged, in cm/s.

    The larger of 2·Γg/ω (a grain falling at the plate's peak speed onto the plate
    rising at its peak speed) and sqrt(2gD) (a fall through one diameter).  Hertzian
    contacts are shorter at higher speed, so this is a conservative choice.
    """
    omega = 2.0 * math.pi * frequency
    return max(2.0 * gamma * gravity / omega, math.sqrt(2.0 * gravity * diameter))



def damping_for_restitution(model: ContactModel, effective_mass, impact_speed, restitution):
    """The damping γ_n (s⁻¹) that gives ``model`` the restitution e at one impact speed.

    For a stiffness sweep at fixed restitution: at fixed γ_n a stiffer contact is shorter and
    so more elastic; this γ_n keeps e of a head-on collision at ``impact_speed`` equal to
    ``restitution`` (e falls monotonically with γ_n; root found by brentq to 1e-10 in e).

    Parameters
    ----------
    model : ContactModel
        Its ``damping`` is ignored.
    effective_mass : float
        m_eff in g (m/2 for two equal discs).
    impact_speed : float
        Normal approach speed in cm/s.
    restitution : float
        Target e, 0 < e < 1.

    Returns
    -------
    float
        γ_n in s⁻¹.
    """
    if not 0.0 < restitution < 1.0:
        raise ValueError(f"restitution = {restitution!r}: must lie strictly between 0 and 1")

    def excess(damping):
        try:
            e = replace(model, damping=damping).collision(effective_mass, impact_speed).restitution
        except ValueError:  # overdamped: the discs stick
            e = 0.0
        return e - restitution

    high = 1.0 / model.elastic_contact_time(effective_mass, impact_speed)
    while excess(high) > 0.0:
        high *= 2.0
    return float(brentq(excess, 0.0, high, xtol=1e-12 * high, rtol=1e-12))
