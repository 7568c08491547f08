"""The dump reader over real dumps written by LAMMPS and LIGGGHTS (tests/data, see its README).

Values are checked against what LAMMPS or LIGGGHTS printed during the run (expected.json),
against the input's lattice, against a second reader (MDAnalysis), and between variants of
the same run (binary against text, compressed against plain, scaled against lab).
"""

import bz2
import gzip
import json
import warnings
from pathlib import Path

import numpy as np
import pytest

from lmpgran.io import dump

DATA = Path(__file__).parent / "data"
EXPECTED = json.loads((DATA / "expected.json").read_text())["files"]
#: Text dumps print %g (6 significant digits): tolerance relative to the box length.
TEXT_RTOL = 1e-5


def _box_length(frame):
    return float(np.max(frame.box.bounds[:, 1] - frame.box.bounds[:, 0]))


def _expected_atoms(entry, frame_record):
    return frame_record.get("atoms") or frame_record.get("atoms_restricted_frame") or []


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_frames_match_what_the_program_printed(name):
    entry = EXPECTED[name]
    names = entry["columns"] if "old-style" in entry["format"] else None  # (such a dump stores none)
    frames = dump.read_frames(DATA / name if "*" not in name else str(DATA / name), sort=True, names=names)
    assert [f.step for f in frames] == [r["timestep"] for r in entry["frames"]]
    assert [f.n_atoms for f in frames] == [r["natoms"] for r in entry["frames"]]
    expected_columns = [c if entry["columns"].index(c) == k else f"{c}#2" for k, c in enumerate(entry["columns"])]
    for frame, record in zip(frames, entry["frames"]):
        assert list(frame.names) == expected_columns
        assert all(frame[c].shape == (frame.n_atoms,) for c in frame.names)
        assert frame["id"].dtype == np.int64 and frame[frame.axes[0] if frame.axes[0] in frame else frame.names[2]].dtype == np.float64
        if entry["time_item"]:
            assert frame.time == pytest.approx(record["time"], rel=1e-15)
            assert frame.units == "lj"
        else:
            assert frame.time is None and frame.units is None
        box = record.get("box")
        if box and frame.box.vectors is None:  # general-triclinic boxes: see test_general_triclinic
            lo, hi = frame.box.lo, frame.box.hi
            for k, a in enumerate("xyz"):
                assert lo[k] == pytest.approx(box[f"{a}lo"], abs=1e-12)
                assert hi[k] == pytest.approx(box[f"{a}hi"], abs=1e-12)
            if "xy" in box:
                np.testing.assert_allclose(frame.box.tilt, [box["xy"], box["xz"], box["yz"]], atol=1e-12)
        if "general" in name and "restricted" not in name:
            continue  # positions are in the rotated frame; see test_general_triclinic
        ids = frame["id"].tolist()
        positions = frame.positions()
        tol = TEXT_RTOL * _box_length(frame) if entry["format"] == "text" else 1e-12 * _box_length(frame)
        for atom in _expected_atoms(entry, record):
            got = positions[ids.index(atom["id"])]
            want = [atom[a] for a in frame.axes]
            np.testing.assert_allclose(got, want, atol=tol, err_msg=f"{name} step {frame.step} id {atom['id']}")


