"""Three-dimensional beds and periodic lateral boundaries: the parameters, the inputs both engines run, and
real beds at rest and vibrating (LAMMPS and LIGGGHTS, short runs)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from helpers import lmp_executable, needs_liggghts

from lmpgran import cli, engines
from lmpgran.analysis import profiles
from lmpgran.driver import runner
from lmpgran.driver.options import RunOptions
from lmpgran.model import geometry, theory
from lmpgran.model.params import StatePoint
from lmpgran.report import runs

#: A short 3D bed: 64 spheres on 4 × 4 sites, μ0 = 4 layers.
BED3D = {"dimension": 3, "n_particles": 64, "columns": 4, "cycles": 8, "transient_cycles": 2, "block_cycles": 2}


# --------------------------------------------------------------------------- parameters


def test_a_3d_bed_has_omega_sites_per_layer_and_its_own_id():
    sp = StatePoint(dimension=3, n_particles=200, columns=4)
    assert (sp.columns_y, sp.degeneracy, sp.mu0) == (4, 16, 12.5)
    assert StatePoint(dimension=3, n_particles=200, columns=4, columns_y=5).degeneracy == 20
    assert sp.run_id != StatePoint(n_particles=200, columns=4).run_id
    assert '"dimension":3' in sp.canonical_json()
    # 2D beds keep the ids they had before dimension, columns_y and lateral existed
    assert "dimension" not in StatePoint().canonical_json() and "lateral" not in StatePoint().canonical_json()
    assert StatePoint(lateral="periodic").run_id != StatePoint().run_id


def test_columns_y_follows_columns_unless_given():
    sp = StatePoint(dimension=3, n_particles=200, columns=4)
    assert sp.replace(columns=5).columns_y == 5
    assert StatePoint(dimension=3, n_particles=200, columns=4, columns_y=2).replace(columns=5).columns_y == 2
    assert StatePoint.from_json(sp.canonical_json()) == sp


def test_the_automatic_box_holds_mu0_layers_of_omega_sites():
    flat, deep = StatePoint(n_particles=100, columns=4), StatePoint(dimension=3, n_particles=400, columns=4)
    assert deep.mu0 == flat.mu0 == 25
    assert deep.box_height == pytest.approx(flat.box_height)


def test_geometry_is_data():
    three = StatePoint(dimension=3, n_particles=64, columns=4, columns_y=2, lateral="periodic").geometry
    assert three.boundary() == "p p f" and three.side_walls() == ()
    assert three.widths == pytest.approx((0.8, 0.4))
    assert StatePoint().geometry.boundary() == "f f p"
    assert StatePoint(lateral="periodic").geometry.boundary() == "p f p"
    assert StatePoint(dimension=3, n_particles=64).geometry.boundary() == "f f f"
    sites = three.layer_sites(5, 2)
    assert sites[0] == pytest.approx((0.1, 0.1, 0.5)) and sites[4] == pytest.approx((0.1, 0.3, 0.5))
    assert geometry.SPACES[2].components == (("x", "x"), ("z", "y"))
    assert geometry.SPACES[3].along_vertical("-1") == "0 0 -1"


BAD = [
    (["--dimension", "4"], "dimension = 4"),
    (["--dimension", "3", "--n-particles", "10", "--columns", "4"], "n_particles = 10"),
    (["--columns-y", "3"], "columns_y = 3"),
    (["--lateral", "open"], "lateral = 'open'"),
    (["--lateral", "periodic", "--columns", "1", "--n-particles", "20"], "columns = 1"),
    (["--dimension", "3", "--n-particles", "400", "--columns", "4", "--box-height", "2"], "box_height = 2"),
    (["--dimension", "x"], "dimension"),
    (["--relax-friction", "sticky"], "relax_friction = 'sticky'"),
    (["--relax-friction", "static", "--engine", "liggghts"], "relax_friction = 'static'"),
]


@pytest.mark.parametrize(("argv", "fragment"), BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_shape_is_one_line_naming_the_parameter(argv, fragment, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    status = cli.main(["generate", *argv, "-o", str(tmp_path / "in.lammps")])
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert status == 2 and len(lines) == 1 and lines[0].startswith("lmpgran: error: "), err
    assert fragment in lines[0]
    assert not (tmp_path / "in.lammps").exists()


# --------------------------------------------------------------------------- inputs


def test_3d_inputs_are_three_dimensional():
    text = engines.render_input(StatePoint(dimension=3, n_particles=70, columns=4, waveform="triangle"))
    for needle in ("dimension       3", "boundary        f f f", "lattice         sc 0.2 origin 0.5 0.5 0.5",
                   "vector 0 0 -1", "xplane 0 0.8", "yplane 0 0.8", "wall/reflect zhi", "plane 0 0 0 0 0 1",
                   "move NULL NULL v_floor_y", "c_com[3]", "bound(all,zmin)", "vz v_vz2"):
        assert needle in text, needle
    assert "enforce2d" not in text and "disc" not in text.split("fix             integrate")[1].splitlines()[0]
    assert text.count("create_atoms    1 single") == 6  # 70 = 4 layers of 16 + 6
    periodic = engines.render_input(StatePoint(dimension=3, n_particles=64, columns=4, lateral="periodic"))
    assert "boundary        p p f" in periodic and "side_walls" not in periodic


def test_liggghts_3d_floor_faces_up_across_the_box():
    sp = StatePoint(dimension=3, n_particles=64, columns=4, columns_y=2, engine="liggghts")
    mesh = engines.get("liggghts").companion_files(sp)["floor.stl"]
    assert mesh.count("facet normal 0 0 1") == 2
    from lmpgran.engines import liggghts

    for a, b, c in liggghts.floor_facets(sp):
        assert np.cross(np.subtract(b, a), np.subtract(c, a))[2] > 0
    corners = {v for t in liggghts.floor_facets(sp) for v in t}
    assert corners == {(0.0, 0.0, 0), (0.8, 0.0, 0), (0.8, 0.4, 0), (0.0, 0.4, 0)}
    text = engines.render_input(sp)
    assert "linear/variable v_floor_still v_floor_still v_floor_v" in text and "yplane 0.4" in text


@pytest.mark.slow
@pytest.mark.parametrize("lateral", ["walls", "periodic"])
def test_generated_3d_input_runs_with_lmp(tmp_path, lateral):
    lmp = lmp_executable()
    subprocess.run([sys.executable, "-m", "lmpgran", "generate", "--dimension", "3", "--gamma", "2", "--lateral",
                    lateral, "--n-particles", "64", "--cycles", "6", "--transient-cycles", "2", "--block-cycles", "2",
                    "-o", str(tmp_path / "in.lammps")], check=True, capture_output=True, text=True)
    done = subprocess.run([lmp, "-in", "in.lammps", "-nocite", "-screen", "none"], cwd=tmp_path, capture_output=True,
                          text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stdout + done.stderr
    assert (tmp_path / "layers_mean.txt").read_text().count("\n") > 10


@needs_liggghts
@pytest.mark.slow
@pytest.mark.parametrize("lateral", ["walls", "periodic"])
def test_generated_3d_input_runs_with_liggghts(tmp_path, lateral):
    subprocess.run([sys.executable, "-m", "lmpgran", "generate", "--engine", "liggghts", "--dimension", "3", "--gamma",
                    "2", "--lateral", lateral, "--n-particles", "64", "--cycles", "6", "--transient-cycles", "2",
                    "--block-cycles", "2", "-o", str(tmp_path / "in.liggghts")], check=True, capture_output=True,
                   text=True)
    done = subprocess.run(["liggghts", "-in", "in.liggghts"], cwd=tmp_path, capture_output=True, text=True,
                          timeout=300, check=False)
    assert done.returncode == 0 and "lmpgran: finished" in done.stdout, done.stdout[-2000:] + done.stderr
    assert "ITEM: ATOMS id x y z vx vy vz" in (tmp_path / "samples.liggghts").read_text()[:2000]


# --------------------------------------------------------------------------- real beds


@pytest.fixture(scope="module")
def still_3d(tmp_path_factory):
    """A 3D bed on a floor too weak to lift it (Γ = 0.3): it stays the lattice it relaxed to."""
    sp = StatePoint(gamma=0.3, **BED3D)
    run_dir = tmp_path_factory.mktemp("still3d") / sp.run_id
    runner.run(sp, run_dir, progress=False)
    return sp, run_dir


def test_a_still_3d_bed_fills_its_mu0_layers_once(still_3d):
    sp, run_dir = still_3d
    prof = profiles.load_run(run_dir)
    assert prof.columns == 16
    assert prof.particles == pytest.approx(sp.n_particles)  # Σ occupancy = N/Ω
    inside = (prof.layer >= 1) & (prof.layer <= sp.mu0)
    assert np.all(prof.occupancy[inside] == 1.0)  # one sphere per site in each of the μ0 layers
    assert np.all(prof.occupancy[~inside] == 0.0)  # heights from the floor: nothing below it or above μ0 D


def test_a_still_3d_bed_rests_at_its_lattice_height(still_3d):
    sp, run_dir = still_3d
    com = profiles.load_com(run_dir)
    assert com.z_rest == pytest.approx(sp.mu0 * sp.diameter / 2, rel=0.01)  # lattice of μ0 layers, a little squeezed


@pytest.mark.slow
def test_a_wide_3d_stack_relaxed_with_static_friction_rests_as_its_lattice(tmp_path):
    """1,000 spheres on 10 × 10 sites: with the paper's viscous friction the simple-cubic stack folds and creeps past
    relax_max_time (measured: the relaxation error after 152,000 steps); with static friction it holds, settles in a
    few thousand steps and rests as μ0 = 10 full layers, and then vibrates with the run's own contact."""
    sp = StatePoint(gamma=0.3, dimension=3, n_particles=1000, columns=10, cycles=4, transient_cycles=0, block_cycles=2,
                    relax_friction="static")
    assert sp.run_id != sp.replace(relax_friction="contact").run_id
    text = engines.get("lammps").render(sp)
    assert text.count("linear_history") == 4  # pair, floor and two side walls while relaxing; then the run's own:
    assert ["linear_history" in line for line in text.splitlines() if line.startswith("pair_coeff")] == [True, False]
    runner.run(sp, tmp_path / sp.run_id, progress=False)
    steps = int((tmp_path / sp.run_id / "relax.txt").read_text().split()[1])
    assert steps <= 20_000
    assert profiles.load_com(tmp_path / sp.run_id).z_rest == pytest.approx(sp.mu0 * sp.diameter / 2, rel=0.01)
    prof = profiles.load_run(tmp_path / sp.run_id)
    inside = (prof.layer >= 1) & (prof.layer <= sp.mu0)
    assert np.all(prof.occupancy[inside] == 1.0) and np.all(prof.occupancy[~inside] == 0.0)


