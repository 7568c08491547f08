"""The cost of a full-length sweep: one long run per point (the old way) against replicas that stop
when converged (the new way), side by side on this machine.

Old way: every point of a preset runs once at its full length (``max_cycles``, 2000 for the paper presets,
which themselves run the new way).
New way: the same points as K replicas each, run in parallel, that stop when converged: at least
``--min-blocks`` blocks after the transient, at most the preset's length (``max_cycles``), and a
per-replica ``target_error`` of E·√K, where E is the largest relative T_f error the old way reached,
so that the K-replica mean has the error E (every point at least as precise as the old sweep's
worst one).  Prints per point T_f with its error
each way — old: the run's within-run error; new: the error of the K-replica mean from the
replicas' within-run errors, √(Σ err²)/K, and the between-replica standard error — the cycles the
replicas ran, and the wall time of each way and their ratio.  Usage::

    python benchmarks/bench_convergence.py [--preset paper_sine_n100_w4] [--replicas 2] [--root runs/bench_convergence]
        [--record docs/data/convergence_cost.jsonl]

``--record`` appends the measurement as one JSON line; ``--table FILE`` prints the markdown table of the
lines recorded in FILE (one row per sweep and the totals) and ``--summary FILE`` what they add up to (the
paragraph under the table in docs/errors.md); neither runs anything.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import time
from pathlib import Path

import numpy as np
import pandas as pd

from lmpgran import report
from lmpgran.driver import sweep
from lmpgran.model import params


def timed_sweep(spec, root, workers):
    t0 = time.perf_counter()
    outcomes = sweep.run_sweep(spec, root, executor=sweep.LocalPool(workers), progress=False)
    wall = time.perf_counter() - t0
    failed = [o for o in outcomes if not o.done]
    if failed:
        raise SystemExit(f"{len(failed)} runs of {spec.name} failed: {failed[0].error}")
    table, replicas, _ = report.summarize_ensemble([o.run_dir for o in outcomes])
    return wall, table, replicas


def fixed_length(spec):
    """The old way of a preset: one run per point at its full length (``max_cycles`` where it stops when
    converged), without run controls, under the preset's own name."""
    base = {key: value for key, value in spec.base.items() if key not in params.RUN_CONTROLS}
    base["cycles"] = spec.base.get("max_cycles", spec.base["cycles"])
    return sweep.parse_spec({"name": spec.name, "base": base, "grid": spec.grid, "zip": spec.zipped})


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="paper_sine_n100_w4")
    parser.add_argument("--replicas", type=int, default=2)
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--root", default="runs/bench_convergence")
    parser.add_argument("--min-blocks", type=int, default=8, help="blocks every replica runs at least (default 8)")
    parser.add_argument("--record", default=None, help="append the measurement to this file as a JSON line")
    parser.add_argument("--table", default=None, help="print the table of the measurements recorded in this file")
    parser.add_argument("--summary", default=None, help="print what the measurements recorded in this file add up to")
    args = parser.parse_args(argv)
    if args.table or args.summary:
        records = [json.loads(line) for line in Path(args.table or args.summary).read_text().splitlines() if line.strip()]
        print(markdown_table(records) if args.table else summary(records))
        return 0
    root = Path(args.root)
    preset = sweep.builtin_spec(args.preset)
    old_spec = fixed_length(preset)
    old_wall, old, _ = timed_sweep(old_spec, root, args.workers)
    relative = old["T_f err [cm]"] / old["T_f [cm]"]
    target = float(relative.max())
    cycles = old_spec.base["cycles"]
    base = old_spec.base
    minimum = base["transient_cycles"] + args.min_blocks * base["block_cycles"]
    per_replica = target * math.sqrt(args.replicas)
    new_spec = sweep.parse_spec({"name": f"{old_spec.name}_converging", "replicas": args.replicas,
                                 "base": {**base, "cycles": minimum, "target_error": round(per_replica, 6),
                                          "max_cycles": cycles},
                                 "grid": old_spec.grid, "zip": old_spec.zipped})
    new_wall, new, new_runs = timed_sweep(new_spec, root, args.workers)
    combined = new_runs.groupby("point_id")["T_f err [cm]"].apply(lambda e: math.sqrt((e**2).sum()) / len(e))
    cycles_run = new_runs.groupby("point_id")["cycles run"].apply(lambda c: "/".join(f"{v:g}" for v in c))
    rows = []
    for (_, o), (_, n) in zip(old.iterrows(), new.iterrows()):
        rows.append({"Gamma": o["Gamma"], "old T_f [cm]": o["T_f [cm]"], "old err [cm]": o["T_f err [cm]"],
                     "new T_f [cm]": n["T_f [cm]"], "new err from within [cm]": combined[n["point_id"]],
                     "new err between [cm]": n["T_f err [cm]"], "new cycles per replica": cycles_run[n["point_id"]]})
    table = pd.DataFrame(rows)
    print(f"{old_spec.name}: {len(old)} points; old way one run of {cycles} cycles each; new way {args.replicas} "
          f"replicas each, {minimum}–{cycles} cycles, target_error = {per_replica:.4g} per replica "
          f"(= E·√{args.replicas}, E = {target:.4g} the old way's largest relative T_f error)")
    print(table.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    if "target_error" in preset.base:
        print(f"the preset itself runs {preset.replicas} replicas with target_error = {preset.base['target_error']:g}")
    worst_new = float((table["new err from within [cm]"] / table["new T_f [cm]"]).max())
    print(f"largest relative error: old {target:.4g}, new {worst_new:.4g} (from within-run errors)")
    print(f"wall time: old {old_wall:.0f} s, new {new_wall:.0f} s, new/old = {new_wall / old_wall:.2f}")
    if args.record:
        record = {"preset": old_spec.name, "points": len(old), "cycles": cycles, "replicas": args.replicas,
                  "min_cycles": minimum, "old_wall_s": old_wall, "new_wall_s": new_wall, "old_worst_rel_err": target,
                  "new_worst_rel_err": worst_new, "target_per_replica": per_replica,
                  "date": datetime.date.today().isoformat(), "cores": os.cpu_count(),
                  "rows": json.loads(table.to_json(orient="records"))}
        Path(args.record).parent.mkdir(parents=True, exist_ok=True)
        with open(args.record, "a") as out:
            out.write(json.dumps(record) + "\n")
    return 0 if np.isfinite(new_wall) else 1


def markdown_table(records):
    """The recorded sweeps as a markdown table: per sweep the wall times, their ratio and the worst errors."""
    lines = [("| sweep | points | old: one 2000-cycle run per point [s] | new: replicas that stop when converged [s] "
             "| new/old | largest relative T_f error old / new | cycles per replica (min–max) "
             "| cycles new/old | the floor: replicas × minimum / cycles | measured |"),
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in records:
        cycles = [int(c) for row in r["rows"] for c in str(row["new cycles per replica"]).split("/")]
        lines.append(f"| {r['preset']} | {r['points']} | {r['old_wall_s']:.0f} | {r['new_wall_s']:.0f} "
                     f"| {r['new_wall_s'] / r['old_wall_s']:.2f} | {100 * r['old_worst_rel_err']:.2f} % / "
                     f"{100 * r['new_worst_rel_err']:.2f} % | {min(cycles)}–{max(cycles)} "
                     f"| {sum(cycles) / (r['points'] * r['cycles']):.2f} | {r['replicas'] * r['min_cycles'] / r['cycles']:.2f} "
                     f"| {r['date']} |")
    old = sum(r["old_wall_s"] for r in records)
    new = sum(r["new_wall_s"] for r in records)
    lines.append(f"| all {len(records)} | {sum(r['points'] for r in records)} | {old:.0f} | {new:.0f} "
                 f"| {new / old:.2f} | | | | | |")
    return "\n".join(lines)


#: How a swept parameter names a point: StatePoint field → (symbol, unit).
SWEPT = {"gamma": ("Γ", ""), "frequency": ("f", " Hz"), "gravity": ("g", " cm/s²"), "diameter": ("D", " cm")}


def point_labels(record):
    """``"Γ = 1.5"``, ``"g = 750 cm/s²"``, … for the points of a recorded sweep, in the order of its rows."""
    spec = sweep.builtin_spec(record["preset"])
    swept = [key for key in (*spec.grid, *spec.zipped) if key in SWEPT]
    return [", ".join(f"{SWEPT[k][0]} = {getattr(sp, k):g}{SWEPT[k][1]}" for k in swept)
            for sp in fixed_length(spec).statepoints()]


def summary(records):
    """What the recorded sweeps add up to, in words: totals, the points the new way was less precise on,
    and the points whose replicas needed more than the minimum or the whole length."""
    old = sum(r["old_wall_s"] for r in records)
    new = sum(r["new_wall_s"] for r in records)
    ratios = [r["new_wall_s"] / r["old_wall_s"] for r in records]
    longer, whole, worse = [], [], []
    replicas = above = 0
    for r in records:
        cycles = [[int(c) for c in str(row["new cycles per replica"]).split("/")] for row in r["rows"]]
        labels = point_labels(r)
        replicas += sum(len(c) for c in cycles)
        above += sum(v > r["min_cycles"] for c in cycles for v in c)
        points = [label for label, c in zip(labels, cycles) if max(c) > r["min_cycles"]]
        longer += [f"{r['preset']} ({', '.join(points)})"] if points else []
        whole += [f"{r['preset']} {label}" for label, c in zip(labels, cycles) if max(c) >= r["cycles"]]
        if r["new_worst_rel_err"] > r["old_worst_rel_err"]:
            worse.append(f"{r['preset']} ({100 * r['new_worst_rel_err']:.2f} % against {100 * r['old_worst_rel_err']:.2f} %)")
    precise = "every sweep's least precise point of the new way is at least as precise as the old way's" + (
        ", except in " + "; ".join(worse) if worse else "")
    return (f"Over the {len(records)} sweeps ({sum(r['points'] for r in records)} points) the old way took {old:.0f} s "
            f"and the new way {new:.0f} s: {new / old:.2f} of the wall time ({min(ratios):.2f}–{max(ratios):.2f} per "
            f"sweep), and {precise} (by the replicas' within-run errors). {above} of the {replicas} replicas ran more than "
            f"the {records[0]['min_cycles']}-cycle minimum, at {'; '.join(longer) or 'no point'}; at "
            f"{'; '.join(whole) or 'no point'} a replica ran the whole {records[0]['cycles']} cycles.")


if __name__ == "__main__":
    raise SystemExit(main())
