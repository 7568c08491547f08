"""Error bars that account for autocorrelation: blocking and the jackknife, on known series and a real run."""

import numpy as np
import pytest
from helpers import sampled_fermi_profile

from lmpgran.analysis import fits, observables, profiles


def _ar1(phi, n, seed):
    rng = np.random.default_rng(seed)
    noise = rng.normal(size=n)
    x = np.empty(n)
    x[0] = noise[0] / np.sqrt(1 - phi**2)
    for t in range(1, n):
        x[t] = phi * x[t - 1] + noise[t]
    return x


@pytest.mark.parametrize("phi", [0.0, 0.9])
def test_blocking_recovers_the_error_of_a_correlated_mean(phi):
    """AR(1): the mean's true error is sqrt(var·s/n) with s = (1 + φ)/(1 − φ)."""
    n = 2**16
    s_true = (1 + phi) / (1 - phi)
    true_error = np.sqrt(1 / (1 - phi**2) * s_true / n)
    est = observables.blocking(_ar1(phi, n, seed=3))
    assert est.error == pytest.approx(true_error, rel=0.25)
    assert est.inefficiency == pytest.approx(s_true, rel=0.4)
    # and the spread of means over independent series agrees with it
    means = [observables.blocking(_ar1(phi, n // 16, seed=s)).value for s in range(40)]
    assert np.std(means, ddof=1) == pytest.approx(np.sqrt(16) * true_error, rel=0.35)


def test_blocking_needs_enough_samples():
    with pytest.raises(ValueError, match="blocking needs"):
        observables.blocking(np.arange(10.0))


def test_jackknife_errors_match_the_fit_errors_on_independent_blocks():
    prof, (_rho_c, mu, t_f) = sampled_fermi_profile(0.97, 5.1, 0.25, n_blocks=20, seed=4)
    full, est = observables.jackknife_fit(prof, "fermi")
    assert full.params["T_f"] == est["T_f"].value
    for name, true in (("mu", mu), ("T_f", t_f)):
        assert abs(est[name].value - true) < 3 * est[name].error
        assert est[name].error == pytest.approx(full.errors[name], rel=0.6)


def test_run_observables_of_a_real_run(sine_run):
    _sp, run_dir = sine_run
    obs = observables.run_observables(run_dir)
    com = profiles.load_com(run_dir)
    assert obs.z_mean.value == pytest.approx(com.z.mean())
    assert obs.delta_z.value == pytest.approx(com.z.mean() - com.z_rest)
    assert obs.delta_z.value > 0 and obs.delta_z2.value > 0  # the vibrated bed expands and fluctuates
    assert obs.z_mean.inefficiency > 1  # the centre of mass is correlated from sample to sample
    assert obs.z_mean.error > np.std(com.z) / np.sqrt(com.z.size)
    assert obs.t_f.value == pytest.approx(fits.fit_fermi(profiles.load_run(run_dir)).params["T_f"])
    assert 0 < obs.t_f.error < obs.t_f.value and obs.better_fit == "fermi"
    assert obs.delta_z_eq2a > 0 and obs.delta_z2_eq2b > 0
