"""What a cluster does to a sweep, done for real to short LAMMPS sweeps: signals, a dying worker,
damaged run folders, a full disk.  Each test is a row of the fault table in docs/sweeps.md."""

from __future__ import annotations

import errno
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from lmpgran.analysis import profiles
from lmpgran.driver import runner
from lmpgran.driver.options import RunOptions
from lmpgran.io import checkpoints, runfolder
from lmpgran.io.runfolder import RunFolder, SweepFolder
from lmpgran.model.params import StatePoint

pytestmark = pytest.mark.slow

#: Four points of a small bed, about 3 s of LAMMPS each, a checkpoint every block.
SPEC = """name = "faults"
[base]
n_particles = 60
columns = 4
cycles = 80
transient_cycles = 10
block_cycles = 5
[grid]
gamma = [2.0, 2.5, 3.0, 3.5]
"""


def _spec(tmp_path):
    path = tmp_path / "faults.toml"
    path.write_text(SPEC)
    return path


def _command(tmp_path, root):
    return [sys.executable, "-m", "lmpgran", "sweep", str(_spec(tmp_path)), "--root", str(root), "--workers", "2",
            "--checkpoint-every", "1", "-q"]


def _sweep(tmp_path, root):
    """The sweep started in a session of its own (SIGINT at its default), as a user's terminal would."""
    return subprocess.Popen(_command(tmp_path, root), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)


def _run(command):
    return subprocess.run(command, capture_output=True, text=True, check=False, timeout=300)


def _wait_for_checkpoints(root, n=1, timeout=120):
    """Wait until ``n`` points hold a checkpoint (so a stop now has something to resume from)."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        folders = [p for p in (root / "faults").glob("*") if p.is_dir()]
        if sum(RunFolder(p).checkpoints.resume_record() is not None for p in folders) >= n:
            return
        time.sleep(0.1)
    raise AssertionError("no checkpoint was written")


def _profiles(root):
    return {p.name: profiles.load_run(p).occupancy_blocks for p in sorted((root / "faults").glob("*"))
            if RunFolder(p).is_finished() and ".damaged-" not in p.name}


@pytest.fixture(scope="module")
def uninterrupted_root(tmp_path_factory):
    """The same sweep, run through without a fault: its root folder."""
    tmp = tmp_path_factory.mktemp("uninterrupted")
    done = _run(_command(tmp, tmp / "runs"))
    assert done.returncode == 0 and "4 run," in done.stdout, done.stderr
    return tmp / "runs"


@pytest.fixture(scope="module")
def uninterrupted(uninterrupted_root):
    """The uninterrupted sweep's profiles (occupancy blocks per run id)."""
    return _profiles(uninterrupted_root)


@pytest.mark.parametrize(("signum", "to_group", "status"), [(signal.SIGINT, True, 130), (signal.SIGTERM, False, 143),
                                                            (signal.SIGINT, False, 130)],
                         ids=["SIGINT-group", "SIGTERM-parent", "SIGINT-parent"])
def test_a_signal_stops_the_sweep_cleanly_and_it_resumes(tmp_path, uninterrupted, signum, to_group, status):
    root = tmp_path / "runs"
    proc = _sweep(tmp_path, root)
    _wait_for_checkpoints(root)
    sent = time.monotonic()
    (os.killpg if to_group else os.kill)(proc.pid, signum)
    out, _ = proc.communicate(timeout=60)
    assert time.monotonic() - sent < 10
    assert proc.returncode == status, out
    assert "Traceback" not in out
    assert "resume with: python -m lmpgran sweep" in out
    assert "interrupted" in out and "resumes from cycle" in out
    assert _run(["pgrep", "-f", f"{root}"]).returncode == 1  # nothing of the sweep left running
    states = {RunFolder(p).state() for p in (root / "faults").glob("*")}
    assert runfolder.RunState.INTERRUPTED in states and runfolder.RunState.RUNNING not in states
    again = _run(_command(tmp_path, root))
    assert again.returncode == 0, again.stderr
    assert "resumed" in again.stdout
    resumed = _profiles(root)
    assert resumed.keys() == uninterrupted.keys()
    for run_id, blocks in resumed.items():
        np.testing.assert_array_equal(blocks, uninterrupted[run_id])  # bit for bit


def test_a_second_signal_stops_at_once_and_the_state_stays_consistent(tmp_path):
    root = tmp_path / "runs"
    proc = _sweep(tmp_path, root)
    _wait_for_checkpoints(root)
    os.killpg(proc.pid, signal.SIGINT)
    os.kill(proc.pid, signal.SIGINT)
    proc.communicate(timeout=30)
    assert proc.returncode == 130
    time.sleep(0.5)
    for folder in (RunFolder(p) for p in (root / "faults").glob("*")):
        assert folder.record_damage() is None and folder.lock_holder() is None


