"""`lmpgran report`: figures 1–6 and report.md from the paper's sweeps (tiny real runs)."""

import json
import subprocess
import sys

import numpy as np
import pytest

from lmpgran import paper
from lmpgran.analysis import observables
from lmpgran.driver import sweep
from lmpgran.io.runfolder import SweepFolder
from lmpgran.paper import report as paper_report

TINY = {"cycles": 30, "transient_cycles": 10, "block_cycles": 5}


@pytest.fixture(scope="module")
def paper_root(tmp_path_factory):
    """Three of the report's sweeps, shortened: Fig. 1's, the N = 100 sine Γ sweep, the stiffness and the damping sweeps (9 runs)."""
    root = tmp_path_factory.mktemp("paper")
    for name, base, grid in (
        ("paper_fig1_quick", {"n_particles": 100, "columns": 4, "waveform": "sine"}, {"gamma": [2.0, 4.0]}),
        ("paper_sine_n100_w4_quick", {"n_particles": 100, "columns": 4, "waveform": "sine"},
         {"gamma": [2.0, 3.0, 4.0]}),
        ("beyond_stiffness_quick", {"n_particles": 100, "columns": 4, "waveform": "sine", "gamma": 2.5},
         {"stiffness": [1e6, 1e7], "mass": [4.188e-3]}),
        ("beyond_damping_quick", {"n_particles": 100, "columns": 4, "waveform": "sine", "gamma": 2.0},
         {"damping": [1000.0, 2500.0]}),
        ("beyond_3d_n400_w4_quick", {"dimension": 3, "n_particles": 96, "columns": 4, "waveform": "sine"},
         {"gamma": [2.0, 3.0]}),
    ):
        outcomes = sweep.run_sweep(sweep.SweepSpec(name, {**base, **TINY}, grid), root, executor=sweep.LocalPool(2),
                                   progress=False)
        assert all(o.done for o in outcomes)
    return root


@pytest.mark.slow
def test_report_writes_the_figures_and_the_tables(paper_root):
    res = subprocess.run([sys.executable, "-m", "lmpgran", "report", "--no-run", "--root", str(paper_root), "-q"],
                         capture_output=True, text=True, check=False)
    assert res.returncode == 0, res.stderr
    out = paper_root / "report_quick"
    for name in ("fig1.png", "fig2.png", "fig3.png", "fig5.png", "fig6.png", "fig7_stiffness.png"):
        assert (out / name).read_bytes()[:4] == b"\x89PNG", name
    text = (out / "report.md").read_text()
    assert "## Fermi against Boltzmann" in text and "## T_f against eqs. 1a and 1b" in text
    assert "| χ²ν Fermi, μ = μ0D |" in text and "| C, z(0) fitted (1/cm) |" in text
    fermi_rows = [r for r in text.split("## Fermi against Boltzmann")[1].split("##")[0].splitlines()
                  if r.startswith("| paper_sine_n100_w4 |")]
    assert len(fermi_rows) == 3 and all(r.endswith("| Fermi |") for r in fermi_rows)  # dense beds at Γ = 2, 3, 4
    assert text.count("| paper_sine_n100_w4 |") >= 3 + 1  # three Γ rows in each table, and the C row
    assert "![fig3.png](fig3.png)" in text
    assert "Runs of 30 cycles." in text  # fixed length: no run controls
    beyond = text.split("## Beyond the paper")[1]
    assert "| 0.004188 | 1e+06 |" in beyond and "| 0.004188 | 1e+07 |" in beyond
    damping = text.split("## Beyond the paper: the contact damping")[1]
    assert "| 100 | 1000 | 2 |" in damping and "| 100 | 2500 | 2 |" in damping
    assert "## μ-sensitivity of C" in text and "| paper_sine_n100_w4 | " in text.split("μ-sensitivity")[1]
    own = text.split("## The centre of mass in the bed's own frames")[1].split("##")[0]
    assert "| paper_sine_n100_w4 | floor mean |" in own and "| paper_sine_n100_w4 | lowest particle |" in own
    assert "| eq. 1b (α = 64/5, mean cycle apex) |" in text
    assert "## The collapse" not in text  # no scaling sweep here
    assert not list(out.glob(".*tmp*"))
    kinetic = text.split("## Beyond the paper: the Fermi temperature against the kinetic temperature")[1]
    assert kinetic.count("| 2D, N = 100, Ω = 4 | ") >= 3 + 2 and kinetic.count("| 3D, N = 400, Ω = 4 × 4 | ") >= 2 + 2
    assert "### The 3D bed" in kinetic and "### Velocity distributions" in kinetic
    assert "| 2D, N = 100, Ω = 4 | 2 | surface | x |" in kinetic  # the Γ nearest 2.5 of each bed: the first
    for name in ("fig8_tkin.png", "fig9_tkin_profiles.png", "fig10_velocities.png", "fig11_3d_profiles.png"):
        assert (out / name).read_bytes()[:4] == b"\x89PNG", name


