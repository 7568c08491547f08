"""Looking at the bed: the snapshot figure (four phases of a cycle, to scale) and ``movie`` (.gif, .mp4), read back.

Two short real LAMMPS runs with a dump (2D: 40 discs, 3D: 32 spheres; 4 cycles, 20 frames per cycle, about 2 s
each), the 2D one run as a one-point sweep whose spec asks for the dump.  The movies are read back with Pillow
(.gif) and imageio-ffmpeg (.mp4); the circles drawn are checked against the dump's radii in data units and in
pixels; every bad input is one line and exit 2.
"""

from __future__ import annotations

import math
import shutil

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import EllipseCollection
from PIL import Image

from lmpgran import cli, paper
from lmpgran.driver import sweep
from lmpgran.driver.options import RunOptions
from lmpgran.errors import ParameterError
from lmpgran.io import dump
from lmpgran.io.runfolder import RunFolder
from lmpgran.model.geometry import AXES
from lmpgran.model.params import StatePoint
from lmpgran.plot import bed as beds
from lmpgran.plot import movie as movies
from lmpgran.report import bed

#: A small short bed: 4 cycles of 4200 steps, a dump every 210 steps (20 frames per cycle, 81 in all).
SMALL = {"n_particles": 40, "columns": 4, "cycles": 4, "transient_cycles": 2, "block_cycles": 1}
DUMP_EVERY = 210
FRAMES = 4 * 4200 // DUMP_EVERY + 1


@pytest.fixture(scope="module")
def root_2d(tmp_path_factory):
    """A results root holding the snapshot sweep, shortened: one 2D run whose spec asks for a dump."""
    root = tmp_path_factory.mktemp("movie")
    spec = sweep.parse_spec({"name": f"{paper.SNAPSHOT}_quick", "dump_every": DUMP_EVERY, "base": SMALL,
                             "grid": {"gamma": [2.0]}})
    (outcome,) = sweep.run_sweep(spec, root, executor=sweep.LocalPool(1), progress=False)
    assert outcome.done, outcome.error
    return root


@pytest.fixture(scope="module")
def run_2d(root_2d):
    """The 2D run folder of :func:`root_2d`."""
    (run,) = (r for r in (root_2d / f"{paper.SNAPSHOT}_quick").iterdir() if RunFolder(r).is_run())
    return run


@pytest.fixture(scope="module")
def run_3d(tmp_path_factory):
    from lmpgran.driver import runner

    sp = StatePoint(dimension=3, n_particles=32, **{k: v for k, v in SMALL.items() if k != "n_particles"})
    run_dir = tmp_path_factory.mktemp("movie3d") / sp.run_id
    runner.run(sp, run_dir, RunOptions(dump_every=DUMP_EVERY), progress=False)
    return run_dir


def _main(argv, capsys):
    """``cli.main`` (argparse's exits caught): (status, stdout, stderr)."""
    try:
        status = cli.main([str(a) for a in argv])
    except SystemExit as done:
        status = done.code
    out, err = capsys.readouterr()
    return status, out, err


def _leftovers(folder):
    return sorted(p.name for p in folder.iterdir() if ".tmp" in p.name)


# --------------------------------------------------------------------------- the movie, read back


def test_gif_has_every_frame_asked_for_at_the_figure_size(run_2d, tmp_path, capsys, monkeypatch):
    pictures = []

    class Recorded(beds.BedMovie):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            pictures.append(self)

    monkeypatch.setattr(bed, "BedMovie", Recorded)
    out = tmp_path / "bed.gif"
    status, text, err = _main(["movie", run_2d, "-o", out, "--every", "4", "-q"], capsys)
    assert status == 0, err
    expected = math.ceil(FRAMES / 4)
    with Image.open(out) as gif:
        assert gif.n_frames == expected
        size = gif.size
    (picture,) = pictures
    w, h = picture.figure.get_size_inches() * picture.figure.dpi
    assert size == (round(w), round(h)) and size[0] % 2 == 0 == size[1] % 2
    assert f"wrote {out}: {expected} frames of {size[0]} × {size[1]} pixels at 10 fps (steps 0…16800)" in text
    assert _leftovers(tmp_path) == []


