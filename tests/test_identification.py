"""Fits that say when a parameter is not identified, on real LAMMPS/LIGGGHTS dumps of that kind (tests/data/README.md):
a dilute pour (the Boltzmann limit), a flat gas (a decay length beyond the data), three frames of a packing (a step
between two layers) — flagged in the fit, fit.json, the table and one warning line, never printed as ±0."""

from __future__ import annotations

import json
import logging
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from lmpgran import report
from lmpgran.analysis import ensemble, fits, identification, synthetic
from lmpgran.report.summary import BoltzmannSummary, FermiSummary

DATA = Path(__file__).parent / "data"


def _analyze(tmp_path, name, *options):
    out = tmp_path / name
    done = subprocess.run([sys.executable, "-m", "lmpgran", "analyze", str(DATA / name), "--axis", "z", "--quiet",
                           "--output", str(out), *options], check=False, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return done, json.loads((out / "fit.json").read_text())


def test_a_dilute_pour_is_reported_at_the_boltzmann_limit(tmp_path, caplog):
    """LAMMPS examples/pour, shortened: μ far below the data, ρ_c ~ 1e7 — only T_f and ρ_c·e^(μ/T_f) are determined,
    and they are the Boltzmann fit's."""
    with caplog.at_level(logging.WARNING, logger="lmpgran.report.runs"):
        analysis = report.analyse_dump(DATA / "pour.lammpstrj", axis="z")
    fermi, boltzmann = analysis.fermi, analysis.boltzmann
    assert fermi.flags == (identification.FitFlag.BOLTZMANN_LIMIT.value,)
    assert math.isnan(fermi.errors["mu"]) and math.isnan(fermi.errors["rho_c"])
    assert fermi.errors["T_f"] > 0 and fermi.params["T_f"] == pytest.approx(boltzmann.params["T_f"], rel=1e-3)
    product = fermi.params["rho_c"] * math.exp(fermi.params["mu"] / fermi.params["T_f"])
    assert product == pytest.approx(boltzmann.params["rho_0"], rel=1e-2)
    assert boltzmann.identified
    assert (round(fermi.params["mu"]), f"{fermi.params['rho_c']:.0e}", f"{product:.3g}") == (-84, "6e+07", "12.8")  # docs
    assert [r.message for r in caplog.records] == [f"{DATA / 'pour.lammpstrj'}: {fermi.warnings[0]}"]
    assert "Boltzmann limit" in fermi.warnings[0] and f"{product:.4g}" in fermi.warnings[0]
    done, payload = _analyze(tmp_path, "pour.lammpstrj")
    assert payload["fermi"]["flags"] == ["boltzmann-limit"] and payload["fermi"]["errors"]["mu"] is None
    assert "μ = -84.26 L (not determined)" in done.stdout and "[flags: boltzmann-limit]" in done.stdout
    assert done.stderr.count("Boltzmann limit") == 1


def test_a_flat_gas_fails_both_fits_and_says_so(tmp_path):
    """No gravity, a flat profile: Boltzmann's decay length exceeds the data's 21 layers, Fermi's T_f is a step at
    the top of the box; nothing printed as ± a vanishing error."""
    done, payload = _analyze(tmp_path, "flat_gas.lammpstrj")
    assert payload["boltzmann"]["flags"] == ["beyond-data"]
    assert payload["boltzmann"]["errors"] == {"rho_0": None, "T_f": None}
    assert payload["boltzmann"]["params"]["T_f"] > payload["boltzmann"]["z_range_cm"][1]
    assert payload["fermi"]["flags"] == ["below-resolution"] and payload["fermi"]["errors"]["T_f"] is None
    assert "T_f = 223.6 L (not determined)" in done.stdout
    assert np.diff(payload["boltzmann"]["z_range_cm"]).item() == 21  # docs/errors.md: 224 over 21 layers
    assert "exceeds the data's height range" in done.stderr and "below 0.1 of the layer width" in done.stderr
    assert "± 0 " not in done.stdout and "e-3" not in done.stdout


def test_zero_errors_are_flagged_not_printed(tmp_path):
    """Three frames of a LIGGGHTS packing: the Fermi fit is a step between two layers whose T_f error comes out 0."""
    done, payload = _analyze(tmp_path, "liggghts_custom.liggghts")
    assert "below-resolution" in payload["fermi"]["flags"]
    assert payload["fermi"]["errors"]["T_f"] is None
    assert payload["fermi"]["params"]["T_f"] / 0.01568 == pytest.approx(0.03, abs=0.005)  # D = 0.01568: 0.03 layers
    assert "± 0 " not in done.stdout and "not determined" in done.stdout


def test_a_zero_error_alone_is_its_own_flag():
    params, errors = {"rho_c": 1.0, "mu": 2.0, "T_f": 0.3}, {"rho_c": 0.01, "mu": 0.0, "T_f": 4.6e-32}
    found = identification.diagnose("fermi", params, errors, (0.1, 4.0), 0.2)
    assert found == {identification.FitFlag.ZERO_ERROR: ("mu", "T_f")}
    line = identification.describe(identification.FitFlag.ZERO_ERROR, ("mu", "T_f"), "fermi", params, (0.1, 4.0), 0.2)
    assert "mu, T_f" in line and "they are not determined" in line
    held = identification.diagnose("fermi", params, {**errors, "T_f": 0.01}, (0.1, 4.0), 0.2, held=("mu",))
    assert held == {}


@pytest.mark.parametrize(("t_over_d", "mu_over_t"), [(1.25, 20.0), (0.2, 20.0), (2.5, 1.5)])
def test_profiles_that_determine_their_parameters_are_not_flagged(t_over_d, mu_over_t):
    """The estimator study's dense and dilute Fermi truths: no flag, finite errors (so the tested fits are unchanged)."""
    rng = np.random.default_rng(5)
    t_f = t_over_d * 0.2
    truth = synthetic.FermiTruth(0.95, mu_over_t * t_f, t_f, 0.2, 4)
    for _ in range(20):
        profile = synthetic.sample_profile(truth, rng)
        for fit in (fits.fit_fermi(profile), fits.fit_fermi(profile, mu=truth.mu)):
            assert fit.identified and all(math.isfinite(e) for e in fit.errors.values())
            assert fit.to_dict()["flags"] == []


def test_the_tables_carry_the_flags_and_an_ensemble_has_those_of_any_replica():
    analysis = report.analyse_dump(DATA / "pour.lammpstrj", axis="z")
    fermi = FermiSummary.of(analysis.fermi, 1.0)
    assert fermi.flags == "boltzmann-limit"
    assert {c: getattr(fermi, f) for f, c in FermiSummary.COLUMNS}["Fermi flags"] == "boltzmann-limit"
    assert BoltzmannSummary.of(analysis.boltzmann).flags == ""

    rows = pd.DataFrame({"point_id": ["p", "p", "p"], "T_f [cm]": [1.0, 1.1, 1.2], "T_f err [cm]": [0.1] * 3,
                         "Fermi flags": ["", "boltzmann-limit", "zero-error; boltzmann-limit"]})
    assert ensemble.aggregate(rows).iloc[0]["Fermi flags"] == "boltzmann-limit; zero-error"
