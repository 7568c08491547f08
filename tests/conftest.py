"""Shared fixtures: short real LAMMPS runs, made once per test session."""

import signal
import subprocess
import sys
import time

import pytest

from lmpgran.io.runfolder import RunFolder
from lmpgran.model.params import StatePoint
from lmpgran.run import runner

#: A short but real run: 100 discs, 30 vibration cycles (about 2 s of LAMMPS).
SHORT = {"cycles": 30, "transient_cycles": 10, "block_cycles": 5}


@pytest.fixture(scope="session")
def sine_run(tmp_path_factory):
    """A finished short sine run at Γ = 2 with a dump; returns (StatePoint, run folder)."""
    sp = StatePoint(gamma=2.0, **SHORT)
    run_dir = tmp_path_factory.mktemp("sine") / sp.run_id
    runner.run(sp, run_dir, dump_every=sp.sample_every, progress=False)
    return sp, run_dir


def kill_after_checkpoint(sp, run_dir, min_step, dump_every=500):
    """Run ``sp`` in another process (checkpoint every block) and ``kill -9`` it once a
    checkpoint at vibration step ≥ ``min_step`` is recorded; returns that checkpoint's step."""
    code = (f"from lmpgran.run import runner; from lmpgran.model.params import StatePoint; "
            f"runner.run(StatePoint.from_json({sp.canonical_json()!r}), {str(run_dir)!r}, checkpoint_every=1, "
            f"dump_every={dump_every!r}, progress=False)")
    proc = subprocess.Popen([sys.executable, "-c", code])
    deadline = time.time() + 120
    while time.time() < deadline:
        record = RunFolder(run_dir).read_checkpoint()
        if record and record["step"] >= min_step:
            break
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)  # a LIGGGHTS child dies with it (PR_SET_PDEATHSIG)
    proc.wait()
    return RunFolder(run_dir).read_checkpoint()["step"]
