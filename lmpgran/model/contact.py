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

# --------------------------------------------------------------------------- LIGGGHTS


#: Atom types of a LIGGGHTS bed: the discs, and the material of the walls and floor.
LIGGGHTS_DISC_TYPE = 1
LIGGGHTS_WALL_TYPE = 2


@dataclass(frozen=True)
class LiggghtsContact:
    """A :class:`ContactModel` expressed in LIGGGHTS's material parameters.

    LIGGGHTS 3.8 takes contact laws from ``fix property/global`` per atom type (type 1
    the discs, type 2 the walls and the floor).  How each model maps:

    ``hooke`` → ``model hooke/stiffness`` with ``tangential no_history``, exactly:
    ``kn`` = K, ``gamman`` = γ_n and ``gammat`` = x_γt·γ_n (LIGGGHTS multiplies both by
    m_eff, as LAMMPS's ``mass_velocity`` does), ``kt`` = 0; ``no_history`` is
    min(μ·F_n, γ_t·|v_t|), LAMMPS's ``linear_nohistory``.  (``tangential history``
    would cap only its spring, so with kt = 0 friction would never bind.)

    ``hertz`` → ``model hertz`` (material parameters: Young's modulus Y, Poisson ratio
    ν, restitution e, friction μ).  LIGGGHTS's Hertz force is (4/3)·Y*·sqrt(R*)·δ^{3/2}
    with 1/Y* = (1 − ν_i²)/Y_i + (1 − ν_j²)/Y_j, so

    * discs: Y*₁₁ = Y₁/(2(1 − ν²)) = 3K/(4·sqrt(R/2)), giving Y₁ = 2(1 − ν²)·Y*₁₁;
    * walls: Y*₁₂ = 3K/(4·sqrt(R)) = Y*₁₁/√2, which a wall material of
      Y₂ = Y₁/(2√2 − 1) gives (same ν);

    so K, the spring of the paper's law, is the same between discs and against walls,
    as in the LAMMPS input.  LIGGGHTS's damping, though, is
    γ = 2·sqrt(5/6)·|ln e|/sqrt(ln²e + π²)·sqrt(2·Y*·sqrt(R*·δ)·m_eff), which makes e
    the same at every impact speed, whereas the paper's γ_n·m_eff gives an e that
    grows with speed (slow contacts last longer and lose more).  e₁₁ and e₁₂ are
    therefore the paper's law's restitution at one matching speed, ``matching_speed``
    (the floor's peak speed Γg/ω; see :attr:`lmpgran.model.params.StatePoint.restitution_matching_speed`).

    Tangential force: ``tangential history``, LIGGGHTS's standard: a spring
    k_t = 8·G*·sqrt(R*·δ) on the accumulated tangential displacement (G* from Y and
    ν) plus damping γ_t while it sticks; μ·F_n (spring only) once the spring exceeds
    it.  LAMMPS's input uses ``linear_nohistory`` (viscous only, x_γt·γ_n·m_eff,
    capped at μ·F_n).  LIGGGHTS's ``no_history``, the nearer law on paper, froze the
    bed here (T_f = 0.03 cm against LAMMPS's 0.10 at Γ = 2, N = 100, while
    ``history`` gave 0.11), so ``history`` it is (see the README's engine section).

    Attributes
    ----------
    normal_model : {"hertz", "hooke/stiffness"}
    tangential : {"history", "no_history"}
    properties : tuple of (str, str, tuple of float)
        (name, kind, values) of each ``fix property/global``: kind ``peratomtype``
        (values per type) or ``peratomtypepair`` (the 2×2 matrix, row by row).
    matching_speed : float or None
        Impact speed in cm/s at which the restitutions were matched (hertz only).
    restitution : dict or None
        ``{"particle": e₁₁, "wall": e₁₂}`` (hertz only).
    """

    normal_model: str
    tangential: str
    properties: tuple
    matching_speed: float | None = None
    restitution: dict | None = None

    def commands(self):
        """The ``fix property/global`` lines, one per property.

        Returns
        -------
        list of str
        """
        lines = []
        for name, kind, values in self.properties:
            size = " 2" if kind == "peratomtypepair" else ""
            text = " ".join(repr(float(v)) for v in values)
            lines.append(f"fix m_{name} all property/global {name} {kind}{size} {text}")
        return lines

    def value(self, name):
        """Values of one property (tuple of float)."""
        for prop, _kind, values in self.properties:
            if prop == name:
                return values
        raise KeyError(name)


def _pair_matrix(particle, wall):
    """The 2×2 per-type-pair matrix (discs = type 1, walls = type 2), row by row."""
    return (particle, wall, wall, wall)