def test_mp4_reads_back_with_its_frames_and_size(run_2d, tmp_path, capsys):
    if movies.ffmpeg_executable() is None:
        pytest.skip("no ffmpeg on PATH and imageio-ffmpeg not installed (pip install imageio-ffmpeg)")
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg", reason="reading an .mp4 back needs imageio-ffmpeg")
    out = tmp_path / "bed.mp4"
    status, text, err = _main(["movie", run_2d, "-o", out, "--frames", "20:40", "--every", "2", "--fps", "5", "-q"],
                              capsys)
    assert status == 0, err
    reader = imageio_ffmpeg.read_frames(str(out))
    meta = next(reader)
    count = sum(1 for _ in reader)
    assert count == 10 and meta["fps"] == pytest.approx(5.0)
    assert f"{meta['size'][0]} × {meta['size'][1]} pixels" in text and "(steps 4200…7980)" in text
    assert _leftovers(tmp_path) == []


@pytest.mark.parametrize("suffix", [".gif", ".mp4"])
def test_a_stopped_movie_leaves_no_file(run_2d, tmp_path, suffix):
    if suffix == ".mp4" and movies.ffmpeg_executable() is None:
        pytest.skip("no ffmpeg on PATH and imageio-ffmpeg not installed")
    calls, seen = [], []

    def check():  # called once per frame read in the first pass, then once per frame drawn
        calls.append(1)
        if len(calls) == FRAMES + 4:
            seen.extend(p.name for p in tmp_path.iterdir())
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        bed.write_movie(run_2d, tmp_path / f"bed{suffix}", every=8, progress=False, check=check)
    if suffix == ".mp4":
        assert [name for name in seen if name.endswith(f".tmp{suffix}")], seen  # ffmpeg was writing it
    assert list(tmp_path.iterdir()) == []


def test_3d_movie_has_a_side_view_and_a_slice(run_3d, tmp_path):
    written = bed.write_movie(run_3d, tmp_path / "bed.gif", frames=slice(None, 6), progress=False)
    with Image.open(written.path) as gif:
        assert (gif.n_frames, gif.size) == (6, written.size) == (written.frames, written.size)
    sp = RunFolder(run_3d).statepoint()
    picture = beds.BedMovie(bed.scene(sp, top=1.0, speed_max=1.0))
    assert [p.view.name for p in picture.panels] == ["side view", "slice"]


# --------------------------------------------------------------------------- the snapshot figure


def _collection(ax):
    (particles,) = [c for c in ax.collections if isinstance(c, EllipseCollection)]
    return particles


def test_snapshot_shows_four_phases_to_scale_with_the_floor_where_it_was(run_2d):
    sp = RunFolder(run_2d).statepoint()
    fig = bed.bed_snapshot(run_2d)
    FigureCanvasAgg(fig).draw()
    *panels, colourbar = fig.axes
    assert len(panels) == 4 and "cm/s" in colourbar.get_ylabel()
    last = list(dump.read(run_2d / "dump.lammpstrj"))[-21:]  # the last whole cycle (cycle 3) and the frame after it
    for ax, name, frame in zip(panels, ("0", "1/4", "1/2", "3/4"), last[0:20:5]):
        assert ax.get_title().startswith(f"phase {name} ("), ax.get_title()
        assert f"t = {frame.step * sp.timestep:.4f} s, cycle 3" in ax.get_title()
        particles = _collection(ax)
        assert particles._units == "xy" and ax.get_aspect() == 1.0
        np.testing.assert_allclose(particles.get_widths() / 2, frame["radius"])  # radii in data units (cm)
        np.testing.assert_allclose(particles.get_offsets(), np.column_stack([frame["x"], frame["y"]]))
        # and in pixels: the circle's radius is the radius's length on the axes
        per_cm = ax.transData.transform([(1.0, 0.0)])[0, 0] - ax.transData.transform([(0.0, 0.0)])[0, 0]
        per_cm_up = ax.transData.transform([(0.0, 1.0)])[0, 1] - ax.transData.transform([(0.0, 0.0)])[0, 1]
        pixels = particles.get_transform().get_matrix() @ particles.get_transforms()  # unit circle → display
        np.testing.assert_allclose(pixels[:, 0, 0], frame["radius"] * per_cm, rtol=1e-6)
        np.testing.assert_allclose(pixels[:, 1, 1], frame["radius"] * per_cm_up, rtol=1e-6)
        np.testing.assert_allclose(pixels[:, 0, 1], 0.0, atol=1e-9)  # circles, not tilted ellipses
        speeds = np.hypot(frame["vx"], frame["vy"])
        np.testing.assert_allclose(particles.get_array(), speeds)
        (floor,) = [p for p in ax.patches if p.get_hatch()]
        assert floor.get_y() + floor.get_height() == pytest.approx(float(sp.floor_position(frame.step)))


