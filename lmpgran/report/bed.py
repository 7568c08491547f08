"""A run's bed as pictures: its dump drawn to scale at four phases of a cycle, and as a movie.

``run_dump``      a run folder → its StatePoint and the dump its engine wrote (one-line errors when there is none)
``bed_frames``    the dump's frames as :class:`~lmpgran.plot.bed.BedFrame` (floor from the StatePoint, speeds)
``phase_frames``  the frames nearest to given phases of the dump's last whole cycle
``bed_snapshot``  the snapshot figure of a run folder (:func:`lmpgran.plot.bed.snapshot_figure`)
``write_movie``   a run folder's dump as ``.gif`` or ``.mp4`` (:func:`lmpgran.plot.movie.save_movie`)

A frame's time is its step × dt (steps count from the start of the vibration, where the floor is at
its rest position), its phase that time over the period, modulo 1: phase 0 is the floor at its lowest
for a sine (at its rest position, rising, for a triangle).
"""

from __future__ import annotations

import itertools
import math
import os
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import cast

import numpy as np
from matplotlib.figure import Figure

from lmpgran import engines
from lmpgran.errors import InputError, ParameterError
from lmpgran.io import dump
from lmpgran.io.runfolder import RunFolder
from lmpgran.model.geometry import AXES
from lmpgran.model.params import StatePoint
from lmpgran.model.validation import is_integer
from lmpgran.plot import movie as movies
from lmpgran.plot.bed import BedFrame, BedMovie, BedScene, snapshot_figure

#: The phases of the snapshot's panels (fractions of the period).
PHASES = (0.0, 0.25, 0.5, 0.75)
_PHASE_NAMES = {0.0: "0", 0.25: "1/4", 0.5: "1/2", 0.75: "3/4"}


def run_dump(run_dir: str | os.PathLike) -> tuple[StatePoint, Path]:
    """A run folder's StatePoint and the dump its engine wrote.

    Raises
    ------
    InputError
        ``run_dir`` is not an lmpgran run folder, or its run wrote no dump.
    """
    folder = RunFolder(Path(run_dir))
    if not folder.path.is_dir():
        raise InputError(folder.path, "no such run folder")
    sp = folder.statepoint()
    path = folder.file(engines.get(sp.engine).dump_name())
    if not path.is_file() or path.stat().st_size == 0:
        raise InputError(folder.path, f"the run wrote no dump ({path.name}): run it with --dump-every N "
                         f"(python -m lmpgran run … --dump-every {max(1, sp.steps_per_cycle // 20)} -o DIR)")
    return sp, path


def cycle_phase(sp: StatePoint, time: float) -> tuple[int, float]:
    """The cycle (from 0) and the phase (a fraction of the period, in [0, 1)) of ``time`` s into the vibration."""
    cycles = time / sp.period
    cycle = math.floor(cycles + 1e-9)
    return cycle, max(cycles - cycle, 0.0)


def frame_label(sp: StatePoint, time: float) -> str:
    """``t = … s · cycle k · phase φ`` of an instant ``time`` s into the vibration."""
    cycle, phase = cycle_phase(sp, time)
    return f"t = {time:.4f} s · cycle {cycle} · phase {phase:.2f}"


def bed_frames(sp: StatePoint, path: str | os.PathLike) -> Iterator[BedFrame]:
    """The frames of a run's dump as drawn: positions, speeds and radii (cm, cm/s), the floor where it was.

    Parameters
    ----------
    sp : StatePoint
        The run's (its axes, dt, floor motion; the radius where the dump has none).
    path : str or Path
        The dump.

    Yields
    ------
    BedFrame
        Labelled with :func:`frame_label`.

    Raises
    ------
    DumpFormatError
        A damaged dump.
    InputError
        A dump without the bed's coordinates or velocities.
    """
    space = sp.geometry.space
    for frame in dump.read(path):
        missing = [name for name in (*space.position_axes, *(f"v{a}" for a in space.moving_axes))
                   if name not in frame.axes and name not in frame]
        if missing:
            raise InputError(path, f"step {frame.step}: no {', '.join(missing)} column (a dump of this bed "
                             f"has {' '.join(space.position_axes)} and their velocities)")
        positions = np.zeros((frame.n_atoms, len(AXES)))
        for axis in space.position_axes:
            positions[:, AXES.index(axis)] = frame.position(axis)
        speeds = np.sqrt(sum(np.asarray(frame[f"v{axis}"]) ** 2 for axis in space.moving_axes))
        radii = np.asarray(frame["radius"]) if "radius" in frame else np.full(frame.n_atoms, sp.radius)
        time = frame.step * cast(float, sp.timestep)  # (a StatePoint fills it in)
        yield BedFrame(positions, speeds, radii, float(sp.floor_position(frame.step)), time, frame_label(sp, time))


