"""The drift test: stationary series and profiles flagged in ≤ 5 % of trials, drifting ones flagged; a drifting run
never stops early; the flag reaches the results table and `status`."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

from lmpgran.analysis import convergence, ensemble, fits, stationarity, synthetic
from lmpgran.driver import status
from lmpgran.io.manifest import Manifest, RunState
from lmpgran.report.summary import StationaritySummary

_TRUTH = synthetic.FermiTruth(0.95, 5.0, 0.25, 0.2, 4)  # dense, T_f/D = 1.25, μ/T_f = 20, 100 particles


def _ar1(rng, n, rho):
    x = np.empty(n)
    x[0] = rng.standard_normal()
    for i in range(1, n):
        x[i] = rho * x[i - 1] + math.sqrt(1 - rho * rho) * rng.standard_normal()
    return x


@pytest.mark.parametrize("blocks", [8, 16, 40])
@pytest.mark.parametrize("rho", [0.0, 0.3])
def test_stationary_series_are_flagged_in_at_most_5_percent(blocks, rho):
    rng = np.random.default_rng(blocks + int(10 * rho))
    flagged = np.mean([stationarity.half_split(_ar1(rng, blocks, rho)).drifting for _ in range(2000)])
    assert flagged <= 0.05


@pytest.mark.parametrize("blocks", [8, 16, 40])
def test_a_series_that_drifts_is_flagged(blocks):
    """A linear drift whose halves differ by 4 block standard deviations: flagged in ≥ 90 % of trials."""
    rng = np.random.default_rng(blocks)
    trend = np.linspace(0.0, 8.0, blocks)
    flagged = np.mean([stationarity.half_split(trend + rng.standard_normal(blocks)).drifting for _ in range(500)])
    assert flagged >= 0.9


def test_too_few_blocks_are_not_tested():
    assert stationarity.half_split([1.0, 2.0, 3.0]) is None
    profile = synthetic.sample_profile(_TRUTH, np.random.default_rng(0), n_blocks=3)
    test = stationarity.drift(profile, fits.fit_fermi(profile))
    assert not test.tested and not test.drifting and test.describe().startswith("not tested")


def test_block_estimates_average_to_the_fit_and_their_spread_is_its_sandwich_error():
    profile = synthetic.sample_profile(_TRUTH, np.random.default_rng(1), n_blocks=16)
    fit = fits.fit_fermi(profile)
    estimates = fits.block_estimates(profile, fit)
    assert estimates.shape == (16, 3)
    for k, name in enumerate(fit.params):
        assert estimates[:, k].mean() == pytest.approx(fit.params[name], rel=1e-9, abs=1e-12)
        assert estimates[:, k].std(ddof=1) / 4.0 == pytest.approx(fit.errors[name], rel=1e-6)


def test_stationary_profiles_are_flagged_in_at_most_5_percent_of_trials():
    rng = np.random.default_rng(2)
    flagged = []
    for _ in range(200):
        profile = synthetic.sample_profile(_TRUTH, rng, n_blocks=16)
        flagged.append(stationarity.drift(profile, fits.fit_fermi(profile)).drifting)
    assert np.mean(flagged) <= 0.05


@pytest.mark.parametrize("change", ["heating", "compacting"])
def test_a_bed_that_heats_or_compacts_over_its_run_is_flagged(change):
    """T_f doubling over 16 blocks, or the surface μ sinking by 2 D: flagged in ≥ 90 % of 40 trials, and the
    line says which series drifts."""
    rng = np.random.default_rng(3)
    flagged, lines = [], []
    for _ in range(40):
        truths = [replace(_TRUTH, t_f=_TRUTH.t_f * (1 + b / 15)) if change == "heating"
                  else replace(_TRUTH, mu=_TRUTH.mu - 2 * _TRUTH.diameter * b / 15) for b in range(16)]
        profile = synthetic.sample_changing_profile(truths, rng)
        test = stationarity.drift(profile, fits.fit_fermi(profile))
        flagged.append(test.drifting)
        lines.append(test.describe())
    assert np.mean(flagged) >= 0.9
    assert any(("T_f" if change == "heating" else "<z>") in line for line in lines)


def test_the_stopping_rule_never_stops_a_drifting_run():
    rng = np.random.default_rng(4)
    truths = [replace(_TRUTH, t_f=_TRUTH.t_f * (1 + b / 15)) for b in range(16)]
    progress = convergence.profile_progress(synthetic.sample_changing_profile(truths, rng))
    assert progress.drifting and progress.relative < 0.2
    assert not progress.reached(0.2)
    assert progress.to_dict()["drifting"] is True
    steady = convergence.profile_progress(synthetic.sample_profile(_TRUTH, rng, n_blocks=16))
    assert not steady.drifting and steady.reached(0.2)


def test_the_flag_is_a_results_column_any_replica_sets_and_status_shows_it():
    rows = [{"point_id": "p", "T_f [cm]": 1.0, "T_f err [cm]": 0.1,
             **dict(zip(("drifting", "drift T_f t", "drift z t"), (flag, 1.0, 1.0)))} for flag in (False, True)]
    row = ensemble.aggregate(pd.DataFrame(rows)).iloc[0]
    assert bool(row["drifting"])
    assert [c for _f, c in StationaritySummary.COLUMNS] == ["drifting", "drift T_f t", "drift z t"]
    manifest = {"status": "finished", "timings": {"wall_s": 1.0}, "attempts": [{}], "flags": ["drifting"]}
    assert status._settled_detail(RunState.FINISHED, Manifest.from_dict(manifest)).endswith(", drifting")
    live = {"status": "finished", "timings": {"wall_s": 1.0}, "attempts": [{}],
            "convergence": {"cycles_run": 900, "relative_error": 0.01, "converged": False, "target_error": 0.03,
                            "drifting": True}}
    assert "drifting" in status._settled_detail(RunState.FINISHED, Manifest.from_dict(live))