def test_scaled_atom_dump_sits_on_the_input_lattice():
    """dump atom writes xs ys zs; lab = lo + xs·L recovers create_atoms' fcc sites (a = 1.6795962)."""
    frame = dump.read_frames(DATA / "atom_scaled.lammpstrj", sort=True)[0]
    a = (4 / 0.8442) ** (1 / 3)
    basis = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    n = np.arange(108)
    cell = n // 4
    sites = a * (np.stack([cell % 3, (cell // 3) % 3, cell // 9], axis=1) + basis[n % 4])
    assert frame.box.lo.tolist() == [0, 0, 0]
    np.testing.assert_allclose(frame.positions(), sites, atol=1e-5 * 3 * a)


def test_unwrapped_forms_agree():
    """x + image·L = xu; xsu → lab = xu; xs → lab = x (orthogonal and triclinic)."""
    for name in ("custom_unwrapped.lammpstrj", "triclinic.lammpstrj"):
        for frame in dump.read(DATA / name):
            tol = 2 * TEXT_RTOL * _box_length(frame)
            xu = np.stack([frame[a + "u"] for a in "xyz"], axis=1)
            x = np.stack([frame[a] for a in "xyz"], axis=1)
            np.testing.assert_allclose(frame.positions(unwrap=True), xu, atol=tol)  # returns xu itself
            np.testing.assert_array_equal(frame.positions(), x)
            images = {k: v for k, v in frame.columns.items() if k not in ("xu", "yu", "zu")}
            no_xu = dump.Frame(frame.step, None, frame.box, images, n_atoms=frame.n_atoms)
            np.testing.assert_allclose(no_xu.positions(unwrap=True), xu, atol=tol)  # x + image flags
            only_xu = dump.Frame(frame.step, None, frame.box, {k: frame[k] for k in ("xu", "yu", "zu")},
                                 n_atoms=frame.n_atoms)
            wrapped = only_xu.positions()  # xu wrapped back into the box: x up to a whole period
            length = frame.box.hi - frame.box.lo  # (LAMMPS's stored x may lie just outside until reneighboring)
            assert np.all((wrapped >= frame.box.lo - tol) & (wrapped < frame.box.hi + tol)) or frame.box.triclinic
            if not frame.box.triclinic:
                off = wrapped - x
                np.testing.assert_allclose(off - np.round(off / length) * length, 0, atol=tol)
            if "xs" in frame:
                scaled = dump.Frame(frame.step, None, frame.box, {k: frame[k] for k in ("xs", "ys", "zs")},
                                    n_atoms=frame.n_atoms)
                np.testing.assert_allclose(scaled.positions(), x, atol=tol)
    for frame in dump.read(DATA / "custom_scaled_unwrapped.lammpstrj"):
        tol = 2 * TEXT_RTOL * _box_length(frame)
        xu = np.stack([frame[a + "u"] for a in "xyz"], axis=1)
        xsu = dump.Frame(frame.step, None, frame.box, {k: frame[k] for k in ("xsu", "ysu", "zsu")},
                         n_atoms=frame.n_atoms)
        np.testing.assert_allclose(xsu.positions(unwrap=True), xu, atol=tol)
    last = dump.read_frames(DATA / "atom_image.lammpstrj")[-1]
    assert np.abs(np.stack([last[f"i{a}"] for a in "xyz"])).max() >= 1  # the atoms did cross boundaries


def test_general_triclinic():
    """abc-origin header: edge vectors and origin; xs → origin + s·[a; b; c] equals the dumped x."""
    for frame in dump.read(DATA / "triclinic_general.lammpstrj"):
        assert frame.box.vectors is not None and frame.box.triclinic
        scaled = dump.Frame(frame.step, None, frame.box, {k: frame[k] for k in ("xs", "ys", "zs")},
                            n_atoms=frame.n_atoms)
        x = np.stack([frame[a] for a in "xyz"], axis=1)
        np.testing.assert_allclose(scaled.positions(), x, atol=TEXT_RTOL * 10)
    restricted = dump.read_frames(DATA / "triclinic_general_restricted.lammpstrj", sort=True)
    general = dump.read_frames(DATA / "triclinic_general.lammpstrj", sort=True)
    for r, g in zip(restricted, general):  # a rotation keeps distances
        d_r = np.linalg.norm(r.positions() - r.positions()[0], axis=1)
        d_g = np.linalg.norm(g.positions() - g.positions()[0], axis=1)
        np.testing.assert_allclose(d_r, d_g, atol=1e-4)


def test_general_triclinic_binary_equals_text():
    """The binary header's flag 2 carries a, b, c and the origin (12 doubles) instead of bounds and tilts."""
    text = dump.read_frames(DATA / "triclinic_general.lammpstrj", sort=True)
    binary = dump.read_frames(DATA / "triclinic_general.bin", sort=True)
    assert len(text) == len(binary) == 3
    for t, b in zip(text, binary):
        np.testing.assert_allclose(b.box.vectors, t.box.vectors, atol=1e-12)
        np.testing.assert_allclose(b.box.origin, t.box.origin, atol=1e-12)
        np.testing.assert_allclose(b.positions(), t.positions(), atol=TEXT_RTOL * 10)


def test_binary_box_changing_between_frames_across_chunk_edges(tmp_path):
    """Each frame keeps its own box, however the buffer is cut (a cached box is keyed by its numbers)."""
    import struct

    frames = []
    for i in range(40):
        length = 1.0 + i
        head = struct.pack("<q", -10) + b"DUMPCUSTOM" + struct.pack("<ii", 1, 2) + struct.pack("<qqi", i, 2, 0)
        head += struct.pack("<6i", 0, 0, 0, 0, 1, 1) + struct.pack("<6d", 0, length, 0, length, 0, length)
        head += struct.pack("<i", 3) + struct.pack("<i", 0) + struct.pack("<b", 0) + struct.pack("<i", 6) + b"id x y"
        head += struct.pack("<i", 1) + struct.pack("<i", 6) + struct.pack("<6d", 1, 0.5, 0.5, 2, 0.25, 0.75)
        frames.append(head)
    (tmp_path / "boxes.bin").write_bytes(b"".join(frames))
    for chunk in (1024, 1025, 1031, 4096):
        got = dump.read_frames(tmp_path / "boxes.bin", chunk_bytes=chunk)
        assert [f.box.hi[0] for f in got] == [1.0 + i for i in range(40)]
        assert [f.step for f in got] == list(range(40)) and got[0].box.boundary == ("pp", "pp", "ff")


def test_binary_frames_of_several_processor_chunks_across_buffer_refills(tmp_path):
    """An MPI run writes a frame as one chunk per processor; a refill of the buffer between chunks keeps the earlier ones."""
    import struct

    frames, expected = [], []
    for i in range(30):
        head = struct.pack("<q", -10) + b"DUMPCUSTOM" + struct.pack("<ii", 1, 2) + struct.pack("<qqi", i, 90, 0)
        head += struct.pack("<6i", 0, 0, 0, 0, 0, 0) + struct.pack("<6d", 0, 1, 0, 1, 0, 1)
        head += struct.pack("<i", 2) + struct.pack("<i", 0) + struct.pack("<b", 0) + struct.pack("<i", 4) + b"id x"
        head += struct.pack("<i", 3)
        values = np.column_stack([np.arange(1, 91), 1000.0 * i + np.arange(90) / 7]).astype("<f8")
        for part in np.split(values, [20 + i % 7, 61]):  # chunks of uneven size, changing between frames
            head += struct.pack("<i", part.size) + part.tobytes()
        frames.append(head)
        expected.append(values)
    (tmp_path / "mpi.bin").write_bytes(b"".join(frames))
    for chunk in (1024, 1100, 1500, 2900, 1 << 20):
        got = dump.read_frames(tmp_path / "mpi.bin", chunk_bytes=chunk)
        assert [f.step for f in got] == list(range(30))
        for f, values in zip(got, expected):
            np.testing.assert_array_equal(f["id"], np.arange(1, 91))
            np.testing.assert_array_equal(f["x"], values[:, 1])


def _same_frames(a, b):
    assert len(a) == len(b)
    for fa, fb in zip(a, b):
        assert (fa.step, fa.time, fa.index, fa.n_atoms, fa.units, fa.names) == (fb.step, fb.time, fb.index, fb.n_atoms,
                                                                              fb.units, fb.names)
        np.testing.assert_array_equal(fa.box.bounds, fb.box.bounds)
        for name in fa.names:
            assert fa[name].dtype == fb[name].dtype
            np.testing.assert_array_equal(fa[name], fb[name])
        np.testing.assert_array_equal(fa.positions(), fb.positions())


def test_binary_frames_read_together_equal_frames_read_one_by_one(tmp_path):
    """Records laid out alike are parsed as a batch; a 1 KiB chunk forces the frame-by-frame path."""
    repeated = tmp_path / "repeated.bin"
    repeated.write_bytes((DATA / "custom_binary_units_time.bin").read_bytes() * 20)  # 60 frames, units and time
    for path in (repeated, DATA / "pour.bin", DATA / "triclinic_general.bin", DATA / "atom_binary.bin"):
        together = dump.read_frames(path, dedupe=None)  # (the steps of ``repeated`` go back 19 times)
        _same_frames(together, dump.read_frames(path, chunk_bytes=1024, dedupe=None))
        _same_frames(dump.read_frames(path, columns=["id", "x"], dedupe=None),
                     dump.read_frames(path, columns=["id", "x"], chunk_bytes=1024, dedupe=None))
    assert len(dump.read_frames(repeated, dedupe=None)) == 60


def test_frames_of_a_batch_own_their_arrays(tmp_path):
    """A frame kept from a batch holds its own arrays, read-only, like a frame read alone; x, y, z are views of positions()."""
    path = tmp_path / "repeated.bin"
    path.write_bytes((DATA / "custom_binary_units_time.bin").read_bytes() * 20)
    for frames in (dump.read_frames(path)[:5], dump.read_frames(path, chunk_bytes=1024)[:5]):  # batch, and alone
        for frame in frames:
            positions = frame.positions()
            assert positions.base is None and positions.flags.c_contiguous  # the frame's own, kept as read
            for name, values in frame.columns.items():
                assert values.base is (positions if name in "xyz" else None) and not values.flags.writeable
            with pytest.raises(ValueError, match="read-only"):
                frame["x"][0] = 1.0
            np.array(positions)[:] += 1.0  # a copy to change


def test_fast_frame_constructor_sets_exactly_the_dataclass_fields():
    import dataclasses

    frame = dump.read_frames(DATA / "custom_units_time.lammpstrj")[1]
    assert set(vars(frame)) == {f.name for f in dataclasses.fields(dump.Frame)}
    rebuilt = dump.Frame(*(getattr(frame, f.name) for f in dataclasses.fields(dump.Frame)))
    assert rebuilt == frame and rebuilt.lab is frame.lab
    with pytest.raises(dataclasses.FrozenInstanceError):
        frame.step = 3


def test_text_frames_are_read_only(tmp_path):
    frame = dump.read_frames(DATA / "custom_units_time.lammpstrj")[1]
    assert all(not v.flags.writeable for v in frame.columns.values())
    np.testing.assert_array_equal(frame.positions()[:, 2], frame["z"])
    sorted_frame = next(dump.read(DATA / "unsorted.lammpstrj", sort=True))
    assert all(not v.flags.writeable for v in sorted_frame.columns.values())
    assert sorted_frame.positions() is sorted_frame.positions() and sorted_frame["x"].base is sorted_frame.positions()
    assert np.all(np.diff(sorted_frame["id"]) > 0)
    with pytest.raises(ValueError, match="read-only"):
        frame.box.bounds[0, 0] = 1.0  # boxes are frozen too (frames share them)


@pytest.mark.parametrize("token", [b"1e19", b"9223372036854775808", b"-9223372036854775809", b"inf", b"1.5"])
def test_text_id_that_int64_cannot_hold_is_an_error(tmp_path, token):
    path = tmp_path / "big.lammpstrj"
    path.write_bytes(b"ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS pp pp pp\n0 1\n0 1\n0 1\n"
                     b"ITEM: ATOMS id type x y z\n1 1 0.5 0.5 0.5\n" + token + b" 1 0.5 0.5 0.5\n")
    with pytest.raises(dump.DumpFormatError, match="line 11: column id"):
        dump.read_frames(path)


def test_text_ids_are_exact_up_to_int64(tmp_path):
    path = tmp_path / "big.lammpstrj"
    path.write_bytes(b"ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n3\nITEM: BOX BOUNDS pp pp pp\n0 1\n0 1\n0 1\n"
                     b"ITEM: ATOMS id type x y z\n9223372036854775807 1 0.5 0.5 0.5\n9007199254740993 1 0.5 0.5 nan\n"
                     b"2.0 1 0.5 0.5 0.5\n")
    (frame,) = dump.read_frames(path)
    assert frame["id"].tolist() == [2**63 - 1, 2**53 + 1, 2]  # not rounded through float64


def test_truncated_gzip_keeps_the_frames_before_the_damage(tmp_path):
    import gzip

    blob = (DATA / "custom_binary_units_time.bin").read_bytes() * 40  # 120 frames, about 850 KB
    packed = gzip.compress(blob)
    path = tmp_path / "cut.bin.gz"
    path.write_bytes(packed[:len(packed) * 3 // 4])
    with pytest.warns(dump.DumpFormatWarning, match="damaged"):
        frames = dump.read_frames(path, strict=False, dedupe=None)
    import zlib

    decodable = len(zlib.decompressobj(wbits=31).decompress(packed[:len(packed) * 3 // 4]))  # bytes before the cut
    frame_bytes = len(blob) // 120
    assert decodable > 2 * (1 << 16)
    assert len(frames) >= (decodable - (1 << 17)) // frame_bytes  # at most the last 64 KiB piece is lost


def _random_binary_dump(n_frames, n_atoms, seed=5):
    """A new-style binary dump (columns id x y z) of random positions: bytes that compress poorly."""
    import struct

    rng = np.random.default_rng(seed)
    records = []
    for step in range(n_frames):
        head = struct.pack("<q", -10) + b"DUMPCUSTOM" + struct.pack("<ii", 1, 2) + struct.pack("<qqi", step, n_atoms, 0)
        head += struct.pack("<6i", 0, 0, 0, 0, 0, 0) + struct.pack("<6d", 0, 1, 0, 1, 0, 1)
        head += struct.pack("<i", 4) + struct.pack("<i", 0) + struct.pack("<b", 0) + struct.pack("<i", 8) + b"id x y z"
        values = np.column_stack([np.arange(1, n_atoms + 1), rng.random((n_atoms, 3))]).astype("<f8")
        records.append(head + struct.pack("<i", 1) + struct.pack("<i", values.size) + values.tobytes())
    return b"".join(records)


@pytest.mark.parametrize("chunk", [4096, 1 << 16])
def test_compressed_binary_read_in_place_equals_plain(tmp_path, chunk):
    """Refills of the reused buffer read straight from the decompressors (gzip, bz2, xz), damaged or not."""
    import lzma

    blob = _random_binary_dump(400, 50)  # 650 KB
    plain = tmp_path / "plain.bin"
    plain.write_bytes(blob)
    expected = dump.read_frames(plain)
    for name, pack in (("a.bin.gz", gzip.compress), ("a.bin.bz2", bz2.compress), ("a.bin.xz", lzma.compress)):
        (tmp_path / name).write_bytes(pack(blob))
        _same_frames(dump.read_frames(tmp_path / name, chunk_bytes=chunk), expected)
    cut = tmp_path / "cut.bin.gz"
    packed = gzip.compress(blob)
    cut.write_bytes(packed[:len(packed) * 3 // 4])
    with pytest.warns(dump.DumpFormatWarning, match="damaged"):
        frames = dump.read_frames(cut, strict=False, chunk_bytes=chunk)
    lost = max(chunk, 1 << 16) + len(blob) // 400  # at most a decompressor's piece and the frame it cuts
    assert len(blob) * 3 // 4 - lost < len(frames) * (len(blob) // 400) < len(blob) * 3 // 4
    _same_frames(frames, expected[:len(frames)])


@pytest.mark.parametrize("chunk", [1024, 1 << 16, 1 << 20])
def test_gzip_without_its_last_byte_keeps_every_frame(tmp_path, chunk):
    """All frames decompress when only the trailer is cut: lenient mode keeps them all, and warns."""
    blob = _random_binary_dump(60, 30)
    path = tmp_path / "cut.bin.gz"
    path.write_bytes(gzip.compress(blob)[:-1])
    with pytest.warns(dump.DumpFormatWarning, match="damaged"):
        frames = dump.read_frames(path, strict=False, chunk_bytes=chunk)
    assert [f.step for f in frames] == list(range(60))


def test_binary_damage_inside_a_batch_is_named(tmp_path):
    """A frame that breaks the batch's layout, or holds a non-integer id, ends the batch and is reported."""
    import struct

    def frame(i, ident=1.0, size_one=3):
        head = struct.pack("<q", -10) + b"DUMPCUSTOM" + struct.pack("<ii", 1, 2) + struct.pack("<qqi", i, 2, 0)
        head += struct.pack("<6i", 0, 0, 0, 0, 1, 1) + struct.pack("<6d", 0, 1, 0, 1, 0, 1)
        head += struct.pack("<i", size_one) + struct.pack("<i", 0) + struct.pack("<b", 0) + struct.pack("<i", 6) + b"id x y"
        return head + struct.pack("<i", 1) + struct.pack("<i", 6) + struct.pack("<6d", ident, 0.5, 0.5, 2, 0.25, 0.75)

    good = [frame(i) for i in range(40)]
    for bad, reason in ((frame(30, ident=1.5), "column id"), (frame(30, ident=1e19), "column id"),
                        (frame(30, size_one=4), "column names for 4 values")):
        path = tmp_path / "bad.bin"
        path.write_bytes(b"".join(good[:30] + [bad] + good[31:]))
        with pytest.raises(dump.DumpFormatError, match=reason) as err:
            dump.read_frames(path)
        assert err.value.frames_complete == 30 and err.value.offset == 30 * len(good[0])
        with pytest.warns(dump.DumpFormatWarning):
            assert [f.step for f in dump.read_frames(path, strict=False)] == list(range(30))


def test_binary_offsets_are_file_offsets(tmp_path):
    blob = (DATA / "pour.bin").read_bytes()
    damaged = bytearray(blob)
    second = blob.index(b"DUMPCUSTOM", 20) - 8  # start of frame 2
    damaged[second + 8 + 10 + 8 + 8:second + 8 + 10 + 8 + 16] = (-5).to_bytes(8, "little", signed=True)  # atom count
    (tmp_path / "bad.bin").write_bytes(bytes(damaged))
    for chunk in (1024, 4096, 1 << 20):
        with pytest.raises(dump.DumpFormatError) as err:
            dump.read_frames(tmp_path / "bad.bin", chunk_bytes=chunk)
        assert err.value.offset == second + 8 + 10 + 8 + 8 and err.value.frames_complete == 1


def test_slow_header_path_reads_valid_headers():
    """Headers the fast pattern does not cover (CR line ends, reordered items) still read, through the slow path."""
    blob = (DATA / "custom_units_time.lammpstrj").read_bytes()
    crlf = blob.replace(b"\n", b"\r\n")
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        path = f"{tmp}/crlf.lammpstrj"
        with open(path, "wb") as f:
            f.write(crlf)
        frames = dump.read_frames(path)
    plain = dump.read_frames(DATA / "custom_units_time.lammpstrj")
    assert [f.step for f in frames] == [f.step for f in plain] and frames[1].time == plain[1].time
    np.testing.assert_array_equal(frames[2].positions(), plain[2].positions())


def test_binary_equals_text_and_compressed_equals_plain():
    text = dump.read_frames(DATA / "atom_binary.txt.lammpstrj", sort=True)
    binary = dump.read_frames(DATA / "atom_binary.bin", sort=True)
    assert len(text) == len(binary) == 3
    for t, b in zip(text, binary):
        assert t.step == b.step and t.names == b.names and t.box.boundary == b.box.boundary == ("pp",) * 3
        np.testing.assert_array_equal(t["id"], b["id"])
        np.testing.assert_allclose(t.positions(), b.positions(), atol=TEXT_RTOL * _box_length(t))
    pour_text, pour_bin = dump.read_frames(DATA / "pour.lammpstrj"), dump.read_frames(DATA / "pour.bin")
    assert [f.n_atoms for f in pour_bin] == [f.n_atoms for f in pour_text] == [0, 40, 40, 40, 80, 80, 80, 120, 120]
    for t, b in zip(pour_text, pour_bin):
        np.testing.assert_allclose(t.positions(), b.positions(), atol=TEXT_RTOL * 20)
    plain = dump.read_frames(DATA / "custom_units_time.lammpstrj")
    for suffix in (".gz", ".bz2", ".xz"):
        packed = dump.read_frames(DATA / f"custom_units_time.lammpstrj{suffix}")
        assert len(packed) == len(plain)
        for p, q in zip(plain, packed):
            assert p.step == q.step and p.time == q.time and p.units == q.units
            for c in p.names:
                np.testing.assert_array_equal(p[c], q[c])


def test_zstd_without_the_package_names_it(tmp_path):
    path = tmp_path / "d.zst"
    path.write_bytes(b"\x28\xb5\x2f\xfd" + b"\0" * 16)
    try:
        import zstandard  # noqa: F401
    except ModuleNotFoundError:
        with pytest.raises(ModuleNotFoundError, match="pip install zstandard"):
            dump.read_frames(path)
    else:  # pragma: no cover - zstandard is not installed here
        pytest.skip("zstandard is installed")


def test_series_glob_in_numeric_order_and_several_paths():
    frames = dump.read_frames(str(DATA / "series" / "dump.*.txt"))
    assert [f.step for f in frames] == [0, 50, 100, 1000]  # a string sort would put 1000 before 50
    assert [Path(f.source).name for f in frames] == ["dump.0.txt", "dump.50.txt", "dump.100.txt", "dump.1000.txt"]
    with pytest.warns(dump.DumpFormatWarning, match="go back from 500 to 50"):
        both = dump.read_frames([DATA / "atom_scaled.lammpstrj", str(DATA / "series" / "dump.*.txt")], dedupe=None)
    assert [f.step for f in both] == [0, 250, 500, 0, 50, 100, 1000]  # (equal first steps keep their order)
    with pytest.raises(FileNotFoundError, match="matches nothing"):
        dump.read_frames(str(DATA / "series" / "nothing.*.txt"))


def test_unsorted_ids_sorted_on_request():
    raw = dump.read_frames(DATA / "unsorted.lammpstrj")
    assert all(np.any(np.diff(f["id"]) < 0) for f in raw)
    for r, s in zip(raw, dump.read_frames(DATA / "unsorted.lammpstrj", sort=True)):
        assert np.all(np.diff(s["id"]) > 0)
        order = np.argsort(r["id"])
        for c in r.names:
            np.testing.assert_array_equal(s[c], r[c][order])


def test_2d_dump_has_no_z():
    frames = dump.read_frames(DATA / "bed2d.lammpstrj")
    assert frames[0].axes == ("x", "y") and frames[0].positions().shape == (40, 2)
    with pytest.raises(ValueError, match="axis = 'z'"):
        frames[0].position("z")
    assert frames[0].position("y") is frames[0]["y"]  # the dump's own column, no arithmetic


def test_liggghts_header_variants():
    """LIGGGHTS: %g bounds, mm boundaries, trailing spaces, a repeated 'type' column."""
    frames = dump.read_frames(DATA / "liggghts_custom.liggghts")
    assert frames[0].box.boundary == ("mm", "mm", "mm")
    assert frames[0].box.bounds.tolist() == [[-0.05, 0.05], [-0.05, 0.05], [0.0, 0.15]]
    np.testing.assert_array_equal(frames[0]["type"], frames[0]["type#2"])


def test_columns_subset():
    full = dump.read_frames(DATA / "custom_unwrapped.lammpstrj")
    part = dump.read_frames(DATA / "custom_unwrapped.lammpstrj", columns=["id", "z"])
    # an axis brings all its coordinate forms; ids and positions are always read
    assert set(part[0].names) == {"id", "x", "y", "z", "zu", "iz"}
    for f, p in zip(full, part):
        np.testing.assert_array_equal(f["z"], p["z"])


# --------------------------------------------------------------------------- damaged files


def _text(name="custom_units_time.lammpstrj"):
    return (DATA / name).read_bytes()


def test_truncated_last_frame_strict_and_lenient(tmp_path):
    blob = _text()
    cut = blob[: blob.rindex(b"\n", 0, len(blob) - 200)]  # last frame loses a few lines
    path = tmp_path / "cut.lammpstrj"
    path.write_bytes(cut)
    with pytest.raises(dump.DumpFormatError) as err:
        dump.read_frames(path)
    assert err.value.frames_complete == 2 and err.value.path == str(path) and err.value.line > 200
    assert "truncated" in str(err.value) and str(path) in str(err.value) and f"line {err.value.line}" in str(err.value)
    with pytest.warns(dump.DumpFormatWarning, match="keeping the 2 complete frames"):
        frames = dump.read_frames(path, strict=False)
    assert [f.step for f in frames] == [0, 250]


def test_malformed_line_names_it_and_lenient_skips_only_that_frame(tmp_path):
    lines = _text().split(b"\n")
    atom_lines = [k for k, line in enumerate(lines) if line[:1].isdigit() and len(line.split()) == 8]
    bad = atom_lines[120]  # inside the second frame
    lines[bad] = lines[bad].replace(b" ", b" 1.5e ", 1)
    path = tmp_path / "bad.lammpstrj"
    path.write_bytes(b"\n".join(lines))
    with pytest.raises(dump.DumpFormatError) as err:
        dump.read_frames(path)
    assert err.value.line == bad + 1 and err.value.frames_complete == 1
    with pytest.warns(dump.DumpFormatWarning, match="skipping the frame at step 250"):
        frames = dump.read_frames(path, strict=False)
    assert [f.step for f in frames] == [0, 500]


def test_truncated_binary_names_byte_offset(tmp_path):
    blob = (DATA / "pour.bin").read_bytes()
    path = tmp_path / "cut.bin"
    path.write_bytes(blob[:-100])
    with pytest.raises(dump.DumpFormatError) as err:
        dump.read_frames(path)
    assert err.value.offset is not None and err.value.frames_complete == 8 and "byte" in str(err.value)
    with pytest.warns(dump.DumpFormatWarning):
        assert len(dump.read_frames(path, strict=False)) == 8


def test_wrong_atom_count_and_unknown_item(tmp_path):
    blob = _text().replace(b"NUMBER OF ATOMS\n108", b"NUMBER OF ATOMS\n107", 1)
    (tmp_path / "n.lammpstrj").write_bytes(blob)
    with pytest.raises(dump.DumpFormatError, match="declares 107 atoms but has 108"):
        dump.read_frames(tmp_path / "n.lammpstrj")
    (tmp_path / "local.txt").write_bytes(b"ITEM: TIMESTEP\n0\nITEM: NUMBER OF ENTRIES\n1\nITEM: ENTRIES c_1\n1\n")
    with pytest.raises(dump.DumpFormatError, match="unknown header item"):
        dump.read_frames(tmp_path / "local.txt")


def test_streaming_memory_is_bounded_by_the_chunk(tmp_path):
    """Many frames through a tiny chunk: same frames as one big read."""
    frames_small = dump.read_frames(DATA / "pour.lammpstrj", chunk_bytes=1024)
    frames_big = dump.read_frames(DATA / "pour.lammpstrj")
    assert [f.step for f in frames_small] == [f.step for f in frames_big]
    for a, b in zip(frames_small, frames_big):
        np.testing.assert_array_equal(a.positions(), b.positions())
    gz = tmp_path / "p.gz"
    with gzip.open(gz, "wb") as f:
        f.write((DATA / "pour.lammpstrj").read_bytes())
    assert [f.n_atoms for f in dump.read(gz, chunk_bytes=1024)] == [f.n_atoms for f in frames_big]
    bz = tmp_path / "p.bz2"
    bz.write_bytes(bz2.compress((DATA / "pour.bin").read_bytes()))
    assert [f.n_atoms for f in dump.read(bz, chunk_bytes=1024)] == [f.n_atoms for f in frames_big]


# --------------------------------------------------------------------------- MDAnalysis as a second reader

#: Why MDAnalysis's LAMMPS dump reader cannot read some of these files.
MDA_CANNOT = {
    "bed2d.lammpstrj": "2D dump: no z column, MDAnalysis needs x, y and z",
    "pour.lammpstrj": "the atom count changes between frames (pouring)",
    "triclinic_general.lammpstrj": "general-triclinic 'abc origin' box header",
    "custom_units_time.lammpstrj": "the ITEM: UNITS and ITEM: TIME header items ('No id column found')",
}


def _mda_files():
    return sorted(n for n, e in EXPECTED.items() if e["format"] == "text" and "*" not in n
                  and not n.endswith((".gz", ".bz2", ".xz")))


@pytest.mark.parametrize("name", _mda_files())
def test_positions_equal_mdanalysis(name):
    import MDAnalysis as mda  # a dependency of lmpgran: without it this fails, it does not skip
    path = DATA / name
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            u = mda.Universe(str(path), format="LAMMPSDUMP")
            positions = [u.atoms.positions.copy() for _ts in u.trajectory]  # MDAnalysis sorts each frame by id
    except Exception as err:  # noqa: BLE001 - the reason is checked below
        assert name in MDA_CANNOT, f"MDAnalysis failed on {name}: {err}"
        return
    assert name not in MDA_CANNOT or name == "triclinic_general.lammpstrj", f"MDAnalysis read {name}"
    ours = dump.read_frames(path, sort=True)
    assert len(ours) == len(positions)
    for frame, xyz in zip(ours, positions):
        assert xyz.dtype == np.float32  # MDAnalysis casts; lmpgran keeps float64
        shifted = frame.positions(unwrap=False) - frame.box.lo  # MDAnalysis subtracts the box origin
        if "x" not in frame and "xs" in frame:
            # For scaled columns MDAnalysis computes s·L and then subtracts the origin as well, so its
            # positions are s·L − lo = lab − 2·lo (seen with LIGGGHTS's box from −0.05 to 0.05).
            shifted = shifted - frame.box.lo
        if "xu" in frame and "x" not in frame or name == "custom_scaled_unwrapped.lammpstrj":
            continue  # MDAnalysis picks unwrapped columns first; covered by test_unwrapped_forms_agree
        np.testing.assert_allclose(xyz, shifted, rtol=2e-6, atol=2e-6 * _box_length(frame))


def test_zstd_equals_plain_where_zstandard_is_installed(tmp_path):
    zstandard = pytest.importorskip("zstandard", reason="zstandard is optional; without it the error names it")
    path = tmp_path / "d.lammpstrj.zst"
    path.write_bytes(zstandard.ZstdCompressor().compress((DATA / "custom_units_time.lammpstrj").read_bytes()))
    plain, packed = dump.read_frames(DATA / "custom_units_time.lammpstrj"), dump.read_frames(path, chunk_bytes=1024)
    assert [f.step for f in packed] == [f.step for f in plain]
    for p, q in zip(plain, packed):
        np.testing.assert_array_equal(p.positions(), q.positions())


def test_damaged_time_item_names_its_line_and_lenient_drops_the_whole_frame(tmp_path):
    lines = _text().split(b"\n")
    assert lines[121] == b"ITEM: TIME" and lines[122] == b"1.25"
    lines[122] = b"one point two five"
    path = tmp_path / "t.lammpstrj"
    path.write_bytes(b"\n".join(lines))
    with pytest.raises(dump.DumpFormatError) as err:
        dump.read_frames(path)
    assert err.value.line == 123 and "time" in err.value.reason and err.value.frames_complete == 1
    with pytest.warns(dump.DumpFormatWarning) as record:
        frames = dump.read_frames(path, strict=False)
    assert [f.step for f in frames] == [0, 500] and len(record) == 1


def test_triclinic_wrap_of_unwrapped_positions():
    """xu wrapped back into a tilted periodic box differs from x by whole box vectors only."""
    for frame in dump.read(DATA / "triclinic.lammpstrj"):
        only_xu = dump.Frame(frame.step, None, frame.box, {k: frame[k] for k in ("xu", "yu", "zu")},
                             n_atoms=frame.n_atoms)
        x = np.stack([frame[a] for a in "xyz"], axis=1)
        shift = (only_xu.positions() - x) @ np.linalg.inv(frame.box.matrix)
        np.testing.assert_allclose(shift, np.round(shift), atol=1e-4)
        assert np.abs(np.round(shift)).max() <= 3
