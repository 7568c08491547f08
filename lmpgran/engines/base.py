"""The engine interface: what a program that runs a bed must tell lmpgran.

An :class:`Engine` renders its input, names its files, says whether it can run, runs a
:class:`Plan` (a fresh start or a resumed one) while reporting progress and checkpoints
through :class:`RunHooks`, knows how to cut its outputs back to a checkpoint, checks that
a finished run left what it should, and reads back the raw samples it left (layer counts
per block, the centre of mass) for the analysis.  The runner, the sweep, the profiles and
the CLI talk to engines only through this interface (:func:`lmpgran.engines.get`).
"""

from __future__ import annotations

import abc
import json
import mmap
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lmpgran.engines import render
from lmpgran.errors import ParameterError
from lmpgran.io.runfolder import RunFolder
from lmpgran.model.params import StatePoint

_FRAME_MARK = b"ITEM: TIMESTEP\n"


@dataclass(frozen=True)
class Plan:
    """What an attempt executes: the input text and the vibration step it starts from (0: fresh).

    Attributes
    ----------
    text : str
        The rendered input.
    resume_step : int
        Vibration step of the checkpoint it continues from; 0 for a fresh start.
    """

    text: str
    resume_step: int

    def to_json(self) -> str:
        """The plan as JSON (handed to the other MPI ranks through the run folder)."""
        return json.dumps({"text": self.text, "resume_step": self.resume_step})

    @classmethod
    def from_json(cls, text: str) -> Plan:
        """The plan back from :meth:`to_json`."""
        return cls(**json.loads(text))


@dataclass(frozen=True)
class RunHooks:
    """What an engine calls while it runs.

    Attributes
    ----------
    progress : callable(int) → bool or None
        With the vibration step reached (at the end of a block).  True asks an engine that
        :attr:`Engine.checkpoints_on_stop` to write a checkpoint there and report it through ``checkpoint``
        (a stop was asked for: the run keeps every block it ran); it may also raise to stop the run there.
    checkpoint : callable(int) → bool
        With the vibration step of a restart file just completed; returns True when the
        run may stop there (a run that converged).
    started : callable(dict) → None
        With what the engine reports about itself (version, executable, MPI layout), once.
    relaxing : callable(int, float) → None
        While the bed relaxes, at each check: the step and the kinetic energy per particle in m g D
        (translational and rotational), which the relaxation brings below ``relax_threshold``.
    stop_asked : callable(int) → bool
        Polled by an engine that runs as a child process (LIGGGHTS) while it waits for its screen, with the
        vibration step of the last block boundary it reached (the resume step, or 0, before the vibration): True
        when a stop was asked for at which the run writes a checkpoint (the engine then has one written at the end
        of the block under way, reported through ``checkpoint``, whose hook stops the run); raises to stop the run
        at once, keeping its last checkpoint.
    interrupted : callable() → None
        Called by such an engine when the checkpoint it asked for did not come in time (it has stopped its child):
        raises to stop the run, which keeps its last checkpoint.
    """

    progress: Callable[[int], bool | None]
    checkpoint: Callable[[int], bool]
    started: Callable[[dict], None]
    relaxing: Callable[[int, float], None] = lambda step, ke_ratio: None
    stop_asked: Callable[[int], bool] = lambda step: False
    interrupted: Callable[[], None] = lambda: None


@dataclass(frozen=True)
class BlockCounts:
    """Layer counts a run accumulated, one row per block.

    Attributes
    ----------
    counts : ndarray of float64, shape (n_blocks, n_layers)
        Mean count per sample in each layer, per block.
    layer : ndarray of int64, shape (n_layers,)
        Layer index i of each column.
    """

    counts: np.ndarray
    layer: np.ndarray


