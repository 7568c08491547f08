"""What LIGGGHTS needs of a StatePoint: the contact law in its material parameters, and prime seeds.

LIGGGHTS 3.8 takes contact laws from ``fix property/global`` per atom type and wants its
random seeds prime and above 10000; both are worked out here from the engine-neutral
:class:`lmpgran.model.contact.ContactModel` and StatePoint seed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from lmpgran.model.contact import Collision, ContactModel
from lmpgran.model.contact_laws import given
from lmpgran.model.seeds import MARSAGLIA_MAX_SEED, REPLICA_SEED_MAX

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
    (the floor's peak speed Γg/ω; see :func:`lmpgran.engines.liggghts.restitution_matching_speed`).

    ``hertz/material`` → ``model hertz`` with the material's own E, ν and e for discs and walls alike (LIGGGHTS's
    damping is the law's, :class:`lmpgran.model.contact.HertzMaterial`: e at every speed, no matching speed).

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


def _hooke(model: ContactModel, mass, radius, poisson_ratio, matching_speed, friction) -> LiggghtsContact:
    """``model hooke/stiffness``, ``tangential no_history``: the paper's law exactly."""
    gamma_t = given(model.tangential_damping_ratio, "tangential_damping_ratio") * given(model.damping, "damping")
    return LiggghtsContact("hooke/stiffness", "no_history", (
        ("kn", "peratomtypepair", _pair_matrix(model.stiffness, model.stiffness)),
        ("kt", "peratomtypepair", _pair_matrix(0.0, 0.0)),
        ("gamman", "peratomtypepair", _pair_matrix(model.damping, model.damping)),
        ("gammat", "peratomtypepair", _pair_matrix(gamma_t, gamma_t)),
        friction,
    ))


def _hertz(model: ContactModel, mass, radius, poisson_ratio, matching_speed, friction) -> LiggghtsContact:
    """``model hertz``, ``tangential history``: Young's moduli for K, restitutions at the matching speed."""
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


def _hertz_material(model: ContactModel, mass, radius, poisson_ratio, matching_speed, friction) -> LiggghtsContact:
    """``model hertz``, ``tangential history``: the material's E, ν and e, discs and walls of one material."""
    e = model.restitution
    return LiggghtsContact("hertz", "history", (
        ("youngsModulus", "peratomtype", (model.youngs_modulus, model.youngs_modulus)),
        ("poissonsRatio", "peratomtype", (model.poisson_ratio, model.poisson_ratio)),
        ("coefficientRestitution", "peratomtypepair", _pair_matrix(e, e)),
        friction,
    ))


#: Contact model name (:data:`lmpgran.model.contact.MODELS`) → its mapping to LIGGGHTS's parameters: the
#: contact models the LIGGGHTS engine has (it refuses the others).
CONTACTS = {"hooke": _hooke, "hertz": _hertz, "hertz/material": _hertz_material}


def liggghts_contact(model: ContactModel, mass, radius, poisson_ratio, matching_speed) -> LiggghtsContact:
    """Express a contact model in LIGGGHTS's parameters (see :class:`LiggghtsContact`).

    Parameters
    ----------
    model : ContactModel
        Its law must be one of :data:`CONTACTS`.
    mass : float
        Disc mass m in g (m_eff = m/2 between discs, m against a wall).
    radius : float
        Disc radius R in cm.
    poisson_ratio : float
        ν (−1 < ν < 0.5) of discs and walls; used by ``hertz`` (``hertz/material`` has its own, ``model.poisson_ratio``).
    matching_speed : float
        Impact speed in cm/s at which ``hertz`` restitutions are taken from the paper's law.

    Returns
    -------
    LiggghtsContact
    """
    friction = ("coefficientFriction", "peratomtypepair", _pair_matrix(model.friction, model.friction))
    return CONTACTS[model.name](model, mass, radius, poisson_ratio, matching_speed, friction)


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


# --------------------------------------------------------------------------- seeds


def is_prime(n):
    """Whether the integer n is prime (trial division; n < 2**31 here)."""
    if n < 2:
        return False
    if n % 2 == 0:
        return n == 2
    return all(n % k for k in range(3, math.isqrt(n) + 1, 2))


#: Spacing of the LIGGGHTS seeds of consecutive StatePoint seeds: prime gaps below 2**31
#: are at most 292, so the first primes after b and after b + 300 (b = 10007 + 600·seed)
#: never meet those of another seed.
_SEED_SPACING = 600
#: Largest StatePoint seed a LIGGGHTS run can take: both its seeds (the primes after b and b + 300, with
#: b = 10007 + 600·seed; prime gaps are below 300 there) must be valid Marsaglia seeds.
LIGGGHTS_MAX_SEED = (MARSAGLIA_MAX_SEED - 10007 - _SEED_SPACING) // _SEED_SPACING
assert LIGGGHTS_MAX_SEED == REPLICA_SEED_MAX, "replica seeds must stay within what LIGGGHTS takes"


def _next_prime(n):
    while not is_prime(n):
        n += 1
    return n


def liggghts_seeds(seed):
    """Two prime seeds above 10000 (LIGGGHTS refuses others) for a StatePoint seed.

    The first primes ≥ b and ≥ b + 300, with b = 10007 + 600·seed: different seeds give
    different primes, and the two streams of one seed are not those of another.
    """
    base = 10007 + _SEED_SPACING * seed
    return _next_prime(base), _next_prime(base + _SEED_SPACING // 2)
