"""`analyze` on dumps: the same profile as the live run, on foreign dumps, through MDAnalysis, and bad input."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from lmpgran import report
from lmpgran.analysis import profiles
from lmpgran.io import dump
from lmpgran.report import dumps as report_dumps

DATA = Path(__file__).parent / "data"


def _counts(profile):
    """Integer counts per block and layer (occupancy × Ω × samples per block)."""
    return dict(zip(profile.layer.tolist(), np.rint(profile.occupancy_blocks * profile.columns
                                                    * profile.samples_per_block).astype(int).T.tolist()))


def _reader_lines(stderr):
    """The lines of ``stderr`` other than the fits' warnings (a dilute pour's Fermi fit is at its Boltzmann limit,
    an LJ crystal's a step between layers: tests/test_identification.py), each of which must be one."""
    lines = stderr.splitlines()
    fit_lines = [line for line in lines if " fit at its Boltzmann limit" in line or " fit failed: " in line]
    return [line for line in lines if line not in fit_lines]


def _nonzero(counts):
    return {k: v for k, v in counts.items() if any(v)}


def test_dump_profile_equals_live_profile_bin_for_bin(sine_run):
    """A run with a dump every sample: analyze on the dump gives LAMMPS's live histogram exactly."""
    sp, run_dir = sine_run
    live = profiles.load_run(run_dir, "mean")
    analysis = report.analyse_dump(run_dir / "dump.lammpstrj")
    ours = analysis.profile
    assert analysis.settings["floor"] == (sp.floor_mean, "statepoint.json")
    assert ours.samples_per_block == live.samples_per_block and ours.n_blocks == live.n_blocks
    assert _nonzero(_counts(ours)) == _nonzero(_counts(live))
    np.testing.assert_allclose(analysis.fermi.params["T_f"], report.analyse_run(run_dir).fermi.params["T_f"],
                               rtol=1e-6)  # the live counts are printed with 15 digits


def test_floor_series_equals_live_floor_reference(sine_run):
    """Heights from the instantaneous floor (com.txt column 2) reproduce layers_floor.txt."""
    _sp, run_dir = sine_run
    live = profiles.load_run(run_dir, "floor")
    series = profiles.load_floor_series(run_dir / "com.txt", column=2)
    ours = report.analyse_dump(run_dir / "dump.lammpstrj", floor=series).profile
    a, b = _nonzero(_counts(ours)), _nonzero(_counts(live))
    assert a.keys() == b.keys()
    moved = sum(abs(x - y) for k in a for x, y in zip(a[k], b[k]))
    assert moved <= 2, "com.txt prints the floor with 15 digits; at most a disc on a layer edge may move"


def test_uniform_lattice_is_flat():
    """The fcc lattice of atom_scaled at step 0: 6 layers of a/2, 18 atoms each, from the floor at −a/4."""
    a = (4 / 0.8442) ** (1 / 3)
    first = dump.read_frames(DATA / "atom_scaled.lammpstrj")[:1]
    counter, read = profiles.count_heights(first, "z", a / 2, -a / 4)
    prof = counter.profile(columns=18, samples_per_block=1)
    np.testing.assert_array_equal(prof.layer, np.arange(1, 8))  # and the empty layer above the top
    np.testing.assert_array_equal(prof.occupancy, [1, 1, 1, 1, 1, 1, 0])
    assert read.frames_used == 1 and read.atoms_max == 108


def test_heights_are_measured_from_the_floor():
    positions = np.array([3.0, 3.5, 4.2])
    np.testing.assert_allclose(profiles.heights_above(positions, 2.0, 0.2), [1.0, 1.5, 2.2])
    np.testing.assert_allclose(profiles.heights_above(positions, "lowest", 0.2), [0.1, 0.6, 1.3])
    series = profiles.FloorSeries(np.array([0, 100]), np.array([0.0, 1.0]))
    np.testing.assert_allclose(profiles.heights_above(positions, series, 0.2, step=50), positions - 0.5)
    with pytest.raises(ValueError, match="outside its range"):
        series.at(200)


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "lmpgran", "analyze", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd, check=False)


