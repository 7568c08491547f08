"""The dump reader at the edges of the dumps users have: string columns, series out of order, steps that
repeat or go back, empty files, old-style binary dumps, CRLF, scribbled box headers, column projection.

Every dump here was written by LAMMPS or LIGGGHTS (tests/data/README.md); the damaged ones are those
files with a few bytes changed.
"""

from __future__ import annotations

import json
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from lmpgran.io import dump
from lmpgran.io.dump import text_atoms

DATA = Path(__file__).parent / "data"
SERIES_BIN = [DATA / "series_bin" / f"dump.{s}.bin" for s in ("0", "100", "1000", "50")]  # as a shell glob lists them


def _records(call):
    """(result of call(), warnings issued in it)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = call()
    return out, caught


# --------------------------------------------------------------------------- string columns


def test_element_and_type_label_columns_are_string_arrays():
    for name, column in (("element.lammpstrj", "element"), ("type_labels.lammpstrj", "typelabel")):
        frames = dump.read_frames(DATA / name)
        assert [f.step for f in frames] == [0, 250, 500]
        for f in frames:
            assert f[column].dtype.kind == "U" and f["type"].dtype == np.int64 and f["x"].dtype == np.float64
            assert set(f[column].tolist()) == {"Ar", "Kr"}  # dump_modify element Ar Kr; labelmap atom 1 Ar 2 Kr
            np.testing.assert_array_equal(f[column] == "Kr", f["type"] == 2)
            assert 0 < np.count_nonzero(f["type"] == 2) < f.n_atoms
        sorted_frame = dump.read_frames(DATA / name, sort=True)[1]
        np.testing.assert_array_equal(sorted_frame[column] == "Kr", sorted_frame["type"] == 2)


def test_string_columns_left_out_when_not_asked_for():
    frame = dump.read_frames(DATA / "element.lammpstrj", columns=["vx"])[0]
    assert set(frame.names) == {"id", "x", "y", "z", "vx"}


@pytest.mark.parametrize("parser", ["pandas", "slow"])
def test_every_text_parser_gives_the_same_columns(parser):
    """polars (the fast path), pandas and token by token agree on every text dump of tests/data."""
    import pandas as pd

    for path in sorted(DATA.glob("*.lammpstrj")) + sorted(DATA.glob("*.liggghts")):
        blob = path.read_bytes()
        start = blob.index(b"\n", blob.index(b"ITEM: ATOMS")) + 1
        lines = blob[start:].split(b"ITEM:")[0]
        frame = next(f for f in dump.read(path, dedupe=None) if f.n_atoms)
        if frame.index:
            continue  # (the first frame has no atoms)
        strings = frozenset(n for n in frame.names if frame[n].dtype.kind == "U")
        names = frame.names
        if parser == "pandas":
            table = text_atoms._parse_block_pandas(pd, lines, names, names, frame.n_atoms, strings)
        else:
            table = text_atoms._parse_block_slow(lines, names, names, strings)
        for n in names:
            np.testing.assert_array_equal(table[n], frame[n], err_msg=f"{path.name} {n}")
            assert table[n].dtype.kind == frame[n].dtype.kind


# --------------------------------------------------------------------------- series, repeats


def test_series_in_lexicographic_order_is_read_in_step_order():
    frames, caught = _records(lambda: dump.read_frames(SERIES_BIN))
    assert [f.step for f in frames] == [0, 50, 100, 1000]
    assert [Path(f.source).name for f in frames] == ["dump.0.bin", "dump.50.bin", "dump.100.bin", "dump.1000.bin"]
    (notice,) = [w for w in caught if w.category is dump.DumpNotice]
    assert "out of step order" in str(notice.message) and "dump.50.bin (50)" in str(notice.message)
    text = [DATA / "series" / f"dump.{s}.txt" for s in ("0", "100", "1000", "50")]
    assert [f.step for f in dump.read_frames(text)] == [0, 50, 100, 1000]
    assert dump.in_step_order([str(p) for p in text]) == [str(DATA / "series" / f"dump.{s}.txt")
                                                         for s in ("0", "50", "100", "1000")]
    assert [f.step for f in dump.read_frames(str(DATA / "series_bin" / "dump.*.bin"))] == [0, 50, 100, 1000]


def test_a_repeated_step_is_warned_and_deduplicated():
    """repeat_step.lammpstrj: step 500 before and after a change_box that grew the box by 2 %."""
    frames, caught = _records(lambda: dump.read_frames(DATA / "repeat_step.lammpstrj"))
    assert [f.step for f in frames] == [0, 250, 500, 750, 1000]
    (warned,) = [str(w.message) for w in caught]
    assert "repeat_step.lammpstrj: step 500 repeats at frame 3" in warned and "left out 1" in warned
    hi = {mode: [f.box.hi[0] for f in dump.read_frames(DATA / "repeat_step.lammpstrj", dedupe=mode) if f.step == 500]
          for mode in ("first", "last", None)}
    assert hi["first"] == [pytest.approx(5.0387885741475218)]  # before the change_box
    assert hi["last"] == [pytest.approx(5.0891764598889973)]  # after it
    assert hi[None] == [hi["first"][0], hi["last"][0]]


def test_steps_that_go_back_after_a_restart():
    """restart_overlap.lammpstrj: 0…1000, then from a restart at 500 again 500, 750, 1000."""
    first, caught = _records(lambda: dump.read_frames(DATA / "restart_overlap.lammpstrj"))
    assert [(f.step, f.index) for f in first] == [(0, 0), (250, 1), (500, 2), (750, 3), (1000, 4)]
    assert "steps go back from 1000 to 500 at frame 5" in str(caught[0].message)
    last = dump.read_frames(DATA / "restart_overlap.lammpstrj", dedupe="last")
    assert [(f.step, f.index) for f in last] == [(0, 0), (250, 1), (500, 5), (750, 6), (1000, 7)]
    with pytest.raises(ValueError, match="dedupe"):
        dump.read_frames(DATA / "restart_overlap.lammpstrj", dedupe="middle")


def test_an_empty_file_in_a_series_is_a_warning_naming_it(tmp_path):
    empty = tmp_path / "dump.75.bin"
    empty.touch()
    frames, caught = _records(lambda: dump.read_frames([*SERIES_BIN, empty]))
    assert [f.step for f in frames] == [0, 50, 100, 1000]
    assert any(f"{empty}: the file is empty" in str(w.message) for w in caught)
    assert dump.first_step(str(empty)) == "empty" and dump.first_step(str(SERIES_BIN[1])) == 100


# --------------------------------------------------------------------------- headers, binary, CRLF


def test_old_style_binary_needs_names_and_reads_with_them():
    """LIGGGHTS's binary dump (no column names): equal to its text dump of the same run."""
    with pytest.raises(dump.DumpFormatError, match="stores no column names.*--names"):
        dump.read_frames(DATA / "liggghts_binary.bin")
    names = ["id", "type", "x", "y", "z", "vx", "vy", "vz", "radius"]
    binary = dump.read_frames(DATA / "liggghts_binary.bin", names=names, sort=True)
    text = dump.read_frames(DATA / "liggghts_custom.liggghts", sort=True)
    assert [f.step for f in binary] == [f.step for f in text] == [1000, 2000, 3000]
    for b, t in zip(binary, text):
        np.testing.assert_array_equal(b["id"], t["id"])
        np.testing.assert_allclose(b.positions(), t.positions(), rtol=1e-5, atol=1e-9)  # text is %g
        np.testing.assert_allclose(b["radius"], t["radius"], rtol=1e-5)


