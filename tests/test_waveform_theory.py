"""Eq. 1a follows the floor's waveform everywhere: a triangle run's results row, profiles.png and report.md agree.

The sine eq. 1a at Γ = 2 (D = 0.2 cm, f = 20 Hz) is 0.1064 cm, the triangle one 0.0782 cm: a
table or a figure that forgot the waveform shows the first for a triangle sweep.
"""

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from lmpgran import paper, plot, report
from lmpgran.io.runfolder import SweepFolder
from lmpgran.model import theory

SWEEP = "paper_triangle_n100_w4_quick"  # the report's triangle Γ sweep, shortened
SPEC = (f'name = "{SWEEP}"\n[base]\nwaveform = "triangle"\nn_particles = 100\ncolumns = 4\ncycles = 30\n'
        "transient_cycles = 10\nblock_cycles = 5\n[grid]\ngamma = [2.0, 3.0]\n")


@pytest.fixture(scope="module")
def triangle_sweep(tmp_path_factory):
    """``lmpgran sweep`` of two short triangle runs (Γ = 2, 3), then ``lmpgran report --no-run`` on them."""
    cwd = tmp_path_factory.mktemp("triangle")
    (cwd / "spec.toml").write_text(SPEC)
    for args in (["sweep", "spec.toml", "--root", "runs", "-q"], ["report", "--no-run", "--root", "runs", "-q"]):
        done = subprocess.run([sys.executable, "-m", "lmpgran", *args], capture_output=True, text=True, cwd=cwd,
                              timeout=600, check=False)
        assert done.returncode == 0, done.stderr
    return cwd / "runs"


def _eq1a(sp, gamma, reference="takeoff", waveform="triangle"):
    return float(theory.fermi_temperature_eq1a(gamma, sp.diameter, sp.frequency, sp.gravity, reference,
                                               waveform=waveform))


@pytest.mark.slow
def test_results_row_profiles_curve_and_report_give_the_triangle_eq1a(triangle_sweep):
    runs = SweepFolder(triangle_sweep / SWEEP).finished_runs()
    table, analyses = report.summarize(runs)
    sp = analyses[0].statepoint
    assert sp.waveform == "triangle" and sp.gamma == 2.0
    triangle, sine = _eq1a(sp, 2.0), _eq1a(sp, 2.0, waveform="sine")
    assert triangle == pytest.approx(0.0782, abs=5e-4) and sine == pytest.approx(0.1064, abs=5e-4)

    # the results row: typed summary, the table and the results.csv the sweep wrote
    summary = analyses[0].summary
    assert summary.t_f_eq1a_takeoff == pytest.approx(triangle, rel=1e-12)
    assert summary.t_f_eq1a_plate_mean == pytest.approx(_eq1a(sp, 2.0, "plate_mean"), rel=1e-12)
    assert table.loc[0, "T_f eq1a takeoff [cm]"] == pytest.approx(triangle, rel=1e-12)
    written = pd.read_csv(triangle_sweep / SWEEP / "results.csv")
    assert written.loc[written["Gamma"] == 2.0, "T_f eq1a takeoff [cm]"].item() == pytest.approx(triangle, rel=1e-9)
    assert (triangle_sweep / SWEEP / "profiles.png").read_bytes()[:4] == b"\x89PNG"

    # the curve profiles.png draws: the function and the lines on the figure's T_f panel
    assert plot.eq1a_curve(sp, [2.0, 3.0]) == pytest.approx([triangle, _eq1a(sp, 3.0)], rel=1e-12)
    fig = plot.profiles_figure(analyses)
    lines = {ln.get_label(): ln for ln in fig.axes[1].get_lines()}  # the T_f panel
    for reference in ("takeoff", "plate_mean"):
        line = lines[f"eq. 1a, H0 above {reference.replace('_', ' ')}"]
        gg, tf_over_d = line.get_xdata(), line.get_ydata()
        np.testing.assert_allclose(tf_over_d, [_eq1a(sp, g, reference) / sp.diameter for g in gg], rtol=1e-12)
    gg, tf_over_d = lines["eq. 1a, H0 above takeoff"].get_data()
    at_two = np.interp(2.0, gg, tf_over_d) * sp.diameter
    assert at_two == pytest.approx(triangle, rel=1e-3) and abs(at_two - sine) > 0.02

    # report.md: the eq. 1a columns of the T_f table, and the paper's CSV of the sweep
    text = (triangle_sweep / "report_quick" / "report.md").read_text()
    section = text.split("## T_f against eqs. 1a and 1b")[1].split("##")[0]
    (row,) = [r for r in section.splitlines() if r.startswith("| paper_triangle_n100_w4 | 2 |")]
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[3] == f"{triangle:.3g}" == "0.0782" and cells[4] == f"{_eq1a(sp, 2.0, 'plate_mean'):.3g}"
    measured = re.match(r"([\d.e+-]+) ± ", cells[2]).group(1)
    assert float(measured) == pytest.approx(table.loc[0, "T_f [cm]"], rel=2e-3)
    paper_csv = pd.read_csv(triangle_sweep / "report_quick" / f"{SWEEP}.csv")
    assert paper_csv.loc[paper_csv["Gamma"] == 2.0, "T_f eq1a takeoff [cm]"].item() == pytest.approx(triangle)
    assert {"T_f Fermi mu0 [cm]", "chi2r Fermi mu0"} <= set(paper_csv)  # the paper's own columns, there only
    assert not {"T_f Fermi mu0 [cm]", "chi2r Fermi mu0"} & set(written)


def test_no_figure_function_switches_the_backend_or_uses_pyplot(tmp_path):
    """The plot functions build Figures themselves: drawing and writing a PNG leaves pyplot unloaded and the
    backend setting untouched, and no module of lmpgran calls ``matplotlib.use``."""
    code = ("import sys, matplotlib; before = dict.__getitem__(matplotlib.rcParams, 'backend'); "
            "import lmpgran.paper, lmpgran.report; from lmpgran import plot; "
            f"plot.save_figure(plot.profiles_figure([], title='empty'), {str(tmp_path / 'p.png')!r}); "
            "assert 'matplotlib.pyplot' not in sys.modules, 'pyplot imported'; "
            "print(dict.__getitem__(matplotlib.rcParams, 'backend') == before)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert done.returncode == 0 and done.stdout.strip() == "True", done.stderr
    assert (tmp_path / "p.png").read_bytes()[:4] == b"\x89PNG"
    sources = Path(paper.__file__).parents[1].rglob("*.py")
    switching = re.compile(r"matplotlib\.use\(|import matplotlib\.pyplot|from matplotlib import pyplot")
    assert not [p for p in sources if switching.search(p.read_text())]
