#!/usr/bin/env python3
"""Regenerate every dump file in tests/data from the input scripts in tests/data/inputs.

Usage (from anywhere, with the venv that provides `lmp` active and `liggghts` on PATH):

    python tests/data/make_dumps.py

What it does:
  1. deletes the previously generated files (the list below),
  2. runs each LAMMPS input  `lmp -in inputs/in.<name>.lmp -log none -screen none -var REFS <tmp>`
     with tests/data as the working directory (dumps are written there),
  3. runs the LIGGGHTS packing tutorial (inputs/liggghts_packing/in.packing) in a scratch
     copy under /tmp and copies its dumps here,
  4. compresses custom_units_time.lammpstrj with Python's gzip / bz2 / lzma modules
     (gzip with mtime=0 and no file name so the .gz is byte-reproducible),
  5. writes expected.json from the values the programs THEMSELVES printed during the runs
     (LAMMPS `print`/`fix print` of step, time, atoms, box, x[i], ...; LIGGGHTS `fix print`).
     No dump file is parsed to build expected.json.
"""
from __future__ import annotations

import bz2
import gzip
import json
import lzma
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
INPUTS = HERE / "inputs"

# LAMMPS inputs, in run order.  name -> dump files it writes
LAMMPS_CASES = {
    "atom_scaled": ["atom_scaled.lammpstrj"],
    "atom_image": ["atom_image.lammpstrj"],
    "custom_units_time": ["custom_units_time.lammpstrj"],
    "custom_unwrapped": ["custom_unwrapped.lammpstrj"],
    "custom_scaled_unwrapped": ["custom_scaled_unwrapped.lammpstrj"],
    "triclinic": ["triclinic.lammpstrj"],
    "triclinic_general": ["triclinic_general.lammpstrj", "triclinic_general_restricted.lammpstrj", "triclinic_general.bin"],
    "unsorted": ["unsorted.lammpstrj"],
    "atom_binary": ["atom_binary.bin", "atom_binary.txt.lammpstrj"],
    "custom_binary_units_time": ["custom_binary_units_time.bin"],
    "series": ["series/dump.*.txt"],
    "bed2d": ["bed2d.lammpstrj"],
    "pour": ["pour.lammpstrj", "pour.bin"],
    "element": ["element.lammpstrj", "type_labels.lammpstrj"],
    "series_bin": ["series_bin/dump.*.bin"],
}
# LAMMPS inputs whose dumps hold a step twice or steps that go back: run, not in expected.json
# (their refs would merge frames of one step); tests/data/README.md says what they hold.
EDGE_CASES = {
    "repeat_step": ["repeat_step.lammpstrj"],
    "restart_overlap": ["restart_overlap.lammpstrj"],
    # (and one the reader's fast path is tested on: ITEM: TIME in every frame, 9 frames)
    "custom_time": ["custom_time.lammpstrj"],
}
LIGGGHTS_FILES = ["liggghts_custom.liggghts", "liggghts_custom_scaled.liggghts"]
# in.packing_binary = in.packing plus one binary dump (old-style header: no column names)
LIGGGHTS_BINARY = "liggghts_binary.bin"
COMPRESSED_SRC = "custom_units_time.lammpstrj"
COMPRESSED = [COMPRESSED_SRC + ext for ext in (".gz", ".bz2", ".xz")]

LAMMPS_VERSION = "LAMMPS 22 Jul 2025 - Update 4 (PyPI `lammps` wheel, lmp executable)"
LIGGGHTS_VERSION = "LIGGGHTS-PUBLIC 3.8.0 (Debian package liggghts 3.8.0+repack1-9+b2)"


def run(cmd, cwd):
    print("+", " ".join(cmd), f"(cwd={cwd})", flush=True)
    res = subprocess.run(cmd, check=False, cwd=cwd, capture_output=True, text=True)
    if res.returncode != 0:
        sys.stderr.write(res.stdout[-3000:] + res.stderr[-3000:])
        raise SystemExit(f"command failed with rc={res.returncode}: {' '.join(cmd)}")
    return res


def clean():
    for files in [*LAMMPS_CASES.values(), *EDGE_CASES.values()]:
        for f in files:
            if "*" not in f:
                (HERE / f).unlink(missing_ok=True)
    shutil.rmtree(HERE / "series", ignore_errors=True)
    shutil.rmtree(HERE / "series_bin", ignore_errors=True)
    (HERE / LIGGGHTS_BINARY).unlink(missing_ok=True)
    shutil.rmtree(HERE / "_refs", ignore_errors=True)
    for f in LIGGGHTS_FILES + COMPRESSED + ["expected.json"]:
        (HERE / f).unlink(missing_ok=True)


def dump_lines(input_path: Path):
    """The dump / dump_modify command lines of an input script (for expected.json)."""
    out = []
    for line in input_path.read_text().splitlines():
        s = line.strip()
        if s.startswith("dump") and not s.startswith("#"):
            out.append(re.sub(r"\s+", " ", s))
    return out


