"""Runs that stop when converged: the first block at or below the target, max_cycles otherwise, and
extensions that repeat an uninterrupted run of the same length."""

import json
import signal
import subprocess
import sys
import time

import pytest
from helpers import SHORT

from lmpgran.analysis import convergence
from lmpgran.driver import runner
from lmpgran.driver.options import RunOptions
from lmpgran.io import runfolder
from lmpgran.io.runfolder import RunFolder
from lmpgran.model import runlength
from lmpgran.model.params import StatePoint

BASE = dict(SHORT, gamma=2.5)  # 30 cycles, 10 of them transient, blocks of 5: 4 sampling blocks


def data(path):
    return [ln for ln in path.read_text().splitlines() if not ln.startswith("#")]


@pytest.mark.slow
def test_a_run_stops_at_the_first_block_at_or_below_its_target(tmp_path):
    sp = StatePoint(**BASE, target_error=0.06, max_cycles=150)
    manifest = runner.run(sp, tmp_path / "run", progress=False)
    done = manifest.convergence
    assert done["converged"] and done["relative_error"] <= 0.06
    errors = [convergence.progress(tmp_path / "run", b).relative for b in range(sp.n_blocks, done["blocks"] + 1)]
    assert errors[-1] == pytest.approx(done["relative_error"])
    assert all(e > 0.06 for e in errors[:-1])  # no earlier block (after the minimum cycles) was good enough
    assert manifest.vibration["blocks"] == done["blocks"] >= sp.n_blocks
    assert list((tmp_path / "run").glob("restart.*.bin"))  # kept: the run may be extended later


@pytest.mark.slow
def test_a_run_that_cannot_reach_its_target_stops_at_max_cycles_and_says_so(tmp_path):
    from lmpgran import report

    sp = StatePoint(**BASE, target_error=0.001, max_cycles=40)
    manifest = runner.run(sp, tmp_path / "run", progress=False)
    assert not manifest.convergence["converged"]
    assert manifest.vibration["cycles"] == pytest.approx(40)
    summary = report.analyse_run(tmp_path / "run").summary
    assert summary.convergence.not_converged and summary.cycles_run == pytest.approx(40) and summary.blocks == 6
    row = summary.row()
    assert row["not converged"] and row["cycles run"] == pytest.approx(40) and row["blocks"] == 6
    # the drift test of the last check, and of the finished run: the same blocks, the same verdict
    assert manifest.convergence["drifting"] is summary.stationarity.drifting is row["drifting"]


@pytest.mark.slow
def test_a_sweep_run_that_ran_past_its_cycles_is_finished_to_status_and_reused_by_the_next_sweep(tmp_path, capsys):
    # the folder's statepoint.json has no target_error: its outputs (6 blocks, not the 4 of its cycles) are checked
    # against the blocks its manifest records, so it is neither "damaged" to status nor set aside and rerun
    from lmpgran import cli
    from lmpgran.driver import damage, sweep

    spec = sweep.SweepSpec("past", {**BASE, "target_error": 0.001, "max_cycles": 40}, {"gamma": [2.5]})
    first = sweep.run_sweep(spec, tmp_path, executor=sweep.LocalPool(1), progress=False)
    run_dir = first[0].run_dir
    manifest = RunFolder(run_dir).manifest()
    assert manifest.vibration["blocks"] == 6 > first[0].statepoint.n_blocks
    assert damage.folder_damage(RunFolder(run_dir)) is None
    assert cli.main(["status", str(tmp_path / "past")]) == 0
    assert "1 finished" in capsys.readouterr().out
    again = sweep.run_sweep(spec, tmp_path, executor=sweep.LocalPool(1), progress=False)
    assert again[0].status == "reused" and not list((tmp_path / "past").glob("*.damaged-*"))
    assert RunFolder(run_dir).manifest().attempts == manifest.attempts


def _run_in_child(sp, run_dir):
    code = (f"import json; from lmpgran.driver import runner; from lmpgran.driver.options import RunOptions; "
            f"from lmpgran.model.params import StatePoint; "
            f"runner.run(StatePoint.from_dict(json.loads({json.dumps(sp.to_dict())!r})), {str(run_dir)!r}, "
            f"RunOptions(reuse=True), progress=False)")
    return subprocess.Popen([sys.executable, "-c", code])


