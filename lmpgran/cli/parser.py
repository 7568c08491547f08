"""The ``lmpgran`` command's parser: sub-commands, their options, and StatePoint parameters as options."""

from __future__ import annotations

import argparse
import dataclasses
import typing

from lmpgran import __version__
from lmpgran.cli import commands as _commands
from lmpgran.cli.commands import EXIT_BAD_INPUT, _base_type
from lmpgran.driver.options import CHECKPOINT_EVERY
from lmpgran.io.runfolder import RunFolder
from lmpgran.model import params

#: Stands in a help text for the names of the figures the report writes (filled in only when help is shown).
FIGURES = "{figures}"


def figure_names() -> str:
    """The figures ``lmpgran report`` writes, from where the report defines them (``fig1, fig2, …``)."""
    import re
    from pathlib import Path

    from lmpgran.paper.study import FIGURES as written

    stems = sorted((Path(name).stem for name in written), key=lambda stem: int(re.findall(r"\d+", stem)[0]))
    return ", ".join(stems)


class _Formatter(argparse.HelpFormatter):
    """Help whose texts may name the report's figures (:data:`FIGURES`)."""

    def _get_help_string(self, action):
        return (action.help or "").replace(FIGURES, figure_names()) if FIGURES in (action.help or "") else action.help

    def _format_text(self, text):
        return super()._format_text(text.replace(FIGURES, figure_names()) if FIGURES in text else text)


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line on stderr."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", _Formatter)
        super().__init__(*args, **kwargs)

    def error(self, message):
        self.exit(EXIT_BAD_INPUT, f"lmpgran: error: {message}\n")


def _verbosity_options():
    """``-q`` and ``-v``, declared once: on the top parser, and given to every sub-command (``lmpgran sweep -q``)."""
    shared = argparse.ArgumentParser(add_help=False)
    group = shared.add_mutually_exclusive_group()
    group.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS,
                       help="no progress bars, and only warnings and errors")
    group.add_argument("-v", "--verbose", action="count", default=argparse.SUPPRESS,
                       help="also say what each run does (resumed, reused)")
    return shared


_METAVARS = {int: "INT", float: "NUM", str: "TEXT"}


def _at_least(minimum):
    """An argparse type: an integer ≥ ``minimum`` (argparse prints the one-line error)."""

    def convert(text):
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"{value} must be ≥ {minimum}")
        return value

    convert.__name__ = f"integer ≥ {minimum}"
    return convert



def _statepoint_options(parser):
    group = parser.add_argument_group("run parameters (cgs units; defaults are the paper's)")
    hints = typing.get_type_hints(params.StatePoint)
    for f in dataclasses.fields(params.StatePoint):
        kind = hints[f.name]
        shown = "auto" if f.default is None else f.default
        group.add_argument(
            f"--{f.name.replace('_', '-')}",
            dest=f"sp_{f.name}",
            metavar=_METAVARS.get(_base_type(kind), "VALUE"),
            default=None,
            help=f.metadata.get("help", f"default {shown}"),
        )
    group.add_argument("--spec", dest="sp_spec", default=None, help="read base parameters from a sweep spec's [base]")


