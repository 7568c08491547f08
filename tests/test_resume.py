"""Sweeps that survive: locks, checkpoints, kill -9 and resume, two sweeps at once, Dask, failures."""

import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
from helpers import SHORT, kill_after_checkpoint

from lmpgran import cli, engines
from lmpgran.analysis import profiles
from lmpgran.driver import runner, sweep
from lmpgran.driver.options import RunOptions
from lmpgran.engines import render
from lmpgran.io import runfolder
from lmpgran.io.runfolder import RunFolder
from lmpgran.model.params import StatePoint

#: Four short runs (about 2-3 s each), a checkpoint every block.
SPEC = {"name": "kill", "base": {**SHORT, "cycles": 40}, "grid": {"gamma": [2.0, 2.5, 3.0, 3.5]}}


def _write_spec(path, spec):
    lines = [f'name = "{spec["name"]}"', "[base]"]
    lines += [f"{k} = {v!r}" if not isinstance(v, str) else f'{k} = "{v}"' for k, v in spec["base"].items()]
    lines += ["[grid]"] + [f"{k} = {v!r}" for k, v in spec["grid"].items()]
    path.write_text("\n".join(lines) + "\n")
    return path


def _sweep_process(spec_path, root, workers=1):
    return subprocess.Popen([sys.executable, "-m", "lmpgran", "sweep", str(spec_path), "--root", str(root), "-q",
                             "--workers", str(workers), "--checkpoint-every", "1"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)


def test_checkpoints_are_whole_cycles_and_resume_input_continues():
    sp = StatePoint(**SHORT)
    segs = render.segments(sp, checkpoint_every=1)
    assert [s.start for s in segs] == [i * sp.block_steps for i in range(len(segs))]
    assert all(s.start % sp.steps_per_cycle == 0 for s in segs)  # wiggle's phase restarts on whole cycles
    assert sum(s.checkpoint for s in segs) == len(segs) - 1
    resumed = engines.render_input(sp, checkpoint_every=1, resume_step=3 * sp.block_steps)
    assert f"read_restart    restart.{3 * sp.block_steps}.bin" in resumed and "create_atoms" not in resumed
    assert "append layers_mean.txt" in resumed and "relax_halt" not in resumed
    # a stopped run checkpoints at the block it reached, off the grid of checkpoint_every: it resumes there
    assert f"read_restart    restart.{sp.block_steps}.bin" in engines.render_input(sp, checkpoint_every=2,
                                                                                    resume_step=sp.block_steps)
    for step in (sp.block_steps // 2, 0):  # inside a block, or before the vibration: no restart file is there
        with pytest.raises(ValueError, match="resume_step"):
            engines.render_input(sp, checkpoint_every=2, resume_step=step)
    with pytest.raises(ValueError, match="resume_step"):
        engines.render_input(sp, checkpoint_every=None, resume_step=sp.block_steps)
    # every block a segment of its own, whatever checkpoint_every: a resume at any block repeats the run
    assert [s.start for s in render.segments(sp, checkpoint_every=3)] == [s.start for s in segs]


@pytest.mark.slow
@pytest.mark.parametrize("waveform", ["sine", "triangle"])
def test_killed_run_resumes_from_its_checkpoint(tmp_path, waveform):
    """kill -9 after a checkpoint; the next attempt resumes there and repeats the uninterrupted run."""
    sp = StatePoint(waveform=waveform, **{**SHORT, "cycles": 40})
    full = tmp_path / "full"
    runner.run(sp, full, RunOptions(dump_every=500, checkpoint_every=1), progress=False)
    cut = tmp_path / "cut"
    kill_after_checkpoint(sp, cut, 3 * sp.block_steps)
    assert RunFolder(cut).state() == runfolder.RunState.INTERRUPTED  # manifest says running, nobody holds the lock
    step = RunFolder(cut).checkpoints.resume_record()["step"]
    manifest = runner.run(sp, cut, RunOptions(dump_every=500, checkpoint_every=1), progress=False)
    assert manifest.status == "finished"
    assert [a.resumed_from_step for a in manifest.attempts] == [0, step]
    assert not list(cut.glob("restart.*.bin")) and not (cut / "checkpoint.json").exists()
    a, b = profiles.load_run(full), profiles.load_run(cut)
    assert a.n_blocks == b.n_blocks == sp.n_blocks
    # every sample and dump frame once, in order, none lost or doubled at the cut
    steps = lambda p: [int(ln.split()[0]) for ln in p.read_text().splitlines() if ln and not ln.startswith("#")]
    assert steps(full / "com.txt") == steps(cut / "com.txt")
    frames = lambda p: p.read_text().count("ITEM: TIMESTEP")
    assert frames(full / "dump.lammpstrj") == frames(cut / "dump.lammpstrj")
    # one process, same seed: the resumed run repeats the uninterrupted one bit for bit
    assert (full / "dump.lammpstrj").read_bytes() == (cut / "dump.lammpstrj").read_bytes()
    data = lambda p: [ln for ln in p.read_text().splitlines() if not ln.startswith("#")]
    for name in ("layers_mean.txt", "layers_floor.txt", "layers_lowest.txt", "com.txt"):
        assert data(full / name) == data(cut / name), name
    np.testing.assert_array_equal(a.occupancy_blocks, b.occupancy_blocks)


@pytest.mark.slow
def test_a_checkpoint_of_a_template_text_with_the_same_commands_resumes(tmp_path):
    """A run folder checkpointed under another text of the template, which wrote the same commands, resumes;
    under a template that wrote other commands it starts anew."""
    sp = StatePoint(**{**SHORT, "cycles": 40})
    engine = engines.get(sp.engine)
    for name, sha, resumes in (("same", engine.same_commands_templates[0], True), ("other", "0" * 64, False)):
        cut = tmp_path / name
        step = kill_after_checkpoint(sp, cut, 2 * sp.block_steps)
        for record in cut.glob("checkpoint*.json"):
            record.write_text(record.read_text().replace(engine.template_hash(), sha))
        manifest = runner.run(sp, cut, RunOptions(dump_every=500, checkpoint_every=1), progress=False)
        assert manifest.status == "finished"
        assert [a.resumed_from_step for a in manifest.attempts] == [0, step if resumes else 0], name


@pytest.fixture(scope="module")
def uninterrupted_sine(tmp_path_factory):
    """A sine run of 40 cycles with a checkpoint every block, run through: (StatePoint, folder)."""
    sp = StatePoint(**{**SHORT, "cycles": 40})
    full = tmp_path_factory.mktemp("uninterrupted") / "full"
    runner.run(sp, full, RunOptions(dump_every=500, checkpoint_every=1), progress=False)
    return sp, full


@pytest.mark.slow
@pytest.mark.parametrize("damaged", ["restart file cut", "record not JSON"])
def test_a_damaged_latest_checkpoint_resumes_from_the_one_before_it(tmp_path, uninterrupted_sine, damaged, caplog):
    """kill -9 after ≥ 3 checkpoints, damage the latest one: the next attempt resumes from the one before it
    (the sine floor's wiggle defined anew on that step) and repeats the uninterrupted run bit for bit."""
    sp, full = uninterrupted_sine
    cut = tmp_path / "cut"
    kill_after_checkpoint(sp, cut, 3 * sp.block_steps)
    latest, previous = RunFolder(cut).checkpoints.found()
    assert latest.intact and previous.intact and previous.step == latest.step - sp.block_steps
    assert sorted(p.name for p in cut.glob("restart.*.bin")) == sorted(
        RunFolder.restart_name(s) for s in (previous.step, latest.step))  # two restart files, no more
    if damaged == "restart file cut":
        restart = cut / RunFolder.restart_name(latest.step)
        os.truncate(restart, restart.stat().st_size // 2)
        what = f"checkpoint at step {latest.step} damaged ({restart}: {restart.stat().st_size} bytes, but "
    else:
        (cut / RunFolder.CHECKPOINT).write_text('{"step": 12')
        what = f"the latest checkpoint damaged ({cut / RunFolder.CHECKPOINT}: not JSON ("
    assert RunFolder(cut).state() == runfolder.RunState.INTERRUPTED and RunFolder(cut).record_damage() is None
    manifest = runner.run(sp, cut, RunOptions(dump_every=500, checkpoint_every=1), progress=False)
    [line] = [r.getMessage() for r in caplog.records if "damaged" in r.getMessage()]  # logged as a warning
    assert line.startswith(f"{sp.run_id}: {what}") and line.endswith(f"), resuming from step {previous.step}")
    assert manifest.status == "finished" and manifest.attempts[-1].checkpoint_damaged == line
    assert [a.resumed_from_step for a in manifest.attempts] == [0, previous.step]
    assert f"read_restart    restart.{previous.step}.bin" in (cut / "in.resume.lammps").read_text()
    aside = sorted(p.name for p in cut.glob("*.damaged-*"))  # kept in the folder, never deleted
    assert [n.split(".damaged-")[0] for n in aside] == (
        ["checkpoint.json", RunFolder.restart_name(latest.step)] if damaged == "restart file cut" else ["checkpoint.json"])
    assert (full / "dump.lammpstrj").read_bytes() == (cut / "dump.lammpstrj").read_bytes()
    data = lambda p: [ln for ln in p.read_text().splitlines() if not ln.startswith("#")]
    for name in ("layers_mean.txt", "layers_floor.txt", "layers_lowest.txt", "com.txt"):
        assert data(full / name) == data(cut / name), name


def test_lock_keeps_a_second_process_out(tmp_path):
    run_dir = tmp_path / "point"
    holder = subprocess.Popen([sys.executable, "-c", textwrap.dedent(f"""
        import time
        from lmpgran.io.runfolder import RunFolder
        with RunFolder({str(run_dir)!r}).lock():
            print("locked", flush=True)
            time.sleep(30)
    """)], stdout=subprocess.PIPE, text=True)
    assert holder.stdout.readline().strip() == "locked"
    with pytest.raises(runfolder.RunLockedError, match=f"pid {holder.pid}"), RunFolder(run_dir).lock():
        pass
    assert RunFolder(run_dir).lock_holder()["pid"] == holder.pid
    holder.send_signal(signal.SIGKILL)  # a killed holder leaves a stale lock file, which is taken over
    holder.wait()
    assert RunFolder(run_dir).lock_holder() is None
    with RunFolder(run_dir).lock() as taken:
        assert taken["stale"]["pid"] == holder.pid


@pytest.mark.slow
def test_sweep_killed_midway_resumes(tmp_path):
    """SIGKILL a sweep after its first run finished and while the second is midway, start it again."""
    spec_path = _write_spec(tmp_path / "kill.toml", SPEC)
    root = tmp_path / "runs"
    points = sweep.parse_spec(SPEC).statepoints()
    dirs = [root / "kill" / sp.run_id for sp in points]
    proc = _sweep_process(spec_path, root, workers=1)
    deadline = time.time() + 180
    while time.time() < deadline:
        done = [d for d in dirs if RunFolder(d).is_finished()]
        midway = [d for d in dirs if d not in done  # a run that just finished may not have cleared its checkpoints yet
                  and (RunFolder(d).checkpoints.resume_record() or {}).get("step", 0) >= 2 * points[0].block_steps]
        if done and midway:
            break
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its pool's workers, as a batch system kills a job
    proc.wait()
    deadline = time.time() + 30
    while any(RunFolder(d).lock_holder() for d in dirs) and time.time() < deadline:
        time.sleep(0.1)
    before = {d.name: RunFolder(d).state() for d in dirs}
    interrupted = [d for d in dirs if before[d.name] == runfolder.RunState.INTERRUPTED]
    finished_first = [d for d in dirs if before[d.name] == runfolder.RunState.FINISHED]
    assert finished_first and interrupted, before
    checkpoint_steps = {d.name: RunFolder(d).checkpoints.resume_record()["step"] for d in interrupted if RunFolder(d).checkpoints.resume_record()}
    assert checkpoint_steps

    again = subprocess.run([sys.executable, "-m", "lmpgran", "sweep", str(spec_path), "--root", str(root), "-q",
                            "--workers", "2", "--checkpoint-every", "1"], capture_output=True, text=True, timeout=300,
                           check=False)
    assert again.returncode == 0, again.stdout + again.stderr
    for d in dirs:
        manifest = RunFolder(d).manifest()
        assert manifest.status == "finished"
        finished_attempts = [a for a in manifest.attempts if a.status == "finished"]
        assert len(finished_attempts) == 1, manifest.attempts  # finished exactly once
        if d in finished_first:
            assert len(manifest.attempts) == 1  # never touched again
        if d.name in checkpoint_steps:
            assert manifest.attempts[-1].resumed_from_step == checkpoint_steps[d.name]  # not rerun from zero

    # an uninterrupted sweep with the same seeds gives the same profiles
    clean = sweep.run_sweep(sweep.parse_spec(SPEC), tmp_path / "clean", RunOptions(checkpoint_every=1),
                            sweep.LocalPool(2), progress=False)
    for outcome, d in zip(clean, dirs):  # bit for bit: one process per run, same seeds, resumed or not
        np.testing.assert_array_equal(profiles.load_run(outcome.run_dir).occupancy_blocks,
                                      profiles.load_run(d).occupancy_blocks)


@pytest.mark.slow
def test_two_sweeps_over_one_folder_run_each_point_once(tmp_path):
    spec = {**SPEC, "name": "twice", "base": {**SHORT, "cycles": 20}}
    spec_path = _write_spec(tmp_path / "twice.toml", spec)
    root = tmp_path / "runs"
    first, second = _sweep_process(spec_path, root), _sweep_process(spec_path, root)
    out = [p.communicate(timeout=300)[0] for p in (first, second)]
    assert first.returncode == 0 and second.returncode == 0, out
    for sp in sweep.parse_spec(spec).statepoints():
        manifest = RunFolder(root / "twice" / sp.run_id).manifest()
        assert manifest.status == "finished"
        assert len(manifest.attempts) == 1, manifest.attempts
    # between them the two sweeps ran every point once, and each reports all four points
    ran = sum(int(o.split(" run,")[0].rsplit(" ", 1)[1]) for o in out)
    assert ran == 4, out


@pytest.mark.slow
def test_dask_local_cluster_matches_local_pool(tmp_path):
    import distributed  # noqa: F401 -- in the test extra: without it this fails, it does not skip
    spec = sweep.parse_spec({**SPEC, "name": "dask", "base": {**SHORT, "cycles": 20}, "grid": {"gamma": [2.0, 3.0]}})
    local = sweep.run_sweep(spec, tmp_path / "local", executor=sweep.LocalPool(2), progress=False)
    on_dask = sweep.run_sweep(spec, tmp_path / "dask", executor=sweep.DaskCluster("local", 2), progress=False)
    assert [o.status for o in on_dask] == ["finished", "finished"]
    for a, b in zip(local, on_dask):
        np.testing.assert_array_equal(profiles.load_run(a.run_dir).occupancy_blocks,
                                      profiles.load_run(b.run_dir).occupancy_blocks)


@pytest.mark.slow
def test_failed_point_is_recorded_and_retried_only_when_asked(tmp_path, capsys):
    # the second point cannot relax in the time it is given: LAMMPS stops it with an error
    spec = {"name": "fails", "base": {**SHORT, "cycles": 20, "relax_check_every": 100},
            "grid": {"relax_max_time": [2.0, 0.005]}}
    spec_path = _write_spec(tmp_path / "fails.toml", spec)
    root = tmp_path / "runs"
    args = ["sweep", str(spec_path), "--root", str(root), "-q", "--workers", "2", "--run-bars"]
    assert cli.main(args) == 1
    out = capsys.readouterr()
    assert "1 run, 0 resumed, 0 reused, 1 failed" in out.out and "bed not still" in out.err
    assert cli.main(["status", str(root / "fails")]) == 0
    status = capsys.readouterr().out
    assert "1 failed, 1 finished" in status and "bed not still" in status

    assert cli.main(args) == 1  # not retried by default
    assert "0 run, 0 resumed, 1 reused, 1 failed (1 earlier" in capsys.readouterr().out
    failed_dir = root / "fails" / sweep.parse_spec(spec).statepoints()[1].run_id
    assert len(RunFolder(failed_dir).manifest().attempts) == 1

    assert cli.main([*args, "--retry-failed"]) == 1
    assert "0 run, 0 resumed, 1 reused, 1 failed" in capsys.readouterr().out
    assert len(RunFolder(failed_dir).manifest().attempts) == 2


def test_status_lists_pending_points(tmp_path, capsys):
    spec = sweep.parse_spec({**SPEC, "name": "pending"})
    sweep.check_writable(tmp_path / "pending")
    sweep._record_sweep(spec, spec.statepoints(), tmp_path / "pending")
    assert cli.main(["status", str(tmp_path / "pending")]) == 0
    out = capsys.readouterr().out
    assert out.count("pending") >= 4 and "4 pending" in out
    assert cli.main(["status", str(tmp_path)]) == 2


@pytest.mark.slow
@pytest.mark.parametrize("waveform", ["sine", "triangle"])
def test_a_run_stopped_by_a_signal_checkpoints_where_it_stops_and_resumes_bit_for_bit(tmp_path, waveform):
    # the default grid checkpoints every 5 blocks (of 6 here: 1 of transient, 5 sampled); a stop between them writes a
    # checkpoint at the block it reached, and the resumed run is the uninterrupted one (the sine floor is defined anew
    # at every block).  The signal is sent as the sampling fixes open their files (the start of block 2), so it stops
    # the run at the end of block 2, 3 or 4: three blocks of margin before the grid's checkpoint, not a race with one
    sp = StatePoint(n_particles=400, columns=10, gamma=2.5, waveform=waveform, cycles=30, transient_cycles=5,
                    block_cycles=5)
    args = ["--n-particles", "400", "--columns", "10", "--gamma", "2.5", "--waveform", waveform, "--cycles", "30",
            "--transient-cycles", "5", "--block-cycles", "5", "-q"]
    cut = tmp_path / "cut"
    proc = subprocess.Popen([sys.executable, "-m", "lmpgran", "run", *args, "-o", str(cut)], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)
    layers = cut / "layers_mean.txt"
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None and not layers.exists():
        time.sleep(0.01)  # the transient is over: the sampling fixes are defined
    assert layers.exists() and proc.poll() is None, "the run ended (or took 300 s) before it sampled"
    os.killpg(proc.pid, signal.SIGINT)
    out, _ = proc.communicate(timeout=120)
    assert proc.returncode == 130 and "Traceback" not in out, out
    record = RunFolder(cut).checkpoints.resume_record()
    assert record is not None, f"no intact checkpoint: {RunFolder(cut).checkpoints.found()}\n{out}"
    step = record["step"]
    assert step % sp.block_steps == 0 and step > sp.transient_blocks * sp.block_steps
    assert step % (runner.CHECKPOINT_EVERY * sp.block_steps), "the stop fell on the checkpoint grid: nothing shown"
    assert RunFolder(cut).state() == runfolder.RunState.INTERRUPTED
    assert subprocess.run([sys.executable, "-m", "lmpgran", "run", *args, "-o", str(cut)], capture_output=True,
                          check=False).returncode == 0
    manifest = RunFolder(cut).manifest()
    assert [a.resumed_from_step for a in manifest.attempts] == [0, step]
    full = tmp_path / "full"
    runner.run(sp, full, progress=False)
    data = lambda path: [ln for ln in path.read_text().splitlines() if not ln.startswith("#")]  # a resumed file
    for name in ("layers_mean.txt", "layers_floor.txt", "com.txt"):  # repeats its header: the data lines
        assert data(cut / name) == data(full / name), name
