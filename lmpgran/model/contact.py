"""Contact models → LAMMPS ``pair_style granular`` coefficients, contact time, restitution.

Three laws are offered, the same law for particle–particle and particle–wall
contacts (only the effective mass and radius differ):

``hertz`` (the paper's)
    F_n = K·δ^{3/2} − γ_n·m_eff·v_n, with K in dyn/cm^{3/2}.  LAMMPS writes the Hertz
    spring as k_N·a·δ with contact radius a = sqrt(R_eff·δ), so k_N = K/sqrt(R_eff):
    R_eff = R/2 between two equal discs, R_eff = R against a flat wall.
``hooke``
    F_n = K·δ − γ_n·m_eff·v_n, with K in dyn/cm (k_N = K).
``hertz/material`` (materials: Young's modulus E, Poisson's ratio ν, restitution e)
    F_n = (4/3)·E*·sqrt(R_eff·δ)·δ + 2·sqrt(5/3)·|β|·sqrt(m_eff·E*·sqrt(R_eff·δ))·v_n, with
    E* = E/(2(1 − ν²)) (particles and walls of one material) and β = ln e/sqrt(ln²e + π²): the
    damping of LAMMPS's ``damping coeff_restitution`` and of LIGGGHTS's ``model hertz``, which gives
    the restitution e at every impact speed (see :class:`HertzMaterial`).

In ``hertz`` and ``hooke``, ``damping mass_velocity`` gives the damping coefficient η_n = γ_n·m_eff and
the tangential force is ``linear_nohistory``: F_t = −min(μ·F_n, x_γt·η_n·|v_t|), the
Coulomb-capped viscous friction of the paper's code.  Effective masses are m/2 between
equal discs and m against a wall (walls are infinitely heavy), so the same
coefficients give a different restitution against the floor than between discs.

The contact time t_c and normal restitution e of a head-on collision follow from
``m_eff·δ'' = −F_el(δ) − η_n(δ)·δ'`` (η_n = γ_n·m_eff, or the material law's) with δ(0) = 0, δ'(0) = v, ending when δ returns
to 0 (LAMMPS does not clip attractive damping forces by default, so neither do we).
For ``hooke`` both have closed forms; for ``hertz`` the elastic contact time has one
(t_c = 2.9432·δ_max/v, δ_max = (5·m_eff·v²/(4K))^{2/5}) and the damped collision is
integrated numerically.  Hertzian contacts are velocity dependent: t_c ∝ v^{−1/5}.

A StatePoint describes its contact in one of two ways, never both: a spring and a dashpot
(``stiffness``, ``damping``, ``tangential_damping_ratio``: ``hertz``, ``hooke``), or a material
(``youngs_modulus``, ``restitution``, with ``poisson_ratio``: ``hertz/material``).  Each law names the
StatePoint fields it reads (:attr:`ContactLaw.fields`), those it needs and its defaults for the others.

Each law is a :class:`ContactLaw` strategy in :data:`MODELS` (its default stiffness, elastic
force, contact time, collision and LAMMPS's normal stiffness), and a :class:`ContactModel` is a
law with its parameters.  A new law is a subclass of :class:`ContactLaw` and a line in
:data:`MODELS`; an engine maps the laws it has to its own input (``Engine.contact_models``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from scipy.optimize import brentq

from lmpgran.model.contact_laws import (  # noqa: F401 - the laws and their constants, where users look
    MIN_STEPS_PER_CONTACT,
    STEPS_PER_CONTACT,
    Collision,
    ContactLaw,
    Hertz,
    HertzMaterial,
    Hooke,
    hertz_contact_time,
)

#: Contact model name → its law, in the order the help lists them (the first is the default).
MODELS: dict[str, ContactLaw] = {law.name: law for law in (Hertz(), Hooke(), HertzMaterial())}

#: Default normal stiffness K per law that has one (hertz: dyn/cm^{3/2}; hooke: dyn/cm).
DEFAULT_STIFFNESS = {name: law.default_stiffness for name, law in MODELS.items() if law.default_stiffness}

#: The StatePoint fields that describe a contact, over all laws: a law refuses those it does not read.
DESCRIPTION_FIELDS = tuple(dict.fromkeys(f for law in MODELS.values() for f in law.fields))


def implied_model(given: set[str]) -> str:
    """The law a StatePoint that names no ``contact_model`` uses.

    The first whose required fields are among ``given`` (the description fields given), else the first law (``hertz``).
    """
    return next((law.name for law in MODELS.values() if law.required and given & set(law.required)), next(iter(MODELS)))


@dataclass(frozen=True)
class ContactModel:
    """One granular contact: a law of :data:`MODELS` and its parameters, used for particle pairs and walls alike.

    Parameters
    ----------
    name : {"hertz", "hooke", "hertz/material"}
        Normal force law (see module docstring).
    stiffness : float or None
        K: dyn/cm^{3/2} for ``hertz``, dyn/cm for ``hooke``; None for ``hertz/material``.
    damping : float or None
        γ_n in s⁻¹ (normal damping force γ_n·m_eff·v_n); None for ``hertz/material``.
    tangential_damping_ratio : float or None
        x_γt = γ_t/γ_n, dimensionless; None for ``hertz/material`` (which takes it from ν).
    friction : float
        Coulomb coefficient μ capping the tangential force.
    youngs_modulus : float or None
        E in dyn/cm² (= Ba; 1 MPa = 1e7 Ba), ``hertz/material`` only.
    poisson_ratio : float or None
        ν, −1 < ν < 0.5, ``hertz/material`` only.
    restitution : float or None
        e, 0 < e ≤ 1, ``hertz/material`` only.
    """

    name: str
    stiffness: float | None
    damping: float | None
    tangential_damping_ratio: float | None
    friction: float
    youngs_modulus: float | None = None
    poisson_ratio: float | None = None
    restitution: float | None = None

    @property
    def law(self) -> ContactLaw:
        """The :class:`ContactLaw` strategy of :attr:`name`."""
        try:
            return MODELS[self.name]
        except KeyError:
            raise ValueError(f"contact_model = {self.name!r}: must be one of {', '.join(MODELS)}") from None

    # -- LAMMPS coefficients ---------------------------------------------------------
    def lammps_normal_stiffness(self, effective_radius: float) -> float:
        """k_N for LAMMPS: K/sqrt(R_eff) for hertz (R_eff in cm), K for hooke, (4/3)·E* for hertz/material."""
        return self.law.lammps_normal_stiffness(self, effective_radius)

    def lammps_coeffs(self, effective_radius: float) -> str:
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
        return self.law.lammps_coeffs(self, effective_radius)

    def static_friction_coeffs(self, effective_radius: float, load: float) -> str:
        """:meth:`lammps_coeffs` with Coulomb friction on a tangential spring (``linear_history``), which holds
        shear at rest: the relaxation's contact when a run asks for ``relax_friction = "static"`` (a law whose
        tangential force has a spring, :attr:`ContactLaw.holds_shear`, relaxes with its own).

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
        if self.law.holds_shear:
            return self.lammps_coeffs(effective_radius)
        k_t = 2.0 / 7.0 * self.law.spring_rate(self, load, effective_radius)
        normal = self.lammps_coeffs(effective_radius).split(" tangential ")[0]
        return f"{normal} tangential linear_history {k_t!r} {self.tangential_damping_ratio!r} {self.friction!r}"

    # -- collision properties --------------------------------------------------------
    def elastic_force(self, overlap, effective_radius: float | None = None):
        """Elastic normal force in dyn for an overlap δ ≥ 0 in cm (R_eff in cm: needed by ``hertz/material``)."""
        return self.law.elastic_force(self, overlap, effective_radius)

    def collision(self, effective_mass: float, impact_speed: float, effective_radius: float | None = None) -> Collision:
        """Contact time, restitution and largest overlap of a head-on collision.

        Parameters
        ----------
        effective_mass : float
            m_eff in g (m/2 for two equal discs, m against a wall).
        impact_speed : float
            Normal approach speed v > 0 in cm/s.
        effective_radius : float or None
            R_eff in cm (R/2 for two equal discs, R against a wall); ``hertz/material`` needs it.

        Returns
        -------
        Collision
        """
        return self.law.collision(self, effective_mass, impact_speed, effective_radius)

    def elastic_contact_time(self, effective_mass: float, impact_speed: float,
                             effective_radius: float | None = None) -> float:
        """Contact time in s without damping (closed form for every law)."""
        return self.law.elastic_contact_time(self, effective_mass, impact_speed, effective_radius)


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
