"""The manifest: a frozen record with its schema version, written whole by the run folder under its lock; manifests
in the first format (no schema version) still read, and their folders are reused and resume."""

from __future__ import annotations

import dataclasses
import fcntl
import json
import shutil
from pathlib import Path

import pytest
from helpers import SHORT, kill_after_checkpoint

from lmpgran.driver import runner
from lmpgran.driver.options import RunOptions
from lmpgran.io import manifest as manifests
from lmpgran.io.runfolder import Manifest, RunFolder, RunState
from lmpgran.model.params import StatePoint

#: A finished run's records written before manifests recorded their schema version (tests/data/README.md).
V1_FOLDER = Path(__file__).parent / "data" / "run_folder_v1" / "ca43bc832d861944"


@pytest.fixture
def v1_folder(tmp_path):
    return RunFolder(shutil.copytree(V1_FOLDER, tmp_path / V1_FOLDER.name))


def test_a_manifest_in_the_first_format_reads(v1_folder):
    written = json.loads(v1_folder.file(RunFolder.MANIFEST).read_text())
    manifest = v1_folder.manifest()
    assert manifest.schema_version == 1 and "schema_version" not in written
    assert manifest.status == RunState.FINISHED and manifest.is_finished and manifest.run_id == v1_folder.name
    assert manifest.engine == "lammps" and manifest.engine_info["processes"] == 1
    [attempt] = manifest.attempts
    assert attempt.status == RunState.FINISHED and attempt.resumed_from_step == 0
    assert attempt.wall_s == manifest.wall_s == written["timings"]["wall_s"]
    assert manifest.vibration["blocks"] == 4 and manifest.outputs[0] == RunFolder.CHECKPOINT
    assert manifest.extra == {} and attempt.extra == {}  # every field of the first format is known
    assert v1_folder.state() == RunState.FINISHED and v1_folder.record_damage() is None  # the StatePoint hashes to it
    assert v1_folder.statepoint().run_id == v1_folder.name  # run ids did not change
    assert manifest.to_dict() == {**written, "schema_version": manifests.SCHEMA_VERSION}  # nothing lost


def test_a_finished_folder_in_the_first_format_is_reused(v1_folder):
    before = v1_folder.file(RunFolder.MANIFEST).read_bytes()
    manifest = runner.run(v1_folder.statepoint(), v1_folder.path, RunOptions(reuse=True), progress=False)
    assert manifest.reused and manifest.is_finished and len(manifest.attempts) == 1
    assert v1_folder.file(RunFolder.MANIFEST).read_bytes() == before  # not run, not rewritten


def test_the_manifest_is_frozen_and_written_only_under_the_lock(tmp_path):
    folder = RunFolder(tmp_path / "run")
    pending = Manifest(RunState.PENDING, run_id="r")
    with pytest.raises(dataclasses.FrozenInstanceError):
        pending.status = RunState.RUNNING
    with pytest.raises(RuntimeError, match="without the folder's lock"):
        folder.write_manifest(pending)
    assert not folder.file(RunFolder.MANIFEST).exists()
    with folder.lock():
        folder.write_manifest(pending)
    written = json.loads(folder.file(RunFolder.MANIFEST).read_text())
    assert written == {"status": "pending", "run_id": "r", "schema_version": manifests.SCHEMA_VERSION}
    assert not list(folder.path.glob(".*.tmp"))  # through a temporary file and a rename
    # a change takes the lock for itself; with the lock held elsewhere it changes nothing
    changed = folder.update_manifest(lambda m: m.replace(status=RunState.FAILED, error="killed"))
    assert changed.status == RunState.FAILED and folder.manifest() == changed
    with open(folder.file(RunFolder.LOCK)) as other:  # another open file: as another process would hold it
        fcntl.flock(other.fileno(), fcntl.LOCK_EX)
        assert folder.update_manifest(lambda m: m.replace(error="other")).error == "killed"
    assert folder.manifest().error == "killed"


def test_what_a_manifest_holds_beyond_its_fields_is_kept(tmp_path):
    folder = RunFolder(tmp_path / "run")
    folder.path.mkdir()
    folder.file(RunFolder.MANIFEST).write_text(json.dumps({
        "status": "running", "run_id": "r", "engine": "liggghts", "liggghts": {"version": "3.8.0"},
        "note": "by hand", "attempts": [{"started": "t", "resumed_from_step": 0, "nodes": 2}]}))
    manifest = folder.manifest()
    assert manifest.engine_info == {"version": "3.8.0"} and manifest.extra == {"note": "by hand"}
    assert manifest.attempts[0].extra == {"nodes": 2}
    closed = manifest.closed(RunState.FAILED, "t2", error="boom")
    assert closed.to_dict()["attempts"] == [{"started": "t", "resumed_from_step": 0, "ended": "t2", "status": "failed",
                                            "error": "boom", "nodes": 2}]
    assert closed.to_dict()["liggghts"] == {"version": "3.8.0"} and closed.to_dict()["note"] == "by hand"
    assert closed.error == "boom" and closed.finished == "t2" and manifest.error is None  # a new record


@pytest.mark.parametrize(("text", "problem"), [
    ('{"status": "done"}', "status 'done' is not one of pending, running, finished, failed"),
    ('{"status": "running", "attempts": 3}', "attempts is not a list of objects"),
    ('["running"]', "not a JSON object"),
    ('{"status": "runn', "not JSON ("),
])
def test_a_damaged_manifest_is_said_in_one_line_naming_it(tmp_path, text, problem):
    folder = RunFolder(tmp_path / "run")
    folder.path.mkdir()
    folder.file(RunFolder.MANIFEST).write_text(text)
    assert folder.record_damage().startswith(f"{folder.file(RunFolder.MANIFEST)}: {problem}")
    assert folder.state() == RunState.DAMAGED and folder.manifest() is None


def test_states_are_written_and_shown_as_their_words():
    assert json.dumps({"status": RunState.FINISHED}) == '{"status": "finished"}'
    assert f"{RunState.INTERRUPTED:13s}|" == "interrupted  |" and RunState("failed") is RunState.FAILED
    assert [s.recorded for s in RunState] == [True, True, True, True, False, False]


@pytest.mark.slow
def test_a_killed_run_whose_manifest_is_in_the_first_format_resumes(tmp_path):
    """A run folder written before manifests had a schema version (the manifest rewritten in that format) resumes
    from its checkpoint and keeps its first attempt."""
    sp = StatePoint(**{**SHORT, "cycles": 40})
    cut = tmp_path / sp.run_id
    step = kill_after_checkpoint(sp, cut, 2 * sp.block_steps)
    folder = RunFolder(cut)
    v1 = {k: v for k, v in json.loads(folder.file(RunFolder.MANIFEST).read_text()).items() if k != "schema_version"}
    folder.file(RunFolder.MANIFEST).write_text(json.dumps(v1, indent=2) + "\n")
    assert folder.manifest().schema_version == 1 and folder.state() == RunState.INTERRUPTED
    manifest = runner.run(sp, cut, RunOptions(dump_every=500, checkpoint_every=1, reuse=True), progress=False)
    assert manifest.is_finished and not manifest.reused and manifest.schema_version == manifests.SCHEMA_VERSION
    assert [a.resumed_from_step for a in manifest.attempts] == [0, step]
    assert manifest.attempts[0].started == v1["attempts"][0]["started"] == manifest.started
    again = runner.run(sp, cut, RunOptions(dump_every=500, checkpoint_every=1, reuse=True), progress=False)
    assert again.reused and again == manifest