def test_a_worker_killed_midway_is_replaced_and_its_point_retried(tmp_path, uninterrupted):
    root = tmp_path / "runs"
    proc = _sweep(tmp_path, root)
    _wait_for_checkpoints(root)
    workers = [int(pid) for pid in _run(["pgrep", "-P", str(proc.pid)]).stdout.split()]
    busy = [pid for pid in workers if "spawn_main" in Path(f"/proc/{pid}/cmdline").read_text()]
    os.kill(busy[0], signal.SIGSEGV)
    out, _ = proc.communicate(timeout=180)
    assert proc.returncode == 0, out
    assert "worker lost" in out and "killed by SIGSEGV" in out
    assert "leaked semaphore" not in out and "resource_tracker" not in out, out  # the replaced worker left nothing
    assert "4 runs: 3 run, 1 resumed" in out or "4 runs: 4 run" in out
    assert _profiles(root).keys() == uninterrupted.keys()


def test_a_damaged_folder_is_named_set_aside_and_rerun(tmp_path, uninterrupted_root, uninterrupted):
    import shutil

    root = tmp_path / "runs"
    shutil.copytree(uninterrupted_root, root)  # a finished sweep, then damaged
    folders = sorted(p for p in (root / "faults").glob("*") if p.is_dir())
    manifest = folders[0] / RunFolder.MANIFEST
    manifest.write_text(manifest.read_text()[:120])  # truncated
    com = folders[1] / RunFolder.COM
    com.write_text("".join(com.read_text().splitlines(keepends=True)[:-5]))  # cut back
    checkpoint = folders[2] / RunFolder.CHECKPOINT
    checkpoint.write_text("{ not json")
    status = _run([sys.executable, "-m", "lmpgran", "status", str(root / "faults")])
    states = [line.split()[1] for line in status.stdout.splitlines()[1:-1]]
    assert states.count("damaged") == 3 and status.stdout.splitlines()[-1].strip().startswith("3 damaged")
    assert f"{manifest}: not JSON" in status.stdout and "com.txt" in status.stdout
    again = _run(_command(tmp_path, root))
    assert again.returncode == 0, again.stderr
    assert again.stderr.count("damaged:") == 3 and "moved to" in again.stderr
    assert len(list((root / "faults").glob("*.damaged-*"))) == 3  # kept, never deleted
    assert set(_profiles(root)) == set(uninterrupted)
    for run_id, blocks in _profiles(root).items():
        np.testing.assert_array_equal(blocks, uninterrupted[run_id])


def _two_checkpoints(path):
    found = RunFolder(path).checkpoints.found()
    return len(found) == 2 and all(c.intact for c in found)


def _data(path):
    return [line for line in path.read_text().splitlines() if not line.startswith("#")]


def test_a_damaged_latest_checkpoint_resumes_from_the_one_before_it(tmp_path, uninterrupted_root):
    """Three points stopped with two checkpoints each: the latest restart file of one is cut, the latest record of
    another is not JSON (both resume from the checkpoint before, bit for bit), the third has both damaged (set
    aside and run anew)."""
    root = tmp_path / "runs"
    command = _command(tmp_path, root)
    command[command.index("--workers") + 1] = "3"
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    deadline = time.time() + 120
    while sum(_two_checkpoints(p) for p in (root / "faults").glob("*")) < 3 and time.time() < deadline:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGINT)
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 130, out
    cut, unreadable, both = [p for p in sorted((root / "faults").glob("*")) if _two_checkpoints(p)][:3]
    steps = {p.name: [c.step for c in RunFolder(p).checkpoints.found()] for p in (cut, unreadable, both)}
    restart = cut / RunFolder.restart_name(steps[cut.name][0])
    os.truncate(restart, restart.stat().st_size - 100)
    (unreadable / RunFolder.CHECKPOINT).write_text("{ not json")
    os.truncate(both / RunFolder.restart_name(steps[both.name][0]), 0)
    (both / RunFolder.PREVIOUS_CHECKPOINT).write_text("")

    status = _run([sys.executable, "-m", "lmpgran", "status", str(root / "faults")])
    line = {ln.split()[0]: ln for ln in status.stdout.splitlines()[1:-1]}
    assert line[cut.name].split()[1] == "interrupted" and line[unreadable.name].split()[1] == "interrupted"
    assert (f"checkpoint at step {steps[cut.name][0]} damaged ({restart}: {restart.stat().st_size} bytes, but "
            f"{restart.stat().st_size + 100} were recorded); resumes from step {steps[cut.name][1]}") in line[cut.name]
    assert (f"the latest checkpoint damaged ({unreadable / RunFolder.CHECKPOINT}: not JSON" in line[unreadable.name]
            and f"resumes from step {steps[unreadable.name][1]}" in line[unreadable.name])
    assert line[both.name].split()[1] == "damaged" and "the checkpoint before it: " in line[both.name]

    again = _run(_command(tmp_path, root))
    assert again.returncode == 0, again.stderr
    assert f"{cut.name}: checkpoint at step {steps[cut.name][0]} damaged ({restart}: " in again.stderr
    for folder in (cut, unreadable):
        assert f"), resuming from step {steps[folder.name][1]}\n" in again.stderr
        attempt = RunFolder(folder).manifest().attempts[-1]
        assert attempt.resumed_from_step == steps[folder.name][1] and attempt.checkpoint_damaged in again.stderr
    assert f"damaged: {both.name}" in again.stderr and "moved to" in again.stderr
    assert [p.name.split(".damaged-")[0] for p in sorted(cut.glob("*.damaged-*"))] == ["checkpoint.json", restart.name]
    assert [p.name.split(".damaged-")[0] for p in unreadable.glob("*.damaged-*")] == ["checkpoint.json"]
    assert len(list((root / "faults").glob(f"{both.name}.damaged-*"))) == 1  # kept, never deleted
    for clean in (p for p in (uninterrupted_root / "faults").glob("*") if p.is_dir()):
        assert RunFolder(root / "faults" / clean.name).is_finished()
        for name in ("layers_mean.txt", "layers_floor.txt", "layers_lowest.txt", RunFolder.COM):
            assert _data(clean / name) == _data(root / "faults" / clean.name / name), name  # bit for bit


