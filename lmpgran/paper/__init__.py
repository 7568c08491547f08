"""The paper as a study: Quinn & Hong's sweeps, their tables and fits, and the report.

``study``    preset names (:data:`GAMMA_SETS`, :data:`SCALING_SETS`, :data:`STIFFNESS_SETS`, ``BEYOND_*``) and
             the paper's values
``tables``   the paper's per-point tables and fits (:func:`scaling_fits`, :func:`com_fits`, …)
``collapse`` T_f/D against A/D for the f, g and D sweeps: one curve's χ²ν, the local slopes
``frames``   the centre of mass in the bed's own frames, C and K from each, the check μ0·K = 2C
``jumps``    the single-ball jump table of the docs, from the ``jump_heights.csv`` beside the report
``report``   figures ``fig1.png`` … ``fig12_bed.png``, ``report.md`` (its prose in ``report.md.j2``) and the CSVs:
             :func:`write_paper_report`

``python -m lmpgran report`` runs (or reuses) the presets of :data:`PAPER_PRESETS` (Fig. 1, the Γ
and scaling sweeps), then the single-ball jumps for h̄0(Γ) of eq. 1b (under ``paper_jump_quick/``
or ``paper_jump/``), then the sweeps beyond the paper (:data:`BEYOND_PRESETS`), then one run with a
dump (:data:`SNAPSHOT`, the bed drawn at four phases of a cycle): the ``_quick`` variants unless
``--full``, as resumable sweeps under the results root (:func:`run_all`); it then writes the report
(:func:`write`).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from lmpgran.io.runfolder import SweepFolder
from lmpgran.paper.report import paper_markdown, write_paper_report
from lmpgran.paper.study import (
    BEYOND_3D,
    BEYOND_DAMPING,
    BEYOND_PRESETS,
    BEYOND_STIFFNESS,
    BEYOND_STIFFNESS_E,
    FIG1,
    FIG2,
    GAMMA_SETS,
    JUMP_SETTINGS,
    JUMP_SWEEP,
    JUMP_TABLE,
    KINETIC_SETS,
    PAPER_C,
    PAPER_DAMPING,
    PAPER_PRESETS,
    PRESETS,
    REPORT_REPLICAS,
    SCALING_SETS,
    SNAPSHOT,
    STIFFNESS_SETS,
    report_replicas,
    suffix,
)
from lmpgran.paper.tables import com_fits, mu_sensitivity, paper_tables, scaling_fits, stiffness_fits

if TYPE_CHECKING:
    from lmpgran.driver.specs import SweepSpec

__all__ = [
    "BEYOND_3D", "BEYOND_DAMPING", "BEYOND_PRESETS", "BEYOND_STIFFNESS", "BEYOND_STIFFNESS_E", "FIG1", "FIG2",
    "GAMMA_SETS", "JUMP_SETTINGS", "JUMP_SWEEP", "JUMP_TABLE", "KINETIC_SETS", "PAPER_C", "PAPER_DAMPING",
    "PAPER_PRESETS", "PRESETS", "REPORT_REPLICAS", "SCALING_SETS", "SNAPSHOT", "STIFFNESS_SETS", "com_fits",
    "jump_spec", "mu_sensitivity", "paper_markdown", "paper_tables", "report_replicas",
    "run_all", "scaling_fits", "stiffness_fits", "write", "write_paper_report",
]


def run_all(root: str | Path = "runs", quick: bool = True, workers: int | None = None, progress: bool = True,
            on_outcome: Callable | None = None, on_sweep: Callable | None = None,
            replicas: int | None = None) -> list:
    """Run (or reuse) every sweep of the report, then write it.

    The sweeps are the paper's, the single-ball jumps, the sweeps beyond the paper, and the run with a dump the
    report draws the bed from (:data:`SNAPSHOT`, one point, never replicated).

    Parameters
    ----------
    root : str or Path
        The results root.
    quick : bool
        The ``_quick`` presets (150 cycles) instead of the paper's length.
    workers : int or None
        Worker processes (default one per core).
    progress : bool
        Progress bars.
    on_outcome : callable or None
        Called with each run's outcome.
    on_sweep : callable or None
        Called as ``on_sweep(name, outcomes, seconds)`` after each sweep (the wall time of
        that sweep in this call, reused runs included).
    replicas : int or None
        Independent runs per state point of every bed sweep (the single-ball jumps are run once);
        None: the presets' own (1).

    Returns
    -------
    list of RunOutcome
        Every run, sweep by sweep.
    """
    from lmpgran.driver import sweep

    def bed(stem):
        spec = sweep.builtin_spec(stem + suffix(quick))
        return spec.with_replicas(replicas) if replicas is not None else spec

    specs = ([bed(stem) for stem in PAPER_PRESETS] + [jump_spec(quick)] + [bed(stem) for stem in BEYOND_PRESETS]
             + [sweep.builtin_spec(SNAPSHOT + suffix(quick))])
    outcomes = []
    for spec in specs:
        t0 = time.perf_counter()
        done = sweep.run_sweep(spec, root, executor=sweep.LocalPool(workers), progress=progress,
                               on_outcome=on_outcome)
        if on_sweep is not None:
            on_sweep(spec.name, done, time.perf_counter() - t0)
        outcomes += done
    return outcomes


def jump_spec(quick: bool = True) -> SweepSpec:
    """The single-ball jumps of eq. 1b at :data:`JUMP_SETTINGS`.

    The paper's contact; 100 cycles ``quick``, else 400.
    """
    from lmpgran.driver import jump

    return jump.jump_spec(base=dict(JUMP_SETTINGS[quick]), name=f"{JUMP_SWEEP}{suffix(quick)}")


def write(root: str | Path = "runs", out_dir: str | Path | None = None, quick: bool = True) -> list[Path]:
    """Figures 1–7, report.md and the CSVs from the finished sweeps under ``root`` (default ``root/report[_quick]``).

    The single-ball jumps' table is written in their sweep (``<root>/paper_jump[_quick]/jump_heights.csv``) and
    beside the report.
    """
    from lmpgran.driver import jump

    out = Path(out_dir) if out_dir else Path(root) / f"report{suffix(quick)}"
    jump_dir = Path(root) / f"{JUMP_SWEEP}{suffix(quick)}"
    jump_dirs = [run.path for run in SweepFolder(jump_dir).finished_runs()]
    jump_table = jump.table(jump_dirs) if jump_dirs else None
    if jump_table is not None:
        jump_table.to_csv(jump_dir / JUMP_TABLE, index=False)
    written = write_paper_report(root, out, suffix(quick), jump_table)
    if jump_table is not None:
        jump_table.to_csv(out / JUMP_TABLE, index=False)
        written.append(out / JUMP_TABLE)
    return written
