"""What each sub-command does: parse its arguments into lmpgran's values, call the library, print."""

from __future__ import annotations

import dataclasses
import errno
import sys
import typing
from pathlib import Path

from lmpgran.errors import EngineRunError, EngineUnavailableError, RunInterrupted
from lmpgran.io.runfolder import RunFolder, SweepFolder
from lmpgran.model import params

#: Exit status of bad input (the status of :class:`lmpgran.errors.ParameterError`).
EXIT_BAD_INPUT = 2
#: OSErrors that mean a path given is wrong (bad input), not that the machine failed.
BAD_PATH_ERRNOS = frozenset({errno.ENOENT, errno.ENOTDIR, errno.EISDIR, errno.EACCES, errno.ENAMETOOLONG})


def _progress(args):
    """The command's progress setting: bars unless ``-q`` (and per-run bars with ``sweep --run-bars``)."""
    from lmpgran.progress import Progress

    return Progress(bars=not args.quiet, run_bars=getattr(args, "run_bars", False))


def _base_type(kind):
    """int, float or str for a field's type hint (``float | None`` → float)."""
    return kind if isinstance(kind, type) else next(t for t in typing.get_args(kind) if t is not type(None))


def _convert(name, text):
    """Convert a command-line string to the StatePoint field's type."""
    base = _base_type(typing.get_type_hints(params.StatePoint)[name])
    if base is str:
        return text
    try:
        return int(text) if base is int else float(text)
    except ValueError:
        raise params.ParameterError(name, text, f"must be {'an integer' if base is int else 'a number'}") from None


def _statepoint_from_args(args):
    values = {}
    if getattr(args, "sp_spec", None):
        from lmpgran.driver import sweep

        values.update(sweep.load_spec(args.sp_spec).base)
    for f in dataclasses.fields(params.StatePoint):
        text = getattr(args, f"sp_{f.name}")
        if text is not None:
            values[f.name] = _convert(f.name, text)
    return params.StatePoint.from_dict(values)


def _cmd_generate(args):
    from lmpgran import engines

    sp = _statepoint_from_args(args)
    engine = engines.check(sp)
    text = engine.render(sp, dump_every=args.dump_every)
    if args.output == "-":
        sys.stdout.write(text)
    else:
        Path(args.output).write_text(text)
        print(f"wrote {args.output} (run id {sp.run_id}, dt = {sp.timestep:.4g} s, {sp.steps_per_cycle} steps/cycle)")
    for name, companion in engine.companion_files(sp).items():  # files the input reads from its directory
        path = (Path(args.output).parent if args.output != "-" else Path(".")) / name
        path.write_text(companion)
        print(f"wrote {path} (the {engine.label} input reads it)",
              file=sys.stderr if args.output == "-" else sys.stdout)
    return 0


def _print_collisions(sp, engine):
    for kind, c in sp.collisions().items():
        print(f"  {kind:8s} contact: t_c = {c.contact_time:.3e} s, e = {c.restitution:.3f}, "
              f"max overlap = {c.max_overlap / sp.diameter:.2%} of D at v = {c.impact_speed:.3g} cm/s")
    for line in engine.describe(sp):
        print(line)


def _cmd_run(args):
    from lmpgran import engines, report
    from lmpgran.driver import runner
    from lmpgran.driver.options import RunOptions

    sp = _statepoint_from_args(args)
    engine = engines.check(sp)
    run_dir = Path(args.output) if args.output else Path("runs") / "single" / sp.run_id
    if engine.launcher_rank() != 0:  # under mpiexec: rank 0 reports and writes, the others compute
        return runner.run(sp, run_dir, RunOptions(dump_every=args.dump_every), progress=False).get("exit_status", 0)
    print(f"run {sp.run_id}: {sp.dimension}D, Γ = {sp.gamma:g} {sp.waveform}, N = {sp.n_particles}, "
          f"Ω = {sp.degeneracy}, "
          f"dt = {sp.timestep:.4g} s → {run_dir}")
    _print_collisions(sp, engine)
    try:
        manifest = runner.run(sp, run_dir, RunOptions(dump_every=args.dump_every), _progress(args))
    except (EngineRunError, EngineUnavailableError) as err:
        print(f"lmpgran: error: {err}", file=sys.stderr)
        return 1
    relax = manifest.relaxation
    print(f"relaxed in {relax['time_s']:.3g} s ({relax['steps']} steps), z(0) = {relax['com_rest_cm']:.4g} cm; "
          f"wall time {manifest.wall_s:.1f} s")
    if done := manifest.convergence:
        verdict = "converged" if done["converged"] else "not converged (max_cycles reached)"
        print(f"{verdict} after {done['cycles_run']:g} cycles: T_f relative error {done['relative_error']:.3g}, "
              f"target {done['target_error']:g}")
    table, _ = report.summarize([run_dir])
    print(report.format_table(table))
    print(report.error_legend(table))
    return 0