def test_the_default_relaxation_renders_as_before():
    """relax_friction = "contact" (the default) leaves the input and the run id as they were."""
    sp = StatePoint(**BED3D)
    assert "relax_friction" not in sp.canonical_json()
    assert "linear_history" not in engines.get("lammps").render(sp)


@pytest.fixture(scope="module")
def vibrated_3d(tmp_path_factory):
    sp = StatePoint(gamma=2.5, **{**BED3D, "cycles": 14, "block_cycles": 3})
    run_dir = tmp_path_factory.mktemp("vib3d") / sp.run_id
    runner.run(sp, run_dir, progress=False)
    return sp, run_dir


def test_a_vibrated_3d_bed_is_analysed_like_a_2d_one(vibrated_3d):
    sp, run_dir = vibrated_3d
    analysis = runs.analyse_run(run_dir)
    row = analysis.summary.row()
    assert (row["dimension"], row["Omega"], row["sites"]) == (3, 16, "4 x 4")
    assert analysis.profile.occupancy.sum() == pytest.approx(sp.n_particles / sp.degeneracy, rel=1e-9)  # N/Ω
    assert analysis.fermi is not None and 0.8 < row["mu/(mu0 D)"] < 1.3  # a thin bed (μ0 = 4) at Γ = 2.5
    assert row["T_kin z [cm]"] > row["T_kin x [cm]"] > 0 and row["T_kin y [cm]"] > 0
    assert np.isfinite(row["T_kin x err [cm]"])
    # eqs. 1a, 2a, 2b with μ0 = N/Ω
    t_f = row["T_f [cm]"]
    assert row["dz eq2a [cm]"] == pytest.approx(theory.com_rise_eq2a(t_f, sp.diameter, 4.0))
    assert row["dz2 eq2b [cm2]"] == pytest.approx(theory.com_fluctuation_eq2b(t_f, sp.diameter, 4.0))
    assert row["T_f eq1a plate-mean [cm]"] == pytest.approx(
        theory.fermi_temperature_eq1a(2.5, sp.diameter, sp.frequency, sp.gravity, "plate_mean"))