def test_a_folder_whose_statepoint_is_not_its_name_is_refused(tmp_path):
    sp = StatePoint(n_particles=60, columns=4, cycles=20, transient_cycles=5, block_cycles=5)
    other = sp.replace(gamma=2.5)
    folder = RunFolder(tmp_path / sp.run_id)
    folder.write_statepoint(other)
    assert f"hashes to {other.run_id}, not {sp.run_id}" in folder.record_damage()
    assert folder.state() == runfolder.RunState.DAMAGED


def test_a_full_disk_fails_the_point_with_one_line_and_the_manifest_stays_valid(tmp_path, monkeypatch):
    """ENOSPC injected at the checkpoint record (the machine may not allow a small tmpfs)."""
    sp = StatePoint(n_particles=60, columns=4, cycles=40, transient_cycles=10, block_cycles=5)
    folder = RunFolder(tmp_path / sp.run_id)
    real = checkpoints.write_atomic

    def full(path, text):
        if Path(path).name == RunFolder.CHECKPOINT:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        return real(path, text)

    monkeypatch.setattr(checkpoints, "write_atomic", full)
    with pytest.raises(Exception) as err:
        runner.run(sp, folder.path, RunOptions(checkpoint_every=1), progress=False)
    assert str(err.value).startswith("no space left on device: ") and str(err.value).endswith(RunFolder.CHECKPOINT)
    manifest = folder.manifest()
    assert manifest is not None and manifest.attempts[-1].status == runfolder.RunState.FAILED  # valid JSON
    assert manifest.error.startswith("no space left on device") and folder.state() == runfolder.RunState.INTERRUPTED
    monkeypatch.setattr(checkpoints, "write_atomic", real)
    rerun = runner.run(sp, folder.path, RunOptions(checkpoint_every=1), progress=False)  # space freed: it runs
    assert rerun.status == runfolder.RunState.FINISHED
    assert SweepFolder(tmp_path).runs()[0].is_finished(sp.run_id)


def _mount_tmpfs(path, size):
    path.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)], capture_output=True,
                          check=False)
    return done.returncode == 0


def test_a_real_full_disk_stops_the_sweep_and_a_rerun_after_space_is_freed_finishes(tmp_path):
    """A 400 kB tmpfs (needs root, as in CI; elsewhere the injected test above stands for it)."""
    disk = tmp_path / "disk"
    if not _mount_tmpfs(disk, "400k"):
        pytest.skip("cannot mount a tmpfs here (not root); test_a_full_disk_… injects ENOSPC instead")
    try:
        root = disk / "runs"
        full = _run(_command(tmp_path, root))
        assert full.returncode == 1 and "Traceback" not in full.stdout + full.stderr
        assert "no space left on device: " in full.stderr and ": None" not in full.stderr
        for folder in (RunFolder(p) for p in (root / "faults").glob("*")):
            assert folder.record_damage() is None or "outputs" in folder.record_damage()  # manifests stay valid JSON
        assert not any(RunFolder(p).is_finished() and RunFolder(p).record_damage() for p in (root / "faults").glob("*"))
        subprocess.run(["mount", "-o", "remount,size=40m", str(disk)], check=True)  # space freed
        again = _run(_command(tmp_path, root))
        assert again.returncode == 0, again.stderr
        assert all(RunFolder(p).is_finished() for p in (root / "faults").glob("*") if p.is_dir())
        assert "2 resumed" in again.stdout or "resumed" in again.stdout
    finally:
        subprocess.run(["umount", "-l", str(disk)], check=False)


