"""Command line: ``lmpgran`` / ``python -m lmpgran`` with sub-commands (no logic here).

    generate [parameters] -o in.lammps     render a LAMMPS input
    run [parameters] -o DIR                run one StatePoint in-process
    sweep [SPEC.toml] [--root runs]        run a sweep (default: the built-in quickstart)
    jump [--gamma Γ…] [--waveform …]       single-ball MD jump heights h̄0(Γ)
    report [--full] [--no-run]             the paper's sweeps, their figures and report.md
    calibrate [--target eq1a|TABLE.csv]    the contact parameter whose ensemble T_f matches a target
    status runs/<sweep>                    every point of a sweep and its state
    analyze DUMP…|RUN_DIR… [options]        profile, fits and a figure of dumps or of finished run folders
    movie RUN_DIR [-o bed.gif|bed.mp4]     a run's dump as a movie (particles to scale, coloured by speed)
    snapshot RUN_DIR [-o bed.png]          a run's bed at four phases of one cycle

Every sub-command takes ``-q`` (no progress bars, only warnings and errors) and ``-v`` (also what
each run does).  The library logs through :mod:`logging`; :func:`main` sends its records to stderr as
``lmpgran: message`` lines, above the progress bars.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import sys
from collections.abc import Iterator

from lmpgran.cli.commands import BAD_PATH_ERRNOS, EXIT_BAD_INPUT, _one_line
from lmpgran.errors import LmpgranError, RunInterrupted
from lmpgran.io.runfolder import RunFolder


def build_parser() -> argparse.ArgumentParser:
    """The argparse parser of the ``lmpgran`` command."""
    from lmpgran.cli.parser import build_parser as build

    return build()


def log_level(quiet: bool, verbose: int) -> int:
    """The level of lmpgran's messages: warnings and errors with ``-q``, what each run does with ``-v``."""
    return logging.WARNING if quiet else logging.DEBUG if verbose else logging.INFO


@contextlib.contextmanager
def logging_to_stderr(level: int) -> Iterator[None]:
    """Lmpgran's log records as ``lmpgran: message`` lines on stderr, above any progress bar, while in the block."""
    from tqdm.contrib.logging import logging_redirect_tqdm

    logger = logging.getLogger("lmpgran")
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("lmpgran: %(message)s"))
    before = logger.level, logger.propagate
    logger.addHandler(handler)
    logger.setLevel(level)
    logger.propagate = False
    try:
        with logging_redirect_tqdm(loggers=[logger]):
            yield
    finally:
        logger.removeHandler(handler)
        logger.setLevel(before[0])
        logger.propagate = before[1]


def main(argv=None) -> int:
    """Entry point; returns the exit status."""
    from lmpgran.cli.parser import parse

    parser = build_parser()
    args = parse(parser, argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_BAD_INPUT
    from lmpgran.driver import signals

    signals.reset()
    try:
        with logging_to_stderr(log_level(args.quiet, args.verbose)), signals.stopping():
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
        return EXIT_BAD_INPUT if err.errno in BAD_PATH_ERRNOS else 1


def _print_interrupted(err, argv):
    """What a stop interrupted, where each point can resume from, and the command that resumes."""
    import shlex

    print(f"lmpgran: {_one_line(err)}", file=sys.stderr)
    if not err.resumes:
        return
    for outcome in err.interrupted:
        checkpoint = RunFolder(outcome.run_dir).checkpoints.resume_record()
        where = f"resumes from cycle {checkpoint['cycles']:g}" if checkpoint else "no checkpoint yet: starts anew"
        print(f"  interrupted {outcome.statepoint.run_id} (Γ = {outcome.statepoint.gamma:g}): {where}", file=sys.stderr)
    print(f"resume with: python -m lmpgran {shlex.join(argv)}", file=sys.stderr)