def test_cli_on_lammps_pour_example(tmp_path):
    """LAMMPS's examples/pour (atom count 0 → 120): profile.csv, fit.json, profile.png and a summary."""
    out = tmp_path / "pour"
    res = _cli(DATA / "pour.lammpstrj", "--skip-frames", "1", "-o", out)
    assert res.returncode == 0, res.stderr
    assert "9 frames read, 8 counted" in res.stdout and "40–120 particles" in res.stdout
    assert "layer_width = 1.0 (dump)" in res.stdout  # from the radius column: diameter 1
    table = np.genfromtxt(out / "profile.csv", delimiter=",", names=True)
    assert table["occupancy"].sum() == pytest.approx((40 * 3 + 80 * 3 + 120 * 2) / 8)
    fit = json.loads((out / "fit.json").read_text())
    assert fit["frames"]["used"] == 8 and fit["settings"]["floor"] == {"value": "lowest", "from": "default"}
    assert (out / "profile.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(out.glob(".*tmp"))


def test_cli_on_liggghts_tutorial(tmp_path):
    res = _cli(DATA / "liggghts_custom.liggghts", "--floor", "0", "--blocks", "3", "-o", tmp_path / "l")
    assert res.returncode == 0, res.stderr
    assert "68–68 particles" in res.stdout and "floor = 0.0 (option)" in res.stdout


def test_cli_bad_input_names_the_parameter(tmp_path):
    res = _cli(DATA / "pour.lammpstrj", "--layer-width", "-1", "-o", tmp_path / "x")
    assert res.returncode == 2 and "layer-width" in res.stderr and not (tmp_path / "x").exists()
    res = _cli(DATA / "pour.lammpstrj", "--floor", "bottom", "-o", tmp_path / "x")
    assert res.returncode == 2 and "floor" in res.stderr
    res = _cli(tmp_path / "missing.lammpstrj", "-o", tmp_path / "x")
    assert res.returncode == 2 and "missing.lammpstrj" in res.stderr
    res = _cli(DATA / "custom_units_time.lammpstrj", "-o", tmp_path / "x")  # no radius column
    assert res.returncode == 2 and "layer_width" in res.stderr and "--layer-width" in res.stderr
    assert not (tmp_path / "x").exists()


def test_cli_damaged_dump_strict_and_lenient(tmp_path):
    blob = (DATA / "pour.lammpstrj").read_bytes()
    cut = tmp_path / "cut.lammpstrj"
    cut.write_bytes(blob[:-300])
    res = _cli(cut, "-o", tmp_path / "x")
    assert res.returncode == 2 and "truncated" in res.stderr and "line" in res.stderr and not (tmp_path / "x").exists()
    res = _cli(cut, "--lenient", "-o", tmp_path / "y")
    assert res.returncode == 0 and "8 frames read" in res.stdout
    (line,) = _reader_lines(res.stderr)  # one line, without lmpgran's own source line
    assert line.startswith("lmpgran: warning: ") and "cut.lammpstrj: line" in line and "truncated" in line


def test_mdanalysis_formats_give_the_same_profile(tmp_path, sine_run):
    """The run's dump written as DCD by MDAnalysis, analysed through DensityProfile, equals the dump's profile."""
    import MDAnalysis as mda  # a dependency of lmpgran: without it this fails, it does not skip
    sp, run_dir = sine_run
    frames = dump.read_frames(run_dir / "dump.lammpstrj")
    u = mda.Universe.empty(frames[0].n_atoms, trajectory=True)
    dcd = tmp_path / "bed.dcd"
    with mda.Writer(str(dcd), n_atoms=u.atoms.n_atoms) as w:
        for f in frames:
            xyz = np.zeros((f.n_atoms, 3))
            xyz[:, :2] = f.positions()
            u.atoms.positions = xyz
            u.trajectory.ts.dimensions = [10, 10, 10, 90, 90, 90]
            w.write(u.atoms)
    skip = sum(f.step <= sp.transient_blocks * sp.block_steps for f in frames)
    via_mda = report.analyse_dump(dcd, axis="y", layer_width=sp.diameter, columns=sp.columns, floor=sp.floor_mean,
                                  skip_frames=skip, samples_per_block=sp.block_steps // sp.sample_every)
    ours = report.analyse_dump(run_dir / "dump.lammpstrj").profile
    a, b = _nonzero(_counts(via_mda.profile)), _nonzero(_counts(ours))
    assert a.keys() == b.keys()
    moved = sum(abs(x - y) for k in a for x, y in zip(a[k], b[k]))
    assert moved <= 4, "DCD stores float32 positions: only discs within ~1e-7 cm of a layer edge may move"
    res = _cli(dcd, "--axis", "y", "--layer-width", sp.diameter, "--columns", sp.columns, "-o", tmp_path / "d")
    assert res.returncode == 0, res.stderr
    assert f"{len(frames)} frames read" in res.stdout


def test_default_axis_is_y_for_2d_dumps():
    """A 2D run dumps z = 0 (or no z at all): heights go along y; a 3D dump uses z."""
    box = dump.Box(np.array([[0, 1], [0, 5], [-0.1, 0.1]]), np.zeros(3))
    xy = {"id": np.arange(1, 4), "x": np.array([0.1, 0.5, 0.9]), "y": np.array([0.1, 0.3, 0.5]),
          "radius": np.full(3, 0.1)}
    flat = dump.Frame(0, None, box, {**xy, "z": np.zeros(3)}, n_atoms=3)
    assert report_dumps._first_frame_defaults(flat) == {"axis": "y", "layer_width": 0.2}
    assert report_dumps._first_frame_defaults(dump.Frame(0, None, box, xy, n_atoms=3))["axis"] == "y"
    deep = dump.Frame(0, None, box, {**xy, "z": np.array([0.0, 0.05, -0.05])}, n_atoms=3)
    assert report_dumps._first_frame_defaults(deep)["axis"] == "z"


# --------------------------------------------------------------------------- the dumps users have (issue 18)


def test_cli_reads_string_columns_and_ignores_them(tmp_path):
    res = _cli(DATA / "element.lammpstrj", "--layer-width", "0.84", "-q", "-o", tmp_path / "e")
    assert res.returncode == 0, res.stderr
    assert "3 frames read, 3 counted (steps 0…500), 108–108 particles" in res.stdout


def test_cli_series_in_lexicographic_order_skips_the_right_frames(tmp_path):
    """What an unquoted shell glob hands over (steps 0, 100, 1000, 50): read in step order, the first skipped."""
    files = [DATA / "series_bin" / f"dump.{s}.bin" for s in ("0", "100", "1000", "50")]
    res = _cli(*files, "--layer-width", "0.84", "--skip-frames", "1", "-q", "-o", tmp_path / "s")
    assert res.returncode == 0, res.stderr
    assert "4 frames read, 3 counted (steps 50…1000)" in res.stdout
    assert res.stdout.count("note: 4 files given out of step order, read by their first steps: dump.0.bin (0), "
                            "dump.50.bin (50)") == 1
    fit = json.loads((tmp_path / "s" / "fit.json").read_text())
    assert fit["frames"]["first_step"] == 50 and [Path(p).name for p in fit["sources"]][1] == "dump.50.bin"


def test_cli_repeated_step_warns_on_one_line_and_dedupes(tmp_path):
    for mode, counted in (("first", 5), ("last", 5), ("none", 6)):
        res = _cli(DATA / "repeat_step.lammpstrj", "--layer-width", "0.84", "--dedupe", mode, "-q", "-o", tmp_path / mode)
        assert res.returncode == 0, res.stderr
        (line,) = _reader_lines(res.stderr)
        assert line.startswith("lmpgran: warning: ") and "step 500 repeats at frame 3" in line
        assert f"{counted} frames read" in res.stdout


def test_cli_crlf_said_once_in_the_summary(tmp_path):
    crlf = tmp_path / "pour_crlf.lammpstrj"
    crlf.write_bytes((DATA / "pour.lammpstrj").read_bytes().replace(b"\n", b"\r\n"))
    res = _cli(crlf, "--skip-frames", "1", "-q", "-o", tmp_path / "c")
    assert res.returncode == 0 and _reader_lines(res.stderr) == []
    assert "9 frames read, 8 counted" in res.stdout and res.stdout.count("CRLF") == 1
    assert f"note: {crlf}: CRLF (Windows) line ends, read as LF" in res.stdout


def test_cli_old_style_binary_with_names(tmp_path):
    res = _cli(DATA / "liggghts_binary.bin", "--names", "id,type,x,y,z,vx,vy,vz,radius", "--floor", "0",
               "--blocks", "3", "-q", "-o", tmp_path / "b")
    assert res.returncode == 0, res.stderr
    text = _cli(DATA / "liggghts_custom.liggghts", "--floor", "0", "--blocks", "3", "-q", "-o", tmp_path / "t")
    assert "68–68 particles" in res.stdout
    assert res.stdout.splitlines()[2] == text.stdout.splitlines()[2]  # the same profile line


def test_cli_zst_without_zstandard_is_one_line(tmp_path, monkeypatch, capsys):
    from lmpgran import cli

    monkeypatch.setitem(sys.modules, "zstandard", None)  # as if it were not installed
    path = tmp_path / "pour.lammpstrj.zst"
    path.write_bytes(b"\x28\xb5\x2f\xfd" + b"\0" * 16)
    assert cli.main(["analyze", str(path), "-q", "-o", str(tmp_path / "z")]) == 2
    err = capsys.readouterr().err
    assert err == f"lmpgran: error: {path}: a zstd-compressed dump needs the zstandard package: pip install zstandard\n"


def test_cli_unexpected_failure_is_one_line(tmp_path, monkeypatch, capsys):
    """Whatever goes wrong inside the analysis (here a library error) ends in one line naming the files."""
    from lmpgran import cli

    def broken(*_args, **_kwargs):
        raise AttributeError("'NoneType' object has no attribute 'n_atoms'")

    monkeypatch.setattr(report, "analyse_dump", broken)
    assert cli.main(["analyze", str(DATA / "pour.lammpstrj"), "-q", "-o", str(tmp_path / "u")]) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith(f"lmpgran: error: {DATA / 'pour.lammpstrj'}: cannot be analysed (AttributeError")


def test_analyze_reads_only_the_columns_it_uses(monkeypatch):
    asked = []
    real = dump.read

    def spy(paths, **options):
        asked.append(options.get("columns"))
        return real(paths, **options)

    monkeypatch.setattr(dump, "read", spy)
    report.analyse_dump(DATA / "pour.lammpstrj", skip_frames=1)
    assert asked == [["radius", "diameter"], ["z"]]  # the defaults' first frame, then the heights
