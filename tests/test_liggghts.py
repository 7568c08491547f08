"""LIGGGHTS as a second engine: the parameter mapping, real LIGGGHTS beds, errors, resume.

Every test that runs LIGGGHTS runs the real ``liggghts`` command (LIGGGHTS-PUBLIC 3.8.0,
Debian); ``.ci/run`` installs it.
"""

import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import SHORT, kill_after_checkpoint, needs_liggghts

from lmpgran import engines, errors
from lmpgran.analysis import profiles
from lmpgran.driver import runner
from lmpgran.driver.options import RunOptions
from lmpgran.engines import liggghts, liggghts_env, liggghts_params
from lmpgran.io import runfolder
from lmpgran.io.runfolder import RunFolder
from lmpgran.model import params
from lmpgran.model.params import ParameterError, StatePoint

LIGGGHTS = {**SHORT, "engine": "liggghts"}


# --------------------------------------------------------------------------- the mapping, on paper


def test_hertz_mapping_gives_liggghts_the_papers_spring_for_discs_and_walls():
    sp = StatePoint()
    youngs = liggghts_params.hertz_youngs_moduli(sp.stiffness, sp.radius, 0.3)
    discs, walls = liggghts_params.liggghts_effective_moduli(youngs, 0.3)
    # LIGGGHTS: F = (4/3) Y* sqrt(R*) delta^1.5; the paper (and the LAMMPS input): K delta^1.5
    assert 4 / 3 * discs * math.sqrt(sp.radius / 2) == pytest.approx(sp.stiffness, rel=1e-12)
    assert 4 / 3 * walls * math.sqrt(sp.radius) == pytest.approx(sp.stiffness, rel=1e-12)
    assert youngs[0] / youngs[1] == pytest.approx(2 * math.sqrt(2) - 1)
    # by hand for D = 0.2 cm, K = 1e6: Y*_11 = 3e6 / (4 sqrt(0.05)) = 3.354e6, Y_1 = 2 (1 - 0.09) Y*_11
    assert discs == pytest.approx(3.3541e6, rel=1e-4)
    assert youngs[0] == pytest.approx(6.1045e6, rel=1e-4)


def test_hertz_restitution_is_the_papers_at_the_matching_speed_and_constant_in_liggghts():
    sp = StatePoint(gamma=2.0)
    v = liggghts.restitution_matching_speed(sp)
    assert v == pytest.approx(2.0 * 981.0 / (40 * math.pi))  # the floor's peak speed, 15.6 cm/s
    mapped = liggghts_params.liggghts_contact(sp.contact, sp.mass, sp.radius, 0.3, v)
    e_discs, e_walls = mapped.restitution["particle"], mapped.restitution["wall"]
    assert e_discs == pytest.approx(sp.contact.collision(sp.mass / 2, v).restitution)
    assert e_walls == pytest.approx(sp.contact.collision(sp.mass, v).restitution)
    assert mapped.value("coefficientRestitution") == (e_discs, e_walls, e_walls, e_walls)
    y_discs, _ = liggghts_params.liggghts_effective_moduli(mapped.value("youngsModulus"), 0.3)
    for speed in (v / 3, v, 3 * v):
        collision = liggghts_params.liggghts_hertz_collision(y_discs, e_discs, sp.mass / 2, sp.radius / 2, speed)
        assert collision.restitution == pytest.approx(e_discs, rel=1e-6)  # LIGGGHTS: e at every speed
    paper_slow = sp.contact.collision(sp.mass / 2, v / 3).restitution
    paper_fast = sp.contact.collision(sp.mass / 2, 3 * v).restitution
    assert paper_slow < e_discs < paper_fast  # the paper's law: e grows with speed (the model difference)
    # same spring: at the matching speed the two laws squeeze the discs alike
    same = liggghts_params.liggghts_hertz_collision(y_discs, e_discs, sp.mass / 2, sp.radius / 2, v)
    assert same.max_overlap == pytest.approx(sp.contact.collision(sp.mass / 2, v).max_overlap, rel=0.02)


