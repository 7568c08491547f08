"""The LAMMPS engine: the bed run in-process through LAMMPS's Python module (under ``mpiexec`` too).

The input (``templates/bed.lmp.j2``) runs unchanged with ``lmp -in in.lammps``.  The runner
executes it as rendered, except that each ``run`` marked ``# lmpgran: chunked-run K`` is split
into runs of K steps (``pre no post no`` after the first) so that a progress bar can follow
the cycles, the relaxation run marked ``# lmpgran: relax-run K below THRESHOLD`` is split into runs of
K steps, its kinetic energy reported after each and stopped once it is below THRESHOLD (where
the input's ``fix halt`` stops it too), and each ``write_restart`` marked ``# lmpgran: checkpoint STEP`` is reported as a
checkpoint.  The split does not change the trajectory.  LAMMPS accumulates the layer profile
live (``fix ave/chunk``, one file per height reference) and the centre of mass
(``fix ave/time``): no dump is needed.

Under ``mpiexec`` every rank runs the same LAMMPS commands; only rank 0 takes the lock and
writes files (:meth:`LammpsEngine.follow` is what the other ranks do).  After every block and at every
checkpoint rank 0's word is every rank's (:func:`shared_stop`, :func:`shared_decision`): a signal, which reaches
each rank on its own, stops them all at the same block, where they write the restart file together.
"""

from __future__ import annotations

import contextlib
import re
from dataclasses import dataclass

import numpy as np

from lmpgran.engines import lammps_env, render
from lmpgran.engines.base import (
    BandHistograms,
    BlockCounts,
    BlockMoments,
    ComSamples,
    Engine,
    Plan,
    RunHooks,
    offset_before_row,
)
from lmpgran.errors import EngineRunError, LmpgranError, RelaxationError, RunInterrupted
from lmpgran.io import lammps_output
from lmpgran.io.runfolder import RunFolder
from lmpgran.model import bands, layers
from lmpgran.model.params import StatePoint

#: Height references of the live profile, one ``layers_<reference>.txt`` each.
HEIGHT_REFERENCES = ("mean", "floor", "lowest")
_CHUNK_MARK = re.compile(r"^#\s*lmpgran:\s*chunked-run\s+(\d+)\s*$")
_RELAX_MARK = re.compile(r"^#\s*lmpgran:\s*relax-run\s+(\d+)\s+below\s+(\S+)\s*$")
_CHECKPOINT_MARK = re.compile(r"^#\s*lmpgran:\s*checkpoint\s+(\d+)\s*$")
_RUN_LINE = re.compile(r"^run\s+(\d+)\s*$")


def layer_file(reference: str) -> str:
    """The live profile file of one height reference."""
    return RunFolder.LAYERS.format(reference=reference)


def velocity_file(band: str, component: str) -> str:
    """The live velocity histogram of one band and component (analysis name: z is vertical)."""
    return RunFolder.VELOCITIES.format(band=band, component=component)


#: Every velocity histogram a bed may write (3D beds write all, 2D beds those of x and z).
VELOCITY_FILES = tuple(velocity_file(band, c) for band in ("floor", "surface", "above") for c in ("x", "y", "z"))


#: Values of a layer file before the velocity moments: the count and the height.
_MOMENTS_FROM = 2


def chunk_values(space, reference: str) -> list[str]:
    """The per-atom values a layer file averages, in the file's order.

    The count (``v_one``), the height, then for each velocity component of ``space``
    (:attr:`~lmpgran.model.geometry.Space.components`) the velocity and its square.  With ``norm none`` each is the mean
    per sample of its sum over the layer.
    """
    values = ["v_one", f"v_h_{reference}"]
    for _name, axis in space.components:
        values += [f"v{axis}", f"v_v{axis}2"]
    return values


def moments_of(blocks: lammps_output.ChunkBlocks, space, layer) -> BlockMoments | None:
    """The velocity moments of a layer file's blocks (None for a file written before they were recorded)."""
    n = len(space.components)
    if blocks.values.shape[2] < _MOMENTS_FROM + 2 * n:
        return None
    first = blocks.values[:, :, _MOMENTS_FROM::2][:, :, :n]
    second = blocks.values[:, :, _MOMENTS_FROM + 1::2][:, :, :n]
    return BlockMoments(blocks.values[:, :, 0], np.moveaxis(first, 2, 0).copy(), np.moveaxis(second, 2, 0).copy(),
                        tuple(name for name, _axis in space.components), layer)


