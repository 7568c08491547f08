"""The Fermi fit's estimator: bias ≤ 2 % and 68 % coverage in 60–76 % on profiles sampled from known
Fermi functions (dense and dilute, correlated samples as in a live run); least squares on floored block errors fails."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from lmpgran.analysis import fits, profiles, synthetic

TRIALS = 240
_STUDY = Path(__file__).resolve().parents[1] / "docs" / "estimator.py"


def _study():
    spec = importlib.util.spec_from_file_location("estimator_study", _STUDY)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


study = _study()

CASES = {
    "dense": study.truth_for(1.25, 20.0),     # μ/T_f = 20, T_f/D = 1.25, Ω = 4, N ≈ 95
    "dense cold": study.truth_for(0.2, 20.0),  # T_f/D = 0.2: the surface is two layers thick
    "dilute": study.truth_for(2.5, 1.5),       # μ/T_f = 1.5, T_f/D = 2.5
}


@pytest.mark.parametrize("case", list(CASES))
def test_estimator_is_unbiased_and_its_intervals_cover(case):
    truth = CASES[case]
    bias, scatter, error, coverage, failed = study.trial_statistics(
        truth, study.lmpgran_t_f, np.random.default_rng(7), TRIALS, hold=30, blocks=13)
    assert failed == 0
    assert abs(bias) <= 0.02
    assert 0.60 <= coverage <= 0.76
    assert error == pytest.approx(scatter, rel=0.25)  # the printed error bar is the scatter of the fits


@pytest.mark.parametrize("case", ["dense", "dilute"])
def test_least_squares_on_floored_block_errors_fails_the_same_test(case):
    truth = CASES[case]
    bias, _scatter, _error, coverage, _failed = study.trial_statistics(
        truth, study.least_squares_t_f, np.random.default_rng(7), TRIALS, hold=30, blocks=13)
    assert bias < -0.02 or not 0.60 <= coverage <= 0.76
    assert bias < -0.08  # the empty layer above the surface pulls T_f down


def test_an_empty_layer_above_the_surface_does_not_pin_the_tail():
    """Fit the same profile with and without several empty layers above it: T_f hardly moves."""
    truth = CASES["dense"]
    profile = synthetic.sample_profile(truth, np.random.default_rng(3))
    fit = fits.fit_fermi(profile)
    occupied = np.nonzero(profile.occupancy > 0)[0][-1]
    cut = profiles.from_blocks(profile.occupancy_blocks[:, : occupied + 1] * profile.columns,
                                         profile.layer[: occupied + 1], profile.diameter, profile.columns,
                                         profile.samples_per_block, reference="floor")
    assert fits.fit_fermi(cut).params["T_f"] == pytest.approx(fit.params["T_f"], rel=0.02)


def test_errors_say_what_they_are():
    profile = synthetic.sample_profile(CASES["dense"], np.random.default_rng(4))
    fit = fits.fit_fermi(profile)
    assert fit.error_method == "sandwich over 13 blocks" and fit.n_blocks == 13
    assert fit.dispersion == pytest.approx(30, rel=0.5)  # samples per independent one: the hold
    one_block = synthetic.sample_profile(CASES["dense"], np.random.default_rng(4), n_blocks=1)
    assert fits.fit_fermi(one_block).error_method == "poisson"


def test_fixed_mu_and_boltzmann_fits_are_unbiased_too():
    truth = CASES["dense"]
    rng = np.random.default_rng(11)
    fixed, boltz = [], []
    for _ in range(60):
        profile = synthetic.sample_profile(truth, rng)
        fixed.append(fits.fit_fermi(profile, mu=truth.mu).params["T_f"])
    assert np.mean(fixed) == pytest.approx(truth.t_f, rel=0.02)
    layer = np.arange(1, 120)
    for _ in range(60):
        p = fits.boltzmann((layer - 0.5) * 0.2, 0.4, 1.5)
        counts = rng.binomial(4 * 15, p, size=(13, layer.size)) / 15
        prof = profiles.from_blocks(counts, layer, 0.2, 4, 450, reference="floor")
        boltz.append(fits.fit_boltzmann(prof).params["T_f"])
    assert np.mean(boltz) == pytest.approx(1.5, rel=0.02)
