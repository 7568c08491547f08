"""The LIGGGHTS engine: the same bed run by LIGGGHTS 3.8 (Debian's ``liggghts`` command) as a child process.

The input (``templates/bed.liggghts.j2``) runs unchanged with ``liggghts -in in.liggghts``
next to the floor mesh ``floor.stl``.  LIGGGHTS has no ``fix ave/chunk``: it dumps every
particle's position and velocity every ``sample_every`` steps of sampling (``samples.liggghts``), and the
layer counts, the centre of mass and the velocity moments are computed from that dump (:meth:`LiggghtsEngine.samples`,
with the layer rule of :mod:`lmpgran.model.layers`), cached in the run folder.  The runner
follows LIGGGHTS's screen: its ``lmpgran: checkpoint STEP`` lines are checkpoints, its
``ERROR`` lines the failure's message.  The contact law goes into LIGGGHTS's material
parameters and the seeds become primes (:mod:`lmpgran.engines.liggghts_params`).

LIGGGHTS ignores SIGINT and SIGTERM and dies with the runner (:func:`lmpgran.engines.liggghts_env.start`).  A run
that writes checkpoints reads :attr:`RunFolder.STOP_REQUEST` after every block that is no checkpoint (its input sets
it to 0 when the vibration starts, so ``liggghts -in`` runs on; reading it changes nothing of the trajectory): on a
signal the runner writes 1 there, LIGGGHTS writes a checkpoint at the end of the block under way and ends, and the
runner records it and stops; when none comes within :data:`STOP_WAIT_S` it stops LIGGGHTS, keeping the last one.
"""

from __future__ import annotations

import os
import queue
import re
import time

import numpy as np

from lmpgran.engines import liggghts_env, render
from lmpgran.engines.base import (
    BandHistograms,
    BlockCounts,
    BlockMoments,
    ComSamples,
    Engine,
    Plan,
    RunHooks,
    count_frames,
    moments_per_block,
    offset_of_frames_from,
)
from lmpgran.engines.liggghts_params import CONTACTS, LIGGGHTS_MAX_SEED, liggghts_contact, liggghts_seeds
from lmpgran.errors import EngineRunError, InputError, ParameterError, RelaxationError
from lmpgran.io import dump
from lmpgran.io.runfolder import RunFolder
from lmpgran.model import bands, geometry, layers
from lmpgran.model.params import StatePoint

#: The sampling dump (id, positions and velocities every ``sample_every`` steps of sampling).
SAMPLES = "samples.liggghts"
SCREEN = "screen.liggghts"
FLOOR_MESH = "floor.stl"
FLOOR_TEMPLATE = "floor.stl.j2"
#: Half the periodic z extent of a LIGGGHTS bed, in diameters (its mesh neighbour lists fail
#: with "assertion failed (region_neighbor_list_I.h)" when the box is one diameter thick).
HALF_THICKNESS = 2.5
_SAMPLES_CACHE = ".samples_counts.npz"
#: Bump when what :meth:`LiggghtsEngine.samples` computes changes, so older caches are recomputed.
_SAMPLES_CACHE_VERSION = 3
_CHECKPOINT = re.compile(r"^lmpgran: checkpoint (\d+)\s*$")
#: A thermo line (``step time atoms v_ke_ratio c_com``): the step and the kinetic energy per particle in m g D.
_THERMO = re.compile(r"^\s*(\d+)\s+\S+\s+\d+\s+(\S+)")
REFERENCES = ("mean", "floor", "lowest")


def restitution_matching_speed(sp: StatePoint) -> float:
    """Impact speed in cm/s at which LIGGGHTS's constant restitution is matched to the paper's velocity-dependent one.

    The floor's peak speed Γg/ω (= Aω for the sine).
    """
    return sp.gamma * sp.gravity / sp.omega


def materials(sp: StatePoint):
    """The StatePoint's contact law in LIGGGHTS's material parameters (a LiggghtsContact)."""
    return liggghts_contact(sp.contact, sp.mass, sp.radius, sp.poisson_ratio, restitution_matching_speed(sp))


