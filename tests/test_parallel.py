"""A bed on two MPI ranks: the ranks cut across the bed, so each holds half of it at every phase."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest
from helpers import mpiexec_executable

from lmpgran.engines import lammps_env
from lmpgran.io.runfolder import RunFolder
from lmpgran.model.geometry import geometry

_NLOCAL = re.compile(r"^Nlocal:\s+(\S+) ave\s+(\S+) max\s+(\S+) min", re.MULTILINE)
_GRID = re.compile(r"^\s+(\d+) by (\d+) by (\d+) MPI processor grid", re.MULTILINE)


@pytest.mark.parametrize(("dimension", "columns", "grid"), [(2, 40, "* 1 1"), (3, 4, "* * 1")])
def test_ranks_only_across_the_bed(dimension, columns, grid):
    assert geometry(dimension, "walls", columns, None, 0.2).processors() == grid


def _launch(command, **kwargs):
    return subprocess.run([mpiexec_executable(), "-n", "2", *command], capture_output=True, text=True, check=False,
                          timeout=300, **kwargs)


@pytest.mark.slow
@pytest.mark.parametrize("dimension", [2, 3])
def test_two_ranks_share_the_bed_evenly(tmp_path, dimension):
    # a bed four times as tall as wide: LAMMPS's default grid would cut it across its height (1 by 2)
    size = ["--n-particles", "400", "--columns", "10"] if dimension == 2 else \
        ["--dimension", "3", "--n-particles", "400", "--columns", "4"]
    args = [*size, "--gamma", "2.5", "--cycles", "4", "--transient-cycles", "2", "--block-cycles", "1"]
    done = _launch([sys.executable, "-m", "lmpgran", "run", *args, "-q", "-o", str(tmp_path / "run")])
    assert done.returncode == 0, done.stderr
    assert RunFolder(tmp_path / "run").is_finished()
    log = (tmp_path / "run" / "log.lammps").read_text()
    assert _GRID.search(log).groups() == ("2", "1", "1")  # cut across x, once, whatever the dimension
    # the same input through lmp, whose runs (not chunked) print how many particles each rank holds
    subprocess.run([sys.executable, "-m", "lmpgran", "generate", *args, "-o", str(tmp_path / "in.lammps")], check=True,
                   capture_output=True)
    done = _launch([lammps_env.lmp_executable(), "-in", "in.lammps", "-nocite", "-screen", "none"], cwd=tmp_path)
    assert done.returncode == 0, done.stdout
    balances = [(float(mx), float(mn)) for _ave, mx, mn in _NLOCAL.findall((tmp_path / "log.lammps").read_text())]
    assert len(balances) >= 3  # the relaxation, the transient and the sampling runs
    for most, fewest in balances:  # the relaxation and the vibration alike: within 10 % of 200 each
        assert most + fewest == 400 and most <= 220, balances


def test_narrow_slabs_are_said():
    from lmpgran.driver.runner import decomposition_note
    from lmpgran.model.params import StatePoint

    assert geometry(2, "walls", 40, None, 0.2).columns_per_rank(2) == 20
    assert geometry(3, "walls", 10, 4, 0.2).columns_per_rank(2) == 5  # cut across the longer side
    assert geometry(3, "walls", 10, 10, 0.2).columns_per_rank(4) == 5  # 2 by 2
    assert decomposition_note(StatePoint(columns=40, n_particles=400), 2) is None
    assert decomposition_note(StatePoint(columns=4), 1) is None
    note = decomposition_note(StatePoint(columns=4), 2)
    assert "2 MPI ranks" in note and "slabs of 2 columns" in note