@dataclass(frozen=True)
class Piece:
    """A slice of a rendered input: commands, one long run to execute in chunks, or a checkpoint.

    Attributes
    ----------
    commands : str
        LAMMPS commands to execute as they are ('' for a run piece).
    run_steps : int
        Steps of the long run (0 for a commands piece).
    chunk_steps : int
        Steps per chunk of that run.
    checkpoint_step : int
        For a checkpoint piece (its commands write the restart file): the vibration
        step of the checkpoint; else 0.
    relax_below : float
        For the relaxation run: the kinetic energy per particle (in m g D, the input's ``v_ke_ratio``)
        below which it stops; else 0.
    """

    commands: str = ""
    run_steps: int = 0
    chunk_steps: int = 0
    checkpoint_step: int = 0
    relax_below: float = 0.0


def split_input(text: str) -> list[Piece]:
    """Split a rendered input at its ``chunked-run``, ``relax-run`` and ``checkpoint`` marks."""
    pieces, pending, chunk, checkpoint, below = [], [], None, None, 0.0
    for line in text.splitlines():
        stripped = line.strip()
        if mark := _CHUNK_MARK.match(stripped):
            chunk = int(mark.group(1))
            continue
        if mark := _RELAX_MARK.match(stripped):
            chunk, below = int(mark.group(1)), float(mark.group(2))
            continue
        if mark := _CHECKPOINT_MARK.match(stripped):
            pieces.append(Piece(commands="\n".join(pending)))
            pending, checkpoint = [], int(mark.group(1))
            continue
        run_line = _RUN_LINE.match(stripped)
        if chunk is not None and run_line:
            pieces.append(Piece(commands="\n".join(pending)))
            pieces.append(Piece(run_steps=int(run_line.group(1)), chunk_steps=chunk, relax_below=below))
            pending, chunk, below = [], None, 0.0
            continue
        if checkpoint is not None and stripped.startswith("write_restart"):
            pieces.append(Piece(commands=stripped, checkpoint_step=checkpoint))
            checkpoint = None
            continue
        pending.append(line)
    pieces.append(Piece(commands="\n".join(pending)))
    return [p for p in pieces if p.run_steps or p.commands.strip()]


def execute_pieces(lmp, pieces: list[Piece], on_steps, on_checkpoint, on_relax=lambda step, ke: None) -> None:
    """Execute pieces in order.

    ``on_steps(n)`` after each chunk of a vibration run, ``on_relax(step, ke_ratio)`` after each of the relaxation; stop
    early when ``on_checkpoint(step)`` is True.

    When ``on_steps`` returns a step (a stop was asked for), a restart file is written there and reported to
    ``on_checkpoint`` (which stops the run); when it returns a negative number (an MPI rank told so by rank 0:
    :func:`shared_stop`) the run ends there.
    """
    for piece in pieces:
        if piece.relax_below:
            _relax(lmp, piece, on_relax)
        elif piece.run_steps:
            done = 0
            while done < piece.run_steps:
                n = min(piece.chunk_steps, piece.run_steps - done)
                lmp.command(f"run {n} post no" if done == 0 else f"run {n} pre no post no")
                done += n
                if (stop_step := on_steps(n)) is not None and stop_step < 0:
                    return
                if stop_step is not None:
                    lmp.command(f"write_restart {RunFolder.restart_name(stop_step)}")
                    on_checkpoint(stop_step)
                    return
        else:
            lmp.commands_string(piece.commands)
            if piece.checkpoint_step and on_checkpoint(piece.checkpoint_step):
                return


def _relax(lmp, piece: Piece, on_relax) -> None:
    """The relaxation run in chunks of its check interval, until the kinetic energy is below the threshold.

    The input's ``fix halt`` checks the same variable on the same steps (the chunk ends), so the run
    stops where the single ``run`` of ``lmp -in`` stops.
    """
    done = 0
    while done < piece.run_steps:
        n = min(piece.chunk_steps, piece.run_steps - done)
        lmp.command(f"run {n} post no" if done == 0 else f"run {n} pre no post no")
        done += n
        ke_ratio = lmp.extract_variable("ke_ratio")
        on_relax(int(lmp.extract_global("ntimestep")), ke_ratio)
        if ke_ratio < piece.relax_below:
            return