def test_hooke_maps_exactly_to_hooke_stiffness():
    sp = StatePoint(contact_model="hooke", damping=500.0)
    mapped = liggghts_params.liggghts_contact(sp.contact, sp.mass, sp.radius, 0.3, 10.0)
    assert mapped.normal_model == "hooke/stiffness" and mapped.restitution is None
    assert mapped.tangential == "no_history"  # capped viscous friction, LAMMPS's linear_nohistory
    text = engines.render_input(StatePoint(engine="liggghts", contact_model="hooke", damping=500.0))
    assert "pair_style      gran model hooke/stiffness tangential no_history" in text
    assert mapped.value("kn") == (sp.stiffness,) * 4
    assert mapped.value("gamman") == (500.0,) * 4
    assert mapped.value("gammat") == (250.0,) * 4
    assert mapped.value("kt") == (0.0,) * 4
    assert "fix m_kn all property/global kn peratomtypepair 2 100000.0 100000.0 100000.0 100000.0" in mapped.commands()


def test_engine_is_validated_and_leaves_lammps_run_ids_alone():
    # the id of this run before engines existed (its box height then the automatic one; see params._auto_box_height)
    assert StatePoint(box_height=7.869715710089917).run_id == "9706b06e816ae35b"
    assert StatePoint(engine="liggghts").run_id != StatePoint().run_id
    assert "engine" not in StatePoint().canonical_json()
    assert StatePoint.from_json(StatePoint(engine="liggghts").canonical_json()).engine == "liggghts"
    # the engine's name and what only it needs are checked where the engine is chosen (engines.check)
    with pytest.raises(ParameterError, match="^engine = 'gromacs': must be one of lammps, liggghts$") as err:
        engines.check(StatePoint(engine="gromacs"))
    assert err.value.parameter == "engine"
    with pytest.raises(ParameterError, match="poisson_ratio"):
        StatePoint(engine="liggghts", poisson_ratio=0.5)
    # overdamped at the slower matching speed: refused up front, not a traceback in the runner
    engines.check(StatePoint(damping=5000.0))
    with pytest.raises(ParameterError, match="matching speed") as err:
        engines.check(StatePoint(engine="liggghts", damping=5000.0))
    assert err.value.parameter == "damping"
    with pytest.raises(ParameterError, match="seed"):
        engines.check(StatePoint(engine="liggghts", seed=liggghts_params.LIGGGHTS_MAX_SEED + 1))
    with pytest.raises(ParameterError, match="relax_friction"):
        engines.check(StatePoint(engine="liggghts", relax_friction="static"))


def test_checkpoint_keeps_later_restart_files(tmp_path):
    """LIGGGHTS may be restarts ahead of the runner: recording one must not delete the newer ones."""
    for step in (100, 200, 300):
        (tmp_path / f"restart.{step}.bin").write_bytes(b"x")
    RunFolder(tmp_path).checkpoints.record({"step": 200, "restart": "restart.200.bin"})
    assert sorted(p.name for p in tmp_path.glob("restart.*.bin")) == ["restart.200.bin", "restart.300.bin"]
    assert RunFolder(tmp_path).checkpoints.resume_record()["step"] == 200


