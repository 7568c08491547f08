"""Pooled errors for fits across a sweep's points with two replicas, and the honesty test of within-run errors.

On synthetic sweeps of known exponent (docs/errors.py), the pooled rule's 95 % intervals cover the truth in
90–97 % of trials; weighting each point by its own one-degree-of-freedom between-replica error covers far less.
"""

from __future__ import annotations

import importlib.util
import math
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from lmpgran.analysis import ensemble, observables, pooled

_DOCS = Path(__file__).resolve().parents[1] / "docs"


def _errors_study():
    spec = importlib.util.spec_from_file_location("errors_study", _DOCS / "errors.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _doc_rows():
    """{(factor, rule): (exponent coverage, mean coverage)} and the trial count of docs/errors.md's table."""
    text = (_DOCS / "errors.md").read_text()
    block = text.split("<!-- POOLED TABLE -->")[1].split("<!-- /POOLED TABLE -->")[0]
    trials = int(re.search(r"--trials (\d+)", block).group(1))
    rows = {}
    for line in block.splitlines():
        cells = [c.strip() for c in line.strip("|").split("|")]
        if len(cells) == 4 and cells[0][:1].isdigit():
            rows[(float(cells[0]), cells[1])] = (float(cells[2].rstrip(" %")), float(cells[3].rstrip(" %")))
    return rows, trials


def test_pooled_intervals_cover_the_known_exponent_and_the_doc_table_is_the_scripts():
    """The honest-errors rows regenerated at the doc's trial count equal the doc's; pooled covers in 90–97 %, the
    old rule (each point's own between-replica error) well below 90 %, in every row of the table."""
    study = _errors_study()
    doc, trials = _doc_rows()
    assert len(doc) == 2 * len(study.FACTORS)
    for row in study.study(trials, factors=study.FACTORS[:1]):
        assert doc[(row["factor"], row["rule"])] == (round(100 * row["exponent"], 1), round(100 * row["mean"], 1))
    for (factor, rule), (exponent, mean) in doc.items():
        if rule == "pooled":
            assert 90.0 <= exponent <= 97.0 and 90.0 <= mean <= 97.0, (factor, exponent, mean)
        else:
            assert exponent < 85.0 and mean < 85.0, (factor, exponent, mean)


def test_over_dispersed_sweeps_are_covered_too():
    """φ = 25 (between-replica SD five times the within-run error), fresh seeds: pooled 90–97 %, the old rule < 85 %."""
    study = _errors_study()
    (old, new) = sorted(study.study(300, factors=(25.0,), seed=7), key=lambda r: r["rule"])
    assert old["rule"] == "between replicas"
    assert 0.90 <= new["exponent"] <= 0.97 and 0.90 <= new["mean"] <= 0.97
    assert old["exponent"] < 0.85 and old["mean"] < 0.85


def test_honest_median_is_that_of_the_chi_distribution():
    assert pooled.honest_median(2) == pytest.approx(0.6745, abs=1e-4)
    for k in (2, 3, 5):
        assert pooled.honest_median(k) == pytest.approx(stats.chi.median(k - 1) / math.sqrt(k - 1), rel=1e-9)
    rng = np.random.default_rng(1)
    ratios = rng.standard_normal((200000, 2)).std(axis=1, ddof=1)  # s_2 / σ with σ = 1
    assert np.median(ratios) == pytest.approx(pooled.honest_median(2), abs=0.01)
    assert math.isnan(pooled.honest_median(1))


def _replicated_table(rng, factor, points=8, replicas=2):
    rows = []
    for _ in range(points):
        sigma = rng.uniform(0.01, 0.05)
        values = 1.0 + math.sqrt(factor) * sigma * rng.standard_normal(replicas)
        s = ensemble.between_replicas(values, np.full(replicas, sigma))
        rows.append({"T_f [cm]": s["mean"], "T_f err [cm]": s["error"], "T_f err within [cm]": s["within"],
                     "T_f err ratio": s["ratio"], "replicas": s["n"]})
    return pd.DataFrame(rows)


def test_sweeps_with_honest_errors_are_called_consistent_and_over_dispersed_ones_are_not():
    rng = np.random.default_rng(2)
    honest = [pooled.honesty(pooled.sweep_dispersion(_replicated_table(rng, 1.0))) for _ in range(1000)]
    flagged = np.mean([not h.consistent for h in honest])
    assert 0.03 <= flagged <= 0.07
    assert all(h.dispersion.dof == 8 and h.dispersion.points == 8 for h in honest)
    over = [pooled.honesty(pooled.sweep_dispersion(_replicated_table(rng, 2.4**2))) for _ in range(200)]
    assert np.mean([h.verdict == "within-run errors too small" for h in over]) > 0.9
    low, high = over[0].dispersion.interval()
    assert low < over[0].dispersion.factor < high


def test_pooled_errors_scale_the_within_run_errors_by_one_factor_and_fall_back_without_replicas():
    table = pd.DataFrame({"T_f [cm]": [1.0, 2.0, 3.0], "T_f err [cm]": [0.5, 0.01, 0.3],
                          "T_f err within [cm]": [0.1, 0.2, 0.1], "T_f err ratio": [1.0, 3.0, 2.0],
                          "replicas": [2, 2, 4]})
    errors, dispersion = pooled.pooled_errors(table)
    factor = (1 * 1.0 + 1 * 9.0 + 3 * 4.0) / 5
    assert dispersion.factor == pytest.approx(factor) and dispersion.dof == 5
    assert errors == pytest.approx(np.array([0.1, 0.2, 0.1]) * math.sqrt(factor) / np.sqrt([2, 2, 4]))
    single = pd.DataFrame({"T_f [cm]": [1.0, 2.0], "T_f err [cm]": [0.1, 0.2]})
    errors, dispersion = pooled.pooled_errors(single)
    assert errors.tolist() == [0.1, 0.2] and not dispersion.pooled


def test_a_fit_with_pooled_errors_uses_their_degrees_of_freedom():
    """Points exactly on the line: χ² = 0, so the pooled scale is ν/(ν + n − p) and t has ν + n − p dof."""
    x = np.arange(1.0, 6.0)
    y = 2.0 * x
    e = np.full(5, 0.1)
    fit = observables.slope_through_origin(x, y, e, error_dof=6)
    bare = math.sqrt(0.01 / np.sum(x * x))
    assert fit.slope_error == pytest.approx(bare * math.sqrt(6 / 10))
    assert fit.high - fit.slope == pytest.approx(stats.t.ppf(0.975, 10) * fit.slope_error)
    old = observables.slope_through_origin(x, y, e)
    assert old.slope_error == pytest.approx(bare)
    mean = observables.weighted_mean([1.0, 1.0, 1.0], [0.1, 0.1, 0.1], error_dof=4)
    assert mean.error == pytest.approx(math.sqrt(0.01 / 3 * 4 / 6))