def test_the_report_says_how_long_runs_that_stop_when_converged_ran():
    """The targets' range, the cycles the points ran, and every point where a replica did not converge or drifts."""
    import pandas as pd

    from lmpgran.paper import report

    gamma_sweep = pd.DataFrame({"Gamma": [2.0, 3.0], "g [cm/s2]": [981.0, 981.0], "cycles": [500, 500],
                                "cycles run": [725.0, 2000.0], "target error": [0.02, 0.02],
                                "not converged": [False, True], "drifting": [True, False]})
    gravity_sweep = pd.DataFrame({"Gamma": [2.0, 2.0], "g [cm/s2]": [150.0, 300.0], "cycles": [500, 500],
                                  "cycles run": [500.0, 1250.0], "target error": [0.035, 0.035],
                                  "not converged": [False, False]})
    context = report._length_context({"paper_a": (gamma_sweep, []), "paper_gravity": (gravity_sweep, [])})
    assert context == {"cycles_range": "500–2000", "minimum_range": "500", "target_range": "2–3.5 %",
                       "not_converged": ["paper_a Γ = 3"], "drifting": ["paper_a Γ = 2"]}
    fixed = report._length_context({"paper_a": (gamma_sweep[["Gamma", "cycles"]].assign(cycles=150), [])})
    assert fixed == {"cycles_range": "150", "minimum_range": "150", "target_range": None, "not_converged": [],
                     "drifting": []}


def test_line_fits_recover_known_slopes_with_intervals():
    x = np.array([5.0, 10, 15, 20, 25, 30, 35])
    rng = np.random.default_rng(2)
    y = 0.3 * x**-1.0 * (1 + 0.02 * rng.normal(size=x.size))
    fit = observables.power_law_fit(x, y, 0.02 * y)
    assert fit.low < -1.0 < fit.high and fit.high - fit.low < 0.2
    c = observables.slope_through_origin([0.01, 0.04, 0.09], [0.03, 0.12, 0.27], [0.001, 0.001, 0.001])
    assert c.slope == pytest.approx(3.0) and c.low <= 3.0 <= c.high
    shifted = observables.line_fit([0.01, 0.04, 0.09, 0.16], [-0.07, 0.02, 0.17, 0.38], [0.001] * 4)
    assert shifted.slope == pytest.approx(3.0) and shifted.intercept == pytest.approx(-0.1)


def test_presets_of_the_report_exist():
    names = set(sweep.preset_names())
    assert all(stem in names and f"{stem}_quick" in names for stem in paper.PRESETS)
    # the quick report replicates its presets 4 times; the full one runs the presets' own 2, whose targets suit 2
    assert paper.report_replicas(quick=True) == 4 and paper.report_replicas(quick=False) is None
    assert {sweep.builtin_spec(stem).replicas for stem in paper.PRESETS} == {2}


@pytest.mark.slow
def test_every_paper_sweep_and_its_jumps_share_one_contact_damping():
    stems = [s for s in paper.PRESETS if s.startswith("paper_")]
    assert len(stems) == 9
    for stem in stems:
        for name in (stem, f"{stem}_quick"):
            assert {sp.damping for sp in sweep.builtin_spec(name).statepoints()} == {paper.PAPER_DAMPING}, name
    for quick in (True, False):
        assert {sp.damping for sp in paper.jump_spec(quick).statepoints()} == {paper.PAPER_DAMPING}


@pytest.mark.slow
def test_fixed_restitution_stiffness_sweep_keeps_e_fixed():
    """Each (K, m, γ_n) row of the preset gives the paper contact's e head-on at the reference impact speed."""
    from lmpgran.model import contact
    from lmpgran.model.params import StatePoint

    paper_contact = StatePoint(gamma=2.5, damping=paper.PAPER_DAMPING)
    v = contact.reference_impact_speed(2.5, paper_contact.frequency, paper_contact.gravity, paper_contact.diameter)
    e_paper = paper_contact.contact.collision(paper_contact.mass / 2, v).restitution
    assert e_paper == pytest.approx(0.863, abs=5e-4)
    for name in (paper.BEYOND_STIFFNESS_E, f"{paper.BEYOND_STIFFNESS_E}_quick"):
        points = [sp for sp in sweep.builtin_spec(name).statepoints() if sp.replica == 0]
        assert len({(sp.stiffness, sp.mass) for sp in points}) == len(points) == 15
        assert any(sp.damping == paper.PAPER_DAMPING and sp.stiffness == 1e6 and sp.mass == 4.188e-3 for sp in points)
        for sp in points:
            assert sp.contact.collision(sp.mass / 2, v).restitution == pytest.approx(e_paper, abs=2e-5)


