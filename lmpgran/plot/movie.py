"""Writing a :class:`~lmpgran.plot.bed.BedMovie` as a movie with Matplotlib's animation writers.

``.gif`` is written by :class:`~matplotlib.animation.PillowWriter` (Pillow is Matplotlib's own dependency),
``.mp4`` by :class:`~matplotlib.animation.FFMpegWriter` with the ``ffmpeg`` on ``PATH``, else the one the
``imageio-ffmpeg`` package ships (``pip install imageio-ffmpeg``, or lmpgran's ``movie`` extra), set as
Matplotlib's ``animation.ffmpeg_path`` for the writing only.  The frames go through
:class:`~matplotlib.animation.FuncAnimation`; the file is written under a temporary name beside it and renamed
into place when complete, and removed if anything stops the writing.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import subprocess
from collections.abc import Callable, Generator, Iterable, Iterator
from pathlib import Path

import matplotlib as mpl

from lmpgran.errors import ParameterError, ToolError
from lmpgran.plot.bed import BedFrame, BedMovie
from lmpgran.progress import Progress, bar

#: The suffixes a movie may have and the writer of each.
SUFFIXES = (".gif", ".mp4")


def ffmpeg_executable() -> str | None:
    """The ffmpeg to write ``.mp4`` with: ``ffmpeg`` on PATH, else imageio-ffmpeg's, else None."""
    found = shutil.which("ffmpeg")
    if found:
        return found
    try:
        import imageio_ffmpeg
    except ImportError:
        return None
    try:
        return imageio_ffmpeg.get_ffmpeg_exe()
    except RuntimeError:  # the package without its binary (a platform it has none for)
        return None


def check_output(path: str | os.PathLike) -> Path:
    """Refuse a movie path lmpgran cannot write, before anything is read or drawn.

    Raises
    ------
    ParameterError
        A suffix other than :data:`SUFFIXES`, an ``.mp4`` where no ffmpeg is found, or a folder that does not
        exist.
    """
    path = Path(path)
    if path.suffix.lower() not in SUFFIXES:
        raise ParameterError("output", str(path), f"a movie ends in {' or '.join(SUFFIXES)}")
    if path.suffix.lower() == ".mp4" and ffmpeg_executable() is None:
        raise ParameterError("output", str(path), "an .mp4 needs ffmpeg, and there is none on PATH nor from "
                             "imageio-ffmpeg: write a .gif, or pip install imageio-ffmpeg")
    if not path.parent.is_dir():
        raise ParameterError("output", str(path), f"no such folder: {path.parent}")
    return path


@contextlib.contextmanager
def _writer(path: Path, fps: float) -> Iterator:
    """The animation writer for ``path``'s suffix (ffmpeg's path set for the writing only)."""
    from matplotlib import animation

    if path.suffix.lower() == ".gif":
        yield animation.PillowWriter(fps=fps)  # type: ignore[arg-type]  # (matplotlib takes any rate)
        return
    with mpl.rc_context({"animation.ffmpeg_path": ffmpeg_executable()}):
        yield animation.FFMpegWriter(fps=fps, codec="h264")  # type: ignore[arg-type]


def save_movie(movie: BedMovie, frames: Callable[[], Iterable[BedFrame]], count: int, path: str | os.PathLike,
               fps: float = 10.0, progress: Progress | bool = True, check: Callable[[], None] | None = None) -> Path:
    """Draw every frame on ``movie`` and write them as a movie.

    Parameters
    ----------
    movie : BedMovie
        The figure the frames are drawn on.
    frames : callable
        Returns a fresh iterable of the frames (read lazily, one at a time).
    count : int
        How many frames it gives (the progress bar's total; the writing stops there).
    path : str or Path
        ``.gif`` or ``.mp4`` (:func:`check_output`).
    fps : float
        Frames per second.
    progress : Progress or bool
        Show a progress bar (:func:`lmpgran.progress.bar`).
    check : callable or None
        Called before each frame; raises to stop (e.g. on Ctrl-C).

    Returns
    -------
    Path
        The movie, complete.

    Raises
    ------
    ParameterError
        See :func:`check_output`.
    ToolError
        ffmpeg stopped with an error.
    """
    from matplotlib.animation import FuncAnimation

    path = check_output(path)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")

    def draw(frame):
        if check is not None:
            check()
        return movie.show(frame)

    def each_frame() -> Generator[BedFrame, None, None]:
        yield from frames()

    animation = FuncAnimation(movie.figure, draw, frames=each_frame, init_func=list,
                              save_count=count, cache_frame_data=False, repeat=False)
    with bar(progress, total=count, unit="frame", desc=path.name, leave=False) as shown:
        try:
            with _writer(path, fps) as writer:
                animation.save(tmp, writer=writer, dpi=movie.dpi, progress_callback=lambda *_: shown.update())
        except subprocess.CalledProcessError as err:
            tmp.unlink(missing_ok=True)
            tail = " ".join(str(err.stderr or err).split()[-30:])
            raise ToolError("ffmpeg", f"stopped with exit status {err.returncode}: {tail}") from None
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
    os.replace(tmp, path)
    return path
