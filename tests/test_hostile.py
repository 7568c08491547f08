"""Nobody else in: no spec or StatePoint value can make lmpgran write outside its folders or put
commands of its own into an input; what lmpgran writes is writable by its owner only."""

from __future__ import annotations

import dataclasses
import stat

import pytest

from lmpgran import engines
from lmpgran.driver import specs
from lmpgran.errors import ParameterError
from lmpgran.io.runfolder import RunFolder, SweepFolder
from lmpgran.model.params import StatePoint

HOSTILE = ["../../outside", "/etc/passwd", "a\nshell rm -rf /", "sine\nshell touch pwned", "${x}", "$(rm -rf /)",
           "lammps; shell id", "hertz # comment", "", " sine", "sine ", "../x", "x/../../y"]
STRING_FIELDS = [f.name for f in dataclasses.fields(StatePoint) if f.type in ("str", str)]


@pytest.mark.parametrize("field", STRING_FIELDS)
@pytest.mark.parametrize("value", HOSTILE)
def test_hostile_strings_in_string_parameters_are_refused(field, value):
    with pytest.raises(ParameterError, match=f"^{field} = "):
        StatePoint(**{field: value})


@pytest.mark.parametrize("value", HOSTILE + ["..", ".hidden", "a" * 101])
def test_a_sweep_name_cannot_climb_out_of_the_root(value):
    with pytest.raises(ParameterError, match="^name = "):
        specs.parse_spec({"name": value, "base": {"cycles": 30, "transient_cycles": 10, "block_cycles": 5}})


@pytest.mark.parametrize("table", ["base", "grid", "zip"])
@pytest.mark.parametrize("key", ["shell", "../x", "gamma\nshell id", "__class__", "run_id"])
def test_spec_keys_must_be_parameters(table, key):
    value = 2.0 if table == "base" else [2.0]
    with pytest.raises(ParameterError):
        specs.parse_spec({"name": "x", table: {key: value}})


def test_every_rendered_command_comes_from_the_template():
    """Whatever the (valid) parameters, the input holds only lines the template writes: no value
    can end a line early, so the command words of every line are the same for two different beds."""
    def commands(sp):
        return [line.split()[0] for line in engines.render_input(sp).splitlines() if line and not line.startswith("#")]

    assert commands(StatePoint()) == commands(StatePoint(gamma=3.7, damping=123.4, seed=98765, diameter=0.31))


def test_what_lmpgran_writes_is_writable_by_its_owner_only(tmp_path):
    import os

    old = os.umask(0o000)  # even with a permissive umask
    try:
        folder = RunFolder(tmp_path / "runs" / "x" / StatePoint().run_id)
        with folder.lock():
            folder.write_statepoint(StatePoint())
        SweepFolder(tmp_path / "runs" / "x").write_record({"name": "x", "run_ids": []})
    finally:
        os.umask(old)
    for path in (folder.path, folder.file(RunFolder.STATEPOINT), tmp_path / "runs" / "x" / SweepFolder.RECORD):
        assert not stat.S_IMODE(path.stat().st_mode) & 0o022, path
