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


def test_the_centre_of_mass_in_the_beds_own_frames_of_a_real_run(sine_run):
    """Above the lowest particle and at phase 0 of each cycle: one sample a cycle, Δz of the series in that frame."""
    sp, run_dir = sine_run
    obs = observables.run_observables(run_dir)
    com = profiles.load_com(run_dir)
    assert com.lowest is not None and np.all(com.z > com.lowest)
    z_low, rest_low = observables.lowest_frame(com, sp)
    assert rest_low == pytest.approx(com.z_rest - sp.radius)
    strobe, rest = observables.stroboscopic_frame(com, sp)
    cycles = (com.steps[-1] - com.steps[0]) / sp.steps_per_cycle
    assert abs(strobe.size - cycles) <= 1 and rest == com.z_rest
    assert obs.frames["lowest"][0].value == pytest.approx(z_low.mean() - rest_low)
    assert obs.frames["lowest"][1].value > 0
    assert ("strobe" in obs.frames) == (strobe.size >= 2 * observables.MIN_BLOCKS)


def test_the_stroboscopic_frame_takes_the_sample_nearest_the_phase_of_each_cycle():
    class Sp:  # the two StatePoint properties the frame reads
        steps_per_cycle, sample_every = 100, 10

    steps = np.arange(5, 1000, 10)
    com = profiles.CentreOfMass(steps, steps.astype(float), 0.0, np.zeros(steps.size))
    z, _rest = observables.stroboscopic_frame(com, Sp, phase=0.25)
    np.testing.assert_array_equal(z, np.arange(25, 1000, 100))
    assert observables.lowest_frame(com, Sp) is None  # no lowest particle recorded
    assert observables.com_in_frames(com, Sp) == {}  # ten stroboscopic samples: too few for blocking


def test_the_temperature_check_is_one_for_eqs_2a_and_2b():
    mu0, d = 10.0, 0.2
    c = observables.LineFit(np.pi**2 / (6 * mu0 * d), 0.01, 0, 0, 0.0, 5)
    k = observables.LineFit(np.pi**2 / (3 * mu0**2 * d), 0.001, 0, 0, 0.0, 5)
    ratio, error = observables.temperature_check(c, k, mu0)
    assert ratio == pytest.approx(1.0) and 0 < error < 0.1
