"""Dump reading speed and memory, side by side: lmpgran, MDAnalysis, pandas.read_csv, and cat.

LAMMPS itself writes the dumps (text and binary, columns ``id type x y z vx vy vz radius``):

* ``bed``: a 100-particle granular bed dumped every step (many small frames);
* ``big``: an fcc Lennard-Jones crystal of 100 800 atoms (few large frames);
* ``bed10``: the bed dump ten times over (a 2 GB file, for the memory comparison).

On the text dumps it also times polars's parse of the atom lines alone, joined beforehand (no
frames found or made): the ceiling of any reader that parses with polars, against pandas.

Each reader then reads ``id`` and the positions of every frame into numpy arrays, in a fresh
process so that its peak memory is its own; the time excludes imports.  The readers take turns
(lmpgran, pandas, lmpgran, pandas …), so that a busy machine slows both alike; MDAnalysis runs
once per text dump.  Prints MB/s (median of ``--repeats``), peak resident memory, and the ratios
of the medians: lmpgran ÷ MDAnalysis and lmpgran ÷ pandas, and the parser lmpgran used.

    python benchmarks/bench_dump.py [--mb 200] [--repeats 5] [--keep DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BED_INPUT = """
units           cgs
dimension       2
atom_style      sphere
boundary        f f p
region          box block 0 0.8 0 40 -0.1 0.1 units box
create_box      1 box
region          bed block 0.1 0.7 0.1 30 -0.1 0.1 units box
create_atoms    1 random 100 4872 bed overlap 0.2
set             type 1 diameter 0.2
set             type 1 mass 4.188e-3
velocity        all create 1e-3 4928 dist gaussian
pair_style      granular
pair_coeff      * * hertz 4472135.955 2500 damping mass_velocity tangential linear_nohistory 0.5 0.5
comm_modify     vel yes
fix             1 all nve/sphere disc
fix             2 all gravity 981 vector 0 -1 0
fix             floor all wall/gran granular hertz 3162277.66 2500 damping mass_velocity tangential linear_nohistory 0.5 0.5 yplane 0 NULL wiggle y 0.06 0.05
fix             side all wall/gran granular hertz 3162277.66 2500 damping mass_velocity tangential linear_nohistory 0.5 0.5 xplane 0 0.8
fix             2d all enforce2d
timestep        2e-6
thermo          100000
dump            text all custom 1 {prefix}.txt id type x y z vx vy vz radius
dump_modify     text sort id
dump            bin all custom 1 {prefix}.bin id type x y z vx vy vz radius
run             {steps}
"""

BIG_INPUT = """
units           lj
lattice         fcc 0.8442
region          box block 0 30 0 30 0 28
create_box      1 box
create_atoms    1 box
mass            1 1.0
velocity        all create 1.0 87287 loop geom
pair_style      lj/cut 2.5
pair_coeff      1 1 1.0 1.0 2.5
neighbor        0.3 bin
fix             1 all nve
thermo          100
dump            text all custom 1 {prefix}.txt id type x y z vx vy vz mass
dump_modify     text sort id
dump            bin all custom 1 {prefix}.bin id type x y z vx vy vz mass
run             {steps}
"""

READERS = {
    "lmpgran": """
from lmpgran.io import dump
import pandas, polars  # the text path uses polars (else pandas): import them before the clock starts
def run(path):
    n = 0
    for f in dump.read(path, columns=["id", "x", "y", "z"], dedupe=None):  # (bed10 is the bed ten times over)
        ids, xyz = f["id"], f.positions()
        n += ids.size
    return n
""",
    "MDAnalysis": """
import warnings
import MDAnalysis as mda
warnings.simplefilter("ignore")
def run(path):
    u = mda.Universe(path, format="LAMMPSDUMP")
    n = 0
    for ts in u.trajectory:
        ids, xyz = u.atoms.ids, u.atoms.positions
        n += ids.size
    return n
""",
    "polars parse alone": """
