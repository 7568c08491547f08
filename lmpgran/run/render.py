"""StatePoint → LAMMPS (or LIGGGHTS) input text, through the Jinja2 templates in ``templates/``.

``bed2d.lmp.j2`` is the LAMMPS input; ``bed2d.liggghts.j2`` the same bed for LIGGGHTS
3.8 (``engine = "liggghts"``), which also needs the floor mesh ``floor.stl``
(:func:`floor_mesh`).

Rendering is pure: the same StatePoint and options always give the same text.  The
environment uses ``StrictUndefined``, so a template that names a missing value fails
instead of writing an empty string into the input.

The rendered input marks each long ``run`` with a comment
``# lmpgran: chunked-run NSTEPS``; the runner executes those runs in chunks of NSTEPS
(for progress and live accumulation), and the ``lmp`` executable runs them whole.

The vibration is cut into *segments* at the end of the transient and at every
checkpoint step (a whole number of blocks, hence of cycles); each checkpoint is a
``write_restart restart.STEP.bin`` marked ``# lmpgran: checkpoint STEP``.  The same
template, given ``resume_step``, renders the input that continues a run from its
restart file: it redefines what a restart file does not hold (fixes, computes,
variables) and runs the remaining segments, appending to the output files.
"""

from __future__ import annotations

import hashlib
import itertools
import math
from dataclasses import dataclass
from importlib import resources

import jinja2
import numpy as np

from lmpgran import __version__
from lmpgran.model import contact, params
from lmpgran.model.params import StatePoint

BED_TEMPLATE = "bed2d.lmp.j2"
LIGGGHTS_TEMPLATE = "bed2d.liggghts.j2"
FLOOR_TEMPLATE = "floor.stl.j2"
#: Half the periodic z extent of a LIGGGHTS bed, in diameters (its mesh neighbour lists fail
#: with "assertion failed (region_neighbor_list_I.h)" when the box is one diameter thick).
LIGGGHTS_HALF_THICKNESS = 2.5
HEIGHT_REFERENCES = ("mean", "floor", "lowest")

#: Speed of the random initial velocities, as a fraction of sqrt(g·D).
INITIAL_SPEED_FRACTION = 1e-3


def template_dir():
    """Folder holding the shipped templates (works for editable and wheel installs)."""
    return resources.files("lmpgran.templates")


def _environment():
    loader = jinja2.FileSystemLoader(str(template_dir()))
    return jinja2.Environment(
        loader=loader,
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
        trim_blocks=True,
        lstrip_blocks=True,
    )


def template_name(sp: StatePoint):
    """The template a StatePoint's engine renders."""
    return LIGGGHTS_TEMPLATE if sp.engine == "liggghts" else BED_TEMPLATE


def template_source(name=BED_TEMPLATE):
    """Text of a template file."""
    return (template_dir() / name).read_text()


def template_hash(name=BED_TEMPLATE):
    """SHA-256 (hex) of a template file's text."""
    return hashlib.sha256(template_source(name).encode()).hexdigest()


@dataclass(frozen=True)
class Segment:
    """One uninterrupted ``run`` of the vibration.

    Attributes
    ----------
    start, stop : int
        Vibration steps (0 = start of vibration) the segment runs between.
    phase : {"transient", "sampling"}
    checkpoint : bool
        Whether a restart file is written at ``stop``.
    redefine_floor : bool
        Whether the sine floor's ``wiggle`` fix is defined anew at ``start`` (on a
        checkpoint step, as a resumed run must do).
    """

    start: int
    stop: int
    phase: str
    checkpoint: bool
    redefine_floor: bool


def checkpoint_steps(sp: StatePoint, checkpoint_every: int | None):
    """Vibration steps between checkpoints (``checkpoint_every`` blocks), or None."""
    if checkpoint_every is None:
        return None
    if not isinstance(checkpoint_every, int) or isinstance(checkpoint_every, bool) or checkpoint_every < 1:
        raise ValueError(f"checkpoint_every = {checkpoint_every!r}: must be a positive number of blocks or None")
    return checkpoint_every * sp.block_steps