@dataclass(frozen=True)
class BlockMoments:
    """Velocity moments per layer a run accumulated, one row per block (what the kinetic temperature is made of).

    Each value is, like :attr:`BlockCounts.counts`, a mean per sample of a sum over the particles in the layer.

    Attributes
    ----------
    counts : ndarray of float64, shape (n_blocks, n_layers)
        Mean count per sample.
    first : ndarray of float64, shape (n_components, n_blocks, n_layers)
        Mean per sample of Σ v_c over the layer, cm/s.
    second : ndarray of float64, shape (n_components, n_blocks, n_layers)
        Mean per sample of Σ v_c², cm²/s².
    components : tuple of str
        The analysis's names of the components (``("x", "z")`` in 2D, ``("x", "y", "z")`` in 3D; z is vertical).
    layer : ndarray of int64, shape (n_layers,)
        Layer index i of each column.
    """

    counts: np.ndarray
    first: np.ndarray
    second: np.ndarray
    components: tuple[str, ...]
    layer: np.ndarray


@dataclass(frozen=True)
class BandHistograms:
    """Velocity histograms a run accumulated in height bands (:mod:`lmpgran.model.bands`), one per block.

    Attributes
    ----------
    bands : tuple of lmpgran.model.bands.Band
    components : tuple of str
        Analysis names of the components (z vertical).
    edges : ndarray of float64, shape (n_bins + 1,)
        Bin edges, cm/s.
    counts : ndarray of float64, shape (n_bands, n_components, n_blocks, n_bins)
        Velocities per bin, summed over each block's samples.
    samples_per_block : int
        Samples behind each block.
    """

    bands: tuple
    components: tuple[str, ...]
    edges: np.ndarray
    counts: np.ndarray
    samples_per_block: int


def moments_per_block(samples, per_block: int, components: tuple[str, ...], layer: np.ndarray) -> BlockMoments:
    """Per-sample (count, Σv, Σv²) of each layer (:func:`lmpgran.model.layers.moments_in_window`) as means per
    sample in each block of ``per_block`` consecutive samples (a trailing incomplete block is dropped), as LAMMPS's
    layer files hold them.

    Raises
    ------
    ValueError
        With fewer samples than one block.
    """
    n_blocks = len(samples) // per_block
    if n_blocks < 1:
        raise ValueError(f"{len(samples)} samples: fewer than one block of {per_block}")
    used = samples[:n_blocks * per_block]

    def blocks(k):  # (n_samples, ...) → (n_blocks, ...)
        stacked = np.asarray([sample[k] for sample in used], dtype=float)
        return stacked.reshape(n_blocks, per_block, *stacked.shape[1:]).mean(axis=1)

    return BlockMoments(blocks(0), np.moveaxis(blocks(1), 1, 0), np.moveaxis(blocks(2), 1, 0), tuple(components),
                        np.asarray(layer, dtype=np.int64))


@dataclass(frozen=True)
class ComSamples:
    """The centre-of-mass series a run left (lab frame).

    Attributes
    ----------
    steps : ndarray of int64, shape (n_samples,)
        Vibration timesteps.
    com_y : ndarray of float64, shape (n_samples,)
        Centre of mass, cm.
    floor_y : ndarray of float64, shape (n_samples,)
        Floor position, cm (0 = rest).
    lowest_y : ndarray of float64, shape (n_samples,), or None
        Centre of the lowest particle, cm (None where the run did not record it).
    """

    steps: np.ndarray
    com_y: np.ndarray
    floor_y: np.ndarray
    lowest_y: np.ndarray | None = None