def columns_for(dump_cmds, filename):
    """Column names as requested in the dump command that writes `filename`."""
    for c in dump_cmds:
        tok = c.split()
        if tok[0] == "dump" and len(tok) > 5 and tok[5] == filename:
            dump_id, style = tok[1], tok[3]
            mods = " ".join(m for m in dump_cmds if m.split()[:2] == ["dump_modify", dump_id])
            if style == "atom":
                cols = ["id", "type", "xs", "ys", "zs"]
                if re.search(r"\bimage yes\b", mods):
                    cols += ["ix", "iy", "iz"]
                return cols, c, mods
            return tok[6:], c, mods
    raise KeyError(filename)


def read_jsonl(path: Path):
    """Merge the JSON lines LAMMPS printed, by step (fix print may repeat a step)."""
    frames = {}
    for line in path.read_text().splitlines():
        if not line.strip() or line.startswith("#"):
            continue
        d = json.loads(line)
        frames.setdefault(d["step"], {}).update(d)
    return [frames[k] for k in sorted(frames)]


def run_lammps(refs: Path):
    beside = Path(sys.executable).parent / "lmp"  # the lammps wheel's, in an environment not activated
    lmp = str(beside) if beside.is_file() else shutil.which("lmp")
    if not lmp:
        raise SystemExit("lmp not found beside python or on PATH (use the venv with the lammps wheel)")
    (HERE / "series").mkdir(exist_ok=True)
    for name in [*LAMMPS_CASES, *EDGE_CASES]:
        run([lmp, "-in", f"inputs/in.{name}.lmp", "-log", "none", "-screen", "none",
             "-var", "REFS", str(refs)], cwd=HERE)


def run_liggghts():
    exe = shutil.which("liggghts")
    if not exe:
        raise SystemExit("liggghts not found on PATH")
    with tempfile.TemporaryDirectory(prefix="lmpgran_liggghts_") as tmp:
        tmp = Path(tmp)
        shutil.copy(INPUTS / "liggghts_packing" / "in.packing", tmp / "in.packing")
        shutil.copy(INPUTS / "liggghts_packing" / "in.packing_binary", tmp / "in.packing_binary")
        (tmp / "post").mkdir()
        # NB: LIGGGHTS 3.8.0 segfaults with "-screen none" (it still writes insertion
        # progress to the screen), so its screen output is captured instead.
        run([exe, "-in", "in.packing_binary", "-log", "log.binary"], cwd=tmp)  # the same run, one dump more
        shutil.copy(tmp / "post" / LIGGGHTS_BINARY, HERE / LIGGGHTS_BINARY)
        (tmp / "post" / "refs.txt").unlink()
        run([exe, "-in", "in.packing", "-log", "log.liggghts"], cwd=tmp)
        for f in LIGGGHTS_FILES:
            shutil.copy(tmp / "post" / f, HERE / f)
        refs = []
        for line in (tmp / "post" / "refs.txt").read_text().splitlines():
            if not line.startswith("REF "):
                continue
            tok = line.split()[1:]
            frame = {"atoms": []}
            i = 0
            while i < len(tok):
                key, val = tok[i], tok[i + 1]
                if key == "id":
                    frame["atoms"].append({"id": int(val)})
                elif frame["atoms"]:
                    frame["atoms"][-1][key] = float(val)
                elif key in ("step", "natoms"):
                    frame[key] = int(val)
                else:
                    frame.setdefault("box", {})[key] = float(val)
                i += 2
            refs.append(frame)
        return refs


def compress():
    raw = (HERE / COMPRESSED_SRC).read_bytes()
    with open(HERE / (COMPRESSED_SRC + ".gz"), "wb") as fh, gzip.GzipFile(filename="", mode="wb", fileobj=fh,
                                                                       mtime=0) as gz:
        gz.write(raw)
    (HERE / (COMPRESSED_SRC + ".bz2")).write_bytes(bz2.compress(raw))
    (HERE / (COMPRESSED_SRC + ".xz")).write_bytes(lzma.compress(raw, format=lzma.FORMAT_XZ))


def box_entry(b):
    """Box as LAMMPS printed it, plus the dump-header bounds for triclinic boxes
    (header bounds = LAMMPS doc formula: xlo_bound = xlo + min(0,xy,xz,xy+xz), ...)."""
    out = {"xlo": b["xlo"], "xhi": b["xhi"], "ylo": b["ylo"], "yhi": b["yhi"],
           "zlo": b["zlo"], "zhi": b["zhi"]}
    xy, xz, yz = b.get("xy", 0.0), b.get("xz", 0.0), b.get("yz", 0.0)
    if xy or xz or yz:
        out.update(xy=xy, xz=xz, yz=yz)
        out["header_bounds_from_doc_formula"] = [
            [b["xlo"] + min(0.0, xy, xz, xy + xz), b["xhi"] + max(0.0, xy, xz, xy + xz), xy],
            [b["ylo"] + min(0.0, yz), b["yhi"] + max(0.0, yz), xz],
            [b["zlo"], b["zhi"], yz],
        ]
    return out


