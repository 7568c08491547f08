"""The runner: real LAMMPS runs, floor motion, manifests, errors, dumps."""

import contextlib
import json

import numpy as np
import pytest
from helpers import SHORT
from scipy.optimize import curve_fit

from lmpgran import engines, errors
from lmpgran.analysis import fits, profiles
from lmpgran.driver import runner
from lmpgran.engines import lammps as lammps_engine
from lmpgran.engines import lammps_env
from lmpgran.io.runfolder import RunFolder
from lmpgran.model.params import StatePoint


def test_finished_run_folder(sine_run):
    sp, run_dir = sine_run
    manifest = json.loads((run_dir / "manifest.json").read_text())
    assert manifest["status"] == "finished" and manifest["run_id"] == sp.run_id
    assert manifest["lammps"]["version"] >= 20250722 and "GRANULAR" in manifest["lammps"]["packages"]
    assert len(manifest["template"]["sha256"]) == 64
    assert manifest["relaxation"]["steps"] > 0 and manifest["relaxation"]["ke_ratio"] < sp.relax_threshold
    # z(0) of a still 25-layer square lattice is 12.5 D less a small compression
    assert manifest["relaxation"]["com_rest_cm"] == pytest.approx(sp.mu0 * sp.diameter / 2, rel=0.02)
    for name in ("in.lammps", "log.lammps", "layers_mean.txt", "com.txt", "dump.lammpstrj", "statepoint.json"):
        assert (run_dir / name).is_file(), name
    assert not list(run_dir.glob(".*.tmp"))


def test_live_profile_counts_every_particle(sine_run):
    sp, run_dir = sine_run
    for ref in profiles.REFERENCES:
        prof = profiles.load_run(run_dir, ref)
        assert prof.n_blocks == sp.n_blocks
        assert prof.particles == pytest.approx(sp.n_particles, rel=1e-6)  # files hold 6 digits
    fermi = fits.fit_fermi(profiles.load_run(run_dir))
    assert fermi.params["mu"] == pytest.approx(sp.mu0 * sp.diameter, rel=0.1)


def test_live_profile_equals_dump_profile(sine_run):
    """The profile accumulated by LAMMPS equals the one binned from the dump, bin for bin."""
    sp, run_dir = sine_run
    lines = (run_dir / "dump.lammpstrj").read_text().split("ITEM: TIMESTEP\n")[1:]
    start = sp.transient_blocks * sp.block_steps
    heights = []
    for frame in lines:
        rows = frame.splitlines()
        step = int(rows[0])
        if step <= start or (step - start) % sp.sample_every:
            continue
        data = np.array([r.split() for r in rows[8:]], dtype=float)
        heights.append(data[:, 2] - sp.floor_mean)
    live = profiles.load_run(run_dir, "mean")
    lo, hi = int(live.layer[0]), int(live.layer[-1])
    from_dump = profiles.from_heights(heights, sp.diameter, sp.columns, sp.block_steps // sp.sample_every,
                                      layer_range=(lo, hi))
    assert from_dump.n_blocks == live.n_blocks
    np.testing.assert_allclose(from_dump.occupancy_blocks, live.occupancy_blocks, atol=1e-9)


def _floor_contacts(tmp_path, sp, cycles=3, chunk=20):
    """Run a bed and record where LAMMPS puts the floor: the contact points of its wall fix.

    Returns (times in s since vibration start, floor y in cm)."""
    text = engines.render_input(sp)
    text = text.replace(f"wiggle y {sp.amplitude} {sp.period}", f"wiggle y {sp.amplitude} {sp.period} contacts")
    text = text.replace("region floor_region\n", "region floor_region contacts\n")
    pieces = lammps_engine.split_input(text)
    first = next(i for i, p in enumerate(pieces) if p.run_steps and not p.relax_below)
    setup = [p for p in pieces[:first + 2] if p.relax_below or not p.run_steps]  # relax + floor definition
    times, ys = [], []
    with contextlib.chdir(tmp_path), lammps_env.open_lammps(log_path=tmp_path / "log.lammps") as lmp:
        lammps_engine.execute_pieces(lmp, setup, lambda n: None, lambda step: None)
        lmp.command("run 0 post no")
        for _ in range(int(cycles * sp.steps_per_cycle / chunk)):
            lmp.command(f"run {chunk} pre no post no")
            arr = lmp.numpy.extract_fix("floor", 1, 2)  # per-atom array
            touching = arr[:, 0] > 0
            if touching.any():
                times.append(lmp.extract_global("ntimestep") * sp.timestep)
                ys.append(float(np.median(arr[touching, 5])))
    return np.array(times), np.array(ys)


