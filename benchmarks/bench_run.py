"""In-process run (lmpgran's runner, live profiling, progress chunks) against the `lmp` executable.

Both run the same rendered input in a fresh folder; the in-process time includes
creating the LAMMPS instance, the `lmp` time the whole process.  Prints each wall time,
the medians and their ratio (in-process / lmp; the target is ≤ 1.05).

    python benchmarks/bench_run.py [--repeats 5] [--cycles 60] [--gamma 2]
"""

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from lmpgran import engines
from lmpgran.driver import runner
from lmpgran.engines import lammps_env
from lmpgran.model.params import StatePoint


def time_in_process(sp, folder):
    t0 = time.perf_counter()
    runner.run(sp, folder, progress=False)
    return time.perf_counter() - t0


def time_lmp(sp, folder):
    folder.mkdir(parents=True)
    # the input the runner executes, checkpoints included
    (folder / "in.lammps").write_text(engines.render_input(sp, checkpoint_every=runner.CHECKPOINT_EVERY))
    t0 = time.perf_counter()
    subprocess.run([lammps_env.lmp_executable(), "-in", "in.lammps", "-nocite", "-screen", "none"], cwd=folder, check=True)
    return time.perf_counter() - t0


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--cycles", type=int, default=60)
    parser.add_argument("--gamma", type=float, default=2.0)
    parser.add_argument("--waveform", default="sine")
    args = parser.parse_args(argv)
    sp = StatePoint(gamma=args.gamma, waveform=args.waveform, cycles=args.cycles, transient_cycles=10, block_cycles=10)
    lammps_env.lammps_module()  # import LAMMPS once, as a sweep worker would
    print(f"N = {sp.n_particles}, Γ = {sp.gamma}, {sp.waveform}, {sp.cycles} cycles "
          f"({(sp.transient_blocks + sp.n_blocks) * sp.block_steps} vibration steps), {args.repeats} repeats each")
    inproc, lmp = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.repeats):
            inproc.append(time_in_process(sp, Path(tmp) / f"inproc{k}"))
            lmp.append(time_lmp(sp, Path(tmp) / f"lmp{k}"))
            print(f"  repeat {k + 1}: in-process {inproc[-1]:.2f} s   lmp {lmp[-1]:.2f} s", flush=True)
    m_in, m_lmp = statistics.median(inproc), statistics.median(lmp)
    print(f"median in-process {m_in:.2f} s, median lmp {m_lmp:.2f} s, ratio in-process/lmp = {m_in / m_lmp:.3f}")
    return 0 if m_in / m_lmp <= 1.05 else 1


if __name__ == "__main__":
    sys.exit(main())
