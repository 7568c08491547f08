"""The centre of mass in the bed's own frames (lmpgran.paper.frames): C and K per frame and the check μ0·K/(2C)."""

import numpy as np
import pandas as pd
import pytest

from lmpgran.paper import frames


def table(mu0=10.0, d=0.2, own=0.8):
    """Δz = C·T_f² and ⟨(Δz)²⟩ = K·T_f³ of eqs. 2a/2b above the floor's mean; the own frames' slopes × ``own``."""
    t_f = np.linspace(0.05, 0.3, 6)
    c, k = np.pi**2 / (6 * mu0 * d), np.pi**2 / (3 * mu0**2 * d)
    columns = {"T_f [cm]": t_f}
    for frame, (dz, dz2) in frames.FRAMES.items():
        scale = 1.0 if frame == "floor mean" else own
        columns.update({dz: scale * c * t_f**2, dz.replace(" [", " err ["): 0.01 * c * t_f**2,
                        dz2: scale**2 * k * t_f**3, dz2.replace(" [", " err ["): 0.01 * k * t_f**3})
    return pd.DataFrame(columns)


def test_each_frame_gets_its_slopes_and_the_check():
    fits_ = frames.frame_fits(table(), mu0=10.0)
    assert set(fits_) == set(frames.FRAMES)
    assert fits_["floor mean"]["C"].slope == pytest.approx(np.pi**2 / 12)
    assert fits_["floor mean"]["check"][0] == pytest.approx(1.0)
    assert fits_["lowest particle"]["C"].slope == pytest.approx(0.8 * np.pi**2 / 12)
    assert fits_["lowest particle"]["check"][0] == pytest.approx(0.8)  # K scaled by 0.8², C by 0.8


def test_tables_without_the_own_frames_have_only_the_floor_mean():
    t = table()[["T_f [cm]", "dz [cm]", "dz err [cm]", "dz2 [cm2]", "dz2 err [cm2]"]]
    assert set(frames.frame_fits(t, mu0=10.0)) == {"floor mean"}


def test_the_pointwise_check_is_one_on_eqs_2a_and_2b_and_scales_with_the_fluctuation():
    t = table()
    np.testing.assert_allclose(frames.pointwise_check(t, mu0=10.0), 1.0, rtol=1e-9)  # Δz ∝ T_f²: exact differences
    np.testing.assert_allclose(frames.pointwise_check(t, mu0=10.0, frame="lowest particle"), 0.8, rtol=1e-9)
    assert frames.pointwise_check(t.iloc[:2], mu0=10.0).size == 0
