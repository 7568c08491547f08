"""Profiles and fits: known profiles are recovered, a uniform bed is flat, heights start at the floor."""

import numpy as np
import pytest
from helpers import sampled_fermi_profile

from lmpgran.analysis import fits, profiles

D, OMEGA = 0.2, 4


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_fermi_fit_recovers_sampled_profile(seed):
    prof, (rho_c, mu, t_f) = sampled_fermi_profile(0.97, 5.1, 0.25, seed=seed)
    fit = fits.fit_fermi(prof)
    for name, true in (("rho_c", rho_c), ("mu", mu), ("T_f", t_f)):
        assert abs(fit.params[name] - true) < 3 * fit.errors[name], name
        assert fit.errors[name] > 0
    assert fit.r_squared > 0.99
    assert 0.3 < fit.chi2_reduced < 3.0


def test_boltzmann_fit_recovers_dilute_profile():
    rng = np.random.default_rng(5)
    layer = np.arange(1, 80)
    z = (layer - 0.5) * D
    p = fits.boltzmann(z, 0.4, 1.5)
    samples = 400
    counts = rng.binomial(OMEGA * samples, p, size=(16, layer.size)) / samples
    prof = profiles.from_blocks(counts, layer, D, OMEGA, samples)
    b = fits.fit_boltzmann(prof)
    # the window ends one layer above the highest occupied one, which trims the noisy tail: allow 3 %
    assert abs(b.params["T_f"] - 1.5) < max(3 * b.errors["T_f"], 0.03 * 1.5)
    f = fits.fit_fermi(prof)
    assert b.chi2_reduced <= f.chi2_reduced * 1.05  # Boltzmann is at least as good for a dilute gas


@pytest.mark.parametrize("t_f", [1.5, 3.0, 5.0])
def test_fermi_fit_reaches_its_boltzmann_limit_on_a_dilute_profile(t_f):
    """Fermi contains Boltzmann (μ → −∞): on a dilute gas its χ²ν is Boltzmann's, up to the extra parameter."""
    rng = np.random.default_rng(5)
    layer = np.arange(1, 200)
    p = fits.boltzmann((layer - 0.5) * D, 0.4, t_f)
    counts = rng.binomial(OMEGA * 400, p, size=(16, layer.size)) / 400
    prof = profiles.from_blocks(counts, layer, D, OMEGA, 400)
    f, b = fits.fit_fermi(prof), fits.fit_boltzmann(prof)
    assert f.chi2_reduced <= b.chi2_reduced * (f.n_points - 2) / (f.n_points - 3) + 1e-6
    assert f.params["mu"] < -2 * t_f  # far into the non-degenerate side


def test_fermi_fit_at_fixed_mu_recovers_the_rest():
    prof, (rho_c, mu, t_f) = sampled_fermi_profile(0.97, 5.1, 0.25, seed=4)
    fit = fits.fit_fermi(prof, mu=mu)
    assert fit.params["mu"] == mu and fit.errors["mu"] == 0.0
    for name, true in (("rho_c", rho_c), ("T_f", t_f)):
        assert abs(fit.params[name] - true) < 3 * fit.errors[name], name
    assert 0.3 < fit.chi2_reduced < 3.0
    # held at the wrong height, the same profile is not a Fermi profile any more
    assert fits.fit_fermi(prof, mu=mu + 0.5).chi2_reduced > 10 * fit.chi2_reduced


def test_fermi_beats_boltzmann_on_dense_profile():
    prof, _ = sampled_fermi_profile(1.0, 5.0, 0.2)
    assert fits.fit_fermi(prof).chi2_reduced < fits.fit_boltzmann(prof).chi2_reduced / 10


def test_uniform_bed_is_flat():
    # heights uniformly spread over 20 layers: every layer holds the same occupancy
    rng = np.random.default_rng(0)
    n_layers, n = 20, 80
    samples = [rng.uniform(0, n_layers * D, n) for _ in range(2000)]
    prof = profiles.from_heights(samples, D, OMEGA, samples_per_block=100)
    expected = n / n_layers / OMEGA
    assert prof.layer[0] == 1 and prof.layer[-1] == n_layers + 1 and prof.occupancy[-1] == 0  # empty layer above
    bed = prof.occupancy[:-1]
    assert bed.mean() == pytest.approx(expected)
    assert np.all(np.abs(bed - expected) < 4 * prof.error[:-1] + 1e-12)


def test_heights_are_measured_from_the_floor():
    # a still square lattice resting on the floor: centres at (j + 1/2) D → layers 1…μ0, occupancy 1
    mu0 = 25
    heights = np.repeat((np.arange(mu0) + 0.5) * D, OMEGA)
    prof = profiles.from_heights([heights] * 10, D, OMEGA, samples_per_block=5)
    assert list(prof.layer) == list(range(1, mu0 + 2))  # μ0 layers and the empty one above
    assert np.allclose(prof.occupancy, [1.0] * mu0 + [0.0])
    assert np.allclose(prof.z, (np.arange(1, mu0 + 2) - 0.5) * D)
    assert prof.particles == pytest.approx(OMEGA * mu0)


def test_fit_window_skips_layers_the_floor_sweeps():
    prof, _ = sampled_fermi_profile(0.97, 5.1, 0.25)
    swept = profiles.from_blocks(prof.occupancy_blocks * OMEGA, prof.layer, D, OMEGA, prof.samples_per_block,
                                 floor_top=0.25)
    mask = fits.fit_window(swept)
    assert not mask[0] and not mask[1] and mask[2]  # layers 1, 2 reach below 0.25 cm


def test_empty_profile_is_a_fit_error():
    prof = profiles.from_blocks(np.zeros((3, 10)), np.arange(1, 11), D, OMEGA, 10)
    with pytest.raises(fits.FitError, match="empty"):
        fits.fit_fermi(prof)
