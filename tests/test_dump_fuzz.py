"""Property test: damaged and random dumps give frames or a DumpFormatError, never another exception or a hang."""

import warnings
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lmpgran.io import dump

DATA = Path(__file__).parent / "data"
TEXT = (DATA / "pour.lammpstrj").read_bytes()[:6000]
BINARY = (DATA / "pour.bin").read_bytes()[:6000]


def _small_binary_frames(count=30):
    """LAMMPS binary records of two atoms each (revision 2, units, time): small enough to be read in batches."""
    import struct

    frames = []
    for i in range(count):
        head = struct.pack("<q", -10) + b"DUMPCUSTOM" + struct.pack("<ii", 1, 2) + struct.pack("<qqi", 10 * i, 2, 0)
        head += struct.pack("<6i", 0, 0, 0, 0, 1, 1) + struct.pack("<6d", 0, 1, 0, 1, 0, 1 + (i > 20))
        head += struct.pack("<i", 3) + struct.pack("<i", 2) + b"lj" + struct.pack("<b", 1) + struct.pack("<d", 0.5 * i)
        head += struct.pack("<i", 6) + b"id x y" + struct.pack("<i", 1) + struct.pack("<i", 6)
        frames.append(head + struct.pack("<6d", 1, 0.5, 0.5, 2, 0.25, 0.75))
    return b"".join(frames)


SMALL_BINARY = _small_binary_frames()
HEADER_WORDS = [b"ITEM: TIMESTEP", b"ITEM: NUMBER OF ATOMS", b"ITEM: BOX BOUNDS pp pp ff", b"ITEM: BOX BOUNDS xy xz yz",
                b"ITEM: BOX BOUNDS abc origin", b"ITEM: ATOMS id type x y z", b"ITEM: ATOMS", b"ITEM: TIME", b"ITEM: UNITS",
                b"ITEM: ENTRIES", b"-1", b"1e400", b"nan", b"", b"  ", b"\r", b"0 0 0", b"x", b"99999999999999999999"]


def _edit(blob, edits):
    data = bytearray(blob)
    for kind, where, payload in edits:
        at = where % (len(data) + 1)
        if kind == 0:
            del data[at:at + len(payload) + 1]
        elif kind == 1:
            data[at:at] = payload
        elif kind == 2:
            data[at:at + len(payload)] = payload
        else:
            del data[at:]
    return bytes(data)


_edits = st.lists(st.tuples(st.integers(0, 3), st.integers(0, 10**6), st.binary(max_size=12)), min_size=1, max_size=4)


def _lines_edit(blob, picks):
    lines = blob.split(b"\n")
    for where, word in picks:
        lines[where % len(lines)] = HEADER_WORDS[word % len(HEADER_WORDS)]
    return b"\n".join(lines)


def _read(path, strict):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", dump.DumpFormatWarning)
        try:
            frames = dump.read_frames(path, strict=strict, chunk_bytes=1024)
        except dump.DumpFormatError as err:
            assert err.frames_complete >= 0 and err.path == str(path)
            return None
        except ModuleNotFoundError as err:  # zstd magic without the zstandard package: says how to install it
            assert "pip install zstandard" in str(err)
            return None
    for f in frames:
        assert all(v.shape == (f.n_atoms,) for v in f.columns.values())
    return frames


FUZZ = settings(max_examples=150, deadline=2000, suppress_health_check=[HealthCheck.function_scoped_fixture])


@FUZZ
@given(edits=_edits, strict=st.booleans())
def test_damaged_text(tmp_path, edits, strict):
    path = tmp_path / "d.lammpstrj"
    path.write_bytes(_edit(TEXT, edits))
    _read(path, strict)


@FUZZ
@given(picks=st.lists(st.tuples(st.integers(0, 400), st.integers(0, 100)), min_size=1, max_size=4),
       strict=st.booleans())
def test_damaged_header_lines(tmp_path, picks, strict):
    path = tmp_path / "d.lammpstrj"
    path.write_bytes(_lines_edit(TEXT, picks))
    _read(path, strict)


@FUZZ
@given(edits=_edits, strict=st.booleans())
def test_damaged_binary(tmp_path, edits, strict):
    path = tmp_path / "d.bin"
    path.write_bytes(_edit(BINARY, edits))
    _read(path, strict)


@FUZZ
@given(edits=_edits, strict=st.booleans())
def test_damaged_binary_read_in_batches(tmp_path, edits, strict):
    path = tmp_path / "d.bin"
    path.write_bytes(_edit(SMALL_BINARY, edits))
    _read(path, strict)


def test_small_binary_frames_are_read_whole():
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "s.bin"
        path.write_bytes(SMALL_BINARY)
        frames = _read(path, True)
    assert [f.step for f in frames] == [10 * i for i in range(30)] and frames[29].time == 14.5
    assert frames[0].units == "lj" and frames[21].box.hi[2] == 2.0 and frames[20].box.hi[2] == 1.0


@FUZZ
@given(blob=st.binary(max_size=400), strict=st.booleans())
def test_random_bytes(tmp_path, blob, strict):
    path = tmp_path / "r.dump"
    path.write_bytes(blob)
    _read(path, strict)


@FUZZ
@given(lines=st.lists(st.sampled_from(HEADER_WORDS + [b"1 1 0.5 0.5 0.5", b"2 1 0.1 0.2"]), max_size=30))
def test_random_header_sequences(tmp_path, lines):
    path = tmp_path / "h.lammpstrj"
    path.write_bytes(b"\n".join(lines) + b"\n")
    _read(path, True)