def floor_displacement(sp: StatePoint, steps: int) -> float:
    """Where the LIGGGHTS floor is after ``steps`` steps of vibration, in cm above its rest position.

    The input moves the mesh by v((k + ½)·dt)·dt at step k (``move/mesh linear/variable``): the
    waveform's :meth:`~lmpgran.model.waveforms.Waveform.midpoint_displacement` (for the sine the
    continuous A − A·cos ωt to a relative 1e-7).
    """
    return sp.waveform_model.midpoint_displacement(sp.amplitude, sp.frequency, sp.timestep, steps)


def floor_facets(sp: StatePoint) -> list[list[tuple]]:
    """The two triangles of a LIGGGHTS bed's floor, each three lab vertices (x, y, z) in cm, ordered so their
    normal points up: the plane at height 0 across the box's lateral extent (a 2D bed's across 0.8 of its thin
    periodic thickness, inside the box).
    """
    geo = sp.geometry
    half = HALF_THICKNESS * sp.diameter
    spans = {axis: (0.0, width) for axis, width in geo.lateral_extents}
    if geo.space.thin_axis:
        spans[geo.space.thin_axis] = (-0.8 * half, 0.8 * half)
    (u, (u_lo, u_hi)), (w, (w_lo, w_hi)) = spans.items()

    def vertex(u_value, w_value):
        at = {u: u_value, w: w_value, geo.space.vertical: 0}
        return tuple(at[axis] for axis in geometry.AXES)

    corners = [(u_lo, w_lo), (u_hi, w_hi), (u_hi, w_lo)], [(u_lo, w_lo), (u_lo, w_hi), (u_hi, w_hi)]
    triangles = [[vertex(*c) for c in triangle] for triangle in corners]
    a, b, c = (np.asarray(v, dtype=float) for v in triangles[0])
    if np.cross(b - a, c - a)[geometry.AXES.index(geo.space.vertical)] < 0:
        triangles = [[t[0], t[2], t[1]] for t in triangles]
    return triangles


def floor_mesh(sp: StatePoint) -> str:
    """The floor of a LIGGGHTS bed as an ASCII STL (``floor.stl``): the plane at height 0 across the box."""
    return render.environment().get_template(FLOOR_TEMPLATE).render(
        facets=floor_facets(sp), normal=sp.geometry.space.along_vertical(1))


def _failure(rc, errors, finished, tail):
    """The message of a failed LIGGGHTS run, or None if it succeeded."""
    if errors:
        return "; ".join(dict.fromkeys(errors))
    if rc != 0:
        return f"LIGGGHTS exited with code {rc}; its last lines: " + " | ".join(tail)
    if not finished:
        return "LIGGGHTS stopped before the end of the input; its last lines: " + " | ".join(tail)
    return None


#: How long a LIGGGHTS run that stops when converged waits at a checkpoint for the runner's word before it gives
#: up with an error (so that it never outlives a runner killed meanwhile), and how often it looks, s.
VOTE_WAIT_S, VOTE_POLL_S = 600.0, 0.02


def vote_file(step) -> str:
    """The file of the runner's word at the checkpoint of vibration step ``step`` (``"*"``: a glob of them)."""
    return f"{RunFolder.STOP_VOTE}.{step}"


def _voter(folder: RunFolder):
    """Write the runner's word at a checkpoint whole (a temporary name, then renamed).

    LIGGGHTS reads it once it is there.
    """

    def vote(step, stop):
        final = folder.file(vote_file(step))
        partial = final.with_name(final.name + ".partial")
        partial.write_text(f"{int(bool(stop))}\n")
        partial.replace(final)

    return vote


#: How long a run stopped by a signal waits for the checkpoint it asked LIGGGHTS for (at the end of the block under
#: way) before it stops LIGGGHTS and keeps its last one, s (under a sweep's own grace,
#: :data:`lmpgran.driver.sweep.STOP_GRACE_S`), and how often the runner looks for a stop between screen lines, s.
STOP_WAIT_S, STOP_POLL_S = 6.0, 0.1


