"""Shared fixtures: short real LAMMPS runs, made once per test session (helpers: tests/helpers.py)."""

import pytest
from helpers import SHORT

from lmpgran.driver import runner
from lmpgran.driver.options import RunOptions
from lmpgran.model.params import StatePoint


@pytest.fixture(scope="session")
def sine_run(tmp_path_factory):
    """A finished short sine run at Γ = 2 with a dump; returns (StatePoint, run folder)."""
    sp = StatePoint(gamma=2.0, **SHORT)
    run_dir = tmp_path_factory.mktemp("sine") / sp.run_id
    runner.run(sp, run_dir, RunOptions(dump_every=sp.sample_every), progress=False)
    return sp, run_dir
