"""Helpers shared by the tests (fixtures live in conftest.py; import these with ``from helpers import …``)."""

from __future__ import annotations

import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from lmpgran.analysis import fits, profiles
from lmpgran.engines import lammps_env
from lmpgran.io.runfolder import RunFolder

#: A short but real run: 100 discs, 30 vibration cycles (about 2 s of LAMMPS).
SHORT = {"cycles": 30, "transient_cycles": 10, "block_cycles": 5}

#: Skip a test that runs LIGGGHTS where the ``liggghts`` command is not installed.
needs_liggghts = pytest.mark.skipif(shutil.which("liggghts") is None,
                                    reason="the liggghts command is not installed (apt-get install liggghts)")


def lmp_executable() -> str | None:
    """The ``lmp`` command of the lammps wheel (beside the interpreter first: ``.venv/bin/python -m pytest``
    finds the environment's own commands when it is not activated)."""
    return lammps_env.lmp_executable()


def mpiexec_executable() -> str | None:
    """The ``mpiexec`` of the mpich wheel that ``lammps[mpi]`` installs."""
    return lammps_env.mpiexec_executable()


def kill_after_checkpoint(sp, run_dir, min_step, dump_every=500):
    """Run ``sp`` in another process (checkpoint every block) and ``kill -9`` it once a
    checkpoint at vibration step ≥ ``min_step`` is recorded; returns that checkpoint's step."""
    code = (f"from lmpgran.driver import runner; from lmpgran.driver.options import RunOptions; "
            f"from lmpgran.model.params import StatePoint; "
            f"runner.run(StatePoint.from_json({sp.canonical_json()!r}), {str(run_dir)!r}, "
            f"RunOptions(checkpoint_every=1, dump_every={dump_every!r}), progress=False)")
    proc = subprocess.Popen([sys.executable, "-c", code])
    deadline = time.time() + 120
    while time.time() < deadline:
        record = RunFolder(run_dir).checkpoints.resume_record()
        if record and record["step"] >= min_step:
            break
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)  # a LIGGGHTS child dies with it (PR_SET_PDEATHSIG)
    proc.wait()
    return RunFolder(run_dir).checkpoints.resume_record()["step"]


def sampled_fermi_profile(rho_c, mu, t_f, n_blocks=20, samples=200, seed=1, layers=60, diameter=0.2, columns=4):
    """Occupancies drawn from a Fermi profile: each site of each layer is filled with
    probability ρ(z) independently in every sample; returns (profile, (rho_c, mu, t_f))."""
    rng = np.random.default_rng(seed)
    layer = np.arange(1, layers + 1)
    z = (layer - 0.5) * diameter
    p = fits.fermi(z, rho_c, mu, t_f)
    counts = rng.binomial(columns * samples, p, size=(n_blocks, layers)) / samples
    return profiles.from_blocks(counts, layer, diameter, columns, samples), (rho_c, mu, t_f)