def build_parser() -> argparse.ArgumentParser:
    """The argparse parser of the ``lmpgran`` command (see :func:`parse` for its ``quiet`` and ``verbose``)."""
    verbosity = _verbosity_options()
    parser = _Parser(prog="lmpgran", description="LAMMPS driver and post-processor for vibrated granular beds",
                     parents=[verbosity])
    parser.add_argument("--version", action="version", version=f"lmpgran {__version__}")

    class _SubParser(_Parser):
        def __init__(self, *args, **kwargs):
            kwargs.setdefault("parents", [verbosity])
            super().__init__(*args, **kwargs)

    sub = parser.add_subparsers(dest="command", parser_class=_SubParser)

    gen = sub.add_parser("generate", help="render a LAMMPS input for one StatePoint")
    _statepoint_options(gen)
    gen.add_argument("-o", "--output", default="in.lammps", help="output file ('-' for stdout)")
    gen.add_argument("--dump-every", type=_at_least(1), default=None, help="also write a dump every N steps")
    gen.set_defaults(func=_commands._cmd_generate)

    run = sub.add_parser("run", help="run one StatePoint in-process")
    _statepoint_options(run)
    run.add_argument("-o", "--output", default=None, help="run folder (default runs/single/<run-id>)")
    run.add_argument("--dump-every", type=_at_least(1), default=None, help="also write a dump every N steps")
    run.set_defaults(func=_commands._cmd_run)

    swp = sub.add_parser("sweep", help="run a sweep (default: the built-in quickstart)")
    swp.add_argument("spec", nargs="?", default=None,
                     help="sweep spec (a TOML file, or a preset name such as paper_sine_n100_w4_quick); "
                          "default the built-in quickstart")
    swp.add_argument("--root", default="runs", help="results folder (default runs/)")
    swp.add_argument("--workers", type=_at_least(1), default=None, help="worker processes (default one per core)")
    swp.add_argument("--dump-every", type=_at_least(1), default=None, help="also write dumps every N steps")
    swp.add_argument("--checkpoint-every", type=_at_least(0), default=CHECKPOINT_EVERY,
                     help=f"blocks of vibration between checkpoints (default {CHECKPOINT_EVERY}; 0 = none)")
    swp.add_argument("--dask", default=None, metavar="local|tls://HOST:PORT",
                     help="run on Dask: 'local' starts a LocalCluster, else a scheduler's address (tls:// with "
                          "--tls-*; plain tcp:// is unauthenticated: trusted networks only)")
    for name, what in (("ca-file", "the CA that signed the scheduler's certificate"),
                       ("cert", "this client's certificate"), ("key", "its private key")):
        swp.add_argument(f"--tls-{name}", default=None, metavar="PEM", help=f"tls:// scheduler: {what}")
    swp.add_argument("--replicas", type=int, default=None, metavar="K",
                     help="independent runs per state point (default: the spec's replicas, else 1)")
    swp.add_argument("--retry-failed", action="store_true", help="rerun only the points that failed")
    swp.add_argument("--run-bars", action="store_true", help="also show a progress bar per run")
    swp.set_defaults(func=_commands._cmd_sweep)

    jmp = sub.add_parser("jump", help="single-ball MD: jump heights h̄0(Γ) on sine and triangle floors (for eq. 1b)")
    jmp.add_argument("--gamma", nargs="+", type=float, default=None,
                     help="values of Γ (default 1.2 1.6 … 4.0)")
    jmp.add_argument("--waveform", nargs="+", choices=tuple(params.WAVEFORMS), default=list(params.WAVEFORMS))
    jmp.add_argument("--cycles", type=_at_least(2), default=200, help="vibration cycles per run (default 200)")
    jmp.add_argument("--root", default="runs", help="results folder (default runs/; the sweep is runs/jump)")
    jmp.add_argument("--workers", type=_at_least(1), default=None, help="worker processes (default one per core)")
    jmp.set_defaults(func=_commands._cmd_jump)

    what = f"run the paper's sweeps (quick variants by default) and write the figures {FIGURES} and report.md"
    rep = sub.add_parser("report", help=what, description=what)
    rep.add_argument("--full", action="store_true",
                     help="the full-length presets (replicas that stop when converged, at most the "
                     "paper's 2000 cycles) instead of the quick variants")
    rep.add_argument("--no-run", action="store_true", help="only write the report from the runs already finished")
    rep.add_argument("--root", default="runs", help="results folder (default runs/)")
    rep.add_argument("-o", "--output", default=None, help="report folder (default <root>/report_quick or report)")
    rep.add_argument("--workers", type=_at_least(1), default=None, help="worker processes (default one per core)")
    rep.add_argument("--replicas", type=int, default=None, metavar="K",
                     help="independent runs per state point of every bed sweep (default 4 for the quick report, "
                          "the presets' own 2 with --full: every interval comes from the scatter between them; "
                          "1 for a quick look, whose intervals are within one run)")
    rep.set_defaults(func=_commands._cmd_report)

    _calibrate_parser(sub)

    sts = sub.add_parser("status", help="every point of a sweep and its state")
    sts.add_argument("sweep_dir", help="a sweep folder, e.g. runs/quickstart")
    sts.set_defaults(func=_commands._cmd_status)

    ana = sub.add_parser("analyze", help="profile and fits of dumps (any LAMMPS/LIGGGHTS dump, MDAnalysis formats) "
                         "or of finished run folders")
    ana.add_argument("paths", nargs="+", metavar="DUMP|RUN_DIR",
                     help="dump files or glob patterns (one trajectory, read in step order), a trajectory "
                          "MDAnalysis reads (.dcd, .xtc, .h5md …), or lmpgran run folders (their live profiles)")
    ana.add_argument("--axis", choices=("x", "y", "z"), default=None,
                     help="vertical axis (default y for 2D dumps and 2D lmpgran runs, else z)")
    ana.add_argument("--layer-width", type=float, default=None,
                     help="layer width D (default the particle diameter from a radius/diameter column)")
    ana.add_argument("--columns", type=_at_least(1), default=None, help="number of columns Ω (default 1, or the run's)")
    ana.add_argument("--floor", default=None, metavar="POSITION|lowest",
                     help="height zero: a position along the axis, or 'lowest' (lowest centre at D/2; the default "
                          "for foreign dumps; lmpgran runs default to the floor's mean position)")
    ana.add_argument("--floor-series", default=None, metavar="FILE[:COL]",
                     help="floor position over time: timestep in column 0, position in COL (default 1; "
                          f"an lmpgran {RunFolder.COM} has it in column 2)")
    ana.add_argument("--skip-frames", type=_at_least(0), default=None, help="leading frames to leave out as transient")
    ana.add_argument("--skip-steps", type=_at_least(0), default=None,
                     help="leave out frames at or before this timestep (default the run's transient)")
    ana.add_argument("--block-frames", type=_at_least(1), default=None, help="frames per block for the error bars")
    ana.add_argument("--blocks", type=_at_least(1), default=None, help="number of blocks instead (default 10)")
    ana.add_argument("--unwrap", action="store_true", help="heights from unwrapped positions")
    ana.add_argument("--lenient", action="store_true", help="skip damaged frames with a warning instead of stopping")
    ana.add_argument("--topology", default=None, help="topology file for MDAnalysis formats that need one")
    ana.add_argument("--names", default=None, metavar="id,type,x,y,z,…",
                     help="column names of an old-style binary dump (LIGGGHTS writes them without names)")
    ana.add_argument("--dedupe", choices=("first", "last", "none"), default="first",
                     help="where steps repeat or go back (a dump appended to, a restarted run): keep the first frame "
                          "of each step (default), the frames written last, or every frame")
    ana.add_argument("--reference", default="mean", choices=("mean", "floor", "lowest"),
                     help="run folders: height reference (default: the floor's mean position)")
    ana.add_argument("-o", "--output", default=None,
                     help="output folder (dumps: default ./analysis; run folders: results.csv, profiles.png, fits)")
    ana.set_defaults(func=_commands._cmd_analyze)

    mov = sub.add_parser("movie", help="a run's dump as a movie (.gif, or .mp4 with ffmpeg): particles to scale, "
                         "coloured by speed, the floor where it is; 3D: a side view and a slice")
    mov.add_argument("run_dir", metavar="RUN_DIR", help="a run folder whose run wrote a dump (run --dump-every N)")
    mov.add_argument("-o", "--output", default="bed.gif", help="the movie, .gif or .mp4 (default bed.gif)")
    mov.add_argument("--every", type=_at_least(1), default=1, metavar="K", help="draw every K-th frame (default 1)")
    mov.add_argument("--frames", default=None, metavar="A:B",
                     help="only the dump's frames A to B − 1 (from 0; either may be left out)")
    mov.add_argument("--fps", type=float, default=10.0, help="frames per second (default 10)")
    mov.set_defaults(func=_commands._cmd_movie)

    snap = sub.add_parser("snapshot", help="a run's bed at four phases of its dump's last whole cycle (PNG)")
    snap.add_argument("run_dir", metavar="RUN_DIR", help="a run folder whose run wrote a dump (run --dump-every N)")
    snap.add_argument("-o", "--output", default="bed.png", help="the PNG (default bed.png)")
    snap.set_defaults(func=_commands._cmd_snapshot)
    return parser


