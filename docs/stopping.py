"""Runs that stop when converged: the bias and coverage of T_f when a run stops at the first block where its
within-run error reaches the target, by the least number of blocks the rule waits for.

Writes ``docs/stopping.md``.  For each case (profiles drawn from known Fermi functions, as in
``docs/estimator.py``: correlated samples, 450 per block) a run is a profile of up to ``--max-blocks``
blocks; the rule (:func:`lmpgran.analysis.convergence.profile_progress`, what a run with ``target_error``
is judged by after every block) stops it at the first block, from the minimum on, where error/T_f is
at or below the target, which is set so that a run of fixed length reaches it at about 10 blocks.
Each row gives the blocks run, the mean T_f against the truth, and the fraction of runs whose ±1σ
interval holds the truth (68 % is right; with b blocks the error has b − 1 degrees of freedom, so
a run of fixed length covers a little less), with a fixed-length run of as many blocks as the rule's
median beside it.  Stopping on a noisy error estimate favours the runs whose error came out small:
the fewer blocks the rule waits for, the more the intervals under-cover.

    python docs/stopping.py [--trials 400]
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import time
from pathlib import Path

import numpy as np

from lmpgran.analysis import convergence

MINIMA = (3, 5, 8, 12)
REFERENCE_BLOCKS = 10  # a fixed-length run of this many blocks reaches the target on average


def _estimator_study():
    spec = importlib.util.spec_from_file_location("estimator_study", Path(__file__).with_name("estimator.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def cases():
    """(name, truth) of the profiles studied: dense and dilute, as in ``docs/estimator.py``."""
    study = _estimator_study()
    return [("dense, T_f/D = 1.25", study.truth_for(1.25, 20.0)),
            ("dense, T_f/D = 0.2", study.truth_for(0.2, 20.0)),
            ("dilute, T_f/D = 2.5", study.truth_for(2.5, 1.5))]


def target_for(truth, rng, trials=40, hold=30):
    """The relative error a fixed-length run of :data:`REFERENCE_BLOCKS` blocks reaches (median over ``trials``)."""
    from lmpgran.analysis import synthetic

    relative = [convergence.profile_progress(synthetic.sample_profile(truth, rng, n_blocks=REFERENCE_BLOCKS,
                                                                       hold=hold)).relative for _ in range(trials)]
    return float(np.median(relative))


class _Run:
    """One synthetic run: its profile of ``max_blocks`` blocks, fitted after b blocks only when asked (cached)."""

    def __init__(self, profile):
        self.profile, self.fits = profile, {}

    def after(self, blocks):
        if blocks not in self.fits:
            self.fits[blocks] = convergence.profile_progress(self.profile, blocks)
        return self.fits[blocks]

    def stop(self, minimum, target, max_blocks):
        """The Progress where the rule stops the run (its last block if it never reaches the target)."""
        for blocks in range(minimum, max_blocks + 1):
            progress = self.after(blocks)
            if progress.reached(target):
                return progress
        return self.after(max_blocks)


def rule_statistics(runs, truth, minimum, target, max_blocks):
    """(median blocks, bias, coverage, mean relative error printed, not converged) of the rule over ``runs``."""
    stops = [run.stop(minimum, target, max_blocks) for run in runs]
    t_f = np.array([p.t_f for p in stops])
    err = np.array([p.error for p in stops])
    blocks = np.array([p.blocks for p in stops])
    unconverged = sum(not p.reached(target) for p in stops)
    return (float(np.median(blocks)), float(np.nanmean(t_f) / truth.t_f - 1), float(np.mean(np.abs(t_f - truth.t_f) <= err)),
            float(np.nanmean(err) / truth.t_f), unconverged)


def fixed_statistics(runs, truth, blocks):
    """(bias, coverage) of runs of a fixed number of blocks."""
    done = [run.after(blocks) for run in runs]
    t_f = np.array([p.t_f for p in done])
    err = np.array([p.error for p in done])
    return float(np.nanmean(t_f) / truth.t_f - 1), float(np.mean(np.abs(t_f - truth.t_f) <= err))


def study_case(truth, trials, max_blocks, seed, hold=30):
    """The rows of one case: per minimum, the rule's statistics and a fixed-length run's beside them."""
    from lmpgran.analysis import synthetic

    rng = np.random.default_rng(seed)
    target = target_for(truth, rng)
    runs = [_Run(synthetic.sample_profile(truth, rng, n_blocks=max_blocks, hold=hold)) for _ in range(trials)]
    rows = []
    for minimum in MINIMA:
        median, bias, cover, err, unconverged = rule_statistics(runs, truth, minimum, target, max_blocks)
        fixed_bias, fixed_cover = fixed_statistics(runs, truth, round(median))
        rows.append({"minimum": minimum, "target": target, "median blocks": median, "bias": bias, "coverage": cover,
                     "error": err, "not converged": unconverged, "fixed bias": fixed_bias, "fixed coverage": fixed_cover})
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=400)
    parser.add_argument("--max-blocks", type=int, default=40)
    parser.add_argument("--out", default=str(Path(__file__).with_name("stopping.md")))
    args = parser.parse_args(argv)
    start = time.time()
    lines = []
    for number, (name, truth) in enumerate(cases()):
        for row in study_case(truth, args.trials, args.max_blocks, seed=20261222 + number):
            lines.append(f"| {name} | {100 * row['target']:.2f} % | {row['minimum']} | {row['median blocks']:g} "
                         f"| {100 * row['bias']:+.1f} % | {100 * row['coverage']:.0f} % | {row['not converged']} "
                         f"| {100 * row['fixed bias']:+.1f} % | {100 * row['fixed coverage']:.0f} % |")
            print(lines[-1], flush=True)
    header = [
        "# Runs that stop when converged: bias and coverage by the minimum number of blocks",
        "",
        (f"Generated by `python docs/stopping.py --trials {args.trials}` ({time.time() - start:.0f} s; the method in "
         f"the script's docstring). Each row: {args.trials} synthetic runs of up to {args.max_blocks} blocks, stopped "
         "at the first block from *minimum* on where the fit's relative T_f error is at or below *target* (the error a "
         f"run of {REFERENCE_BLOCKS} blocks reaches, median); *coverage*: runs whose ±1σ interval holds the true T_f "
         "(68 % is right); *fixed*: the same runs cut at the rule's median number of blocks instead."),
        "",
        ("| profile | target | minimum blocks | median blocks run | bias | coverage | not converged "
        "| fixed length: bias | fixed length: coverage |"),
        "|---|---|---|---|---|---|---|---|---|",
    ]
    Path(args.out).write_text("\n".join(header + lines + [""]))
    print(f"wrote {args.out}")
    return 0 if all(math.isfinite(float(line.split("|")[5].strip(" %+"))) for line in lines) else 1


if __name__ == "__main__":
    raise SystemExit(main())
