"""The contact laws, as :class:`ContactLaw` strategies.

Each law's elastic force, damping, contact time, collision and LAMMPS coefficients (the registry,
:data:`lmpgran.model.contact.MODELS`, and the module's physics are described in :mod:`lmpgran.model.contact`).
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np
from scipy.integrate import solve_ivp

if TYPE_CHECKING:
    from lmpgran.model.contact import ContactModel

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
    """One normal force law, a stateless strategy: what differs between ``hertz``, ``hooke`` and ``hertz/material``.

    Its methods take the :class:`ContactModel` (the law's parameters), so a law with other parameters
    reads its own from there.  A new law is a subclass and a line in :data:`MODELS`; an engine says which
    laws it has (``Engine.contact_models``) and refuses the others.

    Class attributes
    ----------------
    name : str
        The ``StatePoint.contact_model`` value, and the normal model's keyword in LAMMPS's
        ``pair_style granular``.
    fields : tuple of str
        The StatePoint fields of the contact's description this law reads (those of every law are
        :data:`lmpgran.model.contact.DESCRIPTION_FIELDS`; a StatePoint refuses the others given with this law).
    required : tuple of str
        Those of :attr:`fields` a StatePoint must give; giving any of them implies this law
        (:func:`lmpgran.model.contact.implied_model`).
    defaults : dict
        Values of the other :attr:`fields` when a StatePoint gives none.
    default_stiffness : float or None
        K when a StatePoint gives none, in :attr:`stiffness_unit` (None: the law has no K).
    stiffness_unit : str
    holds_shear : bool
        Whether its tangential force has a spring (holds shear at rest): its relaxation with
        ``relax_friction = "static"`` is its own contact.
    """

    name: ClassVar[str]
    fields: ClassVar[tuple[str, ...]] = ("stiffness", "damping", "tangential_damping_ratio")
    required: ClassVar[tuple[str, ...]] = ()
    defaults: ClassVar[dict[str, float]] = {}
    default_stiffness: ClassVar[float | None] = None
    stiffness_unit: ClassVar[str] = ""
    holds_shear: ClassVar[bool] = False

    @abc.abstractmethod
    def elastic_force(self, model: ContactModel, overlap, effective_radius: float | None = None):
        """Elastic normal force in dyn for an overlap δ in cm (float or array; 0 for δ < 0).

        R_eff in cm (the laws with a stiffness K do not need it).
        """

    @abc.abstractmethod
    def elastic_contact_time(self, model: ContactModel, effective_mass: float, impact_speed: float,
                             effective_radius: float | None = None) -> float:
        """Contact time in s without damping."""

    @abc.abstractmethod
    def spring_rate(self, model: ContactModel, load: float, effective_radius: float | None = None) -> float:
        """dF_el/dδ in dyn/cm at the overlap where the elastic force equals ``load`` (dyn)."""

    @abc.abstractmethod
    def lammps_normal_stiffness(self, model: ContactModel, effective_radius: float) -> float:
        """The normal stiffness k_N of LAMMPS's ``pair_style granular`` for this law (R_eff in cm)."""

    def damping_rate(self, model: ContactModel, effective_mass: float, overlap: float,
                     effective_radius: float | None = None) -> float:
        """η_n/m_eff in s⁻¹ at an overlap δ (cm): the normal damping force is η_n·v_n.  Here γ_n, whatever δ."""
        return given(model.damping, "damping")

    def lammps_coeffs(self, model: ContactModel, effective_radius: float) -> str:
        """LAMMPS's ``pair_style granular`` coefficients: ``damping mass_velocity``, ``tangential linear_nohistory``."""
        k_n = self.lammps_normal_stiffness(model, effective_radius)
        return (
            f"{self.name} {k_n!r} {model.damping!r} damping mass_velocity "
            f"tangential linear_nohistory {model.tangential_damping_ratio!r} {model.friction!r}"
        )

    def collision(self, model: ContactModel, effective_mass: float, impact_speed: float,
                  effective_radius: float | None = None) -> Collision:
        """A head-on collision under the law with its damping η_n(δ)·v_n, integrated numerically.

        Raises
        ------
        ValueError
            If the discs never separate (overdamped).
        """
        m_eff, v, r_eff = effective_mass, impact_speed, effective_radius
        t_scale = self.elastic_contact_time(model, m_eff, v, r_eff)

        def rhs(_t, y):
            delta, rate = y
            return [rate, -self.elastic_force(model, delta, r_eff) / m_eff
                    - self.damping_rate(model, m_eff, delta, r_eff) * rate]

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
    defaults: ClassVar[dict[str, float]] = {"stiffness": 1.0e6, "damping": 2500.0, "tangential_damping_ratio": 0.5}
    default_stiffness = 1.0e6
    stiffness_unit = "dyn/cm^{3/2}"

    def elastic_force(self, model, overlap, effective_radius=None):
        return model.stiffness * np.maximum(overlap, 0.0) ** 1.5

    def elastic_contact_time(self, model, effective_mass, impact_speed, effective_radius=None):
        """2.9432·δ_max/v with δ_max = (5·m_eff·v²/(4K))^{2/5}."""
        return hertz_contact_time(model.stiffness, effective_mass, impact_speed)

    def spring_rate(self, model, load, effective_radius=None):
        overlap = (load / model.stiffness) ** (2.0 / 3.0)
        return 1.5 * model.stiffness * math.sqrt(overlap)

    def lammps_normal_stiffness(self, model, effective_radius):
        """K/sqrt(R_eff)."""
        return model.stiffness / math.sqrt(effective_radius)


