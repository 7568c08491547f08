"""Shared fixtures: short real LAMMPS runs, made once per test session."""

import pytest

from lmpgran import runner
from lmpgran.params import StatePoint

#: A short but real run: 100 discs, 30 vibration cycles (about 2 s of LAMMPS).
SHORT = {"cycles": 30, "transient_cycles": 10, "block_cycles": 5}


@pytest.fixture(scope="session")
def sine_run(tmp_path_factory):
    """A finished short sine run at Γ = 2 with a dump; returns (StatePoint, run folder)."""
    sp = StatePoint(gamma=2.0, **SHORT)
    run_dir = tmp_path_factory.mktemp("sine") / sp.run_id
    runner.run(sp, run_dir, dump_every=sp.sample_every, progress=False)
    return sp, run_dir
