"""The Fermi fit's bias and coverage on profiles sampled from known Fermi functions.

For each case (T_f/D from 0.2 to 2.5, dense μ/T_f = 20 and dilute μ/T_f = 1.5, Ω chosen so that
N ≈ 100, samples correlated over ``hold`` samples, K blocks): the mean fitted T_f against the truth,
the scatter of the fits, the mean error bar the fit printed, and the fraction of trials whose ±1σ
interval holds the truth (68 % is right), for lmpgran's estimator (:mod:`lmpgran.analysis.fits`) and
for least squares weighted by block errors floored at one particle in all samples, errors scaled by
√χ²_ν (what a fit of the block means with their error bars gives).

    python docs/estimator.py [--trials 1000]     # run the trials: docs/data/estimator.jsonl and docs/estimator.md
    python docs/estimator.py --page              # only write docs/estimator.md from docs/data/estimator.jsonl

The record holds one JSON line per row; the page is drawn from it alone (a test checks that it is).
"""

from __future__ import annotations

import argparse
import json
import math
import time
import warnings
from pathlib import Path

import numpy as np
from scipy.optimize import curve_fit

from lmpgran.analysis import fits, synthetic


def least_squares_t_f(profile):
    """T_f and its error by least squares on the block means, weighted by their floored block errors."""
    mask = fits.fit_window(profile)
    z, y = profile.z[mask], profile.occupancy[mask]
    quantum = 1.0 / (profile.columns * profile.samples_per_block * profile.n_blocks)
    sigma = np.maximum(profile.error[mask], quantum)
    p0 = fits.fermi_start(z, y, profile.diameter)
    mu_low = z.min() - max(10 * profile.diameter, 20 * (z.max() - z.min()))
    bounds = ([0, mu_low, 1e-4 * profile.diameter], [np.inf, z.max() + 10 * profile.diameter, np.inf])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        popt, pcov = curve_fit(fits.fermi, z, y, p0=p0, sigma=sigma, absolute_sigma=True, bounds=bounds, maxfev=20000)
    chi2 = np.sum(((y - fits.fermi(z, *popt)) / sigma) ** 2) / max(z.size - 3, 1)
    return popt[2], math.sqrt(pcov[2, 2]) * (math.sqrt(chi2) if chi2 > 1 else 1.0)


def lmpgran_t_f(profile):
    """T_f and its error by lmpgran's fit (Poisson likelihood, sandwich errors over the blocks)."""
    fit = fits.fit_fermi(profile)
    return fit.params["T_f"], fit.errors["T_f"]


RULES = {"lmpgran (Poisson likelihood, sandwich errors)": lmpgran_t_f,
         "least squares (floored block errors)": least_squares_t_f}


def truth_for(t_over_d, mu_over_t, particles=100, diameter=0.2, rho_c=0.95):
    """A Fermi truth with the given T_f/D and μ/T_f, Ω chosen so that N is closest to ``particles``."""
    t_f = t_over_d * diameter
    one = synthetic.FermiTruth(rho_c, mu_over_t * t_f, t_f, diameter, 1)
    columns = max(1, round(particles / one.particles))
    return synthetic.FermiTruth(rho_c, mu_over_t * t_f, t_f, diameter, columns)


def cases():
    for mu_over_t, kind in ((20.0, "dense"), (1.5, "dilute")):
        for t_over_d in (0.2, 0.5, 1.25, 2.5):
            if kind == "dilute" and t_over_d < 0.5:
                continue  # μ = 0.3 D: the whole profile is one layer, three parameters cannot be fitted to it
            for hold, blocks in ((30, 13), (1, 13), (30, 5)):
                yield kind, t_over_d, mu_over_t, hold, blocks


def trial_statistics(truth, rule, rng, trials, hold, blocks, samples_per_block=450):
    """(bias, scatter, mean error, coverage, failures) of one rule over ``trials`` sampled profiles."""
    values, errors, failed = [], [], 0
    for _ in range(trials):
        profile = synthetic.sample_profile(truth, rng, n_blocks=blocks, samples_per_block=samples_per_block, hold=hold)
        try:
            value, error = rule(profile)
        except (fits.FitError, RuntimeError, ValueError):
            failed += 1
            continue
        values.append(value)
        errors.append(error)
    v, e = np.array(values), np.array(errors)
    return (v.mean() / truth.t_f - 1.0, v.std(ddof=1) / truth.t_f, e.mean() / truth.t_f,
            float(np.mean(np.abs(v - truth.t_f) <= e)), failed)