def test_liggghts_input_has_the_same_bed_and_floor():
    sp = StatePoint(engine="liggghts", waveform="triangle", **SHORT)
    text = engines.render_input(sp, checkpoint_every=1)
    assert "pair_style      gran model hertz tangential history" in text
    assert "fix             floor_motion all move/mesh mesh floor_mesh linear/variable" in text
    assert "create_atoms    1 region bed" in text and "soft_particles  yes" in text
    assert text.count("write_restart   restart.") == sp.transient_blocks + sp.n_blocks - 1
    assert liggghts_params.liggghts_seeds(12345) == (7417009, 7417307)  # primes > 10000, as LIGGGHTS demands
    seeds = [s for seed in range(1, 2001) for s in liggghts_params.liggghts_seeds(seed)]
    assert len(set(seeds)) == len(seeds) and all(liggghts_params.is_prime(p) and p > 10000 for p in seeds[:50])
    assert max(liggghts_params.liggghts_seeds(liggghts_params.LIGGGHTS_MAX_SEED)) <= params.MARSAGLIA_MAX_SEED
    resumed = engines.render_input(sp, checkpoint_every=1, resume_step=3 * sp.block_steps)
    assert "read_restart    restart." in resumed and "create_atoms" not in resumed and "append yes" in resumed
    mesh = liggghts.floor_mesh(sp)
    assert mesh.count("facet normal 0 1 0") == 2 and f"vertex {sp.width} 0" in mesh