def test_snapshot_of_other_phases(run_2d):
    fig = bed.bed_snapshot(run_2d, phases=(0.1, 0.6))
    assert [ax.get_title().split("\n")[0] for ax in fig.axes[:2]] == ["phase 0.1 (0.10)", "phase 0.6 (0.60)"]
    for bad in ((), (1.0,), (-0.1, 0.5)):
        with pytest.raises(ParameterError, match="phases"):
            bed.bed_snapshot(run_2d, phases=bad)


def test_3d_snapshot_has_a_side_view_and_a_slice_per_phase(run_3d):
    sp = RunFolder(run_3d).statepoint()
    fig = bed.bed_snapshot(run_3d)
    *panels, _colourbar = fig.axes
    assert len(panels) == 8
    assert all("side view" in ax.get_title() for ax in panels[:4])
    assert all("slice |y − 0.4| < 0.2 cm" in ax.get_title() for ax in panels[4:])
    frame = list(dump.read(run_3d / "dump.lammpstrj"))[-21]  # phase 0 of the last whole cycle
    side, cut = _collection(panels[0]), _collection(panels[4])
    assert len(side.get_offsets()) == sp.n_particles
    inside = np.abs(np.asarray(frame["y"]) - 0.4) < sp.diameter
    assert 0 < len(cut.get_offsets()) == inside.sum() < sp.n_particles
    np.testing.assert_allclose(np.sort(cut.get_offsets()[:, 1]), np.sort(np.asarray(frame["z"])[inside]))


def test_views_come_from_the_geometry():
    assert [v.name for v in beds.views(StatePoint().geometry)] == ["bed"]
    side, cut = beds.views(StatePoint(dimension=3, n_particles=64, columns=4, columns_y=2).geometry)
    assert (side.horizontal, side.vertical, side.depth) == ("x", "z", "y") and side.half_thickness is None
    assert (cut.middle, cut.half_thickness) == (pytest.approx(0.2), pytest.approx(0.2))
    positions = np.zeros((3, 3))
    positions[:, AXES.index("y")] = [0.1, 0.5, 0.3]
    assert side.shown(positions).tolist() == [1, 2, 0]  # farthest first
    assert cut.shown(positions).tolist() == [2, 0]  # |y − 0.2| < 0.2


