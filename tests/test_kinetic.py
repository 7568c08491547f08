"""The kinetic temperature: its estimators on known data, the live LAMMPS moments against a velocity dump of the same
run, and equipartition in an elastic gas without gravity (real LAMMPS)."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest
from helpers import lmp_executable

from lmpgran import engines
from lmpgran.analysis import kinetic
from lmpgran.driver import runner
from lmpgran.driver.options import RunOptions
from lmpgran.engines import lammps
from lmpgran.engines.base import BlockMoments
from lmpgran.io import dump, lammps_output
from lmpgran.io.runfolder import RunFolder
from lmpgran.model import geometry, layers
from lmpgran.model.params import StatePoint


def _gaussian_moments(sigmas, n_blocks=40, samples=50, per_layer=(8, 4, 1), seed=3):
    """Block moments of particles with Gaussian velocities of standard deviation ``sigmas`` (one per component)
    about a layer mean of 2 cm/s, ``per_layer`` particles in each layer in every sample."""
    rng = np.random.default_rng(seed)
    k, n_layers = len(sigmas), len(per_layer)
    counts = np.tile(np.asarray(per_layer, dtype=float), (n_blocks, 1))
    first, second = np.zeros((k, n_blocks, n_layers)), np.zeros((k, n_blocks, n_layers))
    for c, sigma in enumerate(sigmas):
        for i, n in enumerate(per_layer):
            v = 2.0 + sigma * rng.standard_normal((n_blocks, samples, n))
            first[c, :, i] = v.sum(axis=2).mean(axis=1)
            second[c, :, i] = (v**2).sum(axis=2).mean(axis=1)
    return BlockMoments(counts, first, second, ("x", "z") if k == 2 else ("x", "y", "z"), np.arange(1, n_layers + 1))


def test_layer_variances_and_their_errors_recover_a_known_gas():
    moments = _gaussian_moments([3.0, 5.0])
    profile = kinetic.from_moments(moments, diameter=0.2, gravity=981.0)
    assert profile.components == ("x", "z")
    truth = np.array([[9.0], [25.0]])
    pull = (profile.variance - truth) / profile.variance_error
    assert np.all(np.abs(pull) < 4)  # each layer's variance within its jackknife error
    assert np.all(np.abs(profile.mean_velocity - 2.0) < 4 * profile.mean_velocity_error)
    assert profile.t_kin[1, 0] == pytest.approx(25.0 / 981.0, rel=0.05)  # ⟨δv²⟩/g in cm
    bulk = profile.bulk(z_min=0.0)
    assert bulk.of("z")[0] == pytest.approx(25.0 / 981.0, rel=0.03)
    assert abs(bulk.anisotropy - 25.0 / 9.0) < 4 * bulk.anisotropy_error
    assert np.isnan(bulk.of("y")[0])  # a 2D bed has no y
    assert bulk.particles == pytest.approx(13.0)
    assert profile.bulk(z_min=0.2).particles == pytest.approx(5.0)  # layers 2 and 3 (centres 0.3 and 0.5 cm)


def test_the_error_bars_are_as_wide_as_the_scatter_between_gases():
    values, errors = [], []
    for seed in range(30):
        bulk = kinetic.from_moments(_gaussian_moments([3.0, 5.0], n_blocks=10, samples=5, seed=seed), 0.2,
                                    981.0).bulk(0.0)
        values.append(bulk.of("x")[0])
        errors.append(bulk.of("x")[1])
    assert np.std(values, ddof=1) == pytest.approx(np.mean(errors), rel=0.35)


def test_fluidized_layers_start_two_temperatures_below_mu_and_above_the_floor():
    assert kinetic.fluidized_from(2.0, 0.3, 0.1) == pytest.approx(1.4)
    assert kinetic.fluidized_from(0.3, 0.3, 0.1) == pytest.approx(0.1)
    assert kinetic.fluidized_from(None, None, 0.1) == pytest.approx(0.1)


# --------------------------------------------------------------------------- live against a dump


def _assert_moments_equal(live, from_dump):
    assert live.components == from_dump.components
    np.testing.assert_array_equal(live.layer, from_dump.layer)
    np.testing.assert_allclose(live.counts, from_dump.counts, rtol=1e-14, atol=0)
    for name in ("first", "second"):
        a, b = getattr(live, name), getattr(from_dump, name)
        scale = np.abs(b).max(axis=(1, 2), keepdims=True)  # per component: printed with 15 significant digits
        np.testing.assert_allclose(a, b, rtol=2e-14, atol=float(1e-13 * scale.max()))


def test_live_kinetic_temperature_is_the_dumps_to_float_precision_2d(sine_run):
    sp, run_dir = sine_run
    folder = RunFolder(run_dir)
    live = engines.get("lammps").block_moments(sp, folder)
    from_dump = kinetic.moments_from_frames(dump.read(folder.file("dump.lammpstrj")), sp)
    _assert_moments_equal(live, from_dump)
    a, b = kinetic.from_moments(live, sp.diameter, sp.gravity), kinetic.from_moments(from_dump, sp.diameter, sp.gravity)
    filled = a.count > 0.5
    np.testing.assert_allclose(a.t_kin[:, filled], b.t_kin[:, filled], rtol=1e-9)


@pytest.fixture(scope="module")
def run_3d_with_dump(tmp_path_factory):
    sp = StatePoint(gamma=2.5, dimension=3, n_particles=48, columns=4, columns_y=3, cycles=8, transient_cycles=2,
                    block_cycles=2)
    run_dir = tmp_path_factory.mktemp("kin3d") / sp.run_id
    runner.run(sp, run_dir, RunOptions(dump_every=sp.sample_every), progress=False)
    return sp, run_dir


def test_live_kinetic_temperature_is_the_dumps_to_float_precision_3d(run_3d_with_dump):
    sp, run_dir = run_3d_with_dump
    folder = RunFolder(run_dir)
    live = engines.get("lammps").block_moments(sp, folder)
    assert live.components == ("x", "y", "z") and live.first.shape[0] == 3
    _assert_moments_equal(live, kinetic.moments_from_frames(dump.read(folder.file("dump.lammpstrj")), sp))


# --------------------------------------------------------------------------- equipartition


GAS = """units cgs
dimension 3
boundary f f f
atom_style sphere
atom_modify map array
comm_modify vel yes
newton off
region box block 0 {L} 0 {L} 0 {L} units box
create_box 1 box
create_atoms 1 random {n} 4817 NULL overlap 0.21 maxtry 1000 units box
set type 1 diameter 0.2
set type 1 mass 0.004188
# all the energy starts in the vertical: only collisions can share it out
variable vz0 atom 20.0*normal(0.0,1.0,9127)
velocity all set 0.0 0.0 v_vz0 units box
pair_style granular
pair_coeff * * hertz 4472135.954999579 0.0 damping mass_velocity tangential linear_nohistory 0.0 0.0
neighbor 0.02 bin
neigh_modify delay 0 every 1 check yes
fix integrate all nve/sphere
fix walls all wall/reflect xlo EDGE xhi EDGE ylo EDGE yhi EDGE zlo EDGE zhi EDGE
timestep 2e-05
run {transient}
{sampling}
run {steps}
"""


def test_an_elastic_gas_without_gravity_shares_its_energy_equally(tmp_path):
    space = geometry.SPACES[3]
    n_layers, box = 5, 1.0
    sampling = "\n".join([
        "variable one atom 1.0", "variable h_mean atom z",
        *(f"variable v{axis}2 atom v{axis}*v{axis}" for axis in space.moving_axes),
        f"variable layer_mean atom {layers.lammps_chunk_formula('v_h_mean', 0.2, 0)}",
        f"compute layers all chunk/atom v_layer_mean nchunk once limit {n_layers} exact ids every compress no",
        (f"fix layers all ave/chunk 50 100 5000 layers {' '.join(lammps.chunk_values(space, 'mean'))} norm none "
         "format ' %.15g' file layers.txt"),
    ])
    (tmp_path / "in.gas").write_text(GAS.format(L=box, n=24, transient=40000, sampling=sampling, steps=400000))
    done = subprocess.run([lmp_executable(), "-in", "in.gas", "-nocite", "-screen", "none"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, (tmp_path / "log.lammps").read_text()[-2000:]
    blocks = lammps_output.read_ave_chunk(tmp_path / "layers.txt")
    moments = lammps.moments_of(blocks, space, layers.window_layers(0, n_layers))
    bulk = kinetic.from_moments(moments, 0.2, 981.0).bulk(z_min=0.0)
    t, err = bulk.t_kin, bulk.t_kin_error
    assert bulk.particles == pytest.approx(24)
    for a in range(3):
        for b in range(a + 1, 3):  # equipartition between every pair of components, within 3 combined errors
            assert abs(t[a] - t[b]) < 3 * np.hypot(err[a], err[b]), (t, err)
    assert abs(bulk.anisotropy - 1.0) < 3 * bulk.anisotropy_error
    assert np.all(err / t < 0.1)  # a test with teeth: errors of a few per cent


def test_analyze_on_a_3d_dump_bins_heights_along_z_as_the_live_profile(run_3d_with_dump, tmp_path):
    from lmpgran import report
    from lmpgran.analysis import profiles

    _sp, run_dir = run_3d_with_dump
    analysis = report.analyse_dump(run_dir / "dump.lammpstrj")
    assert analysis.settings["axis"] == ("z", "statepoint.json") and analysis.settings["columns"][0] == 12
    live = profiles.load_run(run_dir)
    ours = analysis.profile
    both = np.intersect1d(ours.layer, live.layer)
    np.testing.assert_allclose(ours.occupancy_blocks[:, np.isin(ours.layer, both)],
                               live.occupancy_blocks[:, np.isin(live.layer, both)], rtol=1e-12)
    # a foreign copy of the dump (no run folder beside it): z is the vertical of a 3D dump
    (tmp_path / "copy.lammpstrj").write_bytes((run_dir / "dump.lammpstrj").read_bytes())
    assert report.analyse_dump(tmp_path / "copy.lammpstrj").settings["axis"] == ("z", "dump")


# --------------------------------------------------------------------------- velocity distributions


def test_velocity_histograms_are_normalised_and_their_variance_is_the_live_t_kin(sine_run):
    from lmpgran.analysis import velocity

    sp, run_dir = sine_run
    folder = RunFolder(run_dir)
    engine = engines.get("lammps")
    histograms, moments = engine.band_histograms(sp, folder), engine.block_moments(sp, folder)
    assert histograms.components == ("x", "z") and histograms.counts.shape[:3] == (3, 2, sp.n_blocks)
    found = velocity.distributions(histograms, moments)
    assert {(d.band.name, d.component) for d in found} >= {("floor", "x"), ("floor", "z"), ("surface", "x")}
    for d in found:
        dc = np.diff(d.c)[0]
        assert d.in_range == pytest.approx(1.0, abs=1e-12)  # every velocity of the band's layers, once
        assert d.pdf.sum() * dc == pytest.approx(d.in_range, rel=1e-12)  # a density in c
        # the histogram's variance is the band's ⟨δv²⟩ from the live moments, to its bin width: binning moves each
        # velocity by at most half a bin, the variance by at most σ·w + w²/4; where many velocities stand behind it
        # the rounding averages out (a dilute band holds a few particles' velocities, each over many samples)
        width = float(np.diff(histograms.edges)[0])
        assert abs(d.variance_histogram - d.sigma**2) <= d.sigma * width + width**2 / 4
        if d.velocities >= 2000:
            assert d.variance_histogram == pytest.approx(d.sigma**2, rel=0.02)
        assert np.isfinite(d.kurtosis) and d.kurtosis_error > 0


def test_tail_measures_are_those_of_a_gaussian_for_a_gaussian():
    from lmpgran.analysis import velocity
    from lmpgran.engines.base import BandHistograms
    from lmpgran.model import bands

    rng = np.random.default_rng(7)
    edges = bands.histogram_edges(8.0)
    band = bands.Band("surface", 1, 1)
    n_blocks, per_block = 10, 20000
    v = rng.standard_normal((n_blocks, per_block))
    counts = np.array([np.histogram(b, edges)[0] for b in v], dtype=float)[None, None]
    moments = BlockMoments(np.full((n_blocks, 1), per_block / 10.0), v.sum(axis=1)[None, :, None] / 10.0,
                           (v**2).sum(axis=1)[None, :, None] / 10.0, ("z",), np.array([1]))
    (d,) = velocity.distributions(BandHistograms((band,), ("z",), edges, counts, 10), moments)
    assert abs(d.kurtosis - 3.0) < 4 * d.kurtosis_error and d.kurtosis_error < 0.05
    assert abs(d.tail_ratio - 1.0) < 4 * d.tail_ratio_error
    assert abs(d.tail_exponent - 2.0) < 4 * d.tail_exponent_error
    core = np.abs(d.c) < 2
    pull = (d.pdf[core] - velocity.gaussian(d.c[core])) / d.pdf_error[core]
    assert np.mean(pull**2) < 2.0  # f(c) is the Gaussian within its error bars
    c = np.linspace(-12, 12, 24001)
    for law in (velocity.gaussian, velocity.stretched):  # both references are unit-variance densities
        assert np.trapezoid(law(c), c) == pytest.approx(1.0, rel=1e-6)
        assert np.trapezoid(c**2 * law(c), c) == pytest.approx(1.0, rel=1e-4)


def test_velocity_histograms_from_a_dump_are_the_live_ones(sine_run):
    # what the LIGGGHTS engine computes from its samples (bands.histogram_sample per sample, summed per block)
    # is what LAMMPS's fix ave/histo accumulates live, bin for bin
    from lmpgran.model import bands, layers

    sp, run_dir = sine_run
    folder = RunFolder(run_dir)
    live = engines.get("lammps").band_histograms(sp, folder)
    transient, per_block = sp.transient_blocks * sp.block_steps, sp.block_steps // sp.sample_every
    samples = [bands.histogram_sample(layers.layer_index(f.position("y") - sp.floor_mean, sp.diameter),
                                      np.stack([f["vx"], f["vy"]]), sp.velocity_bands, sp.velocity_range)
               for f in dump.read(folder.file("dump.lammpstrj")) if f.step > transient]
    n_blocks = len(samples) // per_block
    summed = np.asarray(samples[:n_blocks * per_block]).reshape(n_blocks, per_block, *samples[0].shape).sum(axis=1)
    assert n_blocks == sp.n_blocks and summed.sum() > 0
    np.testing.assert_array_equal(np.moveaxis(summed, 0, 2), live.counts)
