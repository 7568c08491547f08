"""Single-ball MD (`lmpgran jump`): flights found in a sampled series, and real runs against theory."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from lmpgran.driver import jump
from lmpgran.model import theory


def test_flights_of_a_sampled_parabola():
    """Two flights of known apex and take-off height, with contact samples around them."""
    t = np.linspace(0, 1, 101)
    parabola = 0.3 + 2.0 * t - 0.5 * 9.0 * t**2  # leaves at 0.3, apex 0.3 + 2²/(2·9)
    height = np.concatenate([np.full(5, 0.3), parabola[1:45], np.full(5, 0.1), 0.1 + parabola[1:45] - 0.3,
                             np.full(5, 0.1)])
    floor = np.concatenate([np.full(5, 0.3), np.full(44, 0.25), np.full(5, 0.1), np.full(44, 0.05), np.full(5, 0.1)])
    apex, rise = jump.flights(height - floor, height)
    np.testing.assert_allclose(apex, [0.3 + 4 / 18, 0.1 + 4 / 18], atol=2e-4)
    np.testing.assert_allclose(rise, [4 / 18, 4 / 18], atol=2e-4)


def test_a_flight_cut_by_the_series_end_is_not_counted():
    gap = np.array([1.0, 2.0, 1.0, -1.0, 1.0, 2.0, 3.0])
    apex, _ = jump.flights(gap, gap)
    assert apex.size == 0


def test_single_ball_at_low_gamma_jumps_like_the_inelastic_ball(tmp_path):
    """At Γ = 1.2 the disc (e ≈ 0.4 against the floor) barely rebounds: its largest apex above the
    floor's mean is the completely inelastic ball's (Γ² + 1)/2 · g/ω² within 2 %."""
    res = subprocess.run([sys.executable, "-m", "lmpgran", "jump", "--gamma", "1.2", "--waveform", "sine",
                          "--cycles", "30", "--root", str(tmp_path), "-q"], capture_output=True, text=True, check=False)
    assert res.returncode == 0, res.stderr
    table = pd.read_csv(tmp_path / "jump" / "jump_heights.csv")
    row = table.iloc[0]
    closed = 981.0 / (40 * np.pi) ** 2 * theory.jump_height(1.2, "plate_mean")
    assert row["h0 max above mean [cm]"] == pytest.approx(closed, rel=0.02)
    assert row["H0 closed plate-mean [cm]"] == pytest.approx(closed)
    assert row["flights"] >= 10 and row["waveform"] == "sine"
    assert row[jump.H0_CYCLE_MEAN] <= row[jump.H0_MAX]
    assert row[jump.H0_CYCLE_MEAN] == pytest.approx(closed, rel=0.03)  # one flight a cycle, all alike


def test_each_cycles_highest_apex_is_found_by_the_step_of_its_peak():
    """Three flights: two peak in cycle 0 (the higher counts), one in cycle 1."""
    gap = np.array([-1, 1, 2, 1, -1, 1, 3, 1, -1, 1, 5, 1, -1], dtype=float)
    steps = np.arange(gap.size) * 10  # 60 steps per cycle: samples 0–5 are cycle 0
    np.testing.assert_array_equal(jump.cycle_apexes(gap, gap, steps, 60, min_samples=3), [2.0, 5.0])
    assert jump.cycle_apexes(-np.ones(5), np.zeros(5), np.arange(5), 2).size == 0


def test_the_mean_cycle_apex_does_not_grow_with_run_length_while_the_largest_does():
    """Heavy-tailed per-cycle apexes of a chaotic ball: the mean over 200 and 400 cycles agree within their
    blocking errors in ~95 % of trials; the largest apex grows with the run and is never below the mean."""
    rng = np.random.default_rng(5)
    agree, grew = 0, 0
    for _ in range(200):
        apexes = 0.2 * rng.lognormal(0.0, 0.8, size=400)
        (m200, e200), (m400, e400) = jump.cycle_apex_mean(apexes[:200]), jump.cycle_apex_mean(apexes)
        agree += abs(m400 - m200) < 2 * np.hypot(e200, e400)  # the halves overlap: a conservative check
        grew += apexes.max() > apexes[:200].max()
        assert apexes.max() >= m400 and apexes[:200].max() >= m200
    assert agree >= 190 and grew >= 80


def test_too_few_cycles_give_a_mean_without_a_blocking_error():
    mean, error = jump.cycle_apex_mean([0.1, 0.3])
    assert mean == pytest.approx(0.2) and np.isnan(error)
    values = np.random.default_rng(6).normal(1.0, 0.1, 12)  # few values: blocks of at least 3
    assert jump.cycle_apex_mean(values)[1] >= values.std(ddof=1) / np.sqrt(12) * 0.99


DOCS = Path(__file__).resolve().parent.parent / "docs"


def test_the_docs_jump_table_is_the_full_reports_csv():
    import re

    from lmpgran.paper.jumps import read_jump_markdown

    shown = re.search(r"<!-- JUMP TABLE -->\n(.*)\n<!-- /JUMP TABLE -->", (DOCS / "paper.md").read_text(encoding="utf-8"),
                      flags=re.DOTALL)
    assert shown and shown.group(1) == read_jump_markdown(DOCS / "report_full" / "jump_heights.csv").strip()


def test_the_committed_jumps_largest_apex_grows_with_the_run_while_the_mean_cycle_apex_does_not():
    """The quick report's jumps (100 cycles) are the first quarter of the full report's (400 cycles) trajectories:
    the largest apex never falls and grows at several Γ; the mean cycle apex moves both ways, by a few errors."""
    from lmpgran.paper.study import JUMP_SETTINGS

    assert (JUMP_SETTINGS[True]["cycles"], JUMP_SETTINGS[False]["cycles"]) == (100, 400)
    full, quick = (pd.read_csv(DOCS / folder / "jump_heights.csv") for folder in ("report_full", "report_quick"))
    both = full.merge(quick, on=["waveform", "Gamma"], suffixes=("", " quick"))
    assert len(both) == 16
    assert (both[jump.H0_MAX] >= both[f"{jump.H0_MAX} quick"]).all()
    assert (both[jump.H0_MAX] > 1.05 * both[f"{jump.H0_MAX} quick"]).sum() >= 4
    assert (both[jump.H0_MAX] >= both[jump.H0_CYCLE_MEAN]).all()
    change = both[jump.H0_CYCLE_MEAN] - both[f"{jump.H0_CYCLE_MEAN} quick"]
    pull = change / np.hypot(both[jump.H0_CYCLE_MEAN_ERR], both[f"{jump.H0_CYCLE_MEAN_ERR} quick"])
    assert 4 <= (change > 0).sum() <= 12  # no systematic growth
    assert (pull.abs() < 2).mean() >= 0.7 and (pull.abs() < 4).all()