import sys
import numpy as np
import polars  # (imported before the clock starts, as for lmpgran)
from lmpgran.io.dump import text_atoms
# outside the clock: the atom blocks cut out and joined with their sentinel lines, as the reader hands them over
raw = open(sys.argv[1], "rb").read()
frames = raw.split(b"ITEM: TIMESTEP\\n")[1:]
names = tuple(frames[0].split(b"ITEM: ATOMS ", 1)[1].split(b"\\n", 1)[0].decode().split())
blocks = [f.split(b"ITEM: ATOMS ", 1)[1].split(b"\\n", 1)[1] for f in frames]
del raw, frames
n = blocks[0].count(b"\\n")
sentinel = " ".join("-1" if c == "id" else "0" for c in names).encode() + b"\\n"
blob = sentinel.join(blocks) + sentinel
k = len(blocks)
del blocks
def run(path):
    # polars's share of the reader: the parse (and the sentinels' check) alone, no finding, no frames
    table = text_atoms.start_block(blob, names, ("id", "x", "y", "z"), k * (n + 1), frozenset(),
                                   np.arange(n, k * (n + 1), n + 1)).result()
    return table["id"].size - k
""",
    "pandas.read_csv": """
import pandas as pd
def run(path):
    # the usual one-liner: the whole file into memory, ITEM lines as comments, header numbers dropped
    table = pd.read_csv(path, sep=" ", header=None, comment="I", names=range(9), usecols=[0, 2, 3, 4])
    table = table.dropna()
    ids, xyz = table[0].to_numpy(dtype="int64"), table[[2, 3, 4]].to_numpy()
    return ids.size
""",
}

CHILD = """
import resource, sys, time
{setup}
path = sys.argv[1]
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
t0 = time.perf_counter()
n = run(path)
dt = time.perf_counter() - t0
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(dt, n, base, peak)
"""


def _lmp():
    exe = shutil.which("lmp")
    if exe is None:
        sys.exit("the lmp command (pip install lammps) is needed to write the dumps")
    return exe


def write_dumps(folder, target_mb):
    """Run LAMMPS to write the bed and big dumps (text and binary) of about ``target_mb`` MB each."""
    folder.mkdir(parents=True, exist_ok=True)
    for name, template, bytes_per_step in (("bed", BED_INPUT, 5000), ("big", BIG_INPUT, 6.0e6)):
        prefix = folder / name
        if (folder / f"{name}.txt").exists() and (folder / f"{name}.bin").exists():
            continue
        steps = int(target_mb * 1e6 / bytes_per_step) + 1
        inp = folder / f"in.{name}"
        inp.write_text(template.format(prefix=prefix, steps=steps))
        t0 = time.perf_counter()
        subprocess.run([_lmp(), "-in", str(inp), "-log", "none", "-screen", "none", "-nocite"], check=True)
        print(f"LAMMPS wrote {name}.txt ({os.path.getsize(f'{prefix}.txt') / 1e6:.0f} MB) and {name}.bin "
              f"({os.path.getsize(f'{prefix}.bin') / 1e6:.0f} MB) in {time.perf_counter() - t0:.0f} s", flush=True)
    big = folder / "bed10.txt"
    if not big.exists():
        with open(big, "wb") as out:
            for _ in range(10):
                with open(folder / "bed.txt", "rb") as src:
                    shutil.copyfileobj(src, out, 16 << 20)
    return folder


def measure(reader, path):
    """(seconds, atoms read, peak RSS above the post-import baseline in MB, peak RSS in MB) in a fresh process."""
    code = CHILD.format(setup=READERS[reader])
    out = subprocess.run([sys.executable, "-c", code, str(path)], check=True, capture_output=True, text=True,
                         env={**os.environ, "OMP_NUM_THREADS": "1"})
    dt, n, base, peak = out.stdout.split()
    return float(dt), int(n), (int(peak) - int(base)) / 1024, int(peak) / 1024


def _parser_name():
    """Which text parser lmpgran's reader uses here, with its version."""
    try:
        import polars
    except ModuleNotFoundError:
        import pandas

        return f"pandas {pandas.__version__} (polars is not installed)"
    return f"polars {polars.__version__}, {polars.thread_pool_size()} threads"


def measure_cat(path):
    t0 = time.perf_counter()
    subprocess.run(f"cat '{path}' > /dev/null", shell=True, check=True)
    return time.perf_counter() - t0