def test_a_text_file_that_is_not_a_dump_is_called_that(tmp_path):
    log = tmp_path / "log.lammps"
    log.write_text("LAMMPS (22 Jul 2025 - Update 4)\nunits lj\nrun 100\n")
    with pytest.raises(dump.DumpFormatError, match=r"line 1: not a LAMMPS dump: first line 'LAMMPS \(22 Jul 2025"):
        dump.read_frames(log)


@pytest.mark.parametrize(("value", "reason"), [(b"\xff" * 8, "not finite"), (np.float64(-20.0).tobytes(), "not below")])
def test_scribbled_binary_box_is_named(tmp_path, value, reason):
    """8 bytes over xhi of one frame's box, in the first frame and inside a batch of frames laid out alike."""
    blob = (DATA / "custom_binary_units_time.bin").read_bytes() * 3  # 9 frames (steps go back every 3: dedupe=None)
    xhi = np.float64(5.0387885741475218).tobytes()
    places = [i for i in range(len(blob) - 7) if blob.startswith(xhi, i) and blob.startswith(bytes(8), i - 8)][::3]
    assert len(places) == 9  # (xlo = 0 before each frame's xhi, yhi and zhi of the cubic box)
    for frame in (0, 4):
        damaged = bytearray(blob)
        damaged[places[frame]:places[frame] + 8] = value
        path = tmp_path / f"box{frame}.bin"
        path.write_bytes(bytes(damaged))
        with pytest.raises(dump.DumpFormatError, match=reason) as err:
            dump.read_frames(path, dedupe=None)
        assert err.value.offset == places[frame] - 8 and err.value.frames_complete == frame  # the box's first byte
        with pytest.warns(dump.DumpFormatWarning, match=reason):
            assert len(dump.read_frames(path, strict=False, dedupe=None)) == frame