HERE = Path(__file__).resolve().parent
RECORD = HERE / "data" / "estimator.jsonl"
PAGE = HERE / "estimator.md"
SEED = 20261215  # the same profiles for both rules


def measure(trials):
    """One record per case and rule: the case, the rule, and its statistics over ``trials`` profiles."""
    records = []
    for kind, t_over_d, mu_over_t, hold, blocks in cases():
        truth = truth_for(t_over_d, mu_over_t)
        for name, rule in RULES.items():
            start = time.time()
            bias, scatter, err, cover, failed = trial_statistics(truth, rule, np.random.default_rng(SEED), trials,
                                                                 hold, blocks)
            records.append({"profile": kind, "T_f/D": t_over_d, "mu/T_f": mu_over_t, "Omega": truth.columns,
                            "N": float(truth.particles), "hold": hold, "blocks": blocks, "rule": name,
                            "trials": trials, "seed": SEED, "bias": float(bias), "scatter": float(scatter),
                            "error": float(err), "coverage": float(cover), "failed": failed,
                            "seconds": round(time.time() - start, 1)})
            print(json.dumps(records[-1], ensure_ascii=False), flush=True)
    return records


def page(records):
    """docs/estimator.md: the table of the records, with what its columns mean."""
    trials = sorted({r["trials"] for r in records})
    seconds = sum(r["seconds"] for r in records)
    rows = [f"| {r['profile']} | {r['T_f/D']:g} | {r['Omega']} | {r['N']:.0f} | {r['hold']} | {r['blocks']} "
            f"| {r['rule']} "
            f"| {r['bias'] * 100:+.1f} % | {r['scatter'] * 100:.1f} % | {r['error'] * 100:.1f} % "
            f"| {r['coverage'] * 100:.0f} % | {r['failed']} |" for r in records]
    lines = [
        "# The Fermi fit's estimator: bias and coverage",
        "",
        (f"Generated by `python docs/estimator.py --trials {'/'.join(map(str, trials))}` ({seconds:.0f} s; the "
         "measurements are in `docs/data/estimator.jsonl`, and `python docs/estimator.py --page` draws this page "
         f"from them). Each row: {'/'.join(map(str, trials))} profiles drawn from a known Fermi function "
         "(`lmpgran.analysis.synthetic`: each of the Ω states of a layer occupied with the Fermi probability, "
         "ρ_c = 0.95, D = 0.2 cm, 450 samples per block, each configuration held for `hold` samples), fitted by "
         "each rule: lmpgran's fit (`lmpgran.fit_fermi`), and least squares on the block means weighted by their "
         "block errors floored at one particle in all samples, errors scaled by √χ²_ν (what fitting the profile's "
         "points with their error bars gives). *bias*: mean fitted T_f over the truth − 1; *scatter*: standard "
         "deviation of the fitted T_f over trials (the error bar a fit should print); *error*: the mean error bar "
         "printed; *coverage*: trials whose ±1σ interval holds the true T_f (68 % is right). Dense: μ/T_f = 20; "
         "dilute: μ/T_f = 1.5; Ω is chosen so that N ≈ 100."),
        "",
        "| profile | T_f/D | Ω | N | hold | blocks | rule | bias | scatter | error | coverage | failed |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
        *rows,
        "",
        ("A dilute profile with T_f/D = 0.2 (μ = 0.3 D) is left out: it is one occupied layer, from which no "
         "three-parameter fit can be made."),
        "",
        "With 5 blocks the sandwich variance has 4 degrees of freedom, so ±1σ covers about 63 % (Student t), not 68 %:",
        "the blocks, not the estimator, limit it; runs of lmpgran's presets have 13 or more.",
        "",
    ]
    return "\n".join(lines)


def read_record(path=RECORD):
    """The records of a JSON-lines file."""
    return [json.loads(line) for line in Path(path).read_text(encoding="utf-8").splitlines() if line.strip()]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=1000)
    parser.add_argument("--page", action="store_true", help="only draw the page from the record")
    parser.add_argument("--record", type=Path, default=RECORD)
    parser.add_argument("--out", type=Path, default=PAGE)
    args = parser.parse_args(argv)
    if not args.page:
        records = measure(args.trials)
        args.record.write_text("".join(json.dumps(r, ensure_ascii=False) + "\n" for r in records), encoding="utf-8")
        print(f"wrote {args.record}")
    args.out.write_text(page(read_record(args.record)), encoding="utf-8")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