def median_rate(fn, size, repeats):
    times = [fn() for _ in range(repeats)]
    return size / 1e6 / statistics.median(times), times


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--mb", type=float, default=200, help="size of each dump in MB (default 200)")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--keep", default=None, help="folder for the dumps (kept; reused when present)")
    parser.add_argument("--skip-mdanalysis", action="store_true", help="MDAnalysis takes minutes on 200 MB")
    args = parser.parse_args(argv)
    folder = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="bench_dump_"))
    try:
        write_dumps(folder, args.mb)
        results = {}
        for case in ("bed", "big"):
            for kind in ("txt", "bin"):
                path = folder / f"{case}.{kind}"
                size = os.path.getsize(path)
                row = {"MB": size / 1e6}
                rate, _ = median_rate(lambda p=path: measure_cat(p), size, args.repeats)
                row["cat MB/s"] = rate
                turns = ["lmpgran"] + ([] if kind == "bin" else ["pandas.read_csv", "polars parse alone"])
                runs = {reader: [] for reader in turns}
                for _ in range(args.repeats):  # taking turns
                    for reader in turns:
                        runs[reader].append(measure(reader, path))
                if kind == "txt" and not args.skip_mdanalysis:
                    runs["MDAnalysis"] = [measure("MDAnalysis", path)]
                for reader, done in runs.items():
                    row[f"{reader} MB/s"] = size / 1e6 / statistics.median(r[0] for r in done)
                    row[f"{reader} peak MB"] = max(r[2] for r in done)
                    row[f"{reader} atoms"] = done[0][1]
                results[f"{case}.{kind}"] = row
                print(f"{case}.{kind}: " + ", ".join(f"{k} {v:.4g}" for k, v in row.items()), flush=True)
        for name in ("bed.txt", "bed10.txt", "bed.bin"):
            path = folder / name
            runs = [measure("lmpgran", path) for _ in range(1 if name == "bed10.txt" else args.repeats)]
            results.setdefault(f"memory {name}", {})["lmpgran peak MB"] = max(r[2] for r in runs)
            results[f"memory {name}"]["MB"] = os.path.getsize(path) / 1e6
            results[f"memory {name}"]["lmpgran MB/s"] = os.path.getsize(path) / 1e6 / statistics.median(
                r[0] for r in runs)
        print()
        print(f"text parser: {_parser_name()}; {os.cpu_count()} cores, load average "
              f"{' '.join(f'{v:.1f}' for v in os.getloadavg())}")
        print(f"{'dump':10s} {'MB':>6s} {'cat':>8s} {'lmpgran':>8s} {'pandas':>8s} {'MDAnalysis':>10s}"
              f" {'÷MDA':>6s} {'÷pandas':>7s} {'peak MB lmpgran/pandas':>24s}")
        for name, row in results.items():
            if name.startswith("memory"):
                continue
            mda = row.get("MDAnalysis MB/s")
            pdr = row.get("pandas.read_csv MB/s")
            lm = row["lmpgran MB/s"]
            print(f"{name:10s} {row['MB']:6.0f} {row['cat MB/s']:8.0f} {lm:8.0f} {pdr or float('nan'):8.0f} "
                  f"{mda or float('nan'):10.1f} {lm / mda if mda else float('nan'):6.1f} "
                  f"{lm / pdr if pdr else float('nan'):7.2f} "
                  f"{row['lmpgran peak MB']:11.0f} / {row.get('pandas.read_csv peak MB', float('nan')):.0f}")
        print()
        for name, row in results.items():
            alone, pdr = row.get("polars parse alone MB/s"), row.get("pandas.read_csv MB/s")
            if alone and pdr:
                print(f"{name}: polars's parse of the joined atom lines alone (no finding, no frames) runs at "
                      f"{alone:.0f} MB/s, {alone / pdr:.2f}x pandas: the most a reader parsing with polars can reach")
        print()
        for name in ("bed.txt", "bed10.txt", "bed.bin"):
            row = results[f"memory {name}"]
            print(f"memory: lmpgran on {name} ({row['MB']:.0f} MB): peak {row['lmpgran peak MB']:.0f} MB above "
                  f"its imports, {row['lmpgran MB/s']:.0f} MB/s")
        print(json.dumps(results))
    finally:
        if not args.keep:
            shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    main()