def test_crlf_is_read_and_said_once(tmp_path):
    plain = DATA / "pour.lammpstrj"
    crlf = tmp_path / "pour_crlf.lammpstrj"
    crlf.write_bytes(plain.read_bytes().replace(b"\n", b"\r\n"))
    frames, caught = _records(lambda: dump.read_frames(crlf))
    for a, b in zip(frames, dump.read_frames(plain), strict=True):
        assert a.step == b.step and a.box.boundary == b.box.boundary
        for c in b.names:
            np.testing.assert_array_equal(a[c], b[c])
    assert [str(w.message) for w in caught] == [f"{crlf}: CRLF (Windows) line ends, read as LF"]


def test_missing_zstandard_is_an_input_error(tmp_path, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "zstandard", None)  # as if it were not installed
    path = tmp_path / "pour.lammpstrj.zst"
    path.write_bytes(b"\x28\xb5\x2f\xfd" + b"\0" * 16)
    with pytest.raises(dump.MissingDecompressorError, match="pip install zstandard") as err:
        dump.read_frames(path)
    assert isinstance(err.value, ModuleNotFoundError) and err.value.path == str(path)


# --------------------------------------------------------------------------- columns, runs of frames


def test_columns_convert_only_what_is_asked_for(tmp_path):
    """Damage in a column not asked for is not read; asked for, it is named."""
    lines = (DATA / "custom_units_time.lammpstrj").read_bytes().split(b"\n")
    k = next(i for i, line in enumerate(lines) if line.startswith(b"ITEM: ATOMS")) + 5
    tokens = lines[k].split()
    tokens[5] = b"abc"  # vx
    lines[k] = b" ".join(tokens)
    path = tmp_path / "vx.lammpstrj"
    path.write_bytes(b"\n".join(lines))
    frames = dump.read_frames(path, columns=["z"])
    assert len(frames) == 3 and set(frames[0].names) == {"id", "x", "y", "z"}
    with pytest.raises(dump.DumpFormatError, match=f"line {k + 1}: column vx: 'abc' is not a number"):
        dump.read_frames(path, columns=["vx"])


def _bed_lines():
    return (DATA / "bed2d.lammpstrj").read_bytes().split(b"\n")


def test_lines_moved_between_frames_of_a_run_are_found(tmp_path):
    """The frame at step 2500 has a line too many and the one at 5000 one too few: the counts add up, the frames
    do not."""
    lines = _bed_lines()
    atoms = [i for i, line in enumerate(lines) if line.startswith(b"ITEM: ATOMS")]
    moved = atoms[3] - 9  # the last atom line of the frame at 5000 … goes to the end of the one at 2500
    lines = lines[:atoms[2] - 8] + [lines[moved]] + lines[atoms[2] - 8:moved] + lines[moved + 1:]
    path = tmp_path / "moved.lammpstrj"
    path.write_bytes(b"\n".join(lines))
    with pytest.raises(dump.DumpFormatError, match="declares 40 atoms but has 41") as err:
        dump.read_frames(path)
    assert err.value.line == atoms[1] + 2 and err.value.frames_complete == 1
    frames, caught = _records(lambda: dump.read_frames(path, strict=False))
    assert [f.step for f in frames] == [0, 7500, 10000]  # the frames at 2500 (41 lines) and 5000 (39) are left out
    assert len(caught) == 2