class Hooke(ContactLaw):
    """F_n = K·δ − γ_n·m_eff·v_n (K in dyn/cm): a damped oscillator, in closed form."""

    name = "hooke"
    defaults: ClassVar[dict[str, float]] = {"stiffness": 1.0e5, "damping": 2500.0, "tangential_damping_ratio": 0.5}
    default_stiffness = 1.0e5
    stiffness_unit = "dyn/cm"

    def elastic_force(self, model, overlap, effective_radius=None):
        return model.stiffness * np.maximum(overlap, 0.0)

    def elastic_contact_time(self, model, effective_mass, impact_speed, effective_radius=None):
        """π·sqrt(m_eff/K), whatever the speed."""
        return math.pi * math.sqrt(effective_mass / model.stiffness)

    def spring_rate(self, model, load, effective_radius=None):
        return model.stiffness

    def lammps_normal_stiffness(self, model, effective_radius):
        """K."""
        return model.stiffness

    def collision(self, model, effective_mass, impact_speed, effective_radius=None):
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


class HertzMaterial(ContactLaw):
    """Hertz's law for a material (E, ν) with the damping that gives the restitution e at every speed.

    F_n = k_N·a·δ + c·sqrt(m_eff·k_N·a)·v_n, a = sqrt(R_eff·δ), k_N = (4/3)·E*, E* = E/(2(1 − ν²)), and
    c = sqrt(5)·|β|, β = ln e/sqrt(ln²e + π²): LAMMPS's ``hertz/material E e ν damping coeff_restitution``
    and LIGGGHTS's ``model hertz`` (γ_n = 2·sqrt(5/6)·|β|·sqrt(2·E*·a·m_eff)), the same force.  Its restitution
    is e whatever the speed and the mass (the damping scales with the spring; a measured LAMMPS collision
    gives e to 1e-4).  Walls are of the particles' material (E* the same against them).

    The tangential force is Mindlin's spring k_t = 8·G*·a (G* = E/(4(2 − ν)(1 + ν))) on the accumulated
    tangential displacement, capped at μ·F_n, with the damping x_γt·η_n, x_γt = sqrt(2(1 − ν)/(2 − ν)):
    LAMMPS's ``tangential mindlin NULL x_γt μ``, LIGGGHTS's ``tangential history`` (whose γ_t is
    sqrt(8G*/(2E*)) = x_γt times its γ_n).
    """

    name = "hertz/material"
    fields = ("youngs_modulus", "restitution")
    required = ("youngs_modulus", "restitution")
    holds_shear = True

    @staticmethod
    def effective_modulus(model: ContactModel) -> float:
        """E* = E/(2(1 − ν²)) in dyn/cm² (Ba), between particles and against walls."""
        nu = given(model.poisson_ratio, "poisson_ratio")
        return given(model.youngs_modulus, "youngs_modulus") / (2.0 * (1.0 - nu**2))

    @staticmethod
    def damping_constant(restitution: float) -> float:
        """C = sqrt(5)·|β|, β = ln e/sqrt(ln²e + π²) (dimensionless; 0 for e = 1)."""
        ln_e = math.log(restitution)
        return math.sqrt(5.0) * -ln_e / math.sqrt(ln_e**2 + math.pi**2)

    @staticmethod
    def tangential_damping_ratio(poisson_ratio: float) -> float:
        """x_γt = sqrt(2(1 − ν)/(2 − ν)), LIGGGHTS's γ_t/γ_n for one material."""
        return math.sqrt(2.0 * (1.0 - poisson_ratio) / (2.0 - poisson_ratio))

    def _stiffness(self, model, effective_radius):
        if effective_radius is None:
            raise ValueError("the hertz/material law needs the effective radius R_eff of the contact")
        return 4.0 / 3.0 * self.effective_modulus(model) * math.sqrt(effective_radius)

    def elastic_force(self, model, overlap, effective_radius=None):
        return self._stiffness(model, effective_radius) * np.maximum(overlap, 0.0) ** 1.5

    def elastic_contact_time(self, model, effective_mass, impact_speed, effective_radius=None):
        """Hertz's 2.9432·δ_max/v for K = (4/3)·E*·sqrt(R_eff)."""
        return hertz_contact_time(self._stiffness(model, effective_radius), effective_mass, impact_speed)

    def spring_rate(self, model, load, effective_radius=None):
        stiffness = self._stiffness(model, effective_radius)
        return 1.5 * stiffness * math.sqrt((load / stiffness) ** (2.0 / 3.0))

    def damping_rate(self, model, effective_mass, overlap, effective_radius=None):
        """c·sqrt(k_N·a/m_eff)."""
        spring = self._stiffness(model, effective_radius) * math.sqrt(max(overlap, 0.0))
        return self.damping_constant(given(model.restitution, "restitution")) * math.sqrt(spring / effective_mass)

    def lammps_normal_stiffness(self, model, effective_radius):
        """(4/3)·E*: LAMMPS's k_N for ``hertz/material`` (its force k_N·a·δ)."""
        return 4.0 / 3.0 * self.effective_modulus(model)

    def lammps_coeffs(self, model, effective_radius):
        """``hertz/material E e ν damping coeff_restitution tangential mindlin NULL x_γt μ``."""
        x_t = self.tangential_damping_ratio(given(model.poisson_ratio, "poisson_ratio"))
        return (f"{self.name} {model.youngs_modulus!r} {model.restitution!r} {model.poisson_ratio!r} "
                f"damping coeff_restitution tangential mindlin NULL {x_t!r} {model.friction!r}")


def given(value: float | None, name: str) -> float:
    """``value``, which a law needs.

    A ValueError naming it when it is None (a ContactModel of another law's description).
    """
    if value is None:
        raise ValueError(f"{name} = None: this contact law needs it")
    return value


def hertz_contact_time(stiffness: float, effective_mass: float, impact_speed: float) -> float:
    """Undamped Hertz contact time 2.9432·δ_max/v in s, δ_max = (5·m_eff·v²/(4K))^{2/5} (K in dyn/cm^{3/2})."""
    delta_max = (5.0 * effective_mass * impact_speed**2 / (4.0 * stiffness)) ** 0.4
    return _HERTZ_TC_FACTOR * delta_max / impact_speed