def phase_frames(frames: Iterable[BedFrame], period: float, phases: Sequence[float] = PHASES) -> list[BedFrame]:
    """The frames nearest to ``phases`` of the last cycle that the frames cover up to its last phase.

    Keeps two periods of frames at a time, so memory is bounded by two cycles of the dump, not by all of it.

    Parameters
    ----------
    frames : iterable of BedFrame
        In time order.
    period : float
        The vibration period, s.
    phases : sequence of float
        Fractions of the period, in [0, 1).

    Returns
    -------
    list of BedFrame
        One per phase (the same frame twice where the dump is too sparse to tell them apart).

    Raises
    ------
    InputError
        No frames.
    """
    recent: deque[BedFrame] = deque()
    for frame in frames:
        recent.append(frame)
        while recent[0].time < frame.time - 2.0 * period:
            recent.popleft()
    if not recent:
        raise InputError("dump", "holds no frames")
    times = np.array([f.time for f in recent])
    spacing = float(np.median(np.diff(times))) if len(times) > 1 else 0.0
    cycle = math.floor((times[-1] + spacing / 2) / period - max(phases))
    cycle = max(cycle, math.floor(times[0] / period))
    return [recent[int(np.argmin(np.abs(times - (cycle + phase) * period)))] for phase in phases]


def _snapshot_label(sp: StatePoint, frame: BedFrame, phase: float) -> str:
    """``phase 1/4 (0.25)`` and ``t = … s, cycle k``: the phase asked for, the frame's own, its time."""
    cycle, actual = cycle_phase(sp, frame.time)
    name = _PHASE_NAMES.get(round(phase, 6), f"{phase:g}")
    return f"phase {name} ({actual:.2f})\nt = {frame.time:.4f} s, cycle {cycle}"