def segments(sp: StatePoint, checkpoint_every: int | None = None, resume_step: int = 0, checkpoint_at_end=False):
    """The segments of the vibration from ``resume_step`` to its end.

    ``checkpoint_at_end``: also write a restart file at the end (a run that may be extended later).

    Returns
    -------
    list of Segment
    """
    every = checkpoint_steps(sp, checkpoint_every)
    transient = sp.transient_blocks * sp.block_steps
    total = transient + sp.n_blocks * sp.block_steps
    cuts = {resume_step, transient, total}
    if every:
        cuts.update(range(every, total, every))
    bounds = sorted(c for c in cuts if resume_step <= c <= total)
    out = []
    for start, stop in itertools.pairwise(bounds):
        on_checkpoint = bool(every) and start % every == 0
        out.append(Segment(
            start=start,
            stop=stop,
            phase="transient" if stop <= transient else "sampling",
            checkpoint=bool(every) and stop % every == 0 and (stop < total or checkpoint_at_end),
            redefine_floor=sp.waveform == "sine" and on_checkpoint and start > resume_step,
        ))
    return out


def _check_options(sp, dump_every, checkpoint_every, resume_step):
    if dump_every is not None and (not isinstance(dump_every, int) or dump_every < 1):
        raise ValueError(f"dump_every = {dump_every!r}: must be a positive integer or None")
    every = checkpoint_steps(sp, checkpoint_every)
    if resume_step is not None and (not every or resume_step <= 0 or resume_step % every):
        raise ValueError(f"resume_step = {resume_step!r}: not a checkpoint step of checkpoint_every = {checkpoint_every}")
    return every


def _bed_context(sp, template_name, dump_every, checkpoint_every, resume_step, checkpoint_at_end=False):
    """What both engines' templates need: the bed, the box, the run's segments."""
    every = _check_options(sp, dump_every, checkpoint_every, resume_step)
    full_layers, extra = divmod(sp.n_particles, sp.columns)
    return {
        "sp": sp,
        "version": __version__,
        "run_id": sp.run_id,
        "template_name": template_name,
        "amplitude": sp.amplitude,
        "full_layers": full_layers,
        "extra_particles": extra,
        "extra_sites": [((j + 0.5) * sp.diameter, (full_layers + 0.5) * sp.diameter) for j in range(extra)],
        "box_lo": -(2.0 * sp.amplitude + sp.diameter),
        "initial_speed": INITIAL_SPEED_FRACTION * math.sqrt(sp.gravity * sp.diameter),
        "skin": 0.1 * sp.diameter,
        "drag_coefficient": sp.mass * sp.relax_drag,
        "transient_steps": sp.transient_blocks * sp.block_steps,
        "sample_steps": sp.n_blocks * sp.block_steps,
        "dump_every": dump_every,
        "checkpoint_steps": every,
        "resume_step": resume_step,
        "restart_file": f"restart.{resume_step}.bin" if resume_step is not None else None,
        "segments": segments(sp, checkpoint_every, resume_step or 0, checkpoint_at_end),
    }