@pytest.mark.parametrize("waveform", ["sine", "triangle"])
def test_floor_displacement_of_the_liggghts_mover_is_the_lammps_floor(waveform):
    sp = StatePoint(engine="liggghts", waveform=waveform)
    for steps in (sp.steps_per_cycle // 8, sp.steps_per_cycle // 4, 3 * sp.steps_per_cycle // 5, 7 * sp.steps_per_cycle):
        assert liggghts.floor_displacement(sp, steps) == pytest.approx(float(sp.floor_position(steps)), abs=1e-6 * sp.amplitude)


def test_missing_liggghts_command_names_how_to_install(tmp_path, monkeypatch):
    monkeypatch.setenv(liggghts_env.ENV_VARIABLE, str(tmp_path / "no-such-liggghts"))
    with pytest.raises(errors.EngineUnavailableError, match="apt-get install liggghts"):
        runner.run(StatePoint(**LIGGGHTS), tmp_path / "run", progress=False)
    assert not (tmp_path / "run").exists()  # nothing written before the check


# --------------------------------------------------------------------------- real LIGGGHTS


COLLISION_INPUT = """units cgs
atom_style granular
atom_modify map array
dimension 2
boundary f f p
newton off
communicate single vel yes
region box block -1 1 -1 1 -0.5 0.5 units box
create_box 2 box
create_atoms 1 single 0.0 {y1} 0.0 units box
create_atoms 1 single 0.5 {y2} 0.0 units box
create_atoms 1 single 0.5 {y3} 0.0 units box
set type 1 diameter {diameter}
set type 1 mass {mass}
soft_particles yes
{materials}
pair_style gran model hertz tangential history
pair_coeff * *
neighbor 0.02 bin
neigh_modify delay 0
timestep 1e-6
fix floor all wall/gran model hertz tangential history primitive type 2 yplane 0.0
fix integrate all nve/sphere
fix plane all enforce2d
group one id 1
group two id 2
group three id 3
velocity one set 0.0 -{speed} 0.0 units box
velocity two set 0.0 -{half} 0.0 units box
velocity three set 0.0 {half} 0.0 units box
run 20000
variable v1 equal vy[1]
variable v2 equal vy[2]
variable v3 equal vy[3]
print "after ${{v1}} ${{v2}} ${{v3}}" file after.txt screen no
"""


@needs_liggghts
def test_liggghts_collisions_have_the_mapped_restitution(tmp_path):
    """A disc dropped on the floor at v, and two discs meeting at v: LIGGGHTS gives back the mapped e."""
    sp = StatePoint(gamma=2.0)
    v = liggghts.restitution_matching_speed(sp)
    mapped = liggghts_params.liggghts_contact(sp.contact, sp.mass, sp.radius, 0.3, v)
    text = COLLISION_INPUT.format(y1=sp.radius + 1e-4, y2=0.6, y3=0.6 - sp.diameter - 1e-4, diameter=sp.diameter,
                                  mass=sp.mass, speed=v, half=v / 2, materials="\n".join(mapped.commands()))
    (tmp_path / "in.collide").write_text(text)
    process = liggghts_env.start("in.collide", tmp_path)
    out = process.stdout.read()
    assert process.wait() == 0, out[-2000:]
    v1, v2, v3 = map(float, (tmp_path / "after.txt").read_text().split()[1:])
    assert v1 / v == pytest.approx(mapped.restitution["wall"], rel=0.01)
    assert (v2 - v3) / v == pytest.approx(mapped.restitution["particle"], rel=0.01)


@pytest.fixture(scope="module")
def liggghts_run(tmp_path_factory):
    if shutil.which("liggghts") is None:
        pytest.skip("the liggghts command is not installed")
    sp = StatePoint(gamma=2.0, **LIGGGHTS)
    run_dir = tmp_path_factory.mktemp("liggghts") / sp.run_id
    manifest = runner.run(sp, run_dir, progress=False)
    return sp, run_dir, manifest


def test_liggghts_bed_runs_to_a_finished_folder(liggghts_run):
    sp, run_dir, manifest = liggghts_run
    assert manifest.status == "finished" and manifest.engine == "liggghts"
    assert manifest.engine_info["version"] == "LIGGGHTS-PUBLIC 3.8.0"
    assert manifest.template["name"] == engines.get("liggghts").template
    assert RunFolder(run_dir).is_finished(sp.run_id)
    for name in ("in.liggghts", "floor.stl", "log.liggghts", "screen.liggghts", "samples.liggghts", "relax.txt"):
        assert (run_dir / name).exists(), name
    assert not list(run_dir.glob("restart.*.bin")) and not (run_dir / "checkpoint.json").exists()


def test_liggghts_profile_comes_from_its_dump_with_heights_from_the_floor(liggghts_run, sine_run):
    sp, run_dir, _ = liggghts_run
    prof = profiles.load_run(run_dir)
    assert prof.n_blocks == sp.n_blocks and prof.samples_per_block == sp.block_steps // sp.sample_every
    # every disc counted in every sample: occupancy sums to N / Omega
    assert prof.occupancy.sum() == pytest.approx(sp.n_particles / sp.columns)
    # heights measured from the floor: nothing below the floor's lowest point, by the floor itself
    floor = profiles.load_run(run_dir, "floor")
    assert floor.occupancy[floor.layer < 1].sum() == 0
    # the same still bed as LAMMPS's: same lattice, same spring, same rest centre of mass
    com = profiles.load_com(run_dir)
    lammps_com = profiles.load_com(sine_run[1])
    assert com.z_rest == pytest.approx(lammps_com.z_rest, abs=2e-4)
    assert com.steps[0] == sp.transient_blocks * sp.block_steps + sp.sample_every
    np.testing.assert_allclose(com.floor, sp.floor_position(com.steps))
    # and the same layer bins as the live LAMMPS profile
    np.testing.assert_array_equal(prof.layer, profiles.load_run(sine_run[1]).layer)


@needs_liggghts
def test_liggghts_error_lines_are_surfaced(tmp_path, monkeypatch):
    monkeypatch.setattr(liggghts, "floor_mesh", lambda sp: "solid floor\n  facet normal 0 1 0\nendsolid\n")
    with pytest.raises(errors.EngineRunError, match="LIGGGHTS failed: ERROR: Mesh error") as err:
        runner.run(StatePoint(**LIGGGHTS), tmp_path / "bad", progress=False)
    assert err.value.log_path == tmp_path / "bad" / "screen.liggghts"
    assert RunFolder(tmp_path / "bad").manifest().status == runfolder.RunState.FAILED


@needs_liggghts
def test_liggghts_bed_that_never_settles_is_a_relaxation_error(tmp_path):
    sp = StatePoint(relax_max_time=0.01, relax_check_every=100, **LIGGGHTS)
    with pytest.raises(errors.RelaxationError, match="bed not still"):
        runner.run(sp, tmp_path / "restless", progress=False)


@pytest.mark.slow
@needs_liggghts
def test_killed_liggghts_run_resumes_from_its_checkpoint(tmp_path):
    sp = StatePoint(**{**LIGGGHTS, "cycles": 40})
    full = tmp_path / "full"
    runner.run(sp, full, RunOptions(dump_every=500, checkpoint_every=1), progress=False)
    cut = tmp_path / "cut"
    kill_after_checkpoint(sp, cut, 3 * sp.block_steps)
    assert RunFolder(cut).state() == runfolder.RunState.INTERRUPTED
    step = RunFolder(cut).checkpoints.resume_record()["step"]
    manifest = runner.run(sp, cut, RunOptions(dump_every=500, checkpoint_every=1), progress=False)
    assert manifest.status == "finished"
    assert [a.resumed_from_step for a in manifest.attempts] == [0, step]
    assert (cut / "in.resume.liggghts").exists()
    frame_steps = lambda p: [int(b.split(b"\n", 2)[1]) for b in p.read_bytes().split(b"ITEM: TIMESTEP")[1:]]
    for name in ("samples.liggghts", "dump.liggghts"):
        assert frame_steps(full / name) == frame_steps(cut / name), name  # every frame once, in order
    a, b = profiles.load_run(full), profiles.load_run(cut)
    assert a.n_blocks == b.n_blocks == sp.n_blocks
    # up to the checkpoint the two runs are the same run, frame for frame
    before = lambda p: p.read_bytes().split(b"ITEM: TIMESTEP\n%d\n" % step)[0]
    assert before(full / "samples.liggghts") == before(cut / "samples.liggghts")


@pytest.mark.slow
@needs_liggghts
def test_a_liggghts_run_whose_latest_checkpoint_is_damaged_resumes_from_the_one_before_it(tmp_path):
    """The same protocol as LAMMPS's: the latest restart file cut, the run resumes from the checkpoint before it."""
    sp = StatePoint(**{**LIGGGHTS, "cycles": 40})
    full = tmp_path / "full"
    runner.run(sp, full, RunOptions(dump_every=500, checkpoint_every=1), progress=False)
    cut = tmp_path / "cut"
    kill_after_checkpoint(sp, cut, 3 * sp.block_steps)
    latest, previous = RunFolder(cut).checkpoints.found()
    assert latest.intact and previous.intact and previous.step < latest.step
    restart = cut / RunFolder.restart_name(latest.step)
    os.truncate(restart, restart.stat().st_size // 2)
    manifest = runner.run(sp, cut, RunOptions(dump_every=500, checkpoint_every=1), progress=False)
    assert [a.resumed_from_step for a in manifest.attempts] == [0, previous.step]
    assert manifest.attempts[-1].checkpoint_damaged.endswith(f"resuming from step {previous.step}")
    assert list(cut.glob(f"{restart.name}.damaged-*")) and f"restart.{previous.step}.bin" in (
        cut / "in.resume.liggghts").read_text()
    frame_steps = lambda p: [int(b.split(b"\n", 2)[1]) for b in p.read_bytes().split(b"ITEM: TIMESTEP")[1:]]
    for name in ("samples.liggghts", "dump.liggghts"):
        assert frame_steps(full / name) == frame_steps(cut / name), name  # every frame once, in order
    before = lambda p: p.read_bytes().split(b"ITEM: TIMESTEP\n%d\n" % previous.step)[0]
    assert before(full / "samples.liggghts") == before(cut / "samples.liggghts")


@needs_liggghts
@pytest.mark.parametrize("waveform", ["sine", "triangle"])
def test_liggghts_floor_moves_as_computed(tmp_path, waveform):
    """One disc on the LIGGGHTS floor: it rests on (never sinks into) the floor lmpgran says is there."""
    sp = StatePoint(n_particles=1, columns=1, gamma=1.5, waveform=waveform, **LIGGGHTS)
    runner.run(sp, tmp_path / waveform, progress=False)
    samples = engines.get("liggghts").samples(RunFolder(tmp_path / waveform).statepoint(), RunFolder(tmp_path / waveform))
    gap = samples["lowest_y"] - samples["floor_y"]  # centre above the floor surface
    assert gap.min() > sp.radius * 0.97  # overlaps of a few % of R at most, never through the floor
    assert gap.min() < sp.radius * 1.01  # and it does sit on it
    # the samples (every 100 steps) catch the floor's turning points to within a few % of its travel
    assert 0.95 * 2 * sp.amplitude < np.ptp(samples["floor_y"]) <= 2 * sp.amplitude


def test_generate_writes_the_liggghts_input_and_its_floor_mesh(tmp_path, capsys):
    from lmpgran import cli

    out = tmp_path / "in.liggghts"
    assert cli.main(["generate", "--engine", "liggghts", "-o", str(out)]) == 0
    assert "pair_style      gran model hertz" in out.read_text()
    assert (tmp_path / "floor.stl").read_text() == liggghts.floor_mesh(StatePoint(engine="liggghts"))


def test_liggghts_velocity_histograms_come_from_its_samples(liggghts_run):
    from lmpgran.analysis import velocity

    sp, run_dir, _ = liggghts_run
    folder = RunFolder(run_dir)
    engine = engines.get("liggghts")
    histograms, moments = engine.band_histograms(sp, folder), engine.block_moments(sp, folder)
    assert histograms.components == ("x", "z") and histograms.counts.shape == (3, 2, sp.n_blocks, 400)
    found = velocity.distributions(histograms, moments)
    assert {(d.band.name, d.component) for d in found} >= {("floor", "x"), ("floor", "z")}
    for d in found:  # every velocity of the band's layers in range, once; the variance that of the moments
        assert d.in_range == pytest.approx(1.0, abs=1e-12)
        assert d.variance_histogram == pytest.approx(d.sigma**2, rel=0.02)


@needs_liggghts
@pytest.mark.slow
def test_a_liggghts_run_stops_at_the_first_block_at_or_below_its_target(tmp_path):
    # LIGGGHTS waits at each checkpoint for the runner's word, so it stops at the block the runner chose
    from lmpgran.analysis import convergence

    sp = StatePoint(gamma=2.5, **LIGGGHTS, target_error=0.08, max_cycles=150)
    manifest = runner.run(sp, tmp_path / "run", progress=False)
    reached = manifest.convergence
    assert manifest.status == "finished" and reached["converged"] and reached["relative_error"] <= 0.08
    assert reached["cycles_run"] < 150 and manifest.vibration["blocks"] == reached["blocks"]
    errors = [convergence.progress(tmp_path / "run", b).relative for b in range(sp.n_blocks, reached["blocks"] + 1)]
    assert all(e > 0.08 for e in errors[:-1]) and errors[-1] == pytest.approx(reached["relative_error"])
    assert profiles.load_run(tmp_path / "run").n_blocks == reached["blocks"]
    assert not list((tmp_path / "run").glob(".stop_vote*"))
    screen = (tmp_path / "run" / "screen.liggghts").read_text()
    assert screen.count("lmpgran: checkpoint") == reached["blocks"] + sp.transient_blocks
    assert "lmpgran: finished" in screen
    # asked for a tighter target later: extended from its last checkpoint, not run anew
    tighter = runner.run(sp.replace(target_error=0.06), tmp_path / "run", progress=False)
    assert tighter.convergence["converged"] and tighter.convergence["relative_error"] <= 0.06
    assert tighter.convergence["blocks"] > reached["blocks"] and len(tighter.attempts) == 2
    assert tighter.attempts[-1].resumed_from_step == reached["steps"]
    assert profiles.load_run(tmp_path / "run").n_blocks == tighter.convergence["blocks"]


@needs_liggghts
@pytest.mark.slow
def test_a_liggghts_run_that_cannot_reach_its_target_stops_at_max_cycles(tmp_path):
    sp = StatePoint(gamma=2.5, **LIGGGHTS, target_error=0.001, max_cycles=40)
    manifest = runner.run(sp, tmp_path / "run", progress=False)
    assert manifest.status == "finished" and not manifest.convergence["converged"]
    assert manifest.vibration["cycles"] == pytest.approx(40)
    assert profiles.load_run(tmp_path / "run").n_blocks == 6


LIGGGHTS_SWEEP = """name = "stop"
[base]
engine = "liggghts"
cycles = 60
transient_cycles = 10
block_cycles = 5
[grid]
gamma = [2.0]
"""
#: The sweep's one point: 12 blocks, checkpoints on the grid at blocks 5 and 10; a stop after the first lands between.
STOP_POINT = StatePoint(engine="liggghts", gamma=2.0, cycles=60, transient_cycles=10, block_cycles=5)


@pytest.fixture(scope="module")
def uninterrupted_liggghts_run(tmp_path_factory):
    """STOP_POINT run without a stop, once for both signals."""
    full = tmp_path_factory.mktemp("liggghts_full") / "full"
    runner.run(STOP_POINT, full, progress=False)
    return full


@pytest.mark.slow
@needs_liggghts
@pytest.mark.parametrize(("signum", "to_group", "exit_status"), [(signal.SIGINT, True, 130),
                                                                 (signal.SIGTERM, False, 143)],
                         ids=["SIGINT-group", "SIGTERM-parent"])
def test_a_liggghts_run_stopped_by_a_signal_checkpoints_at_the_block_it_reached_and_resumes(
        tmp_path, signum, to_group, exit_status, uninterrupted_liggghts_run):
    """SIGINT to the sweep's group (or SIGTERM to the sweep alone, which forwards it) between two checkpoints: LIGGGHTS (which ignores it) is asked for a checkpoint at
    the end of the block under way, the runner records it, stops LIGGGHTS and the point shows as interrupted there;
    the next sweep resumes it with every frame once and in order, the same run frame for frame up to the stop."""
    spec, root = tmp_path / "stop.toml", tmp_path / "runs"
    spec.write_text(LIGGGHTS_SWEEP)
    command = [sys.executable, "-m", "lmpgran", "sweep", str(spec), "--root", str(root), "--workers", "1", "-q"]
    sp = STOP_POINT
    cut = root / "stop" / sp.run_id
    periodic = runner.CHECKPOINT_EVERY * sp.block_steps
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    deadline = time.time() + 120
    while time.time() < deadline and not ((record := RunFolder(cut).checkpoints.resume_record()) and record["step"] >= periodic):
        time.sleep(0.01)
    sent = time.monotonic()
    (os.killpg if to_group else os.kill)(proc.pid, signum)
    out, _ = proc.communicate(timeout=60)
    took = time.monotonic() - sent
    assert proc.returncode == exit_status and "Traceback" not in out, out
    assert took < 10, took
    print(f"signal to exit: {took:.2f} s")
    step = RunFolder(cut).checkpoints.resume_record()["step"]
    assert step > periodic and step % sp.block_steps == 0 and step % periodic, step  # off the grid: the stop's own
    assert f"interrupted {sp.run_id} (Γ = 2): resumes from cycle {step / sp.steps_per_cycle:g}" in out, out
    assert (cut / RunFolder.restart_name(step)).exists() and not (cut / RunFolder.STOP_REQUEST).exists()
    assert RunFolder(cut).state() == runfolder.RunState.INTERRUPTED
    assert f"lmpgran: checkpoint {step}\n" in (cut / "screen.liggghts").read_text()  # its screen copied to the end
    assert subprocess.run(["pgrep", "-f", str(cut)], check=False).returncode == 1  # LIGGGHTS did not outlive it
    status = subprocess.run([sys.executable, "-m", "lmpgran", "status", str(root / "stop")], capture_output=True,
                            text=True, check=False)
    line = next(ln for ln in status.stdout.splitlines() if ln.split()[:1] == [sp.run_id])
    assert "interrupted" in line and f"checkpoint at cycle {step / sp.steps_per_cycle:g}" in line, status.stdout
    again = subprocess.run(command, capture_output=True, text=True, check=False, timeout=300)
    assert again.returncode == 0, again.stdout + again.stderr
    manifest = RunFolder(cut).manifest()
    assert manifest.status == "finished" and [a.resumed_from_step for a in manifest.attempts] == [0, step]
    full = uninterrupted_liggghts_run
    frame_steps = lambda p: [int(b.split(b"\n", 2)[1]) for b in p.read_bytes().split(b"ITEM: TIMESTEP")[1:]]
    assert frame_steps(full / "samples.liggghts") == frame_steps(cut / "samples.liggghts")  # once each, in order
    before = lambda p: p.read_bytes().split(b"ITEM: TIMESTEP\n%d\n" % step)[0]
    assert before(full / "samples.liggghts") == before(cut / "samples.liggghts")
    assert profiles.load_run(cut).n_blocks == profiles.load_run(full).n_blocks == sp.n_blocks


def test_liggghts_starts_with_sigint_and_sigterm_ignored(tmp_path, monkeypatch):
    """A stop reaches LIGGGHTS only through the runner (which has a checkpoint written first): the child ignores
    SIGINT and SIGTERM (SIG_IGN survives exec), and dies with its parent (PR_SET_PDEATHSIG)."""
    fake = tmp_path / "liggghts"
    fake.write_text("#!/bin/sh\nexec sleep 30\n")
    fake.chmod(0o755)
    monkeypatch.setenv(liggghts_env.ENV_VARIABLE, str(fake))
    process = liggghts_env.start("in.liggghts", tmp_path)
    try:
        deadline = time.time() + 10
        while time.time() < deadline and "sleep" not in (Path(f"/proc/{process.pid}/cmdline").read_text()):
            time.sleep(0.01)
        status = dict(line.split(":\t", 1) for line in Path(f"/proc/{process.pid}/status").read_text().splitlines())
        ignored = int(status["SigIgn"], 16)
        assert ignored & (1 << (signal.SIGINT - 1)) and ignored & (1 << (signal.SIGTERM - 1))
        process.send_signal(signal.SIGTERM)
        with pytest.raises(subprocess.TimeoutExpired):
            process.wait(0.3)  # still there
    finally:
        process.kill()
        process.wait()


class _Hooks:
    def __init__(self):
        self.asked, self.checkpoints = [], []

    def stop_asked(self, step):
        self.asked.append(step)
        return True

    def interrupted(self):
        raise errors.RunInterrupted(signal.SIGINT, "run stopped by SIGINT")


def test_a_stop_is_asked_of_liggghts_once_it_vibrates_and_given_up_after_a_while():
    hooks, asked = _Hooks(), []
    screen = liggghts._Screen(StatePoint(**LIGGGHTS), hooks, 0, ask=lambda: asked.append(True))
    screen.poll(100.0)
    assert asked == []  # still relaxing: the input would reset the request when the vibration starts
    screen.vibrating = True
    screen.poll(101.0)
    screen.poll(102.0)
    assert asked == [True] and hooks.asked == [0]  # asked once
    with pytest.raises(errors.RunInterrupted):
        screen.poll(100.0 + liggghts.STOP_WAIT_S + 0.5)  # no checkpoint came: the run keeps its last one


def test_liggghts_records_the_lowest_particle_for_the_beds_own_frame(liggghts_run):
    """The lowest particle's centre comes from the sampling dump: above the floor, below the centre of mass."""
    _sp, run_dir, _manifest = liggghts_run
    com = profiles.load_com(run_dir)
    assert com.lowest is not None and com.lowest.shape == com.z.shape
    assert np.all(com.lowest < com.z)
