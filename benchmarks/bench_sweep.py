"""A sweep of 8 equal runs: serially, on a 2-worker local pool, and on 2 Dask workers.

The 8 runs differ only in their seed (equal work).  Each repeat runs the executors
side by side into fresh folders and prints the wall times:

    serial     run_sweep(workers=1)                      pool start-up included
    pool(2)    run_sweep(workers=2)                      pool start-up included
    dask(2)    run_sweep(dask="local")                   LocalCluster start-up included
    tcp(2)     run_sweep(dask="tcp://…") on a cluster started once, before the repeats
               (what a sweep sent to a running scheduler pays)

and at the end the medians and

    parallel efficiency = serial time / (2 × pool time)        target ≥ 0.9
    Dask overhead       = Dask time / pool time − 1            target ≤ 5 %

    python benchmarks/bench_sweep.py [--repeats 3] [--cycles 150] [--runs 8]
"""

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import distributed

from lmpgran.driver import sweep


def time_sweep(spec, root, workers, dask=None):
    t0 = time.perf_counter()
    outcomes = sweep.run_sweep(spec, root, executor=sweep.DaskCluster(dask, workers), progress=False)
    wall = time.perf_counter() - t0
    if not all(o.status == "finished" for o in outcomes):
        raise SystemExit(f"a run did not finish: {[o.error for o in outcomes if not o.done]}")
    return wall


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--cycles", type=int, default=150)
    parser.add_argument("--runs", type=int, default=8)
    args = parser.parse_args(argv)
    spec = sweep.parse_spec({"name": "bench", "base": {"gamma": 2.5, "cycles": args.cycles, "transient_cycles": 10},
                             "grid": {"seed": [1000 + k for k in range(args.runs)]}})
    print(f"{args.runs} runs of {args.cycles} cycles (N = 100, Γ = 2.5), {args.repeats} repeats")
    times = {"serial": [], "pool2": [], "dask2": [], "tcp2": []}
    with tempfile.TemporaryDirectory() as tmp, distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, protocol="tcp", host="127.0.0.1",
            dashboard_address=":0", env={"OMP_NUM_THREADS": "1"}) as running:
        for k in range(args.repeats):
            times["serial"].append(time_sweep(spec, Path(tmp) / f"serial{k}", workers=1))
            times["pool2"].append(time_sweep(spec, Path(tmp) / f"pool{k}", workers=2))
            times["dask2"].append(time_sweep(spec, Path(tmp) / f"dask{k}", workers=2, dask="local"))
            times["tcp2"].append(time_sweep(spec, Path(tmp) / f"tcp{k}", workers=2, dask=running.scheduler_address))
            print(f"  repeat {k + 1}: " + "   ".join(f"{name} {v[-1]:.1f} s" for name, v in times.items()),
                  flush=True)
    med = {name: statistics.median(values) for name, values in times.items()}
    efficiency = med["serial"] / (2 * med["pool2"])
    print("medians: " + ", ".join(f"{name} {v:.1f} s" for name, v in med.items()))
    print(f"parallel efficiency serial/(2×pool) = {efficiency:.3f} (target ≥ 0.9)")
    for name, label in (("dask2", "LocalCluster, start-up included"), ("tcp2", "running scheduler")):
        print(f"Dask ({label}) / pool − 1 = {med[name] / med['pool2'] - 1:+.1%} (target ≤ 5 %)")
    return 0 if efficiency >= 0.9 and med["tcp2"] / med["pool2"] - 1 <= 0.05 else 1


if __name__ == "__main__":
    sys.exit(main())
