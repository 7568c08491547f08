"""StatePoint: every parameter of one run (cgs units), validated, hashable, canonical.

A :class:`StatePoint` is frozen.  Parameters left as ``None`` (the timestep, the
contact stiffness, the box height) are resolved when it is made, so the canonical
JSON — and the run id hashed from it — always holds the values that run.  Numbers are
normalised to their declared type before hashing, so ``gamma=2`` and ``gamma=2.0``
name the same run.

Bad input raises :class:`ParameterError` naming the parameter, the value and what is
allowed, before anything is written or LAMMPS starts.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass

import numpy as np

from lmpgran.errors import ParameterError
from lmpgran.model import bands, contact, geometry, theory, validation, waveforms
from lmpgran.model.seeds import MARSAGLIA_MAX_SEED, MAX_SEED, replica_seed  # noqa: F401 - where users look
from lmpgran.model.waveforms import WAVEFORMS  # noqa: F401 - the allowed values, where users look

#: Parameters added after run ids were first published: left out of the canonical JSON
#: (hence of the run id) while they hold these defaults, so earlier runs keep their ids.
_ID_NEUTRAL_DEFAULTS = {"engine": "lammps", "poisson_ratio": 0.3, "replica": 0, "dimension": 2, "lateral": "walls",
                        "columns_y": None, "relax_friction": "contact", "youngs_modulus": None, "restitution": None,
                        # None only in a material's description, which runs ids never held before it existed
                        "stiffness": None, "damping": None, "tangential_damping_ratio": None}
#: Run controls: how long a run goes on, not what it simulates.  Never part of the canonical JSON
#: (so not of the run id): a run asked for a tighter target later is the same run, extended.
RUN_CONTROLS = ("target_error", "max_cycles")


@dataclass(frozen=True)
class StatePoint:
    """All parameters of one vibrated-bed run, in cgs units (cm, g, s, dyn).

    Parameters
    ----------
    n_particles : int
        N, number of discs (spheres in 3D).
    columns : int
        Sites of a layer along x: the box is columns·D wide.  In 2D the degeneracy Ω = columns.
    diameter : float
        D in cm.
    mass : float
        m in g (set per particle, independent of D).
    gravity : float
        g in cm/s².
    frequency : float
        f in Hz; ω = 2πf.
    gamma : float
        Γ = Aω²/g, so the amplitude is A = Γg/ω².
    waveform : {"sine", "triangle"}
        Floor motion, a name in :data:`lmpgran.model.waveforms.WAVEFORMS` (its strategy is
        :attr:`waveform_model`): A − A·cos(ωt) above the rest position, or a triangle wave of
        amplitude A and speed 4Af about the rest position.
    cycles : int
        Vibration cycles after relaxation (transient included).
    transient_cycles : int
        Leading cycles excluded from averages.
    block_cycles : int
        Cycles per averaging block (error bars come from the spread of blocks).
    sample_every : int
        Timesteps between samples of the profile and centre of mass.
    contact_model : {"hertz", "hooke", "hertz/material"} or None
        A name in :data:`lmpgran.model.contact.MODELS` (see :mod:`lmpgran.model.contact`; the law with
        this run's parameters is :attr:`contact`); None → ``hertz/material`` when ``youngs_modulus`` or
        ``restitution`` is given, else ``hertz``.  The contact is described by a spring and a dashpot
        (``stiffness``, ``damping``, ``tangential_damping_ratio``: hertz, hooke) or by a material
        (``youngs_modulus``, ``restitution``, with ``poisson_ratio``: hertz/material), never both.
    stiffness : float or None
        K (dyn/cm^{3/2} for hertz, dyn/cm for hooke); None → the law's default (1e6, 1e5).
    damping : float or None
        γ_n in s⁻¹; None → 2500.
    tangential_damping_ratio : float or None
        γ_t/γ_n; None → 0.5.
    friction : float
        Coulomb μ (particles and walls).
    youngs_modulus : float or None
        E in dyn/cm² (= Ba, the cgs unit of pressure; 1 MPa = 1e7 Ba) of particles and walls, hertz/material.
    restitution : float or None
        Normal coefficient of restitution e, 0 < e ≤ 1, hertz/material: that of every collision, particles
        with each other and with the walls, at any speed.
    timestep : float or None
        dt in s; None → the largest dt ≤ t_c/50 that puts a whole number of samples
        in one period.  A dt above t_c/20 is refused.
    box_height : float or None
        Height of the box above the floor's rest position in cm (a reflecting
        ceiling); None → room for the bed, the floor's travel and 4 closed-form jumps.
    seed : int
        Seed of the small random initial velocities (1 ≤ seed ≤ 899 999 999, as LAMMPS's
        Marsaglia generator needs; an engine may take fewer, see :func:`lmpgran.engines.check`).
    relax_threshold : float
        The bed is still when kinetic (translational + rotational) energy per
        particle < relax_threshold · m·g·D.
    relax_check_every : int
        Timesteps between checks of that criterion.
    relax_max_time : float
        Cap on relaxation in simulated s; reaching it fails the run.
    relax_drag : float
        Rate in s⁻¹ of a viscous drag (F = −m·rate·v) applied only while relaxing.
    relax_friction : {"contact", "static"}
        The tangential force while relaxing: ``"contact"`` the run's own (the paper's
        Coulomb-capped viscous friction, which holds no shear at rest, so the lattice folds
        into a denser packing and big 3D stacks creep for seconds), or ``"static"``, Coulomb
        friction on a tangential spring (:meth:`~lmpgran.model.contact.ContactModel.static_friction_coeffs`),
        which holds the lattice: the bed rests as the step of μ0 full layers and settles in a
        few thousand steps.  The vibration always uses the run's contact.  LAMMPS only.
    engine : str
        Which program runs the bed, one of :data:`lmpgran.engines.NAMES`: LAMMPS through its
        Python module (the default), or LIGGGHTS 3.8 (its command) with the contact law in its
        material parameters (see :mod:`lmpgran.engines`).  The name, and what only that engine
        needs, are checked where the engine is chosen (:func:`lmpgran.engines.check`), not here.
    poisson_ratio : float
        ν of discs and walls, −1 < ν < 0.5: hertz/material's E* = E/(2(1 − ν²)) and tangential spring; with
        a spring and dashpot only LIGGGHTS's ``hertz`` model uses it (it sets the tangential damping there).
    target_error : float or None
        Run control (not part of the run id): stop when the within-run relative error of T_f
        is at or below this (0 < target_error < 1) and at least ``cycles`` have run, checking
        after every block; None runs exactly ``cycles``.
    max_cycles : int or None
        Run control: with ``target_error``, the most cycles the run may take (≥ cycles;
        default 10·cycles).  A run that reaches it is recorded as not converged.
    replica : int
        Index of an independent realization of the same physics (≥ 0).  Replica 0 runs with
        ``seed`` itself, replica r ≥ 1 with a seed derived from (seed, r) (:attr:`run_seed`),
        so replicas are different trajectories and each is its own run.
    dimension : {2, 3}
        2: discs in a vertical plane (the paper's bed); 3: spheres in a box of ``columns`` ×
        ``columns_y`` sites, so Ω = columns · columns_y and μ0 = N/Ω (see :mod:`lmpgran.model.geometry`).
    columns_y : int or None
        3D only: sites along y (the box is columns_y·D deep); None → ``columns``.  Refused in 2D.
    lateral : {"walls", "periodic"}
        Flat granular side walls (as the paper's bed) or periodic lateral boundaries.
    """

    n_particles: int = 100
    columns: int = 4
    diameter: float = 0.2
    mass: float = 4.188e-3
    gravity: float = 981.0
    frequency: float = 20.0
    gamma: float = 2.0
    waveform: str = "sine"
    cycles: int = 200
    transient_cycles: int = 20
    block_cycles: int = 10
    sample_every: int = 100
    contact_model: str | None = dataclasses.field(default=None, metadata={
        "help": "hertz, hooke or hertz/material; default hertz, or hertz/material with --youngs-modulus"})
    stiffness: float | None = dataclasses.field(default=None, metadata={
        "help": "K of a hertz (dyn/cm^1.5, default 1e6) or hooke (dyn/cm, default 1e5) contact"})
    damping: float | None = dataclasses.field(default=None, metadata={
        "help": "γ_n in 1/s of a hertz or hooke contact; default 2500"})
    tangential_damping_ratio: float | None = dataclasses.field(default=None, metadata={
        "help": "γ_t/γ_n of a hertz or hooke contact; default 0.5"})
    friction: float = 0.5
    youngs_modulus: float | None = dataclasses.field(default=None, metadata={
        "help": "Young's modulus E in dyn/cm² (= Ba; 1 MPa = 1e7): the hertz/material contact, with --restitution"})
    restitution: float | None = dataclasses.field(default=None, metadata={
        "help": "coefficient of restitution e, 0 < e ≤ 1: the hertz/material contact, with --youngs-modulus"})
    timestep: float | None = None
    box_height: float | None = None
    seed: int = 12345
    relax_threshold: float = 1e-8
    relax_check_every: int = 1000
    relax_max_time: float = 2.0
    relax_drag: float = 100.0
    relax_friction: str = "contact"
    engine: str = "lammps"
    poisson_ratio: float = dataclasses.field(default=0.3, metadata={
        "help": "Poisson's ratio ν of particles and walls, -1 < ν < 0.5 (LIGGGHTS: ≥ 0); default 0.3"})
    replica: int = 0
    dimension: int = 2
    columns_y: int | None = None
    lateral: str = "walls"
    target_error: float | None = None
    max_cycles: int | None = None

    def __post_init__(self):
        validation.coerce_types(self)
        validation.check_ranges(self)
        if self.target_error is not None and self.max_cycles is None:
            object.__setattr__(self, "max_cycles", 10 * self.cycles)
        if self.columns_y is None:
            object.__setattr__(self, "columns_y", validation.auto_columns_y(self))
        validation.resolve_contact(self)
        if self.timestep is None:
            object.__setattr__(self, "timestep", validation.auto_timestep(self))
        if self.box_height is None:
            object.__setattr__(self, "box_height", validation.auto_box_height(self))
        validation.check_derived(self)

    # -- derived quantities ------------------------------------------------------------
    @property
    def radius(self):
        """R = D/2 in cm."""
        return self.diameter / 2.0

    @property
    def omega(self):
        """ω = 2πf in s⁻¹."""
        return 2.0 * math.pi * self.frequency

    @property
    def period(self):
        """Vibration period 1/f in s."""
        return 1.0 / self.frequency

    @property
    def amplitude(self):
        """A = Γg/ω² in cm."""
        return theory.amplitude(self.gamma, self.frequency, self.gravity)

    @property
    def geometry(self):
        """The bed's :class:`~lmpgran.model.geometry.BedGeometry`: box, lattice, axes, lateral boundaries."""
        return geometry.geometry(self.dimension, self.lateral, self.columns, self.columns_y, self.diameter)

    @property
    def degeneracy(self):
        """Ω, the sites of one layer: ``columns`` in 2D, ``columns · columns_y`` in 3D."""
        return self.geometry.degeneracy

    @property
    def velocity_bands(self):
        """The height bands of the velocity histograms (:func:`lmpgran.model.bands.bands`)."""
        return bands.bands(self.amplitude, self.mu0, self.diameter)

    @property
    def velocity_range(self):
        """Half-width of the velocity histograms in cm/s (:func:`lmpgran.model.bands.histogram_range`)."""
        return bands.histogram_range(self.gamma, self.gravity, self.omega)

    @property
    def mu0(self):
        """μ0 = N/Ω, the rest thickness of the bed in layers."""
        return self.n_particles / self.degeneracy

    @property
    def width(self):
        """Box width columns·D along x in cm."""
        return self.columns * self.diameter

    @property
    def waveform_model(self) -> waveforms.Waveform:
        """The floor's motion: the :class:`~lmpgran.model.waveforms.Waveform` called :attr:`waveform`."""
        return waveforms.WAVEFORMS[self.waveform]

    @property
    def floor_mean(self):
        """Mean height of the floor in cm, relative to its rest position (0)."""
        return self.waveform_model.mean_position(self.amplitude)

    def floor_position(self, steps):
        """Floor position in cm above its rest position after ``steps`` steps of vibration.

        Sine: A − A·cos(ωt); triangle: A·(2/π)·asin(sin ωt), with t = steps·dt.

        Parameters
        ----------
        steps : int or ndarray of int
        """
        phase = self.omega * np.asarray(steps, dtype=np.float64) * self.timestep
        return self.waveform_model.position(self.amplitude, phase)

    @property
    def run_seed(self):
        """The random seed this run uses: ``seed`` for replica 0, else one derived from (seed, replica)."""
        return replica_seed(self.seed, self.replica)

    @property
    def point_id(self):
        """Run id of replica 0 of this StatePoint: the id shared by all its replicas."""
        return self.run_id if self.replica == 0 else self.replace(replica=0).run_id

    @property
    def contact(self):
        """The :class:`lmpgran.model.contact.ContactModel` of this run."""
        return contact.ContactModel(
            self.contact_model, self.stiffness, self.damping, self.tangential_damping_ratio, self.friction,
            youngs_modulus=self.youngs_modulus, poisson_ratio=self.poisson_ratio, restitution=self.restitution,
        )

    @property
    def impact_speed(self):
        """Reference collision speed in cm/s (see :func:`lmpgran.model.contact.reference_impact_speed`)."""
        return contact.reference_impact_speed(self.gamma, self.frequency, self.gravity, self.diameter)

    def collisions(self):
        """Particle–particle and particle–wall collisions at :attr:`impact_speed`.

        Returns
        -------
        dict
            ``{"particle": Collision, "wall": Collision}``.
        """
        model = self.contact
        return {
            "particle": model.collision(self.mass / 2.0, self.impact_speed, self.radius / 2.0),
            "wall": model.collision(self.mass, self.impact_speed, self.radius),
        }

    @property
    def steps_per_cycle(self):
        """Timesteps in one vibration period (rounded)."""
        return round(self.period / self.timestep)

    @property
    def block_steps(self):
        """Timesteps per averaging block, a whole number of samples."""
        samples = max(1, round(self.block_cycles * self.period / (self.timestep * self.sample_every)))
        return samples * self.sample_every

    @property
    def n_blocks(self):
        """Averaging blocks after the transient."""
        return (self.cycles - self.transient_cycles) // self.block_cycles

    @property
    def transient_blocks(self):
        """Blocks run before sampling starts (the transient, rounded up to blocks)."""
        return math.ceil(self.transient_cycles / self.block_cycles)

    @property
    def layers_below(self):
        """Layer bins kept below layer 1 (heights < 0): the floor travels below the mean."""
        return math.ceil(2.0 * self.amplitude / self.diameter) + 2

    @property
    def n_layers(self):
        """Layer bins in all: chunk id c of the input holds layer i = c − layers_below."""
        above = math.ceil((self.box_height + 2.0 * self.amplitude) / self.diameter) + 2
        return self.layers_below + above

    @property
    def relax_max_steps(self):
        """Cap on relaxation in timesteps, a multiple of ``relax_check_every``."""
        checks = max(1, math.ceil(self.relax_max_time / self.timestep / self.relax_check_every))
        return checks * self.relax_check_every

    # -- identity ----------------------------------------------------------------------
    def to_dict(self):
        """Plain dict of the resolved parameters (JSON-ready)."""
        return {f.name: getattr(self, f.name) for f in _public_fields()}

    def canonical_json(self):
        """Canonical JSON: sorted keys, numbers in their declared type, no whitespace.

        ``engine`` and ``poisson_ratio`` are left out while at their defaults (see
        ``_ID_NEUTRAL_DEFAULTS``): a LAMMPS run has the id it had before they existed.
        """
        values = {k: v for k, v in self.to_dict().items()
                  if not (k in _ID_NEUTRAL_DEFAULTS and v == _ID_NEUTRAL_DEFAULTS[k]) and k not in RUN_CONTROLS}
        return json.dumps(values, sort_keys=True, separators=(",", ":"))

    @property
    def run_id(self):
        """Stable 16-hex-digit id: SHA-256 of :meth:`canonical_json`."""
        return hashlib.sha256(self.canonical_json().encode()).hexdigest()[:16]

    def at_length(self, cycles):
        """The same run at a fixed length of ``cycles`` (no run controls).

        What a run that went on to ``cycles`` simulated.
        """
        return self.replace(cycles=cycles, target_error=None, max_cycles=None)

    @property
    def converges(self):
        """Whether the run goes on until its T_f error reaches ``target_error``."""
        return self.target_error is not None

    def replace(self, **changes):
        """A new StatePoint with some parameters changed (derived defaults re-resolved unless given)."""
        values = self.input_dict()
        values.update(changes)
        return StatePoint(**values)

    def input_dict(self):
        """Parameters as given.

        Resolved defaults that depend on others set back to None when they equal the automatic value, so :meth:`replace`
        re-derives them.
        """
        values = self.to_dict()
        given = {name for name in contact.DESCRIPTION_FIELDS if values[name] is not None}
        automatic = {"contact_model": contact.implied_model(given), **contact.MODELS[self.contact_model].defaults}
        for name, auto in (
            *automatic.items(),
            ("timestep", validation.auto_timestep(self)),
            ("box_height", validation.auto_box_height(self)),
            ("columns_y", validation.auto_columns_y(self)),
        ):
            if values[name] == auto:
                values[name] = None
        return values

    @classmethod
    def from_dict(cls, values):
        """Make a StatePoint from a mapping, refusing unknown keys by name."""
        known = {f.name for f in _public_fields()}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ParameterError(unknown[0], values[unknown[0]], f"unknown parameter; known: {', '.join(sorted(known))}")
        return cls(**values)

    @classmethod
    def from_json(cls, text):
        """Inverse of :meth:`canonical_json`."""
        return cls.from_dict(json.loads(text))


def _public_fields():
    return [f for f in dataclasses.fields(StatePoint) if not f.name.startswith("_")]

