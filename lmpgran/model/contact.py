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

Each law is a :class:`ContactLaw` strategy in :data:`MODELS` (its default stiffness, elastic
force, contact time, collision and LAMMPS's normal stiffness), and a :class:`ContactModel` is a
law with its parameters.  A new law is a subclass of :class:`ContactLaw` and a line in
:data:`MODELS`; an engine maps the laws it has to its own input (``Engine.contact_models``).
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass, replace
from typing import ClassVar

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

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


class ContactLaw(abc.ABC):
    """One normal force law, a stateless strategy: what differs between ``hertz`` and ``hooke``.

    Its methods take the :class:`ContactModel` (the law's parameters), so a law with other parameters
    reads its own from there.  A new law is a subclass and a line in :data:`MODELS`; an engine says which
    laws it has (``Engine.contact_models``) and refuses the others.

    Class attributes
    ----------------
    name : str
        The ``StatePoint.contact_model`` value, and the normal model's keyword in LAMMPS's
        ``pair_style granular``.
    default_stiffness : float
        K when a StatePoint gives none, in :attr:`stiffness_unit`.
    stiffness_unit : str
    """

    name: ClassVar[str]
    default_stiffness: ClassVar[float]
    stiffness_unit: ClassVar[str]

    @abc.abstractmethod
    def elastic_force(self, model: ContactModel, overlap):
        """Elastic normal force in dyn for an overlap δ in cm (float or array; 0 for δ < 0)."""

    @abc.abstractmethod
    def elastic_contact_time(self, model: ContactModel, effective_mass: float, impact_speed: float) -> float:
        """Contact time in s without damping."""

    @abc.abstractmethod
    def spring_rate(self, model: ContactModel, load: float) -> float:
        """dF_el/dδ in dyn/cm at the overlap where the elastic force equals ``load`` (dyn)."""

    @abc.abstractmethod
    def lammps_normal_stiffness(self, model: ContactModel, effective_radius: float) -> float:
        """The normal stiffness k_N of LAMMPS's ``pair_style granular`` for this law (R_eff in cm)."""

    def collision(self, model: ContactModel, effective_mass: float, impact_speed: float) -> Collision:
        """A head-on collision under the law with the damping γ_n·m_eff·v_n, integrated numerically.

        Raises
        ------
        ValueError
            If the discs never separate (overdamped).
        """
        m_eff, v = effective_mass, impact_speed
        t_scale = self.elastic_contact_time(model, m_eff, v)

        def rhs(_t, y):
            delta, rate = y
            return [rate, -self.elastic_force(model, delta) / m_eff - model.damping * rate]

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
                f"damping = {model.damping!r} s⁻¹: the discs never separate (overdamped contact)"
            )
        t_c = float(sol.t_events[0][0])
        v_out = -float(sol.y_events[0][0][1])
        return Collision(t_c, v_out / v, float(np.max(sol.y[0])), v, m_eff)


class Hertz(ContactLaw):
    """F_n = K·δ^{3/2} − γ_n·m_eff·v_n (K in dyn/cm^{3/2}); LAMMPS's spring k_N·a·δ, a = sqrt(R_eff·δ)."""

    name = "hertz"
    default_stiffness = 1.0e6
    stiffness_unit = "dyn/cm^{3/2}"

    def elastic_force(self, model, overlap):
        return model.stiffness * np.maximum(overlap, 0.0) ** 1.5

    def elastic_contact_time(self, model, effective_mass, impact_speed):
        """2.9432·δ_max/v with δ_max = (5·m_eff·v²/(4K))^{2/5}."""
        delta_max = (5.0 * effective_mass * impact_speed**2 / (4.0 * model.stiffness)) ** 0.4
        return _HERTZ_TC_FACTOR * delta_max / impact_speed

    def spring_rate(self, model, load):
        overlap = (load / model.stiffness) ** (2.0 / 3.0)
        return 1.5 * model.stiffness * math.sqrt(overlap)

    def lammps_normal_stiffness(self, model, effective_radius):
        """K/sqrt(R_eff)."""
        return model.stiffness / math.sqrt(effective_radius)