def _asker(folder: RunFolder):
    """Ask LIGGGHTS for a checkpoint at the end of the block under way.

    ``1`` in :attr:`RunFolder.STOP_REQUEST`, written whole (its input reads the file after every block that is no
    checkpoint).
    """

    def ask():
        final = folder.file(RunFolder.STOP_REQUEST)
        partial = final.with_name(final.name + ".partial")
        partial.write_text("1\n")
        partial.replace(final)

    return ask


class _Screen:
    """What the runner learns from LIGGGHTS's screen, line by line, and the stop it asks LIGGGHTS for."""

    def __init__(self, sp, hooks, resume_step, vote=None, ask=None):
        self.sp, self.hooks, self.resume_step, self.vote, self.ask = sp, hooks, resume_step, vote, ask
        self.errors, self.tail, self.finished, self.vibrating, self.announced = [], [], False, False, False
        self.step, self.stop_since, self.asked = resume_step, None, False

    def poll(self, now):
        """Between lines (and after each).

        A stop asked for is passed on to LIGGGHTS once it vibrates (its input resets the request when the vibration
        starts), and given up on after :data:`STOP_WAIT_S` (the hook raises).
        """
        if self.stop_since is None:
            if self.hooks.stop_asked(self.step):  # raises when the run stops at once
                self.stop_since = now
        elif now - self.stop_since > STOP_WAIT_S:
            self.hooks.interrupted()
        if self.stop_since is not None and self.vibrating and not self.asked and self.ask is not None:
            self.asked = True
            self.ask()

    def line(self, line):
        text = line.strip()
        self.tail = [*self.tail[-4:], text] if text else self.tail
        if not self.announced and (version := liggghts_env.version_from_banner(text)):
            self.announced = True
            self.hooks.started({"version": version, "executable": liggghts_env.executable()})
        if text.startswith(("ERROR", "lmpgran: ERROR")):
            self.errors.append(text)
        elif text.startswith("lmpgran: vibration"):
            self.vibrating = True
        elif mark := _CHECKPOINT.match(text):
            stop = self.hooks.checkpoint(int(mark.group(1)))
            if self.vote is not None:  # a run that stops when converged: LIGGGHTS waits for the word
                self.vote(int(mark.group(1)), stop)
        elif text == "lmpgran: finished":
            self.finished = True
        elif thermo := _THERMO.match(line):  # while relaxing too, so that a stop asked for is seen
            if self.vibrating or self.resume_step:
                self.step = int(thermo.group(1)) if self.vibrating else self.resume_step
                self.hooks.progress(self.step)  # True (a stop that checkpoints) is passed on by poll
            else:
                self._relaxing(int(thermo.group(1)), thermo.group(2))

    def _relaxing(self, step, ke_text):
        try:
            self.hooks.relaxing(step, float(ke_text))
        except ValueError:  # not a number: a line that only looks like thermo
            self.hooks.progress(self.resume_step)


def _next_line(lines):
    """The next screen line, ``""`` when none came within :data:`STOP_POLL_S`, None at the end of the screen."""
    try:
        return lines.get(timeout=STOP_POLL_S)
    except queue.Empty:
        return ""


def _copy_what_is_left(lines, copy):
    """Copy the screen lines still queued or in the pipe (a run stopped early leaves some) to ``copy``, until the
    reader's end (it comes once the process is gone) or a second without a line.
    """
    while lines is not None:
        try:
            line = lines.get(timeout=1.0)
        except queue.Empty:
            return
        if line is None:
            return
        copy.write(line)


