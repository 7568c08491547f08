"""The LIGGGHTS executable: where it is, which version, and how it is started.

LIGGGHTS has no Python module here, so lmpgran runs the ``liggghts`` command as a
child process.  Two facts of LIGGGHTS 3.8.0 (Debian) shape how:

* ``-screen none`` makes it crash, so its screen output is read through a pipe;
* on an error it calls ``MPI_Abort``, which loses whatever its stdout buffer held —
  the ``ERROR:`` line included — when stdout is a pipe.  It is therefore started
  under ``stdbuf -oL`` (line-buffered stdout), which keeps every line.

It runs in a session of its own with SIGINT and SIGTERM ignored, and is killed when the runner dies
(``PR_SET_PDEATHSIG``): a stop reaches it only as the runner's request for a checkpoint (see
:mod:`lmpgran.engines.liggghts`).

The command is ``$LMPGRAN_LIGGGHTS`` if set, else ``liggghts`` on the PATH.
"""

from __future__ import annotations

import ctypes
import os
import queue
import re
import shutil
import signal
import subprocess
import threading

from lmpgran.errors import EngineUnavailableError

ENV_VARIABLE = "LMPGRAN_LIGGGHTS"
INSTALL_HINT = ("install it with `sudo apt-get install liggghts` (Debian/Ubuntu: LIGGGHTS-PUBLIC 3.8.0), "
                f"or point ${ENV_VARIABLE} at the executable")
_VERSION = re.compile(r"LIGGGHTS \(Version (?P<version>[^,)]+)")


def executable():
    """Absolute path of the LIGGGHTS command.

    Raises
    ------
    EngineUnavailableError
        Naming how to install it.
    """
    name = os.environ.get(ENV_VARIABLE) or "liggghts"
    path = shutil.which(name)
    if path is None:
        where = f"${ENV_VARIABLE} = {name!r}" if os.environ.get(ENV_VARIABLE) else "`liggghts` on the PATH"
        raise EngineUnavailableError(f"engine = 'liggghts' needs the LIGGGHTS command, but there is no {where}; "
                                       f"{INSTALL_HINT}")
    return path


def version_from_banner(line):
    """The version in LIGGGHTS's first screen line, e.g. ``LIGGGHTS-PUBLIC 3.8.0``; None if it is not the banner."""
    match = _VERSION.search(line)
    return match.group("version").strip() if match else None


def _die_with_parent():
    """In the child.

    Be killed when the parent dies (Linux), so no orphan keeps writing a run folder, and ignore SIGINT and SIGTERM
    (which ``exec`` keeps ignored): a stop reaches LIGGGHTS only through the runner, which has a checkpoint written
    first; SIGKILL, or the runner's death, still stops it at once.
    """
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        libc.signal.argtypes, libc.signal.restype = (ctypes.c_int, ctypes.c_void_p), ctypes.c_void_p
        for signum in (signal.SIGINT, signal.SIGTERM):  # through libc: Python's signal() wants the main thread
            libc.signal(signum, 1)  # SIG_IGN
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        pass


def screen_lines(process) -> queue.Queue:
    """The lines of a started process's screen, read by a thread of their own.

    ``str`` lines, then None at its end (so that the runner can look at the time between lines).
    """
    lines = queue.Queue()

    def read():
        try:
            for line in process.stdout:
                lines.put(line)
        except (OSError, ValueError):  # the pipe closed under the reader (the process killed)
            pass
        finally:
            lines.put(None)

    threading.Thread(target=read, name="liggghts-screen", daemon=True).start()
    return lines


def start(input_name, cwd, log_name=None):
    """Start ``liggghts -in INPUT`` in ``cwd`` with its screen output on a line-buffered pipe.

    Parameters
    ----------
    input_name : str
        Input file name, relative to ``cwd``.
    cwd : Path
    log_name : str or None
        LIGGGHTS's ``-log`` file (None: ``-log none``; the input opens its own).

    Returns
    -------
    subprocess.Popen
        With ``stdout`` a text stream of screen lines (stderr merged into it).
    """
    command = [executable(), "-in", input_name, "-log", log_name or "none", "-nocite"]
    stdbuf = shutil.which("stdbuf")
    if stdbuf:
        command = [stdbuf, "-oL", "-eL", *command]
    env = dict(os.environ, OMP_NUM_THREADS="1")
    # errors="replace": a damaged input file can make LIGGGHTS echo bytes that are not UTF-8
    return subprocess.Popen(command, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            encoding="utf-8", errors="replace",
                            bufsize=1, env=env, preexec_fn=_die_with_parent,  # noqa: PLW1509 - one prctl call
                            start_new_session=True)  # a terminal's Ctrl-C reaches lmpgran, which stops it