def not_still(sp: StatePoint) -> str:
    """What a relaxation that ran out of time says (the start of the error's message)."""
    return (f"bed not still after {sp.relax_max_steps:,} steps (relax_max_time = {sp.relax_max_time:g} s): its kinetic "
            f"energy stayed above relax_threshold = {sp.relax_threshold:g} m g D per particle")


def relaxation_contact(sp: StatePoint) -> dict:
    """The template's values for the relaxation's contact.

    With ``relax_friction = "static"``, the pair and wall coefficients with static friction
    (:meth:`~lmpgran.model.contact.ContactModel.static_friction_coeffs`, the spring set at the weight of the bed on its
    bottom layer, m·g·μ0).
    """
    if sp.relax_friction != "static":
        return {"relax_static": False}
    load = sp.mass * sp.gravity * max(sp.mu0, 1.0)
    return {"relax_static": True, "relax_pair_coeffs": sp.contact.static_friction_coeffs(sp.radius / 2.0, load),
            "relax_wall_coeffs": sp.contact.static_friction_coeffs(sp.radius, load)}


def _shared_word(lmp, rank: int, word: int = 0) -> int:
    """Rank 0's ``word`` on every MPI rank.

    Rank 0 writes it to :attr:`RunFolder.STOP_VOTE` in the working directory, and every rank reads it back through a
    LAMMPS ``file`` variable, which LAMMPS reads on rank 0 and broadcasts (collective: every rank calls this at the same
    point of the input).
    """
    if rank == 0:
        with open(RunFolder.STOP_VOTE, "w") as vote:
            vote.write(f"{int(word)}\n")
    lmp.command(f"variable lmpgran_word file {RunFolder.STOP_VOTE}")
    shared = int(str(lmp.extract_variable("lmpgran_word")).strip())
    lmp.command("variable lmpgran_word delete")
    return shared


def _asked_every_rank(decide, rank: int, stop_word):
    """Rank 0's ``decide(arg)`` as a word for :func:`_shared_word`, and the RunInterrupted it raised (a stop; the
    word is then ``stop_word(exit_status)``), to be raised once every rank has the word (marked
    :attr:`~lmpgran.errors.RunInterrupted.every_rank`).
    """

    def ask(arg):
        if rank != 0:
            return 0, None
        try:
            return decide(arg), None
        except RunInterrupted as err:
            err.every_rank = True
            return stop_word(err.exit_status), err

    return ask


def shared_decision(lmp, decide, rank: int, stopped=lambda status: None):
    """A checkpoint callback whose answer every MPI rank shares: rank 0's.

    Rank 0 asks ``decide(step)`` (whether a run that converges may stop there; it raises RunInterrupted when a
    stop was asked for, which then stops every rank there too) and every rank reads its answer
    (:func:`_shared_word`: 0 go on, 1 stop, else the exit status of a stop asked for, passed to ``stopped`` on the
    other ranks), so all ranks stop at the same checkpoint (no rank waits for another that stopped).
    """
    ask = _asked_every_rank(decide, rank, lambda status: status)

    def at(step):
        word, stopping = ask(step)
        shared = _shared_word(lmp, rank, int(word))
        if stopping is not None:
            raise stopping
        if shared > 1:
            stopped(shared)
        return shared != 0

    return at


def shared_stop(lmp, on_steps, rank: int, stopped=lambda status: None):
    """An ``on_steps`` callback (:func:`execute_pieces`) whose answer every MPI rank shares after every block.

    Rank 0's ``on_steps(n)`` (the step at which a stop asked for writes its checkpoint, or None: 0), or minus the exit
    status when it raised RunInterrupted (a stop without a checkpoint: passed to ``stopped`` on the other ranks), which
    rank 0 raises again once every rank has the word.

    A signal reaches every rank on its own; only rank 0's flag counts, so every rank stops at the same block and
    writes the restart file (collective) there.  The word costs a file write and a broadcast per block.
    """
    ask = _asked_every_rank(on_steps, rank, lambda status: -status)

    def at(n):
        word, stopping = ask(n)
        shared = _shared_word(lmp, rank, word or 0)
        if stopping is not None:
            raise stopping
        if shared < 0:
            stopped(-shared)
        return None if shared == 0 else shared

    return at