@pytest.mark.parametrize("columns", [None, ["id", "y"]])
@pytest.mark.parametrize("next_short", [False, True])
def test_a_line_with_a_value_too_many_inside_a_run_is_named(tmp_path, columns, next_short):
    """One atom line of the frame at 5000 (inside the run of frames 2500 … 10000) gets an eighth value (and the
    next one, in one case, loses its last, so that the spaces add up): polars alone reads such a line without
    a word when it is not the block's first."""
    lines = _bed_lines()
    atoms = [i for i, line in enumerate(lines) if line.startswith(b"ITEM: ATOMS")]
    long_line = atoms[2] + 5
    lines[long_line] += b" 9"
    if next_short:
        lines[long_line + 1] = lines[long_line + 1].rsplit(b" ", 1)[0]
    path = tmp_path / "long.lammpstrj"
    path.write_bytes(b"\n".join(lines))
    with pytest.raises(dump.DumpFormatError, match="atom line has 8 values, the header names 7 columns") as err:
        dump.read_frames(path, columns=columns)
    assert err.value.line == long_line + 1 and err.value.frames_complete == 2


def test_a_reader_stopped_early_or_sent_back_leaves_no_parse_behind(tmp_path):
    """polars 2.2 aborts the process when a query in the background finishes after its handle is gone: a reader
    the caller stops after 1 to 4,000 frames (runs in flight) and readers sent back by damage (1 KiB chunks) wait
    for theirs.  The dump is bed2d.lammpstrj's frames (LAMMPS's) 2,000 times over, 10 MB, steps renumbered."""
    blob = (DATA / "bed2d.lammpstrj").read_bytes()
    frames = [b"ITEM: TIMESTEP\n" + f for f in blob.split(b"ITEM: TIMESTEP\n")[1:]]
    with open(tmp_path / "long.lammpstrj", "wb") as out:
        for i in range(2000):
            out.writelines(b"ITEM: TIMESTEP\n%d\n" % (5 * i + k) + f.split(b"\n", 2)[2] for k, f in enumerate(frames))
    damaged = bytearray((tmp_path / "long.lammpstrj").read_bytes()[:300_000])
    damaged[150_000:150_004] = b"ITEM"
    (tmp_path / "damaged.lammpstrj").write_bytes(bytes(damaged))
    code = f"""
import gc, itertools, time, warnings
from lmpgran.io import dump
for n in (1, 500, 1000, 2000, 3000, 4000) * 3:
    reader = dump.read({str(tmp_path / "long.lammpstrj")!r})
    assert sum(1 for _ in itertools.islice(reader, n)) == n
    del reader
    gc.collect()
warnings.simplefilter("ignore")
for _ in range(5):
    frames = dump.read_frames({str(tmp_path / "damaged.lammpstrj")!r}, strict=False, chunk_bytes=1024)
time.sleep(0.5)
print("still here")
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0 and "still here" in done.stdout, done.stderr[-2000:]


def test_a_run_of_frames_equals_frames_read_one_by_one():
    """The fast path (frames repeating a header, sentinel lines) against 1 KiB chunks (one frame at a time)."""
    for name in ("bed2d.lammpstrj", "custom_units_time.lammpstrj", "liggghts_custom.liggghts", "element.lammpstrj",
                 "pour.lammpstrj", "unsorted.lammpstrj"):
        fast, slow = dump.read_frames(DATA / name), dump.read_frames(DATA / name, chunk_bytes=1024)
        assert [f.step for f in fast] == [f.step for f in slow]
        for a, b in zip(fast, slow):
            assert a.names == b.names and a.box is not None
            for c in a.names:
                np.testing.assert_array_equal(a[c], b[c])


def test_analyze_summary_and_fit_json_say_what_was_read(tmp_path):
    from lmpgran.report import dumps as report_dumps

    analysis = report_dumps.analyse_dump([str(p) for p in SERIES_BIN], layer_width=1.0, skip_frames=1)
    assert analysis.frames.first_step == 50 and analysis.frames.last_step == 1000  # step 0 skipped, not 1000
    assert analysis.sources == tuple(str(DATA / "series_bin" / f"dump.{s}.bin") for s in ("0", "50", "100", "1000"))
    assert len(analysis.notes) == 1 and "out of step order" in analysis.notes[0]
    assert "note: 4 files given out of step order" in report_dumps.format_dump_summary(analysis)
    payload = report_dumps.fit_payload(analysis)
    assert json.loads(json.dumps(payload))["notes"] == list(analysis.notes)


def test_without_polars_the_pandas_path_reads_the_same(monkeypatch):
    """polars is the fast parser; without it pandas's (the fallback) gives the same frames, runs and errors."""
    import sys

    names = ("bed2d.lammpstrj", "element.lammpstrj", "liggghts_custom.liggghts", "pour.lammpstrj",
             "custom_unwrapped.lammpstrj")
    expected = {name: dump.read_frames(DATA / name) for name in names}
    monkeypatch.setitem(sys.modules, "polars", None)
    monkeypatch.setattr(text_atoms, "_PARSER", {})
    for name in names:
        for a, b in zip(dump.read_frames(DATA / name), expected[name], strict=True):
            assert a.step == b.step and a.names == b.names
            for c in a.names:
                np.testing.assert_array_equal(a[c], b[c])
    assert "_parse_block_pandas" in text_atoms._fast_parser().__code__.co_names


