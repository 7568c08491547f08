"""Every error lmpgran raises on purpose: one base, a few kinds that say whose fault it is.

The command line catches :class:`LmpgranError` once and prints its message on one line
(exit status 2 for bad input, 1 when a run itself failed); Python callers can catch the
base or one kind.  Each kind also derives from the built-in exception it refines, so code
written against ``ValueError`` or ``RuntimeError`` keeps working.

====================== ======================================= =====================
kind                   meaning                                 built-in base
====================== ======================================= =====================
ParameterError         a parameter, option or spec value       ValueError
InputError             a file or folder given is missing or    ValueError
                       not what it should be
DumpFormatError        a dump cannot be read as written        (InputError)
OutputFormatError      a LAMMPS output file is malformed       (InputError)
EngineUnavailableError LAMMPS or LIGGGHTS cannot be started    RuntimeError
EngineRunError         the engine stopped with an error        RuntimeError
RelaxationError        the bed never came to rest              (EngineRunError)
RunLockedError         another process runs this folder        RuntimeError
FitError               a fit has too few points or diverged    RuntimeError
ToolError              an external tool (ffmpeg) failed        RuntimeError
====================== ======================================= =====================
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path


class LmpgranError(Exception):
    """Base of every error lmpgran raises on purpose.

    Attributes
    ----------
    exit_status : int
        What the command line exits with: 2 for bad input, 1 for a failed run.
    """

    exit_status = 2


class ParameterError(LmpgranError, ValueError):
    """A parameter of a run, sweep or sub-command is out of range or of the wrong type.

    Attributes
    ----------
    parameter : str
        Name of the offending parameter.
    value : object
        The value given.
    allowed : str
        What would be accepted.
    """

    def __init__(self, parameter: str, value: object, allowed: str):
        self.parameter = parameter
        self.value = value
        self.allowed = allowed
        super().__init__(f"{parameter} = {value!r}: {allowed}")


class InputError(LmpgranError, ValueError):
    """A file or folder given to lmpgran is missing, unreadable or not what it should be.

    Attributes
    ----------
    path : str
        The file or folder.
    reason : str
        What is wrong with it.
    """

    def __init__(self, path: str | os.PathLike, reason: str):
        self.path, self.reason = str(path), reason
        super().__init__(f"{self.path}: {reason}")


class DumpFormatError(InputError):
    """A dump that cannot be read as written.

    Attributes
    ----------
    path : str
        The file.
    line : int or None
        1-based line number of the problem (text dumps).
    offset : int or None
        Byte offset of the problem (binary dumps).
    frames_complete : int
        Frames of this file that were complete before the problem.
    reason : str
        What is wrong.
    """

    def __init__(self, path: str | os.PathLike, reason: str, *, line: int | None = None, offset: int | None = None,
                 frames_complete: int = 0):
        self.line, self.offset, self.frames_complete = line, offset, frames_complete
        where = f"line {line}" if line is not None else f"byte {offset}" if offset is not None else "?"
        super().__init__(path, reason)
        self.args = (f"{self.path}: {where}: {reason} ({frames_complete} complete frames before it)",)

    def __str__(self) -> str:
        return self.args[0]


class DumpFormatWarning(UserWarning):
    """A damaged part of a dump skipped in lenient mode (``strict=False``)."""


class OutputFormatError(InputError):
    """A LAMMPS output file is malformed or truncated (the message names file and line)."""

    def __init__(self, message: str):
        LmpgranError.__init__(self, message)
        self.path, self.reason = "", str(message)


class EngineUnavailableError(LmpgranError, RuntimeError):
    """The engine (LAMMPS's Python module, or the LIGGGHTS command) cannot be loaded or started."""

    exit_status = 1


class EngineRunError(LmpgranError, RuntimeError):
    """The engine stopped with an error.

    Attributes
    ----------
    engine_message : str
        The engine's own error text.
    log_path : Path or None
        The log that holds the whole story.
    engine : str
        The engine's name as printed (``"LAMMPS"`` …).
    """

    exit_status = 1

    def __init__(self, engine_message: str, log_path: str | os.PathLike | None = None, engine: str = "LAMMPS"):
        self.engine_message = str(engine_message).strip()
        self.log_path = Path(log_path) if log_path else None
        self.engine = engine
        where = f" (log: {self.log_path})" if self.log_path else ""
        super().__init__(f"{engine} failed: {self.engine_message}{where}")


class RelaxationError(EngineRunError):
    """The bed was not still within ``relax_max_time``."""


class RunLockedError(LmpgranError, RuntimeError):
    """Another process holds the run folder's lock.

    Attributes
    ----------
    run_dir : Path
    holder : dict
        What the holder wrote into the lock file (host, pid), possibly empty.
    """

    exit_status = 1

    def __init__(self, run_dir: str | os.PathLike, holder: dict | None):
        self.run_dir = Path(run_dir)
        self.holder = holder or {}
        who = f"pid {self.holder.get('pid')} on {self.holder.get('host')}" if self.holder else "another process"
        super().__init__(f"{self.run_dir} is being run by {who}")


class FitError(LmpgranError, RuntimeError):
    """A fit did not converge or the profile has too few points."""


class ToolError(LmpgranError, RuntimeError):
    """An external program lmpgran calls (ffmpeg, writing a movie) stopped with an error.

    Attributes
    ----------
    tool : str
        The program.
    reason : str
        What it said.
    """

    exit_status = 1

    def __init__(self, tool: str, reason: str):
        self.tool, self.reason = tool, reason
        super().__init__(f"{tool} {reason}")


class RunInterrupted(LmpgranError):
    """A run or sweep was stopped by a signal (SIGINT, SIGTERM); its state on disk is consistent.

    Attributes
    ----------
    signum : int
        The signal.
    interrupted : list
        What was interrupted (run outcomes of a sweep; empty for one run).
    resumes : bool
        Whether the same command resumes where it stopped (runs and sweeps); False for work that starts anew
        (a movie).
    every_rank : bool
        Under an MPI launcher: every rank stopped at the same block (rank 0's word, shared), so none waits for
        another and the launch need not be aborted.  Set by the engine that shared the word.

    The command line exits with 128 + the signal's number (130 for SIGINT, 143 for SIGTERM).
    """

    def __init__(self, signum: int, message: str = "", interrupted: Iterable = (), resumes: bool = True):
        import signal as _signal

        self.signum = int(signum)
        self.interrupted = list(interrupted)
        self.resumes = resumes
        self.every_rank = False
        self.exit_status = 128 + self.signum
        name = _signal.Signals(self.signum).name
        super().__init__(message or f"stopped by {name}")


class WorkerDied(LmpgranError, RuntimeError):
    """A worker process died (killed by a signal, or exited) while it ran a point.

    Attributes
    ----------
    exitcode : int
        The process's exit code (negative: the signal that killed it).
    """

    exit_status = 1

    def __init__(self, exitcode: int | None):
        import signal as _signal

        self.exitcode = exitcode
        if exitcode is not None and exitcode < 0:
            try:
                how = f"killed by {_signal.Signals(-exitcode).name}"
            except ValueError:
                how = f"killed by signal {-exitcode}"
        else:
            how = f"exited with code {exitcode}"
        super().__init__(f"worker {how}")


class StorageError(LmpgranError, OSError):
    """The disk refused a write: full (ENOSPC), read-only (EROFS), over quota (EDQUOT).

    The message is one line: ``no space left on device: <path>``.  A sweep that meets one stops
    starting points (the disk is shared), and a rerun after space is freed resumes.
    """

    exit_status = 1
    ERRNOS = frozenset({28, 30, 122})  # ENOSPC, EROFS, EDQUOT (Linux)

    def __init__(self, err: OSError, where: object = None):
        self.errno, self.filename = err.errno, err.filename or where
        super().__init__(f"{(err.strerror or str(err)).lower()}: {self.filename}")

    def __str__(self) -> str:
        return self.args[0]
