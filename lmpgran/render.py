"""StatePoint → LAMMPS input text, through the Jinja2 templates in ``templates/``.

Rendering is pure: the same StatePoint and options always give the same text.  The
environment uses ``StrictUndefined``, so a template that names a missing value fails
instead of writing an empty string into the input.

The rendered input marks each long ``run`` with a comment
``# lmpgran: chunked-run NSTEPS``; the runner executes those runs in chunks of NSTEPS
(for progress and live accumulation), and the ``lmp`` executable runs them whole.
"""

from __future__ import annotations

import hashlib
import math
from importlib import resources

import jinja2

from lmpgran import __version__
from lmpgran.params import StatePoint

BED_TEMPLATE = "bed2d.lmp.j2"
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


def template_source(name=BED_TEMPLATE):
    """Text of a template file."""
    return (template_dir() / name).read_text()


def template_hash(name=BED_TEMPLATE):
    """SHA-256 (hex) of a template file's text."""
    return hashlib.sha256(template_source(name).encode()).hexdigest()


def render(sp: StatePoint, dump_every: int | None = None) -> str:
    """Render the complete LAMMPS input of one run.

    Parameters
    ----------
    sp : StatePoint
        The run's parameters.
    dump_every : int or None
        Also write ``dump.lammpstrj`` (id x y vx vy radius, sorted by id) every so many
        steps during vibration; None writes no dump.

    Returns
    -------
    str
        LAMMPS input text.
    """
    if dump_every is not None and (not isinstance(dump_every, int) or dump_every < 1):
        raise ValueError(f"dump_every = {dump_every!r}: must be a positive integer or None")
    full_layers, extra = divmod(sp.n_particles, sp.columns)
    extra_sites = [((j + 0.5) * sp.diameter, (full_layers + 0.5) * sp.diameter) for j in range(extra)]
    context = {
        "sp": sp,
        "version": __version__,
        "run_id": sp.run_id,
        "template_name": BED_TEMPLATE,
        "amplitude": sp.amplitude,
        "full_layers": full_layers,
        "extra_particles": extra,
        "extra_sites": extra_sites,
        "box_lo": -(2.0 * sp.amplitude + sp.diameter),
        "half_thickness": sp.diameter / 2.0,
        "initial_speed": INITIAL_SPEED_FRACTION * math.sqrt(sp.gravity * sp.diameter),
        "pair_coeffs": sp.contact.lammps_coeffs(sp.radius / 2.0),
        "wall_coeffs": sp.contact.lammps_coeffs(sp.radius),
        "skin": 0.1 * sp.diameter,
        "drag_coefficient": sp.mass * sp.relax_drag,
        "transient_steps": sp.transient_blocks * sp.block_steps,
        "sample_steps": sp.n_blocks * sp.block_steps,
        "samples_per_block": sp.block_steps // sp.sample_every,
        "references": HEIGHT_REFERENCES,
        "layers_below": sp.layers_below,
        "n_layers": sp.n_layers,
        "dump_every": dump_every,
    }
    return _environment().get_template(BED_TEMPLATE).render(**context)