class Hooke(ContactLaw):
    """F_n = K·δ − γ_n·m_eff·v_n (K in dyn/cm): a damped oscillator, in closed form."""

    name = "hooke"
    default_stiffness = 1.0e5
    stiffness_unit = "dyn/cm"

    def elastic_force(self, model, overlap):
        return model.stiffness * np.maximum(overlap, 0.0)

    def elastic_contact_time(self, model, effective_mass, impact_speed):
        """π·sqrt(m_eff/K), whatever the speed."""
        return math.pi * math.sqrt(effective_mass / model.stiffness)

    def spring_rate(self, model, load):
        return model.stiffness

    def lammps_normal_stiffness(self, model, effective_radius):
        """K."""
        return model.stiffness

    def collision(self, model, effective_mass, impact_speed):
        """Closed form: t_c = π/ω, e = exp(−β·t_c), ω² = K/m_eff − β², β = γ_n/2."""
        m_eff, v = effective_mass, impact_speed
        omega0_sq = model.stiffness / m_eff
        beta = model.damping / 2.0
        if beta**2 >= omega0_sq:
            raise ValueError(
                f"damping = {model.damping!r} s⁻¹: overdamped for stiffness {model.stiffness!r} "
                f"and m_eff {m_eff!r} g (needs γ_n < 2·sqrt(K/m_eff) = {2 * math.sqrt(omega0_sq):.4g})"
            )
        omega = math.sqrt(omega0_sq - beta**2)
        t_c = math.pi / omega
        e = math.exp(-beta * t_c)
        # δ(t) = (v/ω)·exp(−βt)·sin(ωt); its maximum is where tan(ωt) = ω/β.
        t_max = math.atan2(omega, beta) / omega
        delta_max = v / omega * math.exp(-beta * t_max) * math.sin(omega * t_max)
        return Collision(t_c, e, delta_max, v, m_eff)


#: Contact model name → its law, in the order the help lists them (the first is the default).
MODELS: dict[str, ContactLaw] = {law.name: law for law in (Hertz(), Hooke())}

#: Default normal stiffness K per model (hertz: dyn/cm^{3/2}; hooke: dyn/cm).
DEFAULT_STIFFNESS = {name: law.default_stiffness for name, law in MODELS.items()}


@dataclass(frozen=True)
class ContactModel:
    """One granular contact: a law of :data:`MODELS` and its parameters, used for particle pairs and walls alike.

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

    @property
    def law(self) -> ContactLaw:
        """The :class:`ContactLaw` strategy of :attr:`name`."""
        try:
            return MODELS[self.name]
        except KeyError:
            raise ValueError(f"contact_model = {self.name!r}: must be one of {', '.join(MODELS)}") from None

    # -- LAMMPS coefficients ---------------------------------------------------------
    def lammps_normal_stiffness(self, effective_radius):
        """k_N for LAMMPS: K/sqrt(R_eff) for hertz (R_eff in cm), K for hooke."""
        return self.law.lammps_normal_stiffness(self, effective_radius)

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
            f"{self.law.name} {k_n!r} {self.damping!r} damping mass_velocity "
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
        k_t = 2.0 / 7.0 * self.law.spring_rate(self, load)
        normal = self.lammps_coeffs(effective_radius).split(" tangential ")[0]
        return f"{normal} tangential linear_history {k_t!r} {self.tangential_damping_ratio!r} {self.friction!r}"

    # -- collision properties --------------------------------------------------------
    def elastic_force(self, overlap):
        """Elastic normal force in dyn for an overlap δ ≥ 0 in cm."""
        return self.law.elastic_force(self, overlap)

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
        return self.law.collision(self, effective_mass, impact_speed)

    def elastic_contact_time(self, effective_mass, impact_speed):
        """Contact time in s without damping (closed form for both models)."""
        return self.law.elastic_contact_time(self, effective_mass, impact_speed)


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