def test_a_rank_that_fails_under_mpiexec_takes_the_others_with_it(tmp_path):
    """Rank 0 cannot take the run's lock (another process holds it) before LAMMPS opens: every rank
    stops at once with the message, instead of rank 1 waiting for rank 0 forever."""
    from helpers import mpiexec_executable

    run_dir = tmp_path / "point"
    code = ("import time; from lmpgran.io.runfolder import RunFolder\n"
            f"with RunFolder({str(run_dir)!r}).lock():\n    print('locked', flush=True); time.sleep(60)")
    holder = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        started = time.monotonic()
        done = subprocess.run([mpiexec_executable(), "-n", "2", sys.executable, "-m", "lmpgran", "run", "--cycles", "30",
                               "--transient-cycles", "10", "--block-cycles", "5", "-o", str(run_dir), "-q"],
                              capture_output=True, text=True, check=False, timeout=60)
        assert time.monotonic() - started < 30
        assert done.returncode != 0 and "is being run by" in done.stderr and "Traceback" not in done.stderr
    finally:
        holder.kill()


def _certificates(folder, name):
    """A CA and a certificate it signed for 127.0.0.1 (made with openssl, valid one day)."""
    folder.mkdir()

    def ssl(*args):
        subprocess.run(["openssl", *args], cwd=folder, capture_output=True, check=True)

    ssl("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", "ca.key", "-out", "ca.crt", "-days", "1",
        "-subj", f"/CN={name}-ca")
    ssl("req", "-newkey", "rsa:2048", "-nodes", "-keyout", "node.key", "-out", "node.csr", "-subj", "/CN=127.0.0.1")
    (folder / "san.ext").write_text("subjectAltName=IP:127.0.0.1,DNS:localhost\n")
    ssl("x509", "-req", "-in", "node.csr", "-CA", "ca.crt", "-CAkey", "ca.key", "-CAcreateserial", "-out", "node.crt",
        "-days", "1", "-extfile", "san.ext")
    return {"ca": folder / "ca.crt", "cert": folder / "node.crt", "key": folder / "node.key"}


def test_a_sweep_over_tls_finishes_and_wrong_certificates_fail_in_one_line(tmp_path):
    distributed = pytest.importorskip("distributed")
    good, wrong = _certificates(tmp_path / "good", "good"), _certificates(tmp_path / "wrong", "wrong")
    security = distributed.Security(tls_ca_file=str(good["ca"]), tls_scheduler_cert=str(good["cert"]),
                                    tls_scheduler_key=str(good["key"]), tls_worker_cert=str(good["cert"]),
                                    tls_worker_key=str(good["key"]), tls_client_cert=str(good["cert"]),
                                    tls_client_key=str(good["key"]), require_encryption=True)
    spec = tmp_path / "tls.toml"
    spec.write_text(SPEC.replace('name = "faults"', 'name = "tls"').replace("[2.0, 2.5, 3.0, 3.5]", "[2.0, 3.0]"))
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, protocol="tls",
                                  host="127.0.0.1", security=security, dashboard_address=":0") as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tls://")

        def sweep_with(certs):
            return _run([sys.executable, "-m", "lmpgran", "sweep", str(spec), "--root", str(tmp_path / "runs"),
                         "--dask", address, "--tls-ca-file", str(certs["ca"]), "--tls-cert", str(certs["cert"]),
                         "--tls-key", str(certs["key"]), "-q"])

        refused = sweep_with(wrong)
        assert refused.returncode == 2 and "Traceback" not in refused.stderr
        assert [line for line in refused.stderr.splitlines() if line.startswith("lmpgran: error: dask = ")]
        done = sweep_with(good)
        assert done.returncode == 0, done.stderr
        assert "2 runs: 2 run" in done.stdout


def test_a_dask_worker_killed_midway_is_restarted_by_its_nanny_and_the_point_resumes(tmp_path, uninterrupted):
    distributed = pytest.importorskip("distributed")
    root = tmp_path / "runs"
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=":0") as cluster:
        proc = subprocess.Popen([*_command(tmp_path, root), "--dask", cluster.scheduler_address],
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
        _wait_for_checkpoints(root)
        victim = next(iter(cluster.workers.values())).process.pid  # the nanny's worker process
        os.kill(victim, signal.SIGKILL)
        out, _ = proc.communicate(timeout=240)
    assert proc.returncode == 0, out
    assert "4 runs:" in out and "0 failed" in out
    finished = _profiles(root)
    assert finished.keys() == uninterrupted.keys()
    for run_id, blocks in finished.items():
        np.testing.assert_array_equal(blocks, uninterrupted[run_id])
