"""The command line and sweeps: bad input exits with one line; sweeps reuse finished runs."""

import subprocess
import sys

import pandas as pd
import pytest
from helpers import SHORT

from lmpgran.driver import sweep
from lmpgran.io.runfolder import RunFolder
from lmpgran.model.params import ParameterError


def lmpgran(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "lmpgran", *args], capture_output=True, text=True, cwd=cwd, timeout=300,
                          check=False)


@pytest.mark.parametrize(
    "args, name",
    [
        (["--gamma", "-1"], "gamma"),
        (["--columns", "0"], "columns"),
        (["--waveform", "square"], "waveform"),
        (["--timestep", "1e-4"], "timestep"),
        (["--gamma", "abc"], "gamma"),
    ],
)
@pytest.mark.parametrize("command", ["generate", "run"])
def test_bad_input_exits_with_one_line(tmp_path, command, args, name):
    done = lmpgran(command, *args, "-o", str(tmp_path / "out"), cwd=tmp_path)
    assert done.returncode != 0
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"lmpgran: error: {name} = ")
    assert not (tmp_path / "out").exists() and not (tmp_path / "runs").exists()


def test_generate_writes_input(tmp_path):
    done = lmpgran("generate", "--gamma", "2", "--waveform", "triangle", "-o", "in.lammps", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "wall/gran/region" in (tmp_path / "in.lammps").read_text()


def _spec(tmp_path, **grid):
    return sweep.parse_spec({"name": "mini", "base": dict(SHORT), "grid": grid or {"gamma": [1.5, 2.5]}})


@pytest.mark.slow
def test_sweep_runs_then_reuses(tmp_path):
    spec = _spec(tmp_path)
    first = sweep.run_sweep(spec, tmp_path, executor=sweep.LocalPool(2), progress=False)
    assert [o.status for o in first] == ["finished", "finished"]
    mtimes = {o.run_dir: (o.run_dir / "manifest.json").stat().st_mtime_ns for o in first}
    again = sweep.run_sweep(spec, tmp_path, executor=sweep.LocalPool(2), progress=False)
    assert [o.status for o in again] == ["reused", "reused"]
    assert all((o.run_dir / "manifest.json").stat().st_mtime_ns == mtimes[o.run_dir] for o in again)
    assert all(RunFolder(o.run_dir).is_finished(o.statepoint.run_id) for o in again)


@pytest.mark.slow
def test_sweep_cli_writes_table_and_figure(tmp_path):
    spec_file = tmp_path / "mini.toml"
    spec_file.write_text(
        'name = "mini"\n[base]\ncycles = 30\ntransient_cycles = 10\nblock_cycles = 5\n[grid]\ngamma = [1.5, 3.0]\n'
    )
    done = lmpgran("sweep", str(spec_file), "--root", str(tmp_path / "runs"), "-q", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    table = pd.read_csv(tmp_path / "runs" / "mini" / "results.csv")
    assert len(table) == 2 and {"Gamma", "A/D", "R", "T_f [cm]", "T_f err [cm]", "mu [cm]", "rho_c", "R2 Fermi",
                                "T_f eq1a takeoff [cm]"} <= set(table.columns)
    assert table["T_f [cm]"].iloc[1] > table["T_f [cm]"].iloc[0]
    assert (tmp_path / "runs" / "mini" / "profiles.png").stat().st_size > 10_000
    assert "Gamma" in done.stdout and "2 runs: 2 run, 0 resumed, 0 reused, 0 failed" in done.stdout


@pytest.mark.parametrize(
    "data, key",
    [
        ({"name": "x", "grid": {"gama": [1]}}, "gama"),
        ({"name": "x", "grid": {"gamma": []}}, "grid.gamma"),
        ({"name": "x", "base": {"cycles": "many"}}, "cycles"),
        ({"name": "x", "extra": 1}, "extra"),
        ({"grid": {"gamma": [1]}}, "name"),
        ({"name": "x", "zip": {"stiffness": [1e6, 1e7], "damping": [500.0]}}, "zip.damping"),
        ({"name": "x", "zip": {"stiffness": []}}, "zip.stiffness"),
        ({"name": "x", "grid": {"gamma": [2.0]}, "zip": {"gamma": [2.0]}}, "zip.gamma"),
        ({"name": "x", "zip": [1]}, "zip"),
    ],
)
def test_bad_spec_names_the_key(data, key):
    with pytest.raises(ParameterError) as info:
        sweep.parse_spec(data)
    assert info.value.parameter == key


def test_zip_rows_change_together_inside_the_grid():
    spec = sweep.parse_spec({"name": "z", "grid": {"gamma": [2.0, 3.0]},
                             "zip": {"stiffness": [1e6, 1e7, 1e8], "damping": [500.0, 900.0, 1600.0]}})
    got = [(p.gamma, p.stiffness, p.damping) for p in spec.statepoints()]
    assert got == [(g, k, d) for g in (2.0, 3.0) for k, d in ((1e6, 500.0), (1e7, 900.0), (1e8, 1600.0))]


def test_builtin_quickstart_spec():
    spec = sweep.builtin_spec()
    points = spec.statepoints()
    assert [p.gamma for p in points] == [1.2, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0]
    assert {(p.n_particles, p.columns, p.waveform) for p in points} == {(100, 4, "sine")}


def test_bad_sweeps_fail_before_any_run(tmp_path):
    """Unknown parameter, empty grid, wrong type, unwritable folder: exit 2, one line naming the key, no run folder."""
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("a file where the results folder should be\n")  # root can write anywhere, not under a file
    good = 'name = "bad"\n[base]\ncycles = 40\n[grid]\ngamma = [2.0]\n'
    cases = [
        ('name = "bad"\n[grid]\ngama = [2.0]\n', "runs", "gama"),
        ('name = "bad"\n[grid]\ngamma = []\n', "runs", "grid.gamma"),
        ('name = "bad"\n[base]\ncycles = "many"\n[grid]\ngamma = [2.0]\n', "runs", "cycles"),
        (good, str(blocker / "runs"), "root"),
    ]
    for text, root, key in cases:
        spec = tmp_path / "bad.toml"
        spec.write_text(text)
        done = lmpgran("sweep", str(spec), "--root", root, "-q", cwd=tmp_path)
        assert done.returncode == 2, done.stdout + done.stderr
        lines = done.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"lmpgran: error: {key} = "), lines
        assert not (tmp_path / "runs").exists()


@pytest.mark.slow
def test_paper_presets_parse_and_pair_up():
    """Every preset validates; each paper sweep has a quick variant over the same grid."""
    from lmpgran.driver import sweep

    names = sweep.preset_names()
    paper = [n for n in names if n.startswith("paper_") and not n.endswith("_quick")]
    assert {"paper_fig1", "paper_sine_n100_w4", "paper_sine_n200_w4", "paper_sine_n200_w8", "paper_triangle_n100_w4",
            "paper_triangle_n200_w4", "paper_frequency", "paper_gravity", "paper_diameter"} <= set(paper)
    for name in paper:
        full, quick = sweep.find_spec(name), sweep.find_spec(f"{name}_quick")
        assert full.grid == quick.grid and quick.base["cycles"] < 500
        # the full length stops when converged: 2 replicas, from 8 blocks after the transient to the paper's 2000 cycles
        assert full.replicas == 2 and full.base["max_cycles"] == 2000 and 0 < full.base["target_error"] < 0.1
        assert full.base["cycles"] == full.base["transient_cycles"] + 8 * full.base["block_cycles"]
        assert all(sp.mass == 4.188e-3 for sp in full.statepoints())  # fixed mass, also when D changes
    assert sweep.find_spec("paper_frequency").grid["frequency"][0] == 5.0  # f in Hz (see the preset's note)


def test_unknown_spec_name_lists_the_presets(tmp_path):
    res = subprocess.run([sys.executable, "-m", "lmpgran", "sweep", "no_such_sweep", "--root", str(tmp_path)],
                         capture_output=True, text=True, check=False)
    assert res.returncode == 2 and "paper_fig1_quick" in res.stderr and not list(tmp_path.iterdir())


def test_analyze_of_a_folder_that_is_not_a_run_is_one_line(tmp_path):
    (tmp_path / "empty").mkdir()
    done = lmpgran("analyze", str(tmp_path / "empty"), cwd=tmp_path)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        f"lmpgran: error: paths = '{tmp_path / 'empty'}': is a folder but not an lmpgran run folder (no statepoint.json)"]