class LiggghtsEngine(Engine):
    """LIGGGHTS-PUBLIC 3.8 through its command (``$LMPGRAN_LIGGGHTS`` or ``liggghts`` on the PATH)."""

    name = "liggghts"
    label = "LIGGGHTS"
    template = "bed.liggghts.j2"
    input_name, resume_name, log_name = "in.liggghts", "in.resume.liggghts", "log.liggghts"
    outputs = (SAMPLES, "dump.liggghts")
    supports_convergence = True
    checkpoints_on_stop = True
    contact_models = tuple(CONTACTS)
    same_commands_templates = ("54f9081019fa27b6e269fafceee76a8effa8399a282581952e88bbee378df33e",)

    def validate(self, sp) -> None:
        """A contact it has, a Poisson ratio ≥ 0, a seed its C ints hold, restitutions at the matching speed, the
        relaxation with the run's own contact.
        """
        super().validate(sp)
        if sp.relax_friction != "contact":
            raise ParameterError("relax_friction", sp.relax_friction, "must be 'contact' for engine = 'liggghts' "
                                 "(its relaxation uses the run's contact law)")
        if sp.run_seed > LIGGGHTS_MAX_SEED:
            raise ParameterError("seed", sp.seed, f"must be ≤ {LIGGGHTS_MAX_SEED} for engine = 'liggghts'")
        try:
            contact = materials(sp)
        except ValueError as err:
            raise ParameterError("damping", sp.damping,
                                 f"{str(err).split(': ', 1)[-1]} at the LIGGGHTS matching speed "
                                 f"{restitution_matching_speed(sp):.3g} cm/s") from None
        if any(name == "poissonsRatio" and min(values) < 0.0 for name, _kind, values in contact.properties):
            raise ParameterError("poisson_ratio", sp.poisson_ratio, "must be ≥ 0 for engine = 'liggghts' "
                                 f"with contact_model = '{sp.contact_model}' (LIGGGHTS takes 0 ≤ ν ≤ 0.5)")

    def template_hash(self):
        return render.template_hash(self.template, *render.SHARED_TEMPLATES, FLOOR_TEMPLATE)

    def render(self, sp, dump_every=None, checkpoint_every=None, resume_step=None, checkpoint_at_end=False,
               converging=False):
        context = render.bed_context(sp, self.template, dump_every, checkpoint_every, resume_step, checkpoint_at_end)
        contact = materials(sp)
        context.update({
            "half_thickness": HALF_THICKNESS * sp.diameter,
            "box_top": sp.box_height + sp.diameter,
            "materials": contact,
            "tangential": contact.tangential,
            "seeds": liggghts_seeds(sp.run_seed),
            "relax_checks": sp.relax_max_steps // sp.relax_check_every,
            "resume_floor_y": floor_displacement(sp, resume_step) if resume_step else 0.0,
            # the floor's velocity at the middle of each step: move/mesh evaluates it once the step counter has
            # advanced, hence step - 0.5
            "floor_v_formula": sp.waveform_model.velocity_formula(sp.amplitude, sp.frequency,
                                                                  f"(step-0.5)*{sp.timestep}"),
            "converging": converging,
            "vote_file": vote_file,
            "vote_wait_checks": round(VOTE_WAIT_S / VOTE_POLL_S),
            "vote_poll_s": VOTE_POLL_S,
            "stop_request": RunFolder.STOP_REQUEST,
        })
        return render.environment().get_template(self.template).render(**context)

    def companion_files(self, sp):
        return {FLOOR_MESH: floor_mesh(sp)}

    def describe(self, sp):
        contact = materials(sp)
        lines = [f"  LIGGGHTS model {contact.normal_model}: " + "; ".join(
            f"{name} {', '.join(f'{v:.4g}' for v in values[:2])}" for name, _kind, values in contact.properties)]
        if contact.restitution:
            lines.append(f"  LIGGGHTS restitution (constant): {sp.geometry.space.particle} "
                         f"{contact.restitution['particle']:.3f}, "
                         f"walls {contact.restitution['wall']:.3f}, the paper's law's at v = "
                         f"{contact.matching_speed:.3g} cm/s")
        return lines

    def dump_name(self):
        return "dump.liggghts"

    def check_available(self):
        liggghts_env.executable()

    def execute(self, sp: StatePoint, folder: RunFolder, plan: Plan, hooks: RunHooks) -> None:
        """Run the plan with the ``liggghts`` command, following its screen.

        The screen output is copied to ``screen.liggghts`` line by line (LIGGGHTS's own log
        loses its last lines when it aborts).  LIGGGHTS ignores SIGINT and SIGTERM: on a stop that checkpoints
        (``hooks.stop_asked``, polled every :data:`STOP_POLL_S`) the runner asks it for a checkpoint at the end of
        the block under way (:attr:`RunFolder.STOP_REQUEST`) and follows its screen until that checkpoint is
        reported (whose hook stops the run) or :data:`STOP_WAIT_S` have passed; LIGGGHTS is then killed.
        """
        screen_path = folder.file(SCREEN)
        if not plan.resume_step:
            screen_path.unlink(missing_ok=True)
        folder.file(RunFolder.STOP_REQUEST).unlink(missing_ok=True)
        screen = _Screen(sp, hooks, plan.resume_step, _voter(folder) if sp.converges else None, _asker(folder))
        with open(screen_path, "a") as copy:
            process = liggghts_env.start(self.resume_name if plan.resume_step else self.input_name, folder.path,
                                         None if plan.resume_step else self.log_name)
            lines = None
            try:
                lines = liggghts_env.screen_lines(process)
                while (line := _next_line(lines)) is not None:
                    if line:
                        copy.write(line)
                        screen.line(line)
                    screen.poll(time.monotonic())
                rc = process.wait()
            finally:
                if process.poll() is None:
                    process.kill()
                    process.wait()
                _copy_what_is_left(lines, copy)
                for name in (*(p.name for p in folder.path.glob(vote_file("*"))), RunFolder.STOP_REQUEST):
                    folder.file(name).unlink(missing_ok=True)
        if (message := _failure(rc, screen.errors, screen.finished, screen.tail)) is not None:
            if "bed not still" in message:
                raise RelaxationError(f"{message}; relax it longer (relax_max_time)", screen_path, engine=self.label)
            raise EngineRunError(message, screen_path, engine=self.label)

    def output_offsets(self, folder, step):
        # LIGGGHTS writes on while the runner reads its screen, so its dumps are cut before the
        # checkpoint's frame, which the resumed run writes again
        return {name: offset_of_frames_from(folder.file(name), step)
                for name in self.outputs if folder.file(name).exists()}

    def check_outputs(self, sp, folder, sampling_blocks) -> None:
        expected = sampling_blocks * sp.block_steps // sp.sample_every + 1
        found = count_frames(folder.file(SAMPLES))
        if found != expected:
            raise EngineRunError(f"expected {expected} frames in {SAMPLES}, found {found}", folder.file(SCREEN),
                                 engine=self.label)

    def has_samples(self, folder):
        return folder.file(SAMPLES).is_file()

    def block_counts(self, sp, folder, reference):
        per_sample = self.samples(sp, folder)[reference]
        per_block = sp.block_steps // sp.sample_every
        n_blocks = per_sample.shape[0] // per_block
        counts = per_sample[:n_blocks * per_block].reshape(n_blocks, per_block, -1).mean(axis=1)
        return BlockCounts(counts, layers.window_layers(sp.layers_below, sp.n_layers))

    def block_moments(self, sp, folder, reference="mean"):
        samples = self.samples(sp, folder)
        if reference != "mean" or "moments_counts" not in samples:
            return None  # velocities are binned for the floor's mean position only; older runs dumped none
        return BlockMoments(samples["moments_counts"], samples["moments_first"], samples["moments_second"],
                            tuple(name for name, _axis in sp.geometry.space.components),
                            layers.window_layers(sp.layers_below, sp.n_layers))

    def band_histograms(self, sp, folder):
        samples = self.samples(sp, folder)
        if "histograms" not in samples:
            return None  # a run that dumped no velocities
        return BandHistograms(tuple(sp.velocity_bands), tuple(name for name, _axis in sp.geometry.space.components),
                              bands.histogram_edges(sp.velocity_range), samples["histograms"].astype(float),
                              sp.block_steps // sp.sample_every)

    def com_samples(self, sp, folder):
        samples = self.samples(sp, folder)  # the dump starts after the transient
        return ComSamples(samples["steps"], samples["com"], samples["floor_y"], samples.get("lowest_y"))

    def samples(self, sp: StatePoint, folder: RunFolder) -> dict[str, np.ndarray]:
        """Per-sample layer counts and centre of mass, from the sampling dump (cached in the folder).

        The cache is keyed by the dump's size and modification time.

        Returns
        -------
        dict
            ``"steps"`` (n_samples,) int64; ``"mean"``, ``"floor"``, ``"lowest"``
            (n_samples, n_layers) int32 counts; ``"com"`` and ``"lowest_y"`` (n_samples,)
            float64 lab positions in cm; ``"floor_y"`` (n_samples,) the floor in cm; and when the dump has
            velocities, ``"moments_counts"`` (n_blocks, n_layers), ``"moments_first"`` and ``"moments_second"``
            (n_components, n_blocks, n_layers): per block, the mean per sample of the count, Σ v and Σ v² of
            each layer (floor's mean reference; see :class:`~lmpgran.engines.base.BlockMoments`), and
            ``"histograms"`` (n_bands, n_components, n_blocks, n_bins): the velocity histograms of the height bands,
            summed over each block's samples (see :class:`~lmpgran.engines.base.BandHistograms`).
        """
        path = folder.file(SAMPLES)
        stat = path.stat()
        key = np.array([_SAMPLES_CACHE_VERSION, stat.st_size, stat.st_mtime_ns], dtype=np.int64)
        cache = folder.file(_SAMPLES_CACHE)
        try:
            with np.load(cache) as stored:
                if np.array_equal(stored["key"], key):
                    return {name: stored[name] for name in stored.files if name != "key"}
        except (OSError, ValueError, KeyError, EOFError):  # none yet, or unreadable: compute it again
            pass
        result = _count_samples(sp, path)
        partial = cache.with_name(f"{cache.name}.{os.getpid()}.partial.npz")  # one per process: readers may race
        np.savez_compressed(partial, key=key, **result)
        partial.replace(cache)
        return result


def _count_samples(sp, path):
    """Bin every frame of the sampling dump after the transient, for the three height references, and the
    velocity moments per block for the ``mean`` one (when the dump has velocities).
    """
    transient = sp.transient_blocks * sp.block_steps
    space = sp.geometry.space
    steps, tables, com, lowest, moments, histograms = [], {ref: [] for ref in REFERENCES}, [], [], [], []

    def count(heights):
        return layers.count_in_window(heights, sp.diameter, sp.layers_below, sp.n_layers)

    for frame in dump.read(path):
        if frame.step <= transient:
            continue
        y = frame.position(space.vertical)
        floor_y = float(sp.floor_position(frame.step))
        steps.append(frame.step)
        tables["mean"].append(count(y - sp.floor_mean))
        tables["floor"].append(count(y - floor_y))
        tables["lowest"].append(count(y - y.min() + sp.radius))
        com.append(y.mean())
        lowest.append(y.min())
        if all(f"v{axis}" in frame for _name, axis in space.components):
            velocities = np.stack([frame[f"v{axis}"] for _name, axis in space.components])
            moments.append(layers.moments_in_window(y - sp.floor_mean, velocities, sp.diameter, sp.layers_below,
                                                    sp.n_layers))
            histograms.append(bands.histogram_sample(layers.layer_index(y - sp.floor_mean, sp.diameter), velocities,
                                                     sp.velocity_bands, sp.velocity_range))
    if not steps:
        raise InputError(path, f"no frames after the transient (step {transient})")
    steps = np.asarray(steps, dtype=np.int64)
    out = {"steps": steps, "com": np.asarray(com), "lowest_y": np.asarray(lowest),
           "floor_y": np.asarray(sp.floor_position(steps), dtype=float),
           **{ref: np.asarray(t, dtype=np.int32) for ref, t in tables.items()}}
    if len(moments) == len(steps):
        out.update(_per_block(sp, moments))
        per_block = sp.block_steps // sp.sample_every
        n_blocks = len(histograms) // per_block
        summed = np.asarray(histograms[:n_blocks * per_block]).reshape(n_blocks, per_block, *histograms[0].shape)
        out["histograms"] = np.moveaxis(summed.sum(axis=1), 0, 2)  # (bands, components, blocks, bins)
    return out


def _per_block(sp, moments):
    """The per-sample moments as means per sample in each block (as LAMMPS writes them), for the cache."""
    blocks = moments_per_block(moments, sp.block_steps // sp.sample_every, ("",) * len(moments[0][1]),
                               layers.window_layers(sp.layers_below, sp.n_layers))
    return {"moments_counts": blocks.counts, "moments_first": blocks.first, "moments_second": blocks.second}