def frame_entry(fr):
    e = {"timestep": fr["step"], "natoms": fr["natoms"], "box": box_entry(fr["box"])}
    if "time" in fr:
        e["time"] = fr["time"]
    if "general" in fr:
        e["general_triclinic"] = dict(fr["general"], origin=[fr["box"]["xlo"], fr["box"]["ylo"], fr["box"]["zlo"]])
    if "atoms" in fr:
        e["atoms"] = fr["atoms"]
    if "atoms_restricted_frame" in fr:
        e["atoms_restricted_frame"] = fr["atoms_restricted_frame"]
    return e


def build_expected(refs: Path, liggghts_refs):
    exp = {
        "_comment": ("Written by make_dumps.py. Every number here was printed by LAMMPS / LIGGGHTS "
                     "itself during the run (print / fix print with %.17g, LIGGGHTS %.15g) -- "
                     "no dump file was parsed.  Atom x/y/z are LAMMPS's internal lab-frame, "
                     "WRAPPED-as-stored coordinates (may lie slightly outside the box between "
                     "reneighborings); dump text columns are %g (6 significant digits), so "
                     "compare with a tolerance (~1e-5 relative to the box length)."),
        "lammps_version": LAMMPS_VERSION,
        "liggghts_version": LIGGGHTS_VERSION,
        "files": {},
    }
    for name, files in LAMMPS_CASES.items():
        inp = INPUTS / f"in.{name}.lmp"
        cmds = dump_lines(inp)
        frames = [frame_entry(f) for f in read_jsonl(refs / f"{name}.jsonl")]
        for fname in files:
            cols, dcmd, mods = columns_for(cmds, fname)
            entry = {
                "program": LAMMPS_VERSION,
                "input": f"inputs/in.{name}.lmp",
                "dump_command": dcmd,
                "dump_modify": mods or None,
                "format": "binary" if fname.endswith(".bin") else "text",
                "columns": cols,
                "units_item": "units yes" in mods,
                "time_item": "time yes" in mods,
                "frames": frames,
            }
            if fname == "triclinic_general_restricted.lammpstrj":
                # the companion restricted-frame dump: ordinary "xy xz yz" header
                entry["frames"] = [{k: v for k, v in f.items() if k != "general_triclinic"} for f in frames]
            elif fname in ("triclinic_general.lammpstrj", "triclinic_general.bin"):
                # header is "ITEM: BOX BOUNDS abc origin": rows (avec, origin_x), (bvec, origin_y),
                # (cvec, origin_z); LAMMPS's internal restricted box is kept as restricted_box.
                entry["frames"] = []
                for f in frames:
                    g = dict(f)
                    g["restricted_box"] = g.pop("box")
                    g["box"] = g.pop("general_triclinic")
                    entry["frames"].append(g)
            if "*" in fname:
                entry["files"] = [fname.replace("*", str(f["timestep"])) for f in frames]
            exp["files"][fname] = entry
    cu = exp["files"][COMPRESSED_SRC]
    for c in COMPRESSED:
        exp["files"][c] = dict(cu, compressed_copy_of=COMPRESSED_SRC,
                               compressed_with="python " + {"gz": "gzip (mtime=0)", "bz2": "bz2", "xz": "lzma (FORMAT_XZ)"}[c.rsplit(".", 1)[1]])
    lig_inp = INPUTS / "liggghts_packing" / "in.packing"
    cmds = dump_lines(lig_inp)
    lig_frames = [{"timestep": f["step"], "natoms": f["natoms"], "box": box_entry(f["box"]),
                   "atoms": f["atoms"]} for f in liggghts_refs]
    for fname in [*LIGGGHTS_FILES, LIGGGHTS_BINARY]:
        cols, dcmd, _ = columns_for(cmds if fname != LIGGGHTS_BINARY else dump_lines(lig_inp.with_name(
            "in.packing_binary")), "post/" + fname)
        exp["files"][fname] = {
            "program": LIGGGHTS_VERSION,
            "input": "inputs/liggghts_packing/in.packing",
            "dump_command": dcmd,
            "dump_modify": None,
            "format": "binary (old-style header: no column names)" if fname == LIGGGHTS_BINARY else "text",
            "columns": cols,
            "units_item": False,
            "time_item": False,
            "frames": lig_frames,
        }
    (HERE / "expected.json").write_text(json.dumps(exp, indent=1) + "\n")


def main():
    clean()
    with tempfile.TemporaryDirectory(prefix="lmpgran_refs_") as refs:
        refs = Path(refs)
        run_lammps(refs)
        lig = run_liggghts()
        compress()
        build_expected(refs, lig)
    total = 0
    for p in sorted(HERE.rglob("*")):
        if p.is_file():
            total += p.stat().st_size
    print(f"done; tests/data total {total} bytes")


if __name__ == "__main__":
    main()