def parse(parser: argparse.ArgumentParser, argv: list[str] | None = None) -> argparse.Namespace:
    """``argv`` parsed; ``quiet`` (False) and ``verbose`` (0) are set whether given before the sub-command or after."""
    args = parser.parse_args(argv)
    args.quiet = getattr(args, "quiet", False)
    args.verbose = getattr(args, "verbose", 0)
    return args


def _calibrate_parser(sub):
    from lmpgran.cli.calibrate import cmd_calibrate

    cal = sub.add_parser("calibrate", help="the value of one contact parameter for which the ensemble T_f matches a "
                         "target (eq. 1a on the paper's beds, or a table)")
    _statepoint_options(cal)
    cal.add_argument("--target", default="eq1a", metavar="eq1a|TABLE.csv",
                     help="eq1a (default: eq. 1a, alpha = 1, on N = 100 and 200, Omega = 4, sine, Gamma = 2-4; one bed "
                          "if --n-particles is given) or a CSV with columns Gamma, 'T_f [cm]', 'T_f err [cm]' and "
                          "optional bed columns named as run parameters (n_particles, ...)")
    cal.add_argument("--parameter", default="damping", help="damping (default), stiffness or restitution")
    cal.add_argument("--bounds", nargs=2, type=float, default=None, metavar=("LO", "HI"),
                     help="search interval (default damping 250 5000 1/s, stiffness 3e5 3e7, restitution 0.3 0.95)")
    cal.add_argument("--replicas", type=_at_least(1), default=2, metavar="K",
                     help="independent runs per point and value (default 2)")
    cal.add_argument("--tolerance", type=float, default=0.05,
                     help="a bed meets the target when its mean T_f is within this fraction of it (default 0.05)")
    cal.add_argument("--level", type=float, default=0.95, help="confidence level of the interval (default 0.95)")
    cal.add_argument("--root", default="runs", help="results folder (default runs/; the calibration's folder is "
                     "<root>/calibration-<parameter>-<target>-<hash>)")
    cal.add_argument("--workers", type=_at_least(1), default=None, help="worker processes (default one per core)")
    cal.set_defaults(func=cmd_calibrate)
