"""``lmpgran calibrate``: targets, the least squares on ln T_f, the interval, bad input, and a real calibration
that recovers a known damping from a target made at it."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from lmpgran import cli
from lmpgran.analysis import calibration
from lmpgran.analysis.calibration import Response, Target, TargetPoint
from lmpgran.model import theory


def test_eq1a_target_is_the_papers_eq1a_on_both_beds():
    target = calibration.eq1a_target(calibration.PAPER_BASE)
    assert target.beds == [(("n_particles", 100),), (("n_particles", 200),)]
    assert [p.gamma for p in target.points[:5]] == [2.0, 2.5, 3.0, 3.5, 4.0]
    assert target.points[0].t_f == pytest.approx(0.1064415, rel=1e-6)  # the committed reports' eq. 1a at Γ = 2
    assert target.points[4].t_f == pytest.approx(float(theory.fermi_temperature_eq1a(4.0, 0.2, 20.0, 981.0)))
    assert not target.weighted and (target.weights() == 1).all()


def test_a_table_target_reads_its_beds(tmp_path):
    path = tmp_path / "exp.csv"
    pd.DataFrame({"Gamma": [2, 3, 2, 3], "T_f [cm]": [0.1, 0.2, 0.11, 0.21], "T_f err [cm]": [0.01] * 4,
                  "n_particles": [100, 100, 200, 200], "note": ["a"] * 4}).to_csv(path, index=False)
    target = calibration.read_target_table(path)
    assert target.name == "exp" and target.weighted
    assert target.beds == [(("n_particles", 100),), (("n_particles", 200),)]
    assert target.weights()[0] == pytest.approx(100.0)


BASE_T = np.array([0.2, 0.3, 0.25, 0.4])  # T_f at the true value, cm (two beds × two Γ)


def _target(target_err, rng):
    return Target("synthetic", "test", tuple(
        TargetPoint((("n_particles", 100 if i < 2 else 200),), 2.0 + i % 2,
                    float(t * (1 + target_err * rng.normal())), target_err * float(t)) for i, t in enumerate(BASE_T)))


def _response(p, truth, exponents, model_err, rng, hot=1.0):
    """The ensembles at p of T_i(p) = T_i(truth)·(p/truth)^(−a_i), each with relative noise ``model_err``."""
    t = BASE_T * (p / truth) ** (-np.asarray(exponents)) * hot
    return Response(p, t * (1 + model_err * rng.normal(size=4)), model_err * t, model_err * t * math.sqrt(2),
                    np.full(4, 2), "test", (), "")


def test_the_interval_covers_a_known_value_in_about_95_percent_of_trials():
    """Propagation through the slope: on synthetic power-law responses with known errors, evaluated as the search
    does (the best value near the truth, one a flank either side, a few between), the 95 % interval covers the
    truth in 90–99 % of 400 trials."""
    rng = np.random.default_rng(7)
    par = calibration.parameter("damping")
    covered, exponents = 0, [0.5, 0.6, 1.0, 1.4]
    for _ in range(400):
        target = _target(0.03, rng)
        u_best = math.log(600.0) + rng.normal(0, 0.05)
        responses = [_response(par.from_search(u_best + d), 600.0, exponents, 0.03, rng) for d in (-0.03, 0, 0.02)]
        best = min(responses, key=lambda r: calibration.objective(target, r))
        responses += [_response(par.from_search(math.log(best.value) + d), 600.0, exponents, 0.03, rng)
                      for d in (-par.flank, par.flank)]
        value, (low, high), at_bound, fit = calibration.search_result(target, par, responses, (200.0, 2000.0),
                                                                      best.value, par.flank)
        assert not at_bound and len(fit.values) >= 4 and low < value < high
        covered += low <= 600.0 <= high
    assert 0.90 <= covered / 400 <= 0.99


def test_a_target_no_value_meets_is_a_finding_with_residuals_per_bed():
    """Two beds that need different values (one 50 % too hot at the other's): not met, the value between, both
    beds off in opposite directions, and the parameters that would have to move named."""
    rng = np.random.default_rng(1)
    par = calibration.parameter("damping")
    target = _target(0.0, rng)
    values = [par.from_search(u) for u in np.linspace(math.log(300), math.log(1200), 15)]
    hot = [_response(p, 600.0, [0.5, 0.5, 1.0, 1.0], 0.001, rng, np.array([1.5, 1.5, 1, 1])) for p in values]
    best = min(hot, key=lambda r: calibration.objective(target, r))
    value, interval, at_bound, _ = calibration.search_result(target, par, hot, (300.0, 1200.0), best.value,
                                                             par.flank)
    assert 600.0 < value < 1200.0 and not at_bound
    final = _response(value, 600.0, [0.5, 0.5, 1.0, 1.0], 0.001, rng, np.array([1.5, 1.5, 1, 1]))
    result = calibration.conclude(target, par, [*hot, final], final, interval, (300.0, 1200.0), at_bound, 0.05)
    assert not result.met and best.value == pytest.approx(value, rel=0.1)
    assert [b.meets for b in result.beds] == [False, False]
    assert result.beds[0].mean > 0 > result.beds[1].mean
    assert "stiffness or friction would have to move" in result.verdict
    record = result.to_dict()
    assert {"parameter", "value", "interval", "residuals", "beds", "runs"} <= set(record)
    assert len(record["residuals"]) == 4 and record["residuals"][0]["bed"] == {"n_particles": 100}


def test_a_target_beyond_the_bounds_is_at_the_bound():
    rng = np.random.default_rng(2)
    par = calibration.parameter("damping")
    target = _target(0.0, rng)
    values = [par.from_search(u) for u in np.linspace(math.log(1000), math.log(1500), 5)]
    responses = [_response(p, 600.0, [1.0] * 4, 0.001, rng) for p in values]
    value, _, at_bound, _ = calibration.search_result(target, par, responses, (1000.0, 1500.0), 1000.0, 0.3)
    assert at_bound and value == 1000.0


def test_restitution_maps_to_the_damping_of_the_paper_contact():
    """e = 0.863 at the stiffness sweep's reference speed is the paper sweeps' γ_n = 500 s⁻¹ (runs/*.toml)."""
    damping = calibration.parameter("restitution").set({}, 0.8630)["damping"]
    assert damping == pytest.approx(500.0, rel=2e-3)


def _table(tmp_path, name, **columns):
    path = tmp_path / name
    pd.DataFrame(columns).to_csv(path, index=False)
    return str(path)


BAD = [
    # (arguments, a fragment of the one line)
    (["--target", "{no_err}"], "T_f err [cm]"),
    (["--target", "{one_gamma}"], "at least two"),
    (["--target", "{missing}"], "missing.csv"),
    (["--target", "{n200}", "--n-particles", "100"], "contradicts the target"),
    (["--bounds", "2000", "500"], "LO < HI"),
    (["--bounds", "-10", "500"], "must lie in (0, inf)"),
    (["--parameter", "restitution", "--bounds", "0.5", "1.5"], "restitution must lie in (0, 1)"),
    (["--parameter", "friction"], "unknown; known: damping, stiffness, restitution"),
    (["--gamma", "2"], "the target gives Γ"),
    (["--tolerance", "3"], "tolerance"),
    (["--replicas", "0"], "replicas"),
    (["--bounds", "1", "x"], "bounds"),
]


@pytest.mark.parametrize(("argv", "fragment"), BAD)
def test_bad_input_is_one_line_and_exit_2_before_anything_runs(argv, fragment, tmp_path, capsys):
    files = {"no_err": _table(tmp_path, "no_err.csv", Gamma=[2, 3], **{"T_f [cm]": [0.1, 0.2]}),
             "one_gamma": _table(tmp_path, "one.csv", Gamma=[2, 2], n_particles=[100, 200],
                                 **{"T_f [cm]": [0.1, 0.2], "T_f err [cm]": [0.01, 0.01]}),
             "n200": _table(tmp_path, "n200.csv", Gamma=[2, 3], n_particles=[200, 200],
                            **{"T_f [cm]": [0.1, 0.2], "T_f err [cm]": [0.01, 0.01]}),
             "missing": str(tmp_path / "missing.csv")}
    root = tmp_path / "root"
    status = _main(["calibrate", *[a.format(**files) for a in argv], "--root", str(root)])
    err = capsys.readouterr().err
    assert status == 2
    assert len(err.strip().splitlines()) == 1 and fragment in err, err
    assert "Traceback" not in err
    assert not root.exists()  # nothing ran, nothing was written


def _main(argv):
    """cli.main's exit status, argparse's own errors included."""
    try:
        return cli.main(argv)
    except SystemExit as err:
        return err.code


SMALL = {"n_particles": 40, "columns": 4, "cycles": 60, "transient_cycles": 10, "block_cycles": 5}


@pytest.mark.slow
def test_calibration_recovers_a_known_damping_within_its_interval(tmp_path, capsys):
    """A target made from runs at γ_n = 400 s⁻¹ (2 replicas of other seeds, Γ = 2 and 3, a 40-disc bed of 60
    cycles; its errors pooled as the calibration's own: within-run errors over √K, the between-replica error of
    two replicas having one degree of freedom) is met, and its 99 % interval holds 400; calibrating again reuses
    every run."""
    from lmpgran.driver import calibrate, sweep
    from lmpgran.driver.specs import SweepSpec

    known = SweepSpec("known", {**SMALL, "damping": 400.0, "seed": 777}, {"gamma": [2.0, 3.0]}, {}, 2)
    outcomes = sweep.run_sweep(known, root=tmp_path, progress=False)
    rows = []
    for gamma in (2.0, 3.0):
        stats = calibrate._ensemble([o.run_dir for o in outcomes if o.statepoint.gamma == gamma])
        rows.append({"Gamma": gamma, "T_f [cm]": stats["mean"], "T_f err [cm]": stats["within"] / math.sqrt(2),
                     "n_particles": 40})
    table = _table(tmp_path, "known.csv", **pd.DataFrame(rows).to_dict("list"))
    options = [f"--{k.replace('_', '-')}={v}" for k, v in SMALL.items() if k != "n_particles"]
    argv = ["calibrate", "--target", table, "--bounds", "250", "640", "--level", "0.99", "--root",
            str(tmp_path / "cal"), "-q", *options]
    assert cli.main(argv) == 0
    out = capsys.readouterr().out
    record_path = next((tmp_path / "cal").glob("calibration-damping-known-*/calibration.json"))
    record = json.loads(record_path.read_text())
    low, high = record["interval"]
    assert record["parameter"] == "damping" and low <= 400.0 <= high and low < record["value"] < high, record
    assert high / low < 2.0  # informative: narrower than the bounds (250 … 640)
    assert record["met"] and len(record["residuals"]) == 2 and record["residuals"][0]["replicas"] == 2
    assert "damping = " in out and "meets the target" in out
    folders = sorted(p.name for p in record_path.parent.iterdir() if p.is_dir())
    assert len(folders) == len(record["evaluations"])
    # again: the same values, every run reused (no new value folder, the same record)
    assert cli.main(argv) == 0
    assert sorted(p.name for p in record_path.parent.iterdir() if p.is_dir()) == folders
    assert json.loads(record_path.read_text())["value"] == record["value"]
    assert Path(record["evaluations"][0]["sweep_dir"]).is_dir()