def hertz_youngs_moduli(stiffness, radius, poisson_ratio):
    """Young's moduli (Y₁ discs, Y₂ walls) in dyn/cm² that give LIGGGHTS the spring K·δ^{3/2}.

    Parameters
    ----------
    stiffness : float
        K in dyn/cm^{3/2}.
    radius : float
        Disc radius R in cm.
    poisson_ratio : float
        ν of both materials.

    Returns
    -------
    (float, float)
    """
    y_eff_discs = 3.0 * stiffness / (4.0 * math.sqrt(radius / 2.0))
    y_discs = 2.0 * (1.0 - poisson_ratio**2) * y_eff_discs
    return y_discs, y_discs / (2.0 * math.sqrt(2.0) - 1.0)


def liggghts_effective_moduli(youngs, poisson_ratio):
    """LIGGGHTS's Y* of (discs, disc–wall) for Young's moduli (Y₁, Y₂) and one ν, in dyn/cm²."""
    y1, y2 = youngs
    nu2 = 1.0 - poisson_ratio**2
    return 1.0 / (2.0 * nu2 / y1), 1.0 / (nu2 / y1 + nu2 / y2)


def liggghts_contact(model: ContactModel, mass, radius, poisson_ratio, matching_speed):
    """Express a contact model in LIGGGHTS's parameters (see :class:`LiggghtsContact`).

    Parameters
    ----------
    model : ContactModel
    mass : float
        Disc mass m in g (m_eff = m/2 between discs, m against a wall).
    radius : float
        Disc radius R in cm.
    poisson_ratio : float
        ν (0 ≤ ν < 0.5) of discs and walls; used by ``hertz`` only.
    matching_speed : float
        Impact speed in cm/s at which ``hertz`` restitutions are taken from the paper's law.

    Returns
    -------
    LiggghtsContact
    """
    friction = ("coefficientFriction", "peratomtypepair", _pair_matrix(model.friction, model.friction))
    if model.name == "hooke":
        return LiggghtsContact("hooke/stiffness", "no_history", (
            ("kn", "peratomtypepair", _pair_matrix(model.stiffness, model.stiffness)),
            ("kt", "peratomtypepair", _pair_matrix(0.0, 0.0)),
            ("gamman", "peratomtypepair", _pair_matrix(model.damping, model.damping)),
            ("gammat", "peratomtypepair", _pair_matrix(*(2 * (model.tangential_damping_ratio * model.damping,)))),
            friction,
        ))
    e_particle = model.collision(mass / 2.0, matching_speed).restitution
    e_wall = model.collision(mass, matching_speed).restitution
    youngs = hertz_youngs_moduli(model.stiffness, radius, poisson_ratio)
    return LiggghtsContact(
        "hertz",
        "history",
        (
            ("youngsModulus", "peratomtype", youngs),
            ("poissonsRatio", "peratomtype", (poisson_ratio, poisson_ratio)),
            ("coefficientRestitution", "peratomtypepair", _pair_matrix(e_particle, e_wall)),
            friction,
        ),
        matching_speed=float(matching_speed),
        restitution={"particle": e_particle, "wall": e_wall},
    )


def liggghts_hertz_collision(youngs_eff, restitution, effective_mass, effective_radius, impact_speed):
    """A head-on collision under LIGGGHTS's ``model hertz`` law, integrated (for checks).

    F = (4/3)·Y*·sqrt(R*·δ)·δ + γ·δ', γ = 2·sqrt(5/6)·|β|·sqrt(2·Y*·sqrt(R*·δ)·m_eff),
    β = ln e / sqrt(ln²e + π²).

    Returns
    -------
    Collision
    """
    beta = math.log(restitution) / math.sqrt(math.log(restitution) ** 2 + math.pi**2)

    def rhs(_t, y):
        delta, rate = y
        root = math.sqrt(effective_radius * max(delta, 0.0))
        k_n = 4.0 / 3.0 * youngs_eff * root
        gamma = -2.0 * math.sqrt(5.0 / 6.0) * beta * math.sqrt(2.0 * youngs_eff * root * effective_mass)
        return [rate, -(k_n * delta + gamma * rate) / effective_mass]

    def separated(_t, y):
        return y[0]

    separated.terminal = True
    separated.direction = -1.0
    k_equiv = 4.0 / 3.0 * youngs_eff * math.sqrt(effective_radius)
    t_scale = ContactModel("hertz", k_equiv, 0.0, 0.0, 0.0).elastic_contact_time(effective_mass, impact_speed)
    sol = solve_ivp(rhs, (0.0, 50.0 * t_scale), [0.0, impact_speed], events=separated, rtol=1e-10,
                    atol=[1e-12 * impact_speed * t_scale, 1e-12 * impact_speed], max_step=t_scale / 200.0)
    t_c = float(sol.t_events[0][0])
    return Collision(t_c, -float(sol.y_events[0][0][1]) / impact_speed, float(np.max(sol.y[0])), impact_speed,
                     effective_mass)
