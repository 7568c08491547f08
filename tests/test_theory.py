"""The paper's formulas against hand-computed values."""

import math

import numpy as np
import pytest

from lmpgran import theory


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
