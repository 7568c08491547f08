"""The paper's formulas against hand-computed values."""

import math

import numpy as np
import pytest

from lmpgran.model import theory


def test_jump_heights_closed_form():
    assert theory.jump_height(2.0, "takeoff") == pytest.approx(1.5)
    assert theory.jump_height(2.0, "plate_mean") == pytest.approx(2.5)
    assert theory.jump_height(0.5, "takeoff") == 0.0
    g, f = 981.0, 20.0
    assert theory.jump_height_cm(2.0, f, g) == pytest.approx(g / (2 * math.pi * f) ** 2 * 1.5)
    with pytest.raises(ValueError, match="reference"):
        theory.jump_height(2.0, "apex")


def test_eq1a_by_hand():
    # Γ = 2, D = 0.2, f = 20: gH0/ω² = 0.0621·1.5 = 0.09318 cm; T = sqrt(6·0.2·0.09318)/π
    expected = math.sqrt(6 * 0.2 * (981 / (40 * math.pi) ** 2) * 1.5) / math.pi
    assert theory.fermi_temperature_eq1a(2.0, 0.2, 20.0, 981.0) == pytest.approx(expected)
    assert theory.fermi_temperature_eq1a(2.0, 0.2, 20.0, 981.0, alpha=4.0) == pytest.approx(expected / 2)


def test_eq2_and_criterion():
    assert theory.com_rise_eq2a(0.2, 0.2, 50) == pytest.approx(math.pi**2 / 6 * 0.04 / 10)
    assert theory.com_fluctuation_eq2b(0.2, 0.2, 50) == pytest.approx(math.pi**2 / 3 * 0.04 / 2500)
    a = theory.amplitude(np.array([1.2, 4.0]), 20.0, 981.0)
    r = theory.fermi_criterion(25, 0.2, np.array([1.2, 4.0]), a)
    assert r[0] == pytest.approx(25 / (1.2 * 0.3727), rel=1e-3)
    assert r[1] == pytest.approx(25 / (4 * 1.2425), rel=1e-3)


def test_amplitude_over_diameter_for_the_default_bed():
    """Paper: A/D = 0.373 at Γ = 1.2 and 1.24 at Γ = 4 (D = 0.2 cm, f = 20 Hz, g = 981 cm/s²)."""
    assert theory.amplitude_over_diameter(1.2, 0.2, 20.0, 981.0) == pytest.approx(0.373, abs=5e-4)
    assert theory.amplitude_over_diameter(4.0, 0.2, 20.0, 981.0) == pytest.approx(1.24, abs=5e-3)


def test_criterion_over_the_papers_runs():
    """R = μ0·D/(Γ·A) over (N, Ω) = (100, 4), (200, 4), (200, 8) and Γ = 1.2 … 4 lies in 4.9 … 112."""
    gammas = np.linspace(1.2, 4.0, 15)
    r = np.concatenate([theory.fermi_criterion(n / omega, 0.2, gammas, theory.amplitude(gammas, 20.0, 981.0))
                        for n, omega in ((100, 4), (200, 4), (200, 8))])
    assert 4.9 < r.min() < 5.1 and 111 < r.max() < 112


def test_triangle_closed_form_by_hand():
    # take-off at the top (height Γ) with the plate's speed 2Γ/π: rise (2Γ/π)²/2
    assert theory.jump_height(2.0, "takeoff", "triangle") == pytest.approx(8 / math.pi**2)
    assert theory.jump_height(2.0, "plate_mean", "triangle") == pytest.approx(2 + 8 / math.pi**2)
    with pytest.raises(ValueError, match="waveform"):
        theory.jump_height(2.0, "takeoff", "square")


@pytest.mark.parametrize("waveform, gammas", [("sine", [1.2, 1.5, 2.0, 2.5, 3.0, 3.2]),
                                              ("triangle", [1.2, 2.0, 3.0, 4.0])])
def test_integrated_jump_equals_closed_form_on_the_single_flight_orbit(waveform, gammas):
    for g in gammas:
        j = theory.integrated_jump(g, waveform, flights=100, transient=50)
        assert j.flights_per_cycle == pytest.approx(1.0)
        for ref, (largest, mean) in {"takeoff": (j.max_above_takeoff, j.mean_above_takeoff),
                                     "plate_mean": (j.max_above_mean, j.mean_above_mean)}.items():
            closed = theory.jump_height(g, ref, waveform)
            assert largest == pytest.approx(closed, rel=1e-9) and mean == pytest.approx(closed, rel=1e-9)


def test_integrated_jump_leaves_the_closed_form_above_3_3_on_a_sine_plate():
    at_34 = theory.integrated_jump(3.4, "sine", flights=100, transient=100)
    assert at_34.max_above_takeoff < 0.95 * theory.jump_height(3.4, "takeoff")  # 4.93 against 5.28
    at_4 = theory.integrated_jump(4.0, "sine", flights=200, transient=100)
    assert at_4.mean_above_mean < 0.9 * at_4.max_above_mean  # flights of unequal height
    assert theory.integrated_jump(0.9, "sine").flights == 0


def test_fermi_centre_of_mass_rises_as_eq2a():
    """With μ fixed, the Fermi profile's centre of mass is μ/2 + (π²/6μ)·T_f² (Sommerfeld), eq. 2a."""
    mu = 10.0
    for t_f in (0.1, 0.3, 0.5):
        rise = theory.fermi_centre_of_mass(mu, t_f) - mu / 2
        assert rise == pytest.approx(math.pi**2 / (6 * mu) * t_f**2, rel=1e-6)
    assert theory.fermi_centre_of_mass(mu, 0.0) == mu / 2


def test_eq1a_of_a_triangle_floor_is_the_triangle_jump():
    """The results table's eq. 1a follows the waveform (report.md gives 0.0782 cm for triangle Γ = 2)."""
    from lmpgran.model import theory

    tri = theory.fermi_temperature_eq1a(2.0, 0.2, 20.0, 981.0, "takeoff", waveform="triangle")
    sine = theory.fermi_temperature_eq1a(2.0, 0.2, 20.0, 981.0, "takeoff")
    assert abs(tri - 0.0782) < 5e-4 and abs(sine - 0.1064) < 5e-4