def test_periodic_sides_are_dashed_and_a_triangle_floor_is_where_it_is():
    sp = StatePoint(n_particles=8, columns=4, lateral="periodic", waveform="triangle")
    steps = [0, sp.steps_per_cycle // 4, sp.steps_per_cycle // 2]
    positions = np.zeros((8, 3))
    positions[:, 0] = np.tile([0.1, 0.3, 0.5, 0.7], 2)
    positions[:, 1] = np.repeat([0.1, 0.3], 4) + 0.5
    frames = [beds.BedFrame(positions, np.arange(8.0), np.full(8, sp.radius), float(sp.floor_position(k)),
                            k * sp.timestep, f"step {k}") for k in steps]
    fig = beds.snapshot_figure(frames, bed.scene(sp, frames))
    for ax, k in zip(fig.axes[:3], steps):
        sides = [line for line in ax.get_lines() if line.get_xdata()[0] == line.get_xdata()[1]]
        assert len(sides) == 2 and all(line.get_linestyle() == "--" for line in sides)
        (floor,) = [p for p in ax.patches if p.get_hatch()]
        assert floor.get_y() + floor.get_height() == pytest.approx(float(sp.floor_position(k)))
    assert [float(sp.floor_position(k)) for k in steps] == pytest.approx([0.0, sp.amplitude, 0.0], abs=1e-9)


def test_phase_frames_picks_the_last_whole_cycle():
    period = 0.05
    frames = [beds.BedFrame(np.zeros((1, 3)), np.zeros(1), np.ones(1), 0.0, k * period / 8) for k in range(8 * 5 + 3)]
    chosen = bed.phase_frames(iter(frames), period)
    assert [round(f.time / period, 3) for f in chosen] == [4.0, 4.25, 4.5, 4.75]
    short = bed.phase_frames(frames[:6], period)  # less than a cycle: the nearest there are
    assert [round(f.time / period, 3) for f in short] == [0.0, 0.25, 0.5, 0.625]


# --------------------------------------------------------------------------- the report


def test_the_report_draws_the_bed_from_the_run_with_a_dump(root_2d, tmp_path):
    written = paper.write(root_2d, tmp_path / "report")
    assert (tmp_path / "report" / "fig12_bed.png").read_bytes()[:4] == b"\x89PNG"
    text = (tmp_path / "report" / "report.md").read_text()
    section = text.split("## The bed")[1].split("##")[0]
    assert f"of {paper.SNAPSHOT}_quick" in section and "![the bed at four phases of one cycle](fig12_bed.png)" in section
    assert "fig12_bed.png" not in text.split("## Figures")[1] and len(written) == 2


def test_the_report_without_a_dump_says_how_to_make_one(tmp_path):
    paper.write(tmp_path, tmp_path / "report")
    section = (tmp_path / "report" / "report.md").read_text().split("## The bed")[1].split("##")[0]
    assert "No run of this study wrote a dump" in section
    assert f"python -m lmpgran sweep {paper.SNAPSHOT}_quick --root {tmp_path}" in section
    assert not (tmp_path / "report" / "fig12_bed.png").exists()


def test_a_spec_asks_for_dumps():
    assert sweep.builtin_spec(f"{paper.SNAPSHOT}_quick").dump_every == 245
    assert sweep.parse_spec({"name": "s", "grid": {"gamma": [2.0]}}).dump_every is None
    for bad in (0, -3, 2.5, True, "100"):
        with pytest.raises(ParameterError, match="dump_every"):
            sweep.parse_spec({"name": "s", "dump_every": bad, "grid": {"gamma": [2.0]}})


# --------------------------------------------------------------------------- bad input: one line, exit 2


def _damaged(run_2d, tmp_path):
    """A copy of the run whose dump ends in the middle of a frame."""
    copy = tmp_path / "damaged"
    shutil.copytree(run_2d, copy)
    lines = (copy / "dump.lammpstrj").read_text().splitlines(keepends=True)
    (copy / "dump.lammpstrj").write_text("".join(lines[: len(lines) // 2 + 3]) + "1 0.1 0.")
    return copy


CASES = [
    # (arguments, with {run} the 2D run, {tmp} a scratch folder; a fragment the one line must hold)
    (["movie", "{tmp}/plain"], "not an lmpgran run folder"),
    (["movie", "{tmp}/missing"], "no such run folder"),
    (["movie", "{tmp}/bare"], "--dump-every"),
    (["movie", "{run}", "-o", "{tmp}/bed.avi"], "a movie ends in .gif or .mp4"),
    (["movie", "{run}", "-o", "{tmp}/no/such/bed.gif"], "no such folder"),
    (["movie", "{run}", "-o", "{tmp}/bed.gif", "--every", "0"], "every"),
    (["movie", "{run}", "-o", "{tmp}/bed.gif", "--frames", "7"], "frames = '7'"),
    (["movie", "{run}", "-o", "{tmp}/bed.gif", "--frames", "200:"], "selects none of the dump's 81 frames"),
    (["movie", "{run}", "-o", "{tmp}/bed.gif", "--fps", "0"], "fps"),
    (["movie", "{tmp}/damaged", "-o", "{tmp}/bed.gif"], "dump.lammpstrj: line"),
    (["snapshot", "{tmp}/damaged", "-o", "{tmp}/bed.png"], "dump.lammpstrj: line"),
    (["snapshot", "{run}", "-o", "{tmp}/bed.jpg"], ".png"),
    (["snapshot", "{tmp}/bare", "-o", "{tmp}/bed.png"], "--dump-every"),
    (["movie"], "RUN_DIR"),
]


@pytest.mark.parametrize(("argv", "fragment"), CASES, ids=[" ".join(a) for a, _ in CASES])
def test_bad_input_is_one_line_and_exit_2(argv, fragment, run_2d, tmp_path, capsys):
    (tmp_path / "plain").mkdir()
    (tmp_path / "bare").mkdir()
    (tmp_path / "bare" / RunFolder.STATEPOINT).write_text('{"gamma": 2.0}\n')
    _damaged(run_2d, tmp_path)
    status, _out, err = _main([a.replace("{run}", str(run_2d)).replace("{tmp}", str(tmp_path)) for a in argv], capsys)
    lines = [line for line in err.splitlines() if line.strip() and not line.startswith(("usage:", " "))]
    assert status == 2, err
    assert "Traceback" not in err and len(lines) == 1 and lines[0].startswith("lmpgran: error: "), err
    assert fragment in lines[0], lines[0]
    assert not list(tmp_path.glob("bed.*")) and _leftovers(tmp_path) == []  # nothing half-written


def test_mp4_without_ffmpeg_is_one_line_naming_what_is_missing(run_2d, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(movies, "ffmpeg_executable", lambda: None)
    status, _out, err = _main(["movie", run_2d, "-o", tmp_path / "bed.mp4"], capsys)
    assert status == 2 and len(err.strip().splitlines()) == 1
    assert "needs ffmpeg" in err and ".gif" in err and "pip install imageio-ffmpeg" in err
    assert list(tmp_path.iterdir()) == []