@pytest.mark.slow
def test_an_extension_killed_and_resumed_equals_an_uninterrupted_run(tmp_path):
    run_dir = tmp_path / "run"
    first = runner.run(StatePoint(**BASE, target_error=0.06, max_cycles=150), run_dir, progress=False)
    start = first.convergence["steps"]
    tighter = StatePoint(**BASE, target_error=0.001, max_cycles=first.vibration["cycles"] + 25)
    assert tighter.run_id == first.run_id  # run controls are not part of the run id
    child = _run_in_child(tighter, run_dir)
    deadline = time.time() + 120
    while time.time() < deadline:
        record = RunFolder(run_dir).checkpoints.resume_record()
        if record and record["step"] >= start + 2 * tighter.block_steps:
            break
        time.sleep(0.01)
    child.send_signal(signal.SIGKILL)
    child.wait()
    assert RunFolder(run_dir).state() == runfolder.RunState.INTERRUPTED
    manifest = runner.run(tighter, run_dir, RunOptions(reuse=True), progress=False)
    steps = [a.resumed_from_step for a in manifest.attempts]
    assert steps[0] == 0 and steps[1] == start and steps[2] > start  # extended, then resumed: never rerun
    assert manifest.vibration["cycles"] == pytest.approx(tighter.max_cycles)
    reference = tmp_path / "reference"
    runner.run(tighter.at_length(tighter.max_cycles), reference, RunOptions(checkpoint_every=1), progress=False)
    for name in ("layers_mean.txt", "layers_floor.txt", "layers_lowest.txt", "com.txt"):
        assert data(run_dir / name) == data(reference / name), name


@pytest.mark.slow
def test_a_finished_run_is_reused_when_it_meets_the_target_and_extended_when_not(tmp_path):
    sp = StatePoint(**BASE, target_error=0.5)
    first = runner.run(sp, tmp_path / "run", progress=False)
    assert first.convergence["converged"]
    assert runner.run(sp, tmp_path / "run", RunOptions(reuse=True), progress=False).reused
    assert runlength.satisfies(first, StatePoint(**BASE, target_error=0.9))
    assert not runlength.satisfies(first, StatePoint(**BASE, target_error=first.convergence["relative_error"] / 2))


@pytest.mark.parametrize("args, key", [
    (["--target-error", "0"], "target_error"),
    (["--target-error", "1"], "target_error"),
    (["--target-error", "-0.1"], "target_error"),
    (["--target-error", "0.05", "--max-cycles", "10"], "max_cycles"),
    (["--max-cycles", "400"], "max_cycles"),
])
def test_bad_run_controls_are_one_line_errors(tmp_path, args, key):
    done = subprocess.run([sys.executable, "-m", "lmpgran", "run", "--cycles", "60", *args, "-o", "out"],
                          capture_output=True, text=True, cwd=tmp_path, timeout=120, check=False)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"lmpgran: error: {key} = "), lines
    assert not (tmp_path / "out").exists()


def test_run_controls_leave_the_run_id_alone():
    assert StatePoint(gamma=2.0, target_error=0.03).run_id == StatePoint(gamma=2.0).run_id
    assert StatePoint(engine="liggghts", target_error=0.03).run_id == StatePoint(engine="liggghts").run_id


def _stopping_study():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "docs" / "stopping.py"
    spec = importlib.util.spec_from_file_location("stopping_study", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_stopping_at_the_target_keeps_t_f_unbiased_and_its_intervals_honest_after_8_blocks():
    """Synthetic runs (known Fermi truth) stopped by the rule: from 8 blocks on it covers as a fixed-length run
    does; stopping from 3 blocks on favours the runs whose error came out small (docs/stopping.md)."""
    study = _stopping_study()
    _name, truth = study.cases()[0]
    rows = {row["minimum"]: row for row in study.study_case(truth, trials=200, max_blocks=30, seed=20261222)}
    assert rows[8]["not converged"] == 0
    assert abs(rows[8]["bias"]) <= 0.02
    assert 0.60 <= rows[8]["coverage"] <= 0.76
    assert rows[3]["coverage"] < rows[8]["coverage"] - 0.05