@pytest.mark.slow
def test_runs_of_an_earlier_spec_are_left_out(paper_root, tmp_path):
    """A finished folder the sweep's sweep.json does not list (an older version of the preset) is not reported."""
    import shutil

    sweep_dir = tmp_path / "paper_sine_n100_w4_quick"
    shutil.copytree(paper_root / "paper_sine_n100_w4_quick", sweep_dir)
    current = SweepFolder(sweep_dir).finished_runs()
    shutil.copytree(current[0].path, sweep_dir / "0000older000run0")
    assert SweepFolder(sweep_dir).finished_runs() == current and len(current) == 3
    record_path = sweep_dir / SweepFolder.RECORD
    record = json.loads(record_path.read_text())
    record["run_ids"] = sorted(record["run_ids"], reverse=True)  # the spec's order, not the folders' names
    record_path.write_text(json.dumps(record))
    assert [run.name for run in SweepFolder(sweep_dir).finished_runs()] == record["run_ids"]
    (sweep_dir / SweepFolder.RECORD).unlink()  # not a sweep lmpgran wrote: every finished run counts
    assert len(SweepFolder(sweep_dir).finished_runs()) == 4


@pytest.mark.slow
def test_report_on_replicas_gives_ensemble_intervals_and_the_ratio_table(paper_root, tmp_path):
    import shutil

    for name in ("paper_sine_n100_w4_quick", "beyond_damping_quick", "beyond_stiffness_quick"):
        shutil.copytree(paper_root / name, tmp_path / name)  # replica 0 of each point: the module's run, reused
    bed = {"n_particles": 100, "columns": 4, "waveform": "sine", **TINY}
    for spec in (sweep.SweepSpec("paper_sine_n100_w4_quick", bed, {"gamma": [2.0, 3.0, 4.0]}, replicas=2),
                 sweep.SweepSpec("beyond_damping_quick", {**bed, "gamma": 2.0}, {"damping": [1000.0, 2500.0]},
                                 replicas=2),
                 sweep.SweepSpec("beyond_stiffness_quick", {**bed, "gamma": 2.5},
                                 {"stiffness": [1e6, 1e7], "mass": [4.188e-3]}, replicas=2)):
        assert all(o.done for o in sweep.run_sweep(spec, tmp_path, executor=sweep.LocalPool(2), progress=False))
    res = subprocess.run([sys.executable, "-m", "lmpgran", "report", "--no-run", "--root", str(tmp_path), "-q"],
                         capture_output=True, text=True, check=False)
    assert res.returncode == 0, res.stderr
    text = (tmp_path / "report_quick" / "report.md").read_text()
    assert "14 runs of 7 state points" in text and "between 2 independent replicas" in text
    assert "## Beyond the paper: the contact damping" in text and "| 100 | 1000 | 2 |" in text
    assert "## How far one run's error bar can be trusted" in text
    assert "| paper_sine_n100_w4 | 2 |" in text
    # the ratio table: the median honest errors give for K = 2, the pooled factor and the verdict on it
    row = next(line for line in text.splitlines() if line.startswith("| paper_sine_n100_w4 | 2 |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[4] == "0.67" and "(ν = 3)" in cells[5]
    assert cells[7] in ("consistent", "within-run errors too small", "within-run errors too large")
    assert "## Confinement" in text
    tables = paper.paper_tables(tmp_path, "_quick")
    table, analyses = tables["paper_sine_n100_w4"]
    assert len(table) == len(analyses) == 3 and (table["replicas"] == 2).all()
    assert list(table["Gamma"]) == [a.statepoint.gamma for a in analyses]
    # Fig. 2's T_f panel draws the ensemble means with their between-replica errors, not one run's fit
    temperatures = paper_report.paper_figures_of(tables, None)["fig2.png"].axes[1]
    labels = temperatures.get_legend_handles_labels()[1]
    assert any("mean of 2 replicas ± between-replica error" in label for label in labels), labels
    bars = temperatures.containers[0]
    assert np.allclose(bars.lines[0].get_ydata() * analyses[0].statepoint.diameter, table["T_f [cm]"])
