"""Checks of a StatePoint's parameters and its automatic values (timestep, box height).

Bad input raises :class:`lmpgran.errors.ParameterError` naming the parameter, the value and
what would be accepted; its message is built only when a check fails.  What holds for one engine
only (its seeds, its contact models, stopping when converged) is not checked here but where the
engine is chosen (:func:`lmpgran.engines.check`): the model imports nothing above it.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import re
from collections.abc import Callable

from lmpgran.errors import ParameterError
from lmpgran.model import contact, geometry, theory, waveforms
from lmpgran.model.seeds import MARSAGLIA_MAX_SEED, MAX_SEED

#: The tangential force while relaxing: the run's own contact, or static (spring) friction.
RELAX_FRICTIONS = ("contact", "static")
#: What an engine's name may be (which names there are is the engines' registry's, :func:`lmpgran.engines.check`).
ENGINE_NAME = re.compile(r"[a-z][a-z0-9_]{0,31}")
_OPTIONAL = {"stiffness", "timestep", "box_height", "target_error", "max_cycles", "columns_y", "contact_model",
             *contact.DESCRIPTION_FIELDS}


def is_integer(value: object) -> bool:
    """Whether ``value`` is an ``int`` and not a ``bool`` (which Python counts as one)."""
    return isinstance(value, int) and not isinstance(value, bool)


def coerce_types(sp) -> None:
    """Normalise each field to its declared type; refuse what cannot be."""
    for f in dataclasses.fields(sp):
        value = getattr(sp, f.name)
        kind = f.type.split(" | ")[0] if isinstance(f.type, str) else f.type
        if value is None and f.name in _OPTIONAL:
            continue
        if kind == "int":
            ok = is_integer(value)
            if isinstance(value, float) and value.is_integer():
                value, ok = int(value), True
            if not ok:
                raise ParameterError(f.name, value, "must be an integer")
        elif kind == "float":
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParameterError(f.name, value, "must be a number")
            value = float(value)
            if not math.isfinite(value):
                raise ParameterError(f.name, value, "must be finite")
        elif kind == "str" and not isinstance(value, str):
            raise ParameterError(f.name, value, "must be a string")
        object.__setattr__(sp, f.name, value)


def _require(sp, name: str, ok: bool, allowed: str | Callable[[], str]) -> None:
    """Raise ParameterError(name) unless ``ok``.

    ``allowed`` is the message, or a function making it (called only when the check fails, for messages that cost
    something to build).
    """
    if not ok:
        raise ParameterError(name, getattr(sp, name), allowed() if callable(allowed) else allowed)


def _one_of(names) -> Callable[[], str]:
    return lambda: f"must be one of {', '.join(map(str, names))}"


def check_ranges(sp) -> None:
    """The ranges of the given parameters (before the automatic ones are filled in)."""
    positive = ("diameter", "mass", "gravity", "frequency", "gamma", "relax_threshold", "relax_max_time")
    for name in positive:
        _require(sp, name, getattr(sp, name) > 0, "must be > 0")
    for name in ("damping", "tangential_damping_ratio", "friction", "relax_drag"):
        _require(sp, name, getattr(sp, name) is None or getattr(sp, name) >= 0, "must be ≥ 0")
    _check_shape(sp)
    _require(sp, "waveform", sp.waveform in waveforms.WAVEFORMS, _one_of(waveforms.WAVEFORMS))
    _require(sp, "engine", ENGINE_NAME.fullmatch(sp.engine) is not None,
             "must be an engine's name: lower-case letters, digits and '_' (see lmpgran.engines.NAMES)")
    _require(sp, "relax_friction", sp.relax_friction in RELAX_FRICTIONS, _one_of(RELAX_FRICTIONS))
    _check_materials(sp)
    _require(sp, "contact_model", sp.contact_model is None or sp.contact_model in contact.MODELS,
             _one_of(contact.MODELS))
    _require(sp, "cycles", sp.cycles >= 1, "must be ≥ 1")
    _require(sp, "transient_cycles", 0 <= sp.transient_cycles < sp.cycles,
             lambda: f"must be ≥ 0 and < cycles ({sp.cycles})")
    _require(sp, "block_cycles", sp.block_cycles >= 1, "must be ≥ 1")
    _require(
        sp,
        "block_cycles",
        (sp.cycles - sp.transient_cycles) // sp.block_cycles >= 2,
        lambda: f"must leave at least 2 blocks after the transient ({sp.cycles - sp.transient_cycles} cycles)",
    )
    _require(sp, "sample_every", sp.sample_every >= 1, "must be ≥ 1")
    _require(sp, "relax_check_every", sp.relax_check_every >= 1, "must be ≥ 1")
    _require(sp, "seed", 1 <= sp.seed <= MAX_SEED,
             lambda: f"must be in [1, {MAX_SEED}] (LAMMPS's Marsaglia generator takes seeds up to "
                     f"{MARSAGLIA_MAX_SEED}; the input also uses seed + 1)")
    _require(sp, "replica", sp.replica >= 0, "must be ≥ 0")
    for name in ("stiffness", "timestep", "box_height"):
        value = getattr(sp, name)
        _require(sp, name, value is None or value > 0, "must be > 0 (or omitted for the automatic value)")
    _check_run_controls(sp)


def _check_materials(sp):
    """The ranges of the material parameters (cgs: E in dyn/cm² = Ba)."""
    _require(sp, "poisson_ratio", -1.0 < sp.poisson_ratio < 0.5, "must be > -1 and < 0.5")
    _require(sp, "youngs_modulus", sp.youngs_modulus is None or sp.youngs_modulus > 0,
             "must be > 0 (dyn/cm² = Ba; 1 MPa = 1e7)")
    _require(sp, "restitution", sp.restitution is None or 0.0 < sp.restitution <= 1.0, "must be > 0 and ≤ 1")


def resolve_contact(sp) -> None:
    """The contact's description.

    Its law (``contact_model``, implied by the fields given when not named), the fields of the other description
    refused, the law's required fields asked for, its defaults filled in.

    A StatePoint gives one description or the other: a spring and a dashpot (``stiffness``, ``damping``,
    ``tangential_damping_ratio``) or a material (``youngs_modulus``, ``restitution``).
    """
    given = {name for name in contact.DESCRIPTION_FIELDS if getattr(sp, name) is not None}
    if sp.contact_model is None:
        object.__setattr__(sp, "contact_model", contact.implied_model(given))
    law = contact.MODELS[sp.contact_model]
    for name in sorted(given - set(law.fields), key=contact.DESCRIPTION_FIELDS.index):
        _require(sp, name, False, f"is not a parameter of contact_model = '{law.name}' (it takes "
                 f"{', '.join(law.fields)}): give a spring and dashpot (stiffness, damping) or a material "
                 "(youngs_modulus, restitution), not both")
    for name in law.required:
        if name not in given:
            _require(sp, name, False, f"is needed by contact_model = '{law.name}' (it takes "
                     f"{', '.join(law.required)}, with poisson_ratio and friction)")
    for name, value in law.defaults.items():
        if getattr(sp, name) is None:
            object.__setattr__(sp, name, value)


def _check_shape(sp):
    """Dimension, lateral boundaries, the sites of a layer, and enough particles for one layer."""
    _require(sp, "dimension", sp.dimension in geometry.DIMENSIONS, _one_of(geometry.DIMENSIONS))
    _require(sp, "lateral", sp.lateral in geometry.LATERAL_NAMES, _one_of(geometry.LATERAL_NAMES))
    space, lateral = geometry.SPACES[sp.dimension], geometry.LATERALS[sp.lateral]
    depth = len(space.lateral_axes) > 1
    _require(sp, "columns_y", sp.columns_y is None or depth,
             lambda: f"is for dimension = 3 only (a {sp.dimension}D bed has one lateral axis, x); leave it out")
    least = lateral.minimum_columns
    for name in ("columns", "columns_y") if depth else ("columns",):
        value = getattr(sp, name)
        _require(sp, name, value is None or value >= least, lambda: f"must be ≥ {least}" + (
            f" with lateral = '{sp.lateral}' (a particle must not touch its own image)" if least > 1 else ""))
    omega = _degeneracy(sp)
    sites = "Ω = columns · columns_y" if depth else "columns"
    _require(sp, "n_particles", sp.n_particles >= omega, lambda: f"must be ≥ {sites} ({omega}): at least one full layer")


def auto_columns_y(sp):
    """``columns_y`` when not given: ``columns`` for a bed with a second lateral axis (3D), else None."""
    return sp.columns if len(geometry.SPACES[sp.dimension].lateral_axes) > 1 else None


def _check_run_controls(sp):
    target, most = sp.target_error, sp.max_cycles
    _require(sp, "target_error", target is None or 0.0 < target < 1.0,
             "must be > 0 and < 1 (a relative error of T_f, e.g. 0.03)")
    _require(sp, "max_cycles", most is None or target is not None, "needs target_error (it caps a run that converges)")
    _require(sp, "max_cycles", most is None or most >= sp.cycles, lambda: f"must be ≥ cycles ({sp.cycles})")


def _shortest_contact_time(sp):
    """The shorter of the disc–disc and disc–wall contact times at the reference impact speed, in s (the
    contact resolved, :func:`resolve_contact`).
    """
    v = contact.reference_impact_speed(sp.gamma, sp.frequency, sp.gravity, sp.diameter)
    try:
        return _contact_time(sp.contact, sp.mass, sp.radius, v)
    except ValueError as err:
        raise ParameterError("damping", sp.damping, str(err).split(": ", 1)[-1]) from None


@functools.lru_cache(maxsize=4096)
def _contact_time(model: contact.ContactModel, mass: float, radius: float, speed: float) -> float:
    """Cached: a collision is integrated numerically (tens of ms), and sweeps build many alike StatePoints."""
    return min(model.collision(mass / 2.0, speed, radius / 2.0).contact_time,
               model.collision(mass, speed, radius).contact_time)


def auto_timestep(sp):
    """Largest dt ≤ t_c/50 with a whole number of samples per period."""
    dt_max = _shortest_contact_time(sp) / contact.STEPS_PER_CONTACT
    period = 1.0 / sp.frequency
    samples_per_period = math.ceil(period / (sp.sample_every * dt_max))
    return period / (samples_per_period * sp.sample_every)


#: Room above the bed, in units of eq. 1a's T_f (plate-mean H0), that the automatic box height leaves:
#: measured T_f reach 2.6× eq. 1a at Γ = 4 and 4× at Γ = 20 (γ_n = 500 s⁻¹), so 60 of them put the
#: ceiling 15 or more measured T_f above the bed, where the occupancy is below exp(−15) ≈ 3e-7.
BOX_HEIGHT_TEMPERATURES = 60.0


def auto_box_height(sp):
    """Bed thickness + twice the floor's travel + the larger of (4 closed-form jumps + 10 D) and
    ``BOX_HEIGHT_TEMPERATURES`` × eq. 1a's T_f, in cm.

    The jumps alone would put the ceiling within reach of the hot beds of the paper's presets (N = 100 at
    Γ ≥ 3, Ω = 8 at Γ ≥ 2.5), which :mod:`lmpgran.analysis.confinement` would flag. The box height is part
    of the run id: a run folder made with another box height holds another run, and still loads.

    The room is the sine floor's whatever the waveform, so that a StatePoint's box (and so its run id) does not
    depend on which H0 the waveform's eq. 1a would give.
    """
    a = theory.amplitude(sp.gamma, sp.frequency, sp.gravity)
    jump = theory.jump_height_cm(sp.gamma, sp.frequency, sp.gravity, "plate_mean")
    t_f = float(theory.fermi_temperature_eq1a(sp.gamma, sp.diameter, sp.frequency, sp.gravity, "plate_mean"))
    layers = math.ceil(sp.n_particles / _degeneracy(sp))
    room = max(4.0 * jump + 10.0 * sp.diameter, BOX_HEIGHT_TEMPERATURES * t_f)
    return layers * sp.diameter + 2.0 * a + room


def _degeneracy(sp):
    return geometry.geometry(sp.dimension, sp.lateral, sp.columns, sp.columns_y, sp.diameter).degeneracy


def _required_box_height(sp):
    a = theory.amplitude(sp.gamma, sp.frequency, sp.gravity)
    jump = theory.jump_height_cm(sp.gamma, sp.frequency, sp.gravity, "plate_mean")
    layers = math.ceil(sp.n_particles / _degeneracy(sp))
    return layers * sp.diameter + 2.0 * a + jump + 2.0 * sp.diameter


def check_derived(sp) -> None:
    """What depends on the automatic values: the timestep, the box."""
    t_c = _shortest_contact_time(sp)
    limit = t_c / contact.MIN_STEPS_PER_CONTACT
    _require(sp, "timestep", sp.timestep <= limit,
             lambda: f"must be ≤ t_c/{contact.MIN_STEPS_PER_CONTACT} = {limit:.4g} s (contact time t_c = {t_c:.4g} s)")
    _require(sp, "timestep", sp.period / sp.timestep >= 10,
             lambda: f"must resolve the vibration: ≤ period/10 = {sp.period / 10:.4g} s")
    need = _required_box_height(sp)
    _require(
        sp,
        "box_height",
        sp.box_height >= need,
        lambda: f"too short for the bed's expansion: needs ≥ {need:.4g} cm (bed + floor travel + jump + 2 D)",
    )