@needs_liggghts
@pytest.mark.slow
def test_liggghts_runs_a_3d_bed_and_reports_its_kinetic_temperature(tmp_path):
    sp = StatePoint(gamma=2.5, engine="liggghts", **BED3D)
    runner.run(sp, tmp_path / sp.run_id, progress=False)
    analysis = runs.analyse_run(tmp_path / sp.run_id)
    assert analysis.profile.particles == pytest.approx(sp.n_particles, rel=1e-9)
    assert analysis.kinetic is not None and analysis.kinetic.components == ("x", "y", "z")
    assert analysis.summary.row()["T_kin z [cm]"] > 0


@pytest.mark.slow
@pytest.mark.parametrize("engine, relax_friction", [("lammps", "contact"), ("lammps", "static"),
                                                    pytest.param("liggghts", "contact", marks=needs_liggghts)])
def test_a_killed_3d_run_resumes_as_if_uninterrupted(tmp_path, engine, relax_friction):
    from helpers import kill_after_checkpoint

    from lmpgran.io.runfolder import RunFolder

    sp = StatePoint(gamma=2.5, engine=engine, waveform="triangle", relax_friction=relax_friction,
                    **{**BED3D, "cycles": 12})
    full, cut = tmp_path / "full", tmp_path / "cut"
    runner.run(sp, full, RunOptions(dump_every=500, checkpoint_every=1), progress=False)
    kill_after_checkpoint(sp, cut, 2 * sp.block_steps)
    step = RunFolder(cut).checkpoints.resume_record()["step"]
    manifest = runner.run(sp, cut, RunOptions(dump_every=500, checkpoint_every=1), progress=False)
    assert [a.resumed_from_step for a in manifest.attempts] == [0, step]
    name = engines.get(engine).dump_name()
    frames = lambda p: [(int(b.split(b"\n", 1)[0]), b) for b in p.read_bytes().split(b"ITEM: TIMESTEP\n")[1:]]
    a, b = frames(full / name), frames(cut / name)
    assert [s for s, _ in a] == [s for s, _ in b]  # every frame once, in order
    assert [f for s, f in a if s < step] == [f for s, f in b if s < step]  # the same run up to the checkpoint
    if engine == "lammps":  # one process: the resumed run repeats the uninterrupted one bit for bit
        assert (full / name).read_bytes() == (cut / name).read_bytes()
        data = lambda p: [ln for ln in p.read_text().splitlines() if not ln.startswith("#")]
        for output in ("layers_mean.txt", "velocities_surface_z.txt", "velocities_floor_y.txt"):
            assert data(full / output) == data(cut / output), output  # each block once, the same blocks
    assert profiles.load_run(cut).n_blocks == sp.n_blocks
