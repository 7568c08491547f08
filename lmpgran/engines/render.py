"""StatePoint → input text, through the Jinja2 templates in ``templates/``: what every engine shares.

Each engine (:mod:`lmpgran.engines`) names its template and adds its own values to the
context built here (:func:`bed_context`: the bed, the box, the vibration's segments).  The
templates share their header, bed and thermo blocks through ``{% include %}``
(``templates/_*.j2``).

Rendering is pure: the same StatePoint and options always give the same text.  The
environment uses ``StrictUndefined``, so a template that names a missing value fails
instead of writing an empty string into the input.

The vibration is cut into *segments* at the end of the transient and at every
checkpoint step (a whole number of blocks, hence of cycles); each checkpoint is a
``write_restart restart.STEP.bin``.  Every block is a segment of its own: it starts with a
setup (as a resumed run does: LAMMPS rebuilds its neighbour lists, which orders its sums), and a
sine floor (LAMMPS's ``wiggle``, whose phase counts from the step it is defined on) is defined
anew, so that a run resumed at any block boundary — a checkpoint, or the one a stopped run
writes where it stops — repeats the uninterrupted run exactly, whatever ``checkpoint_every``.  The same template, given ``resume_step``, renders the
input that continues a run from its restart file: it redefines what a restart file does
not hold (fixes, computes, variables) and runs the remaining segments, appending to the
output files.
"""

from __future__ import annotations

import functools
import hashlib
import itertools
import math
from dataclasses import dataclass
from importlib import resources

import jinja2

from lmpgran import __version__
from lmpgran.model.params import StatePoint
from lmpgran.model.validation import is_integer

#: Files every template includes (their text is part of each engine's template hash).
SHARED_TEMPLATES = ("_shared.j2",)

#: Speed of the random initial velocities, as a fraction of sqrt(g·D).
INITIAL_SPEED_FRACTION = 1e-3


def template_dir():
    """Folder holding the shipped templates (works for editable and wheel installs)."""
    return resources.files("lmpgran.templates")


@functools.cache
def environment() -> jinja2.Environment:
    """The Jinja2 environment of the shipped templates (StrictUndefined), built once per process.

    Jinja keeps the templates it compiled and reloads one whose file changed (``auto_reload``).
    """
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(template_dir())),
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
        trim_blocks=True,
        lstrip_blocks=True,
    )


def template_source(name: str) -> str:
    """Text of a template file."""
    return (template_dir() / name).read_text()


def template_hash(*names: str) -> str:
    """SHA-256 (hex) of template files' text, in order (an engine's template and the shared blocks)."""
    digest = hashlib.sha256()
    for name in names:
        digest.update(template_source(name).encode())
    return digest.hexdigest()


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
        Whether a harmonic floor (:attr:`Waveform.harmonic <lmpgran.model.waveforms.Waveform.harmonic>`: LAMMPS's
        ``wiggle``, whose phase counts from the step it is defined on) is defined anew at ``start`` (at every
        block boundary, as a run resumed there must do).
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
    if not is_integer(checkpoint_every) or checkpoint_every < 1:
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
    # one segment a block: every block starts with a setup (LAMMPS rebuilds its neighbour lists, which orders its
    # sums) and, for a harmonic floor (LAMMPS's wiggle), the floor defined anew, as a run resumed at that block starts
    cuts.update(range(sp.block_steps, total, sp.block_steps))
    harmonic = sp.waveform_model.harmonic
    bounds = sorted(c for c in cuts if resume_step <= c <= total)
    out = []
    for start, stop in itertools.pairwise(bounds):
        out.append(Segment(
            start=start,
            stop=stop,
            phase="transient" if stop <= transient else "sampling",
            checkpoint=bool(every) and stop % every == 0 and (stop < total or checkpoint_at_end),
            redefine_floor=harmonic and start > resume_step,
        ))
    return out


def _check_options(sp, dump_every, checkpoint_every, resume_step):
    if dump_every is not None and (not is_integer(dump_every) or dump_every < 1):
        raise ValueError(f"dump_every = {dump_every!r}: must be a positive integer or None")
    every = checkpoint_steps(sp, checkpoint_every)
    if resume_step is not None and (not every or resume_step <= 0 or resume_step % sp.block_steps):
        raise ValueError(f"resume_step = {resume_step!r}: not a block boundary (blocks of {sp.block_steps} steps) of a "
                         f"run with checkpoints (checkpoint_every = {checkpoint_every})")
    return every


def bed_context(sp: StatePoint, template_name: str, dump_every: int | None, checkpoint_every: int | None,
                resume_step: int | None, checkpoint_at_end: bool = False) -> dict:
    """What every engine's template needs.

    The bed, its geometry (``geo``, ``space``, the ``vertical`` axis), the floor's motion (``waveform``, its strategy,
    and ``floor_y_formula``, its height as an input variable), the box, the run's segments.
    """
    every = _check_options(sp, dump_every, checkpoint_every, resume_step)
    geo = sp.geometry
    full_layers, extra = divmod(sp.n_particles, geo.degeneracy)
    return {
        "sp": sp,
        "waveform": sp.waveform_model,
        "floor_y_formula": sp.waveform_model.position_formula(sp.amplitude, sp.period),
        "geo": geo,
        "space": geo.space,
        "vertical": geo.space.vertical,
        "version": __version__,
        "run_id": sp.run_id,
        "template_name": template_name,
        "amplitude": sp.amplitude,
        "full_layers": full_layers,
        "extra_particles": extra,
        "extra_sites": geo.layer_sites(extra, full_layers),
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
