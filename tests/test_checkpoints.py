"""A run folder keeps its latest checkpoint and the one before it, each checked against its recorded size and
SHA-256 (no engine runs here: restart files are bytes of our own; the real runs are in test_resume.py and
test_faults.py)."""

from __future__ import annotations

import json

import pytest

from lmpgran.driver import damage
from lmpgran.io import checkpoints, runfolder
from lmpgran.io.runfolder import RunFolder


def _checkpoint(folder, step, payload=None):
    """A restart file of ``step`` (bytes that differ per step) and its record, as the runner writes them."""
    folder.file(folder.restart_name(step)).write_bytes(payload or f"restart of step {step}\n".encode() * 100)
    folder.checkpoints.record({"run_id": "r", "step": step, "cycles": step / 100, "restart": folder.restart_name(step),
                             "offsets": {"com.txt": step}})


@pytest.fixture
def folder(tmp_path):
    made = RunFolder(tmp_path / "run")
    made.path.mkdir()
    return made


def _restarts(folder):
    return sorted(step for _path, step in folder.checkpoints.restart_files())


def test_two_checkpoints_are_kept_with_their_sizes_and_digests(folder):
    for step in (100, 200, 300):
        _checkpoint(folder, step)
    assert _restarts(folder) == [200, 300]  # at most two restart files
    latest, previous = folder.checkpoints.found()
    assert (latest.step, previous.step) == (300, 200) and latest.intact and previous.intact
    assert latest.record["restart_bytes"] == folder.file("restart.300.bin").stat().st_size
    assert latest.record["restart_sha256"] == checkpoints.sha256(folder.file("restart.300.bin"))
    assert json.loads(folder.file(RunFolder.PREVIOUS_CHECKPOINT).read_text())["step"] == 200
    assert folder.checkpoints.resume_record()["step"] == 300 and folder.record_damage() is None
    folder.checkpoints.clear()
    assert folder.checkpoints.found() == [] and _restarts(folder) == []


def test_a_truncated_latest_restart_file_falls_back_to_the_previous_checkpoint(folder):
    _checkpoint(folder, 100)
    _checkpoint(folder, 200)
    restart = folder.file("restart.200.bin")
    restart.write_bytes(restart.read_bytes()[:-10])  # cut short
    latest, previous = folder.checkpoints.found()
    assert f"{restart}: {restart.stat().st_size} bytes, but {restart.stat().st_size + 10} were recorded" == latest.problem
    assert checkpoints.falls_back(folder.checkpoints.found()) and previous.intact
    assert folder.record_damage() is None and folder.checkpoints.resume_record()["step"] == 100  # not damage: it resumes
    note = damage.fallback_note(folder)
    assert note.startswith(f"checkpoint at step 200 damaged ({restart}: ") and note.endswith("resumes from step 100 (cycle 1)")
    moved = folder.checkpoints.fall_back("20250101T000000Z")
    assert sorted(p.name for p in moved) == ["checkpoint.json.damaged-20250101T000000Z",
                                             "restart.200.bin.damaged-20250101T000000Z"]
    assert all(p.exists() for p in moved)  # kept aside, never deleted
    [only] = folder.checkpoints.found()
    assert only.step == 100 and only.intact and not folder.file(RunFolder.PREVIOUS_CHECKPOINT).exists()
    _checkpoint(folder, 200)  # the resumed run writes it again
    assert [c.step for c in folder.checkpoints.found()] == [200, 100] and _restarts(folder) == [100, 200]
    assert all(p.exists() for p in moved)  # the aside files are not restart files: never cleaned up


def test_a_restart_file_of_the_recorded_size_with_other_bytes_is_damaged(folder):
    _checkpoint(folder, 100)
    _checkpoint(folder, 200)
    restart = folder.file("restart.200.bin")
    restart.write_bytes(b"X" * restart.stat().st_size)
    assert folder.checkpoints.found()[0].problem == f"{restart}: its SHA-256 is not the one recorded"


@pytest.mark.parametrize("text", ["{ not json", "[1, 2]", '{"step": "two"}'])
def test_a_damaged_latest_record_falls_back_to_the_previous_checkpoint(folder, text):
    _checkpoint(folder, 100)
    _checkpoint(folder, 200)
    folder.file(RunFolder.CHECKPOINT).write_text(text)
    latest, previous = folder.checkpoints.found()
    assert latest.record is None and latest.problem.startswith(f"{folder.file(RunFolder.CHECKPOINT)}: not ")
    assert latest.name() == "the latest checkpoint" and previous.intact
    assert folder.record_damage() is None and folder.checkpoints.resume_record()["step"] == 100
    moved = folder.checkpoints.fall_back("T")
    assert [p.name for p in moved] == ["checkpoint.json.damaged-T"] and moved[0].read_text() == text
    assert folder.checkpoints.resume_record()["step"] == 100


def test_both_checkpoints_damaged_damage_the_folder(folder):
    _checkpoint(folder, 100)
    _checkpoint(folder, 200)
    folder.file("restart.200.bin").write_bytes(b"")
    folder.file("restart.100.bin").unlink()
    problem = folder.record_damage()
    assert "restart.200.bin: 0 bytes" in problem and "the checkpoint before it: " in problem
    assert "names 'restart.100.bin', which is not there" in problem
    assert folder.state() == runfolder.RunState.DAMAGED and folder.checkpoints.resume_record() is None
    assert damage.fallback_note(folder) is None


def test_a_record_written_before_digests_were_recorded_is_checked_for_its_file_only(folder):
    folder.file("restart.100.bin").write_bytes(b"old")
    folder.write_text(RunFolder.CHECKPOINT, json.dumps({"step": 100, "restart": "restart.100.bin", "offsets": {}}))
    [old] = folder.checkpoints.found()
    assert old.intact and folder.checkpoints.resume_record()["step"] == 100
    folder.file("restart.100.bin").unlink()
    assert "which is not there" in folder.record_damage()


def test_a_record_naming_another_file_is_damaged(folder):
    folder.file("restart.100.bin").write_bytes(b"x")
    folder.write_text(RunFolder.CHECKPOINT, json.dumps({"step": 100, "restart": "../restart.100.bin"}))
    assert "names '../restart.100.bin', not 'restart.100.bin'" in folder.record_damage()