class Engine(abc.ABC):
    """One program that runs vibrated beds (see the module docstring).

    Class attributes
    ----------------
    name : str
        The StatePoint's ``engine`` value (``"lammps"``).
    label : str
        The name as printed (``"LAMMPS"``).
    template : str
        The input template (in ``templates/``).
    input_name, resume_name, log_name : str
        The input, the input of a resumed attempt, and the engine's log, in the run folder.
    outputs : tuple of str
        Files the engine appends to while vibrating (cut back to a checkpoint on resume).
    supports_convergence : bool
        Whether runs can stop when converged (``target_error``).
    contact_models : tuple of str
        The contact models (:data:`lmpgran.model.contact.MODELS`) the engine can express; :meth:`validate`
        refuses the others.
    checkpoints_on_stop : bool
        Whether a run stopped by a signal writes a checkpoint at the block boundary where it stops.
    """

    name: str
    label: str
    template: str
    input_name: str
    resume_name: str
    log_name: str
    outputs: tuple[str, ...]
    supports_convergence: bool = False
    contact_models: tuple[str, ...] = ()
    #: Template hashes whose inputs are this engine's commands, comments aside (tests/test_render.py pins the
    #: commands while any is listed): checkpoints recorded under them resume (:meth:`resumes_from`).
    same_commands_templates: tuple[str, ...] = ()
    #: Whether a run stopped by a signal writes a checkpoint where it stops (at the end of the block it ran).
    checkpoints_on_stop: bool = False

    # ---------------------------------------------------------------- parameters and inputs

    def validate(self, sp: StatePoint) -> None:
        """Check what only this engine needs of a StatePoint (called by :func:`lmpgran.engines.check`).

        The base class refuses a contact model the engine lacks; an engine that needs more extends it.

        Raises
        ------
        lmpgran.errors.ParameterError
            Naming the parameter this engine cannot take.
        """
        if sp.contact_model not in self.contact_models:
            raise ParameterError("contact_model", sp.contact_model,
                                 f"{self.label} has no such contact (it has {', '.join(self.contact_models)})")

    def template_hash(self) -> str:
        """SHA-256 of the engine's template and the shared blocks it includes."""
        return render.template_hash(self.template, *render.SHARED_TEMPLATES)

    def resumes_from(self, template_sha256: str | None) -> bool:
        """Whether a checkpoint recorded under the template hash ``template_sha256`` resumes with this engine's input.

        Its own templates' (:meth:`template_hash`), or texts of them that write the same commands and differ in comments
        only (:attr:`same_commands_templates`).
        """
        return template_sha256 == self.template_hash() or template_sha256 in self.same_commands_templates

    @abc.abstractmethod
    def render(self, sp: StatePoint, dump_every: int | None = None, checkpoint_every: int | None = None,
               resume_step: int | None = None, checkpoint_at_end: bool = False, converging: bool = False) -> str:
        """The input of one run (complete, or continuing from ``restart.<resume_step>.bin``).

        Parameters
        ----------
        sp : StatePoint
        dump_every : int or None
            Also write a dump (id, positions, velocities, radius; sorted by id) every so many steps of vibration.
        checkpoint_every : int or None
            Write a restart file every so many blocks of vibration; None writes none.
        resume_step : int or None
            Continue from that checkpoint step instead of building and relaxing the bed.
        checkpoint_at_end : bool
            Also write a restart file at the end (a run that may be extended later).
        converging : bool
            The input of a run that stops when converged (``sp`` is then that run at ``max_cycles``): an engine
            that runs as a child process waits at each checkpoint for the runner's word (LIGGGHTS); one in this
            process stops where the runner tells it to (LAMMPS) and renders as without it.
        """

    def companion_files(self, sp: StatePoint) -> dict[str, str]:
        """Files the input reads from its working directory besides itself (name → text)."""
        return {}

    def describe(self, sp: StatePoint) -> list[str]:
        """Lines ``run`` prints about how this engine expresses the StatePoint (beyond the contact times)."""
        return []

    def dump_name(self) -> str:
        """The dump file a run writes when asked for one."""
        return "dump.lammpstrj"

    # ---------------------------------------------------------------- running

    @abc.abstractmethod
    def check_available(self) -> None:
        """Raise EngineUnavailableError (saying how to install it) if the engine cannot run here."""

    def launcher_rank(self) -> int:
        """This process's rank when the engine runs under an MPI launcher; 0 otherwise."""
        return 0

    def under_launcher(self) -> bool:
        """Whether this process was started by an MPI launcher."""
        return False

    @abc.abstractmethod
    def execute(self, sp: StatePoint, folder: RunFolder, plan: Plan, hooks: RunHooks) -> None:
        """Run the plan in the run folder; raise EngineRunError if the engine fails."""

    def abort_launch(self, code: int) -> None:
        """Stop every process of this launch (MPI ranks) after this one failed, so none waits forever."""

    def follow(self, sp: StatePoint, folder: RunFolder) -> dict:
        """MPI rank > 0: take part in the run rank 0 leads, writing nothing.

        Returns
        -------
        dict
            Empty, or ``{"exit_status": N}`` when rank 0 stopped the run on a signal (this rank then exits with
            ``N`` as rank 0 does).
        """
        raise NotImplementedError(f"{self.label} does not run under an MPI launcher")

    @abc.abstractmethod
    def output_offsets(self, folder: RunFolder, step: int) -> dict[str, int]:
        """Sizes (bytes) to cut each existing output back to when resuming at vibration ``step``."""

    @abc.abstractmethod
    def check_outputs(self, sp: StatePoint, folder: RunFolder, sampling_blocks: int) -> None:
        """Raise EngineRunError unless a finished run left complete outputs (``sampling_blocks`` blocks)."""

    # ---------------------------------------------------------------- what it left

    @abc.abstractmethod
    def has_samples(self, folder: RunFolder) -> bool:
        """Whether the run folder holds this engine's raw samples."""

    @abc.abstractmethod
    def block_counts(self, sp: StatePoint, folder: RunFolder, reference: str) -> BlockCounts:
        """The layer counts per block for one height reference (``mean``, ``floor``, ``lowest``)."""

    def band_histograms(self, sp: StatePoint, folder: RunFolder) -> BandHistograms | None:
        """The velocity histograms in the bed's height bands; None when the run recorded none."""
        return None

    def block_moments(self, sp: StatePoint, folder: RunFolder, reference: str = "mean") -> BlockMoments | None:
        """The velocity moments per layer and block for one height reference.

        None when the run did not record velocities (a run folder made before they were).
        """
        return None

    @abc.abstractmethod
    def com_samples(self, sp: StatePoint, folder: RunFolder) -> ComSamples:
        """The centre-of-mass series of the run."""


