"""The whole paper from one call: run its sweeps and the single-ball jumps, then write the report.

``python -m lmpgran report`` runs (or reuses) the presets of :data:`PAPER_PRESETS` (Fig. 1,
:data:`lmpgran.report.GAMMA_SETS` and :data:`lmpgran.report.SCALING_SETS`), then the
single-ball jumps for h̄0(Γ) of eq. 1b (under ``paper_jump_quick/`` or ``paper_jump/``), then
the sweeps beyond the paper (:data:`BEYOND_PRESETS`): the ``_quick`` variants unless
``--full``, as resumable sweeps under the results root.  It then writes the figures and
``report.md`` (:func:`lmpgran.report.write_paper_report`).
"""

from __future__ import annotations

import time
from pathlib import Path

from lmpgran import report
from lmpgran.run import jump, sweep

#: Contact damping γ_n (s⁻¹) of every paper sweep (``damping`` in runs/paper_*.toml) and of the
#: single-ball jumps that feed their eq. 1b: one contact for all five beds, as in the paper.
PAPER_DAMPING = 500.0

#: The paper's sweeps, run first, then the single-ball jumps, then the sweeps beyond the paper.
PAPER_PRESETS = ["paper_fig1", *report.GAMMA_SETS, *report.SCALING_SETS]
BEYOND_PRESETS = [*report.STIFFNESS_SETS, report.BEYOND_DAMPING]
PRESETS = PAPER_PRESETS + BEYOND_PRESETS


def run_all(root="runs", quick=True, workers=None, progress=True, on_outcome=None, on_sweep=None, replicas=None):
    """Run (or reuse) every sweep of the paper, the single-ball jumps, then the sweeps beyond the paper.

    Parameters
    ----------
    replicas : int or None
        Independent runs per state point of every bed sweep (the single-ball jumps are run once);
        None: the presets' own (1).
    on_sweep : callable or None
        Called as ``on_sweep(name, outcomes, seconds)`` after each sweep (the wall time of
        that sweep in this call, reused runs included).

    Returns
    -------
    list of RunOutcome
        Every run, sweep by sweep.
    """
    suffix = "_quick" if quick else ""
    def bed(stem):
        spec = sweep.builtin_spec(stem + suffix)
        return spec.with_replicas(replicas) if replicas is not None else spec

    specs = [bed(stem) for stem in PAPER_PRESETS] + [jump_spec(quick)] + [bed(stem) for stem in BEYOND_PRESETS]
    outcomes = []
    for spec in specs:
        t0 = time.perf_counter()
        done = sweep.run_sweep(spec, root=root, workers=workers, progress=progress, on_outcome=on_outcome)
        if on_sweep is not None:
            on_sweep(spec.name, done, time.perf_counter() - t0)
        outcomes += done
    return outcomes


def jump_spec(quick=True):
    """The single-ball jumps of eq. 1b: the paper's contact, 100 cycles (``quick``) or 400."""
    suffix = "_quick" if quick else ""
    return jump.jump_spec(base={"cycles": 100 if quick else 400, "damping": PAPER_DAMPING}, name=f"paper_jump{suffix}")


def write(root="runs", out_dir=None, quick=True):
    """Figures 1–6 and report.md from the finished sweeps under ``root`` (default ``root/report[_quick]``)."""
    suffix = "_quick" if quick else ""
    out = Path(out_dir) if out_dir else Path(root) / f"report{suffix}"
    jump_dir = Path(root) / f"paper_jump{suffix}"
    jump_dirs = report.finished_runs(jump_dir)
    jump_table = jump.table(jump_dirs) if jump_dirs else None
    if jump_table is not None:
        jump_table.to_csv(jump_dir / "jump_heights.csv", index=False)
    return report.write_paper_report(root, out, suffix, jump_table)
