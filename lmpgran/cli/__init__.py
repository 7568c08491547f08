"""Command line: ``lmpgran`` / ``python -m lmpgran`` with sub-commands (no logic here).

    generate [parameters] -o in.lammps     render a LAMMPS input
    run [parameters] -o DIR                run one StatePoint in-process
    sweep [SPEC.toml] [--root runs]        run a sweep (default: the built-in quickstart)
    jump [--gamma Γ…] [--waveform …]       single-ball MD jump heights h̄0(Γ)
    report [--full] [--no-run]             the paper's sweeps, figures 1–6 and report.md
    calibrate [--target eq1a|TABLE.csv]    the contact parameter whose ensemble T_f matches a target
    status runs/<sweep>                    every point of a sweep and its state
    analyze DUMP…|RUN_DIR… [options]        profile, fits and a figure of dumps or of finished run folders
    movie RUN_DIR [-o bed.gif|bed.mp4]     a run's dump as a movie (particles to scale, coloured by speed)
    snapshot RUN_DIR [-o bed.png]          a run's bed at four phases of one cycle
"""

from __future__ import annotations

import errno
import sys

from lmpgran.cli.commands import _one_line
from lmpgran.errors import LmpgranError, RunInterrupted
from lmpgran.io.runfolder import RunFolder

_EXIT_BAD_INPUT = 2
#: OSErrors that mean a path given is wrong (bad input), not that the machine failed.
_BAD_PATH_ERRNOS = {errno.ENOENT, errno.ENOTDIR, errno.EISDIR, errno.EACCES, errno.ENAMETOOLONG}


def build_parser():
    """The argparse parser of the ``lmpgran`` command."""
    from lmpgran.cli.parser import build_parser as build

    return build()


def main(argv=None):
    """Entry point; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return _EXIT_BAD_INPUT
    from lmpgran.driver import signals

    signals.reset()
    try:
        with signals.stopping():
            return args.func(args)
    except RunInterrupted as err:
        _print_interrupted(err, sys.argv[1:] if argv is None else argv)
        return err.exit_status
    except LmpgranError as err:  # bad input (exit 2), or a run that failed (exit 1): one line, no traceback
        print(f"lmpgran: error: {_one_line(err)}", file=sys.stderr)
        return err.exit_status
    except OSError as err:  # a path that cannot be read or written
        where = f"{err.filename}: " if err.filename else ""
        print(f"lmpgran: error: {where}{err.strerror or err}", file=sys.stderr)
        return _EXIT_BAD_INPUT if err.errno in _BAD_PATH_ERRNOS else 1


def _print_interrupted(err, argv):
    """What a stop interrupted, where each point can resume from, and the command that resumes."""
    import shlex

    print(f"lmpgran: {_one_line(err)}", file=sys.stderr)
    if not err.resumes:
        return
    for outcome in err.interrupted:
        checkpoint = RunFolder(outcome.run_dir).read_checkpoint()
        where = f"resumes from cycle {checkpoint['cycles']:g}" if checkpoint else "no checkpoint yet: starts anew"
        print(f"  interrupted {outcome.statepoint.run_id} (Γ = {outcome.statepoint.gamma:g}): {where}", file=sys.stderr)
    print(f"resume with: python -m lmpgran {shlex.join(argv)}", file=sys.stderr)