def test_a_forked_child_reads_without_polars_threads(tmp_path):
    """After the parent read with polars (and its worker thread), a forked child reads with pandas and its own
    worker: no deadlock."""
    import multiprocessing

    dump.read_frames(DATA / "bed2d.lammpstrj")  # polars and the worker thread in use here
    with multiprocessing.get_context("fork").Pool(1) as pool:
        steps, parser = pool.apply_async(_steps_in_child, (str(DATA / "bed2d.lammpstrj"),)).get(timeout=60)
    assert steps == [0, 2500, 5000, 7500, 10000] and parser == "_parse_block_pandas"


def _steps_in_child(path):
    steps = [f.step for f in dump.read(path)]
    return steps, next(n for n in text_atoms._fast_parser().__code__.co_names if n.startswith("_parse_block"))


def _frames_through_runs(monkeypatch):
    """A list that collects the steps of the frames the text reader cuts out of runs (its fast path)."""
    from lmpgran.io.dump import text_run

    seen, cut = [], text_run._RunReader.frames_of_run

    def spy(self, run, *args):
        seen.extend(run.steps)
        return cut(self, run, *args)

    monkeypatch.setattr(text_run._RunReader, "frames_of_run", spy)
    return seen


def test_dump_modify_time_frames_take_the_fast_path(monkeypatch):
    """``dump_modify time yes``: the headers after the first repeat it but for time and step (a run)."""
    from lmpgran.io.dump import text_run

    for name, steps in (("custom_time.lammpstrj", list(range(50, 400, 50))), ("custom_units_time.lammpstrj", [])):
        path = DATA / name  # LAMMPS-written: time yes (9 frames); units yes time yes (3: no run but of the last)
        seen = _frames_through_runs(monkeypatch)
        fast = dump.read_frames(path)
        assert seen == steps
        assert [f.time for f in fast] == pytest.approx([f.step * 0.005 for f in fast], abs=1e-12)
        assert [f.index for f in fast] == list(range(len(fast)))
        assert {f.units for f in fast} == ({None} if name == "custom_time.lammpstrj" else {"lj"})
        with monkeypatch.context() as m:
            m.setattr(text_run._RunReader, "fast_run", lambda self, *args: None)  # frame by frame
            alone = dump.read_frames(path)
        assert len(alone) == len(fast)
        for a, b in zip(fast, alone):
            assert (a.step, a.time, a.units, a.names, a.n_atoms) == (b.step, b.time, b.units, b.names, b.n_atoms)
            np.testing.assert_array_equal(a.box.bounds, b.box.bounds)
            for column in a.names:
                np.testing.assert_array_equal(a[column], b[column])
            np.testing.assert_array_equal(a.positions(), b.positions())


def test_damage_in_a_timed_run_names_its_line(tmp_path):
    text = (DATA / "custom_time.lammpstrj").read_bytes()  # 119 lines a frame: 11 of header, 108 atoms
    bad_time = tmp_path / "bad_time.lammpstrj"
    bad_time.write_bytes(text.replace(b"ITEM: TIME\n1.25\n", b"ITEM: TIME\n1.25x\n"))
    with pytest.raises(dump.DumpFormatError, match="time: expected a number") as err:
        dump.read_frames(bad_time)
    assert err.value.line == 2 + 5 * 119
    lines = text.split(b"\n")
    lines.insert(400, lines.pop(300))  # an atom line of step 100 moved into step 150's
    moved = tmp_path / "moved.lammpstrj"
    moved.write_bytes(b"\n".join(lines))
    with pytest.raises(dump.DumpFormatError, match="step 100 declares 108 atoms but has 107") as err:
        dump.read_frames(moved)
    assert err.value.line == 12 + 2 * 119
