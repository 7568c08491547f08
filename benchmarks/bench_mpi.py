"""Parallel efficiency of a big bed on 2 MPI ranks: lmpgran's decomposition against one process and LAMMPS's default.

For each bed (a 4,000-disc 2D bed of 40 columns, and a 3D bed of similar size, 4,000 spheres on 20 × 20
columns) three runs side by side, one after the other:

* ``python -m lmpgran run …`` on one process;
* ``mpiexec -n 2 python -m lmpgran run …`` (ranks across the bed: ``processors * 1 1`` in 2D, ``* * 1`` in 3D);
* the peer: the same input with its ``processors`` line taken out (LAMMPS's default grid, which cuts a tall
  box across its height), run by ``mpiexec -n 2 lmp -in``.

The relaxation stops on a kinetic-energy threshold, so its step count differs between runs (the trajectory
depends on the order of floating-point sums, hence on the ranks); the figures are therefore LAMMPS's loop
time per step, for the relaxation and the vibration apart, and the efficiency is
t₁ / (2 t₂) per step.  Prints a table (markdown) and, for the ``lmp`` runs (lmpgran's chunked runs print none), the
balance of particles over the ranks.

    python benchmarks/bench_mpi.py [--cycles 8] [--beds 2d,3d]
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from lmpgran.engines import lammps_env

_LOOP = re.compile(r"^Loop time of (\S+) on (\d+) procs for (\d+) steps")
_NLOCAL = re.compile(r"^Nlocal:\s+\S+ ave\s+(\S+) max\s+(\S+) min")

BEDS = {
    "2d": ["--n-particles", "4000", "--columns", "40"],
    # 10 layers of 20 x 20 spheres, settled to 1e-4 m g D: a simple-cubic stack this big creeps into a denser packing
    # at ~2e-5 m g D for longer than relax_max_time (docs/parallel.md)
    "3d": ["--dimension", "3", "--n-particles", "4000", "--columns", "20", "--relax-threshold", "1e-4"],
}


@dataclass(frozen=True)
class Timing:
    """LAMMPS's loop times of one run: relaxation and vibration, seconds and steps; the particles per rank."""

    relax_s: float
    relax_steps: int
    vibration_s: float
    vibration_steps: int
    nlocal_max: float
    nlocal_min: float

    def per_step(self, phase: str) -> float:
        """Loop time per step of ``phase`` ("relax" or "vibration"), µs."""
        return 1e6 * getattr(self, f"{phase}_s") / getattr(self, f"{phase}_steps")


def read_log(path: Path) -> Timing:
    """Sum a LAMMPS log's loop times before and after the first 0-step run (the ``run 0`` after relaxing)."""
    phase, sums, nlocal = 0, [[0.0, 0], [0.0, 0]], (0.0, 0.0)
    for line in path.read_text().splitlines():
        if m := _LOOP.match(line):
            seconds, steps = float(m.group(1)), int(m.group(3))
            if steps == 0:
                phase = 1
                continue
            sums[phase][0] += seconds
            sums[phase][1] += steps
        elif m := _NLOCAL.match(line):
            nlocal = (float(m.group(1)), float(m.group(2)))
    return Timing(sums[0][0], sums[0][1], sums[1][0], sums[1][1], *nlocal)


def run_lmpgran(bed_args, folder: Path, ranks: int) -> Timing:
    command = [sys.executable, "-m", "lmpgran", "run", *bed_args, "-q", "-o", str(folder)]
    if ranks > 1:
        command = [lammps_env.mpiexec_executable(), "-n", str(ranks), *command]
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(command)} failed:\n{done.stderr}")
    return read_log(folder / "log.lammps")


def run_default_grid(bed_args, folder: Path, ranks: int) -> Timing:
    folder.mkdir(parents=True)
    generated = folder / "generated.lammps"
    subprocess.run([sys.executable, "-m", "lmpgran", "generate", *bed_args, "-o", str(generated)], check=True,
                   capture_output=True, text=True)
    text = "\n".join(ln for ln in generated.read_text().splitlines() if not ln.startswith("processors"))
    (folder / "in.lammps").write_text(text + "\n")
    subprocess.run([lammps_env.mpiexec_executable(), "-n", str(ranks), lammps_env.lmp_executable(), "-in", "in.lammps",
                    "-nocite", "-screen", "none"], cwd=folder, check=True)
    return read_log(folder / "log.lammps")


def table(rows) -> str:
    lines = [("| bed | run | ranks | relax steps | relax µs/step | vibration µs/step | particles per rank (max/min) "
              "| efficiency relax | efficiency vibration |"),
             "|---|---|---|---|---|---|---|---|---|"]
    for bed, label, ranks, timing, one in rows:
        eff = [one.per_step(p) / (ranks * timing.per_step(p)) for p in ("relax", "vibration")]
        balance = f"{timing.nlocal_max:.0f}/{timing.nlocal_min:.0f}" if timing.nlocal_max else "–"
        lines.append(f"| {bed} | {label} | {ranks} | {timing.relax_steps:,} | {timing.per_step('relax'):.0f} "
                     f"| {timing.per_step('vibration'):.0f} | {balance} "
                     f"| {eff[0]:.2f} | {eff[1]:.2f} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=8, help="vibration cycles (half of them transient)")
    parser.add_argument("--gamma", type=float, default=2.5)
    parser.add_argument("--beds", default="2d,3d")
    args = parser.parse_args(argv)
    length = ["--gamma", str(args.gamma), "--cycles", str(args.cycles), "--transient-cycles", str(args.cycles // 2),
              "--block-cycles", str(max(1, args.cycles // 4))]
    rows, worst = [], 1.0
    with tempfile.TemporaryDirectory() as tmp:
        for bed in args.beds.split(","):
            bed_args = [*BEDS[bed], *length]
            one = run_lmpgran(bed_args, Path(tmp) / f"{bed}-1", 1)
            two = run_lmpgran(bed_args, Path(tmp) / f"{bed}-2", 2)
            peer = run_default_grid(bed_args, Path(tmp) / f"{bed}-default", 2)
            rows += [(bed, "lmpgran", 1, one, one), (bed, "lmpgran", 2, two, one),
                     (bed, "LAMMPS default grid", 2, peer, one)]
            worst = min(worst, *(one.per_step(p) / (2 * two.per_step(p)) for p in ("relax", "vibration")))
            print(table(rows[-3:]), flush=True)
    print()
    print(table(rows))
    print(f"\nlowest efficiency of lmpgran on 2 ranks: {worst:.2f} (target ≥ 0.9)")
    return 0 if worst >= 0.9 else 1


if __name__ == "__main__":
    sys.exit(main())
