"""Hidden confinement: a run whose ceiling is within the bed's reach is flagged ceiling-bound."""

import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from lmpgran.analysis import confinement, profiles
from lmpgran.model.params import StatePoint


def _profile_with_top_counts(counts_per_block, sp):
    """A 'mean'-reference profile of ``sp``'s layers, empty except the layer just below the ceiling."""
    layer = np.arange(1, sp.n_layers + 1) - sp.layers_below
    blocks = np.zeros((len(counts_per_block), layer.size))
    z = (layer - 0.5) * sp.diameter
    top = np.nonzero(z < sp.box_height - sp.floor_mean)[0][-1]
    blocks[:, top] = counts_per_block
    blocks[:, :20] = 4.0
    return profiles.from_blocks(blocks, layer, sp.diameter, sp.columns, 100, "mean", sp.amplitude)


def test_significant_counts_at_the_ceiling_are_flagged_and_a_single_visit_is_not():
    sp = StatePoint(gamma=2.0)
    assert confinement.check_ceiling(_profile_with_top_counts([0.2, 0.3, 0.25, 0.2], sp), sp).bound
    once = confinement.check_ceiling(_profile_with_top_counts([0.0, 0.0, 1.0, 0.0], sp), sp)
    assert not once.bound and once.particles == 0.25
    assert not confinement.check_ceiling(_profile_with_top_counts([0.0] * 4, sp), sp).bound


@pytest.mark.slow
def test_a_run_under_a_low_ceiling_is_flagged_in_the_tables_and_the_manifest(tmp_path):
    """Real LAMMPS: Γ = 4, γ_n = 500 (a hot bed, T_f ≈ 3 D) under a ceiling 1.2 D above its surface."""
    (tmp_path / "low.toml").write_text(
        'name = "low"\n[base]\ngamma = 4.0\ndamping = 500.0\ncycles = 30\ntransient_cycles = 10\n'
        "block_cycles = 5\n[grid]\nbox_height = [6.5]\n")
    done = subprocess.run([sys.executable, "-m", "lmpgran", "sweep", "low.toml", "--root", "runs", "-q"],
                          capture_output=True, text=True, cwd=tmp_path, timeout=300, check=False)
    assert done.returncode == 0, done.stderr
    assert "ceiling-bound:" in done.stderr and "raise box_height" in done.stderr
    row = pd.read_csv(tmp_path / "runs/low/results.csv").iloc[0]
    assert bool(row["ceiling-bound"]) and row["ceiling particles"] > 2 * row["ceiling particles err"]
    (run_dir,) = (p for p in (tmp_path / "runs/low").iterdir() if p.is_dir())
    manifest = json.loads((run_dir / "manifest.json").read_text())
    assert manifest["ceiling"]["bound"] and "ceiling-bound" in manifest["flags"]


@pytest.mark.parametrize("gamma, t_f", [(2.0, 0.30), (4.0, 0.66), (20.0, 4.9)])
def test_the_automatic_box_leaves_fifteen_measured_temperatures_above_the_hot_beds(gamma, t_f):
    """The quick report's hottest measured T_f (γ_n = 500 s⁻¹, N = 100): the ceiling is ≥ 15 T_f above μ0·D."""
    sp = StatePoint(gamma=gamma, damping=500.0)
    assert sp.box_height - sp.floor_mean - sp.mu0 * sp.diameter >= 15 * t_f