def test_sine_floor_motion(tmp_path):
    sp = StatePoint(gamma=0.8, **SHORT)  # below Γ = 1 the bed never leaves the floor
    t, y = _floor_contacts(tmp_path, sp)
    model = lambda t, a, f: a - a * np.cos(2 * np.pi * f * t)
    (a, f), _ = curve_fit(model, t, y, p0=(sp.amplitude * 0.9, sp.frequency * 0.98))
    assert a == pytest.approx(sp.gravity * sp.gamma / sp.omega**2, rel=0.01)
    assert f == pytest.approx(sp.frequency, rel=0.005)
    assert np.max(np.abs(y - model(t, a, f))) < 0.01 * a


def test_triangle_floor_motion(tmp_path):
    sp = StatePoint(gamma=0.8, waveform="triangle", **SHORT)
    t, y = _floor_contacts(tmp_path, sp)
    model = lambda t, a, f: a * (2 / np.pi) * np.arcsin(np.sin(2 * np.pi * f * t))
    (a, f), _ = curve_fit(model, t, y, p0=(sp.amplitude * 0.9, sp.frequency * 0.98))
    assert a == pytest.approx(sp.amplitude, rel=0.01)
    assert f == pytest.approx(sp.frequency, rel=0.005)
    # constant speed 4Af between turning points: slopes of samples away from the turns
    phase = (t * sp.frequency) % 1.0
    speed = 4 * sp.amplitude * sp.frequency
    for lo, hi, sign in ((0.30, 0.70, -1), (0.80, 0.95, +1)):
        sel = (phase > lo) & (phase < hi)
        cycle = np.floor(t[sel] * sp.frequency)
        per_cycle = {int(c): int(np.sum(cycle == c)) for c in np.unique(cycle)}
        # every one of the 3 recorded cycles has contacts to fit in this window: a check that cannot pass vacuously
        assert len(per_cycle) == 3 and min(per_cycle.values()) >= 3, f"contacts per cycle at phase {lo}–{hi}: {per_cycle}"
        for c in per_cycle:
            pick = sel.copy()
            pick[sel] = cycle == c
            slope = np.polyfit(t[pick], y[pick], 1)[0]
            assert slope == pytest.approx(sign * speed, rel=0.01), f"cycle {c}, phase {lo}–{hi}"


def test_lammps_failure_raises_and_manifest_says_failed(tmp_path):
    # relaxation capped far below what the bed needs: LAMMPS's own fix halt stops the run with an
    # error, which the RelaxationError says in the user's words, with what to do
    sp = StatePoint(relax_max_time=0.005, relax_check_every=100, **SHORT)
    with pytest.raises(errors.RelaxationError) as info:
        runner.run(sp, tmp_path / sp.run_id, progress=False)
    assert str(info.value).startswith(f"LAMMPS failed: bed not still after {sp.relax_max_steps:,} steps "
                                      "(relax_max_time = 0.005 s)")
    assert "relax_friction = 'static'" in info.value.engine_message
    assert isinstance(info.value, errors.EngineRunError)
    assert info.value.log_path == (tmp_path / sp.run_id / "log.lammps").resolve()
    manifest = RunFolder(tmp_path / sp.run_id).manifest()
    assert manifest.status == "failed" and "bed not still" in manifest.error
    assert not RunFolder(tmp_path / sp.run_id).is_finished()


def test_split_input_keeps_every_command():
    text = engines.render_input(StatePoint(**SHORT))
    pieces = lammps_engine.split_input(text)
    runs = [p for p in pieces if p.run_steps]
    sp = StatePoint(**SHORT)
    relax, vibration = runs[0], runs[1:]
    assert relax.run_steps == sp.relax_max_steps and relax.chunk_steps == sp.relax_check_every
    assert relax.relax_below == sp.relax_threshold
    assert len(vibration) == sp.transient_blocks + sp.n_blocks  # a run a block
    assert all(p.run_steps == p.chunk_steps == sp.block_steps and not p.relax_below for p in vibration)
    joined = "\n".join(p.commands for p in pieces if not p.run_steps)
    assert [ln.split()[:2] for ln in joined.splitlines() if ln.startswith("run")] == [["run", "0"]]