def _cmd_sweep(args):
    from lmpgran import progress
    from lmpgran.driver import sweep
    from lmpgran.driver.executors import executor_of
    from lmpgran.driver.options import RunOptions
    from lmpgran.report import outputs
    from lmpgran.report.runs import headline

    spec = sweep.find_spec(args.spec)
    if args.replicas is not None:
        spec = spec.with_replicas(args.replicas)
    points = spec.statepoints()
    executor = executor_of(args.workers, args.dask, _tls_option(args))
    where = f" on Dask ({args.dask})" if args.dask else ""
    per_point = f" ({len(points) // spec.replicas} points × {spec.replicas} replicas)" if spec.replicas > 1 else ""
    print(f"sweep {spec.name!r}: {len(points)} runs{per_point} → {Path(args.root) / spec.name}{where}")
    options = RunOptions(dump_every=args.dump_every, checkpoint_every=args.checkpoint_every or None)
    outcomes = sweep.run_sweep(spec, args.root, options, executor, progress=_progress(args),
                               retry_failed=args.retry_failed, on_outcome=lambda o: progress.write(headline(o)))
    sweep_dir = Path(args.root) / spec.name
    failed = [o for o in outcomes if not o.done]
    if done := [o for o in outcomes if o.done]:
        results = outputs.write_sweep_results([o.run_dir for o in done], sweep_dir, title=(
            f"{spec.name}: N = {points[0].n_particles}, Ω = {points[0].degeneracy}, {points[0].waveform}"))
        _print_results(results)
        print(f"\nwrote {sweep_dir / outputs.RESULTS} (one row per state point), {sweep_dir / outputs.REPLICAS} "
              f"(one row per run) and {sweep_dir / outputs.PROFILES}")
    counts = {s.value: sum(o.status == s for o in outcomes) for s in sweep.Outcome}
    print(f"{len(outcomes)} runs: {counts['finished']} run, {counts['resumed']} resumed, {counts['reused']} reused, "
          f"{counts['failed'] + counts['skipped']} failed"
          + (f" ({counts['skipped']} earlier; rerun them with --retry-failed)" if counts["skipped"] else "")
          + (f", {counts['interrupted']} stopped (they resume on the next sweep)" if counts["interrupted"] else ""))
    for o in failed:
        print(f"  failed {o.statepoint.run_id} (Γ = {o.statepoint.gamma:g}): {o.error}", file=sys.stderr)
    for o in (o for o in outcomes if o.set_aside):
        print(f"  damaged: {o.statepoint.run_id} (Γ = {o.statepoint.gamma:g}): {o.set_aside}; run anew: {o.status}",
              file=sys.stderr)
    for o in (o for o in outcomes if o.retried_after):
        print(f"  worker lost: {o.statepoint.run_id} (Γ = {o.statepoint.gamma:g}): {o.retried_after}; run again: "
              f"{o.status}", file=sys.stderr)
    return 1 if failed else 0


def _tls_option(args):
    """--tls-ca-file, --tls-cert, --tls-key: all three, or none."""
    from lmpgran.driver.executors import DaskTLS

    given = {name: getattr(args, f"tls_{name}") for name in ("ca_file", "cert", "key")}
    if not any(given.values()):
        return None
    if missing := [name for name, value in given.items() if not value]:
        raise params.ParameterError(f"tls-{missing[0].replace('_', '-')}", None, "give --tls-ca-file, --tls-cert "
                                    "and --tls-key together")
    return DaskTLS(**given)