def scene(sp: StatePoint, frames: Iterable[BedFrame] = (), top: float | None = None,
          speed_max: float | None = None, title: str = "") -> BedScene:
    """The :class:`BedScene` of a run: heights from below the floor's lowest to above the highest particle.

    Parameters
    ----------
    sp : StatePoint
    frames : iterable of BedFrame
        The frames shown (for the top and the colour scale when those are not given).
    top : float or None
        The highest particle top shown, cm (None: from ``frames``).
    speed_max : float or None
        Top of the colour scale, cm/s (None: the 99th percentile of the speeds in ``frames``).
    title : str
    """
    frames = list(frames)
    if top is None:
        top = max((float(np.max(f.positions[:, AXES.index(sp.geometry.space.vertical)] + f.radii))
                   for f in frames if len(f.radii)), default=sp.mu0 * sp.diameter)
    if speed_max is None:
        speeds = np.concatenate([f.speeds for f in frames]) if frames else np.zeros(1)
        speed_max = float(np.percentile(speeds, 99)) if speeds.size else 0.0
    floor = sp.floor_position(np.arange(0, sp.steps_per_cycle + 1, max(1, sp.steps_per_cycle // 200)))
    bottom = float(floor.min()) - sp.diameter
    box_height = cast(float, sp.box_height)  # (a StatePoint fills it in)
    shown = min(top + 2 * sp.diameter, box_height + 0.5 * sp.diameter)
    return BedScene(sp.geometry, bottom, max(shown, float(floor.max()) + 2 * sp.diameter), box_height,
                    speed_max or 1.0, title)


def describe(sp: StatePoint) -> str:
    """The bed in a line: N, Ω, Γ, the floor's waveform and frequency."""
    return (f"{sp.n_particles} {sp.geometry.space.particle}, Ω = {' × '.join(map(str, sp.geometry.sites))}, "
            f"Γ = {sp.gamma:g} {sp.waveform}, f = {sp.frequency:g} Hz")


def bed_snapshot(run_dir: str | os.PathLike, phases: Sequence[float] = PHASES) -> Figure:
    """The snapshot figure of a run folder: its bed at ``phases`` of the dump's last whole cycle.

    Particles to scale, coloured by speed; the floor where it was at each instant, the side walls; for 3D
    beds a side view and a slice through the middle (two rows).

    Parameters
    ----------
    run_dir : str or Path
        A run folder whose run wrote a dump (``run --dump-every N``).
    phases : sequence of float
        Fractions of the period, one panel each (default 0, 1/4, 1/2, 3/4).

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    ParameterError
        ``phases`` empty or outside [0, 1).
    InputError
        Not a run folder, no dump, a damaged dump (:class:`~lmpgran.errors.DumpFormatError`).
    """
    if not phases or not all(0.0 <= phase < 1.0 for phase in phases):
        raise ParameterError("phases", list(phases), "one or more fractions of the period, each in [0, 1)")
    sp, path = run_dump(run_dir)
    chosen = phase_frames(bed_frames(sp, path), sp.period, phases)
    labelled = [BedFrame(f.positions, f.speeds, f.radii, f.floor, f.time, _snapshot_label(sp, f, phase))
                for f, phase in zip(chosen, phases)]
    return snapshot_figure(labelled, scene(sp, chosen, title=f"{describe(sp)}: four phases of one cycle"))


@dataclass(frozen=True)
class MovieWritten:
    """What :func:`write_movie` wrote.

    Attributes
    ----------
    path : Path
    frames : int
        Frames in the movie.
    size : (int, int)
        Width and height of a frame in pixels.
    fps : float
    steps : (int, int)
        The first and last timestep shown.
    """

    path: Path
    frames: int
    size: tuple[int, int]
    fps: float
    steps: tuple[int, int]


def frame_selection(text: str | None) -> slice:
    """``A:B`` (either end may be left out) as a slice of frame indices; None: every frame."""
    if text is None:
        return slice(None)
    start, sep, stop = text.partition(":")
    try:
        if not sep:
            raise ValueError
        return slice(int(start) if start.strip() else None, int(stop) if stop.strip() else None)
    except ValueError:
        raise ParameterError("frames", text, "must be A:B (frame indices from 0; either may be left out)") from None


def _scan(sp: StatePoint, path: Path, check: Callable[[], None] | None) -> tuple[list[int], float, float]:
    """One pass over the dump: its steps, the highest particle top (cm), a colour scale (cm/s)."""
    steps, top, speed = [], -math.inf, 0.0
    vertical = AXES.index(sp.geometry.space.vertical)
    for frame in bed_frames(sp, path):
        if check is not None:
            check()
        steps.append(round(frame.time / cast(float, sp.timestep)))
        if len(frame.radii):
            top = max(top, float(np.max(frame.positions[:, vertical] + frame.radii)))
            speed = max(speed, float(np.percentile(frame.speeds, 99)))
    return steps, top, speed


def write_movie(run_dir: str | os.PathLike, output: str | os.PathLike, every: int = 1, frames: slice | None = None,
                fps: float = 10.0, progress: bool = True, check: Callable[[], None] | None = None) -> MovieWritten:
    """A run folder's dump as a movie (``.gif`` with Pillow, ``.mp4`` with ffmpeg), one picture per frame.

    Parameters
    ----------
    run_dir : str or Path
        A run folder whose run wrote a dump.
    output : str or Path
        The movie; written under a temporary name in its folder and renamed when complete.
    every : int
        Draw every ``every``-th of the frames selected (≥ 1).
    frames : slice or None
        The dump's frames to draw, by index (None: all).
    fps : float
        Frames per second (> 0).
    progress : bool
        A progress bar.
    check : callable or None
        Called before each frame is read or drawn; raises to stop (the partial file is removed).

    Returns
    -------
    MovieWritten

    Raises
    ------
    ParameterError
        ``every`` < 1, ``fps`` ≤ 0, an output lmpgran cannot write (:func:`lmpgran.plot.movie.check_output`),
        a selection of no frames.
    InputError
        Not a run folder, no dump, a damaged dump.
    """
    if not is_integer(every) or every < 1:
        raise ParameterError("every", every, "must be an integer ≥ 1")
    if not (fps > 0 and math.isfinite(fps)):
        raise ParameterError("fps", fps, "must be a number > 0")
    output = movies.check_output(output)
    sp, path = run_dump(run_dir)
    steps, top, speed = _scan(sp, path, check)
    frames = frames or slice(None)
    chosen = range(len(steps))[frames][::every]
    if not chosen:
        shown = ":".join("" if end is None else str(end) for end in (frames.start, frames.stop))
        raise ParameterError("frames", shown, f"selects none of the dump's {len(steps)} frames")
    wanted = set(chosen)
    picture = BedMovie(scene(sp, top=top, speed_max=speed, title=describe(sp)))

    def selected():
        shown = (f for i, f in enumerate(bed_frames(sp, path)) if i in wanted)
        return itertools.islice(shown, len(chosen))

    movies.save_movie(picture, selected, len(chosen), output, fps=fps, progress=progress, check=check)
    return MovieWritten(output, len(chosen), picture.size, fps, (steps[chosen[0]], steps[chosen[-1]]))
