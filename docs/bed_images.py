"""The pictures of ``docs/bed.md``: the bed at four phases of a cycle (2D and 3D) and a short movie.

Runs the shipped preset ``bed_snapshot_quick`` (100 discs, Ω = 4, Γ = 3, 20 cycles, a dump with 20 frames per
cycle) and a 3D bed with the same floor and dump (128 spheres on 4 × 4 sites, 8 layers, 20 cycles), about 15 s
in all on one core, under a scratch root; then draws them with the commands a user types::

    python docs/bed_images.py [--root /tmp/lmpgran-bed-images]

and writes ``docs/bed/snapshot_2d.png``, ``docs/bed/snapshot_3d.png`` and ``docs/bed/bed_2d.gif`` (the last
cycle of the 2D run).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from lmpgran import cli
from lmpgran.driver import runner, sweep
from lmpgran.driver.options import RunOptions
from lmpgran.model.params import StatePoint

HERE = Path(__file__).resolve().parent / "bed"
#: The 3D bed: 8 layers of 4 × 4 spheres, the preset's floor, contact and length.
BED_3D = {"dimension": 3, "n_particles": 128, "columns": 4, "gamma": 3.0, "damping": 500.0, "cycles": 20,
          "transient_cycles": 10, "block_cycles": 5}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", default=None, help="where the runs go (default a temporary folder)")
    args = parser.parse_args(argv)
    root = Path(args.root or tempfile.mkdtemp(prefix="lmpgran-bed-images-"))
    HERE.mkdir(exist_ok=True)
    spec = sweep.builtin_spec("bed_snapshot_quick")
    (outcome,) = sweep.run_sweep(spec, root, executor=sweep.LocalPool(1), progress=False)
    run_2d = outcome.run_dir
    sp = StatePoint(**BED_3D)
    run_3d = root / "bed_3d" / sp.run_id
    runner.run(sp, run_3d, RunOptions(dump_every=spec.dump_every), progress=False)
    frames = 20 * 20 + 1  # 20 cycles of 20 frames and the last one
    for argv_ in (["snapshot", run_2d, "-o", HERE / "snapshot_2d.png"],
                  ["snapshot", run_3d, "-o", HERE / "snapshot_3d.png"],
                  ["movie", run_2d, "-o", HERE / "bed_2d.gif", "--frames", f"{frames - 21}:", "-q"]):
        assert cli.main([str(a) for a in argv_]) == 0


if __name__ == "__main__":
    main()