def render(sp: StatePoint, dump_every: int | None = None, checkpoint_every: int | None = None,
           resume_step: int | None = None, checkpoint_at_end: bool = False) -> str:
    """Render the input of one run for its engine (complete, or continuing from a checkpoint).

    Parameters
    ----------
    sp : StatePoint
        The run's parameters; ``sp.engine`` picks the template (LAMMPS or LIGGGHTS).
    dump_every : int or None
        Also write a dump (``dump.lammpstrj`` or ``dump.liggghts``: id x y vx vy radius,
        sorted by id) every so many steps during vibration; None writes no dump.
    checkpoint_every : int or None
        Write a restart file every so many blocks of vibration; None writes none.
    resume_step : int or None
        Continue from ``restart.<resume_step>.bin`` (a checkpoint step of the same
        ``checkpoint_every``) instead of building and relaxing the bed.
    checkpoint_at_end : bool
        Also write a restart file at the end of the vibration (LAMMPS only), so that the run can
        be extended later.

    Returns
    -------
    str
        Input text (for LIGGGHTS, to run next to the mesh of :func:`floor_mesh`).
    """
    if sp.engine == "liggghts":
        return render_liggghts(sp, dump_every, checkpoint_every, resume_step)
    context = _bed_context(sp, BED_TEMPLATE, dump_every, checkpoint_every, resume_step, checkpoint_at_end)
    context.update({
        "half_thickness": sp.diameter / 2.0,
        "pair_coeffs": sp.contact.lammps_coeffs(sp.radius / 2.0),
        "wall_coeffs": sp.contact.lammps_coeffs(sp.radius),
        "samples_per_block": sp.block_steps // sp.sample_every,
        "references": HEIGHT_REFERENCES,
        "layers_below": sp.layers_below,
        "n_layers": sp.n_layers,
    })
    return _environment().get_template(BED_TEMPLATE).render(**context)


# --------------------------------------------------------------------------- LIGGGHTS


def floor_displacement(sp: StatePoint, steps):
    """Where the LIGGGHTS floor is after ``steps`` steps of vibration, in cm above its rest position.

    The input moves the mesh by v((k + ½)·dt)·dt at step k (``move/mesh linear/variable``);
    this is that sum: for the sine A·(1 − cos nθ)·(θ/2)/sin(θ/2) with θ = ω·dt (the
    continuous A − A·cos ωt to a relative 1e-7), for the triangle the count of steps
    moving up less those moving down, times 4Af·dt.
    """
    theta = sp.omega * sp.timestep
    if sp.waveform == "sine":
        return sp.amplitude * (1.0 - math.cos(steps * theta)) * (theta / 2.0) / math.sin(theta / 2.0)
    total, chunk = 0, 10_000_000
    for start in range(0, steps, chunk):
        k = np.arange(start, min(steps, start + chunk), dtype=np.float64)
        up = np.cos(sp.omega * (k + 0.5) * sp.timestep) > 0
        total += 2 * int(np.count_nonzero(up)) - k.size
    return 4.0 * sp.amplitude * sp.frequency * sp.timestep * total


def floor_mesh(sp: StatePoint) -> str:
    """The floor of a LIGGGHTS bed as an ASCII STL (``floor.stl``): the plane y = 0 across the box."""
    half = LIGGGHTS_HALF_THICKNESS * sp.diameter
    return _environment().get_template(FLOOR_TEMPLATE).render(x_lo=0.0, x_hi=sp.width, z_lo=-0.8 * half,
                                                                z_hi=0.8 * half)


def render_liggghts(sp: StatePoint, dump_every=None, checkpoint_every=None, resume_step=None) -> str:
    """The LIGGGHTS input of one run (see :func:`render`); needs ``floor.stl`` beside it."""
    context = _bed_context(sp, LIGGGHTS_TEMPLATE, dump_every, checkpoint_every, resume_step)
    materials = contact.liggghts_contact(sp.contact, sp.mass, sp.radius, sp.poisson_ratio,
                                         sp.restitution_matching_speed)
    context.update({
        "half_thickness": LIGGGHTS_HALF_THICKNESS * sp.diameter,
        "box_top": sp.box_height + sp.diameter,
        "materials": materials,
        "tangential": materials.tangential,
        "seeds": params.liggghts_seeds(sp.run_seed),
        "relax_checks": sp.relax_max_steps // sp.relax_check_every,
        "resume_floor_y": floor_displacement(sp, resume_step) if resume_step else 0.0,
    })
    return _environment().get_template(LIGGGHTS_TEMPLATE).render(**context)
