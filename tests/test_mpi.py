"""One bed under MPI: `mpiexec -n 2 python -m lmpgran run …` with the mpich that lammps[mpi] installs."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from helpers import SHORT, mpiexec_executable

from lmpgran.analysis import fits, profiles
from lmpgran.driver import runner
from lmpgran.io import runfolder
from lmpgran.io.runfolder import RunFolder
from lmpgran.model.params import StatePoint

pytestmark = pytest.mark.slow  # LAMMPS under mpiexec, and the same bed serially


def test_two_ranks_give_the_physics_of_one(tmp_path):
    mpiexec = mpiexec_executable()
    assert mpiexec, "no mpiexec beside python or on PATH: the mpich wheel that lammps[mpi] needs installs one"
    sp = StatePoint(gamma=2.5, **SHORT)
    mpi_dir, serial_dir = tmp_path / "mpi", tmp_path / "serial"
    options = ["--gamma", "2.5", "--cycles", str(SHORT["cycles"]), "--transient-cycles", str(SHORT["transient_cycles"]),
               "--block-cycles", str(SHORT["block_cycles"])]
    done = subprocess.run([mpiexec, "-n", "2", sys.executable, "-m", "lmpgran", "run", *options, "-o", str(mpi_dir), "-q"],
                          capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stdout + done.stderr
    assert done.stdout.count("relaxed in") == 1  # rank 0 reports, rank 1 only computes
    runner.run(sp, serial_dir, progress=False)
    mpi, serial = RunFolder(mpi_dir).manifest(), RunFolder(serial_dir).manifest()
    assert mpi.status == "finished" and mpi.run_id == sp.run_id
    assert mpi.engine_info["processes"] == 2 and serial.engine_info["processes"] == 1
    assert "2 by 1 by 1" in (mpi_dir / "log.lammps").read_text()  # ranks across the bed, not up its height
    # the same bed at rest (the decomposition only reorders sums), and the same profile within errors
    assert mpi.relaxation["com_rest_cm"] == pytest.approx(serial.relaxation["com_rest_cm"], abs=1e-4 * sp.diameter)
    a, b = profiles.load_run(mpi_dir), profiles.load_run(serial_dir)
    assert a.particles == pytest.approx(sp.n_particles, rel=1e-6)
    assert b.particles == pytest.approx(sp.n_particles, rel=1e-6)
    fa, fb = fits.fit_fermi(a), fits.fit_fermi(b)
    for name in ("T_f", "mu"):
        assert abs(fa.params[name] - fb.params[name]) <= 3 * np.hypot(fa.errors[name], fb.errors[name]), name
    assert not (mpi_dir / ".plan.json").exists() and json.loads((mpi_dir / "statepoint.json").read_text())


def test_a_run_under_mpiexec_stops_when_converged_on_every_rank(tmp_path):
    # rank 0 judges the error at each checkpoint; every rank stops at the block it chose (none hangs)
    options = ["--gamma", "2.5", "--cycles", str(SHORT["cycles"]), "--transient-cycles", str(SHORT["transient_cycles"]),
               "--block-cycles", str(SHORT["block_cycles"]), "--target-error", "0.06", "--max-cycles", "150"]
    done = subprocess.run([mpiexec_executable(), "-n", "2", sys.executable, "-m", "lmpgran", "run", *options, "-o",
                           str(tmp_path / "run"), "-q"], capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stdout + done.stderr
    manifest = RunFolder(tmp_path / "run").manifest()
    assert manifest.status == "finished" and manifest.engine_info["processes"] == 2
    reached = manifest.convergence
    assert reached["converged"] and reached["relative_error"] <= 0.06 and reached["cycles_run"] < 150
    assert manifest.vibration["blocks"] == reached["blocks"]
    assert len(profiles.load_run(tmp_path / "run").occupancy_blocks) == reached["blocks"]
    assert not (tmp_path / "run" / RunFolder.STOP_VOTE).exists()


#: A bed whose blocks last long enough to stop between them: 6 blocks, the checkpoint grid at block 5.
STOP_POINT = StatePoint(n_particles=400, columns=10, gamma=2.5, cycles=30, transient_cycles=10, block_cycles=5)
STOP_LAUNCH = [mpiexec_executable(), "-n", "2", sys.executable, "-m", "lmpgran", "run", "--n-particles", "400",
               "--columns", "10", "--gamma", "2.5", "--cycles", "30", "--transient-cycles", "10", "--block-cycles", "5",
               "-q", "-o"]


@pytest.fixture(scope="module")
def uninterrupted_mpi_run(tmp_path_factory):
    """STOP_POINT on two ranks without a stop, once for both signals."""
    full = tmp_path_factory.mktemp("mpi_full") / "full"
    done = subprocess.run([*STOP_LAUNCH, str(full)], capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stdout + done.stderr
    return full


@pytest.mark.parametrize(("signum", "to_group", "status"), [(signal.SIGINT, True, 130), (signal.SIGTERM, False, 143)],
                         ids=["SIGINT-group", "SIGTERM-mpiexec"])
def test_a_run_under_mpiexec_stopped_by_a_signal_checkpoints_at_the_block_rank_0_chose_and_resumes(
        tmp_path, signum, to_group, status, uninterrupted_mpi_run):
    # SIGINT to the launch's group, or SIGTERM to mpiexec alone (it passes either to every rank, each sees it on its
    # own): after every block
    # rank 0's word is every rank's, so all write the restart file at one block, off the checkpoint grid, and stop
    sp, launch = STOP_POINT, STOP_LAUNCH
    cut, full = tmp_path / "cut", uninterrupted_mpi_run
    proc = subprocess.Popen([*launch, str(cut)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    layers = cut / "layers_mean.txt"
    deadline = time.time() + 120
    while time.time() < deadline and not (layers.exists() and layers.read_text().count("\n") > 40):
        time.sleep(0.02)  # the first sampling block is written
    sent = time.monotonic()
    (os.killpg if to_group else os.kill)(proc.pid, signum)
    out, _ = proc.communicate(timeout=60)
    took = time.monotonic() - sent
    assert proc.returncode == status and "Traceback" not in out and "MPI_Abort" not in out, out
    assert took < 10, took
    print(f"signal to exit: {took:.2f} s")
    assert out.count(f"stopped by {signal.Signals(signum).name}") == 1  # rank 0 reports, rank 1 exits as it does
    record = RunFolder(cut).checkpoints.resume_record()
    step = record["step"]
    assert step % sp.block_steps == 0 and step > sp.transient_blocks * sp.block_steps
    assert step % (runner.CHECKPOINT_EVERY * sp.block_steps), "the stop fell on the checkpoint grid: nothing shown"
    assert RunFolder(cut).state() == runfolder.RunState.INTERRUPTED and not (cut / RunFolder.STOP_VOTE).exists()
    again = subprocess.run([*launch, str(cut)], capture_output=True, text=True, timeout=300, check=False)
    assert again.returncode == 0, again.stdout + again.stderr
    manifest = RunFolder(cut).manifest()
    assert manifest.status == "finished" and [a.resumed_from_step for a in manifest.attempts] == [0, step]
    data = lambda path: [ln for ln in path.read_text().splitlines() if not ln.startswith("#")]
    for name in ("layers_mean.txt", "layers_floor.txt", "com.txt"):  # two ranks both times: the same run
        assert data(cut / name) == data(full / name), name