# -------------------------------------------------------------------- helpers for engines' outputs


def offset_before_row(path: Path, step: int) -> int:
    """Byte offset of the last line of a ``fix ave/time`` file if that row is for ``step``, else the size.

    A resumed ``fix ave/time`` writes the row of the step it is defined on again, so the
    file is cut back to before it.
    """
    size = path.stat().st_size
    with open(path, "rb") as handle:
        handle.seek(max(0, size - 4096))
        tail = handle.read()
    stripped = tail.rstrip(b"\n")
    last = stripped.rsplit(b"\n", 1)[-1]
    if last.split()[:1] == [str(step).encode()]:
        return size - (len(tail) - len(stripped)) - len(last)
    return size


def offset_of_frames_from(path: Path, step: int) -> int:
    """Byte offset of the first dump frame with timestep ≥ ``step`` (the size if there is none).

    Searches back from the end, so it costs the frames after ``step``, not the file.
    """
    size = path.stat().st_size
    if size == 0:
        return 0
    with open(path, "rb") as handle, mmap.mmap(handle.fileno(), 0, access=mmap.ACCESS_READ) as data:
        offset, end = size, size
        while (found := data.rfind(_FRAME_MARK, 0, end)) >= 0:
            line_end = data.find(b"\n", found + len(_FRAME_MARK))
            text = data[found + len(_FRAME_MARK):line_end if line_end >= 0 else size].strip()
            if text.isdigit() and int(text) < step:
                break
            offset, end = found, found
    return offset


def count_frames(path: Path, chunk_bytes: int = 8 << 20) -> int:
    """Frames in a text dump (``ITEM: TIMESTEP`` lines), read in chunks: memory does not grow with the file."""
    found, carry = 0, b""
    with open(path, "rb") as handle:
        while block := handle.read(chunk_bytes):
            data = carry + block
            found += data.count(_FRAME_MARK)
            carry = data[-(len(_FRAME_MARK) - 1):]  # a mark cut by the chunk edge is counted in the next
    return found