def _print_results(results):
    """The results table, what its errors are, and a line per ceiling-bound and per drifting run."""
    from lmpgran import report

    print(report.format_table(results.table))
    print(report.error_legend(results.table))
    for a in results.ceiling_bound:
        c = a.ceiling
        print(f"ceiling-bound: {a.statepoint.run_id} (Γ = {a.statepoint.gamma:g}): {c.particles:.3g} ± "
              f"{c.error:.2g} particles per sample within 2 D of the ceiling at {c.height:.4g} cm; "
              "its profile is shaped by the box: raise box_height", file=sys.stderr)
    for a in results.drifting:
        print(f"drifting: {a.statepoint.run_id} (Γ = {a.statepoint.gamma:g}): {a.stationarity.describe()}; "
              "not a stationary state: run it longer", file=sys.stderr)


def _cmd_jump(args):
    from lmpgran.driver import jump, sweep

    if args.cycles < 2:
        raise params.ParameterError("cycles", args.cycles, "must be ≥ 2")
    gammas = args.gamma or jump.DEFAULT_GAMMAS
    transient = min(20, args.cycles // 3)
    spec = jump.jump_spec(gammas, args.waveform, {"cycles": args.cycles, "transient_cycles": transient,
                                                  "block_cycles": max(1, min(20, (args.cycles - transient) // 2))})
    print(f"jump: {len(spec.statepoints())} single-ball runs → {Path(args.root) / spec.name}")
    outcomes = sweep.run_sweep(spec, args.root, executor=sweep.LocalPool(args.workers), progress=_progress(args))
    done = [o.run_dir for o in outcomes if o.done]
    failed = [o for o in outcomes if not o.done]
    for o in failed:
        print(f"  failed {o.statepoint.run_id} (Γ = {o.statepoint.gamma:g}): {o.error}", file=sys.stderr)
    if done:
        table = jump.table(done)
        out = Path(args.root) / spec.name / SweepFolder.JUMP_HEIGHTS
        table.to_csv(out, index=False)
        shown = [c for c in table.columns if c != "run_id"]
        print(table[shown].to_string(index=False, float_format=lambda v: f"{v:.4g}"))
        print(f"\nwrote {out}")
    return 1 if failed else 0


def _cmd_report(args):
    import time

    from lmpgran import paper
    from lmpgran.driver import sweep

    replicas = paper.report_replicas(quick=not args.full) if args.replicas is None else args.replicas
    if replicas is not None:
        sweep.check_replicas(replicas, "--replicas")
    t0 = time.perf_counter()
    failed = []
    if not args.no_run:
        def sweep_done(name, done, seconds):
            print(f"{name}: {len(done)} runs ({sum(not o.done for o in done)} failed) in {seconds:.0f} s", flush=True)

        outcomes = paper.run_all(args.root, quick=not args.full, workers=args.workers, progress=_progress(args),
                                 on_sweep=sweep_done, replicas=replicas)
        failed = [o for o in outcomes if not o.done]
        for o in failed:
            print(f"  failed {o.statepoint.run_id}: {o.error}", file=sys.stderr)
        print(f"{len(outcomes)} runs ({len(failed)} failed) in {time.perf_counter() - t0:.0f} s")
    written = paper.write(args.root, args.output, quick=not args.full)
    for path in written:
        print(f"wrote {path}")
    return 1 if failed else 0


def _cmd_status(args):
    from lmpgran.driver.status import sweep_status

    record, points = sweep_status(args.sweep_dir)
    print(f"sweep {record['name']!r}: {len(points)} points in {Path(args.sweep_dir)}")
    counts = {}
    for point in points:
        counts[point.state] = counts.get(point.state, 0) + 1
        print(f"  {point.run_id}  {point.state:11s}  {point.swept}  {point.detail}".rstrip())
    print("  " + ", ".join(f"{n} {s}" for s, n in sorted(counts.items())))
    return 0


def _floor_option(args):
    """--floor / --floor-series as a value for the analysis (None: its default)."""
    from lmpgran.analysis import profiles

    if args.floor_series:
        path, _, col = args.floor_series.partition(":")
        try:
            return profiles.load_floor_series(path, int(col) if col else 1)
        except (OSError, ValueError) as err:
            raise params.ParameterError("floor-series", args.floor_series, str(err)) from None
    if args.floor is None or args.floor == "lowest":
        return args.floor
    try:
        return float(args.floor)
    except ValueError:
        raise params.ParameterError("floor", args.floor,
                                    "must be a number (the floor's position) or 'lowest'") from None


def _cmd_analyze(args):
    from lmpgran import report

    paths = args.paths
    run_dirs = [p for p in paths if Path(p).is_dir()]
    if run_dirs and len(run_dirs) != len(paths):
        raise params.ParameterError("paths", " ".join(paths), "give either run folders or dump files, not both")
    if run_dirs:
        from lmpgran import engines

        for path in run_dirs:
            folder = RunFolder(path)
            if not folder.is_run():
                raise params.ParameterError("paths", path,
                                            f"is a folder but not an lmpgran run folder (no {folder.STATEPOINT})")
            if not engines.get(folder.statepoint().engine).has_samples(folder):
                raise params.ParameterError("paths", path,
                                            "is a run folder without outputs yet (not run, or not finished)")
        return _analyze_run_dirs(args, run_dirs)
    for name in ("layer_width", "columns", "skip_frames"):
        value = getattr(args, name)
        if value is not None and value <= (0 if name != "skip_frames" else -1):
            raise params.ParameterError(name.replace("_", "-"), value, "must be positive" if name != "skip_frames"
                                        else "must be ≥ 0")
    import warnings

    with warnings.catch_warnings():  # the reader's warnings: one line each, without lmpgran's source line
        warnings.showwarning = lambda message, *_: print(f"lmpgran: warning: {_one_line(message)}", file=sys.stderr)
        try:
            analysis = report.analyse_dump(paths, axis=args.axis, layer_width=args.layer_width, columns=args.columns,
                                           floor=_floor_option(args), skip_frames=args.skip_frames or 0,
                                           skip_steps=args.skip_steps, samples_per_block=args.block_frames,
                                           blocks=args.blocks, strict=not args.lenient, unwrap=args.unwrap,
                                           topology=args.topology, progress=_progress(args), names=args.names,
                                           dedupe=None if args.dedupe == "none" else args.dedupe,
                                           notes_as_warnings=False)
        except (FileNotFoundError, ValueError) as err:  # a missing or damaged dump, or a bad option: bad input
            print(f"lmpgran: error: {_one_line(err)}", file=sys.stderr)
            return EXIT_BAD_INPUT
        except Exception as err:  # noqa: BLE001 - no traceback reaches a user: one line naming the files
            print(f"lmpgran: error: {' '.join(paths)}: cannot be analysed ({type(err).__name__}: {_one_line(err)})",
                  file=sys.stderr)
            return EXIT_BAD_INPUT
    out = Path(args.output) if args.output else Path("analysis")
    written = report.write_dump_analysis(analysis, out)
    print(report.format_dump_summary(analysis))
    print(f"wrote {', '.join(map(str, written))}")
    return 0


def _analyze_run_dirs(args, run_dirs):
    from lmpgran.report import outputs

    _print_results(outputs.write_run_analysis(run_dirs, args.output, reference=args.reference))
    return 0


def _cmd_movie(args):
    import signal

    from lmpgran.driver import signals
    from lmpgran.report import bed

    def check():  # Ctrl-C or SIGTERM: stop between frames, the partial file removed
        if (signum := signals.requested()) is not None:
            raise RunInterrupted(signum, f"movie stopped by {signal.Signals(signum).name}: nothing written",
                                 resumes=False)

    written = bed.write_movie(args.run_dir, args.output, every=args.every, frames=bed.frame_selection(args.frames),
                              fps=args.fps, progress=_progress(args), check=check)
    width, height = written.size
    print(f"wrote {written.path}: {written.frames} frames of {width} × {height} pixels at {written.fps:g} fps "
          f"(steps {written.steps[0]}…{written.steps[1]})")
    return 0


def _cmd_snapshot(args):
    from lmpgran.plot import save_figure
    from lmpgran.report import bed

    out = Path(args.output)
    if out.suffix.lower() != ".png":
        raise params.ParameterError("output", args.output, "the snapshot is a PNG: end it in .png")
    if not out.parent.is_dir():
        raise params.ParameterError("output", args.output, f"no such folder: {out.parent}")
    save_figure(bed.bed_snapshot(args.run_dir), out)
    print(f"wrote {out}")
    return 0


def _one_line(err):
    """An error's message on one line."""
    return " ".join(str(err).split())