class LammpsEngine(Engine):
    """LAMMPS 22 Jul 2025 (the ``lammps[mpi]`` wheel) through its Python module."""

    name = "lammps"
    label = "LAMMPS"
    template = "bed.lmp.j2"
    input_name, resume_name, log_name = "in.lammps", "in.resume.lammps", "log.lammps"
    outputs = (*(layer_file(ref) for ref in HEIGHT_REFERENCES), RunFolder.COM, "dump.lammpstrj", *VELOCITY_FILES)
    supports_convergence = True
    checkpoints_on_stop = True
    #: ``pair_style granular``'s normal models (:meth:`ContactModel.lammps_coeffs
    #: <lmpgran.model.contact.ContactModel.lammps_coeffs>` writes them)
    contact_models = ("hertz", "hooke", "hertz/material")
    same_commands_templates = ("ed0967cb7f10dc222f4d104bd13e14f135f208bbb42f70290c0ee7f2c159f7ed",)

    def render(self, sp, dump_every=None, checkpoint_every=None, resume_step=None, checkpoint_at_end=False,
               converging=False):
        context = render.bed_context(sp, self.template, dump_every, checkpoint_every, resume_step, checkpoint_at_end)
        context.update({
            "seeds": (sp.run_seed, sp.run_seed + 1),
            "half_thickness": sp.diameter / 2.0,
            "pair_coeffs": sp.contact.lammps_coeffs(sp.radius / 2.0),
            "wall_coeffs": sp.contact.lammps_coeffs(sp.radius),
            **relaxation_contact(sp),
            "samples_per_block": sp.block_steps // sp.sample_every,
            "references": HEIGHT_REFERENCES,
            "layers_below": sp.layers_below,
            "n_layers": sp.n_layers,
            "layer_formula": lambda ref: layers.lammps_chunk_formula(f"v_h_{ref}", sp.diameter, sp.layers_below),
            "chunk_values": lambda ref: chunk_values(sp.geometry.space, ref),
            "histogram_bins": bands.HISTOGRAM_BINS,
        })
        return render.environment().get_template(self.template).render(**context)

    def check_available(self):
        lammps_env.lammps_module()

    def launcher_rank(self):
        return lammps_env.launcher_rank()

    def under_launcher(self):
        return lammps_env.under_launcher()

    def abort_launch(self, code):
        if self.under_launcher():
            lammps_env.abort_world(code)

    def execute(self, sp: StatePoint, folder: RunFolder, plan: Plan, hooks: RunHooks) -> None:
        steps = [plan.resume_step]

        def on_steps(n):
            steps[0] += n
            return steps[0] if hooks.progress(steps[0]) else None

        log_path = folder.file(self.log_name)
        try:
            with contextlib.chdir(folder.path), \
                    lammps_env.open_lammps(log_path=None if plan.resume_step else log_path) as lmp:
                if plan.resume_step:  # a resumed attempt continues the run's log
                    lmp.command(f"log {self.log_name} append")
                hooks.started(lammps_env.instance_info(lmp))
                checkpoint, steps_done = hooks.checkpoint, on_steps
                if self.under_launcher():  # every rank stops where rank 0 does
                    checkpoint, steps_done = shared_decision(lmp, checkpoint, 0), shared_stop(lmp, on_steps, 0)
                execute_pieces(lmp, split_input(plan.text), steps_done, checkpoint, hooks.relaxing)
        except (LmpgranError, OSError):  # lmpgran's own (the engine failed, or is not installed), or the disk's
            raise
        except Exception as err:  # noqa: BLE001 - LAMMPS raises plain Exception with its ERROR text
            message = str(err)
            if "relax_cap" in message:
                raise RelaxationError(not_still(sp) + "; relax it longer (relax_max_time) or with static friction "
                                      "(relax_friction = 'static'), which holds its lattice", log_path) from None
            raise EngineRunError(message, log_path) from None
        finally:
            folder.file(RunFolder.STOP_VOTE).unlink(missing_ok=True)  # rank 0's last word, read by every rank

    def follow(self, sp: StatePoint, folder: RunFolder) -> dict:
        with lammps_env.open_lammps() as lmp:
            # opening LAMMPS is collective, so it returns only once rank 0 has opened its instance,
            # which it does after writing the plan (and creating the folder): touch nothing before
            plan = Plan.from_json(folder.read_plan())
            try:
                with contextlib.chdir(folder.path):
                    rank, stopped = self.launcher_rank(), []
                    execute_pieces(lmp, split_input(plan.text), shared_stop(lmp, None, rank, stopped.append),
                                   shared_decision(lmp, None, rank, stopped.append))
            except Exception as err:  # noqa: BLE001 - LAMMPS raises plain Exception with its ERROR text
                raise EngineRunError(str(err)) from None
        # a stop by a signal: every rank exits as rank 0 does (mpiexec may report the rank that ended first)
        return {"exit_status": stopped[0]} if stopped else {}

    def output_offsets(self, folder, step):
        # the outputs are complete up to the checkpoint when it is recorded (the runner is in the
        # same process); the centre-of-mass file repeats its row of the checkpoint step on resume
        offsets = {}
        for name in self.outputs:
            path = folder.file(name)
            if path.exists():
                offsets[name] = offset_before_row(path, step) if name == RunFolder.COM else path.stat().st_size
        return offsets

    def check_outputs(self, sp, folder, sampling_blocks) -> None:
        """Every layer file holds ``sampling_blocks`` whole blocks and the centre-of-mass file a row per
        sample (one more for the step sampling starts on); raises EngineRunError naming the file.
        """
        log = folder.file(self.log_name)
        for reference in HEIGHT_REFERENCES:
            name = layer_file(reference)
            try:
                blocks = lammps_output.read_ave_chunk(folder.file(name))
            except (OSError, ValueError) as err:
                raise EngineRunError(f"{name}: {err}", log) from None
            if len(blocks.steps) != sampling_blocks or len(set(blocks.steps.tolist())) != sampling_blocks:
                raise EngineRunError(f"expected {sampling_blocks} blocks in {name}, found {len(blocks.steps)}", log)
        expected = sampling_blocks * sp.block_steps // sp.sample_every + 1
        try:
            steps, _values, _names = lammps_output.read_ave_time(folder.file(RunFolder.COM))
        except (OSError, ValueError) as err:
            raise EngineRunError(f"{RunFolder.COM}: {' '.join(str(err).split())}", log) from None
        if len(steps) != expected:
            raise EngineRunError(f"expected {expected} rows in {RunFolder.COM}, found {len(steps)}", log)

    def has_samples(self, folder):
        return folder.file(layer_file("mean")).is_file()

    def block_counts(self, sp, folder, reference):
        blocks = lammps_output.read_ave_chunk(folder.file(layer_file(reference)))
        # v_one with norm none: the mean count per sample, at full precision
        return BlockCounts(blocks.values[:, :, 0], layers.window_layers(sp.layers_below, blocks.counts.shape[1]))

    def block_moments(self, sp, folder, reference="mean"):
        blocks = lammps_output.read_ave_chunk(folder.file(layer_file(reference)))
        return moments_of(blocks, sp.geometry.space, layers.window_layers(sp.layers_below, blocks.counts.shape[1]))

    def band_histograms(self, sp, folder):
        space, found = sp.geometry.space, []
        for band in sp.velocity_bands:
            paths = [folder.file(velocity_file(band.name, name)) for name, _axis in space.components]
            if not all(p.is_file() for p in paths):
                return None  # a run folder made before the histograms were recorded
            found.append([lammps_output.read_ave_histo(p).counts for p in paths])
        return BandHistograms(tuple(sp.velocity_bands), tuple(name for name, _axis in space.components),
                              bands.histogram_edges(sp.velocity_range), np.asarray(found, dtype=float),
                              sp.block_steps // sp.sample_every)

    def com_samples(self, sp, folder):
        steps, values, _names = lammps_output.read_ave_time(folder.file(RunFolder.COM))
        return ComSamples(steps, values[:, 0], values[:, 1], values[:, 2] if values.shape[1] > 2 else None)
