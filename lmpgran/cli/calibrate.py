"""``lmpgran calibrate``: parse its options, call :mod:`lmpgran.driver.calibrate`, print the value and residuals."""

from __future__ import annotations

import dataclasses
import math

from lmpgran.model import params


def bed_options(args) -> tuple[dict, dict]:
    """(base, given).

    The bed's parameters from ``--spec`` (a file or a preset's [base]) and those given as options (which may contradict
    nothing).
    """
    from lmpgran.cli.commands import _convert
    from lmpgran.driver import sweep

    base = dict(sweep.find_spec(args.sp_spec).base) if getattr(args, "sp_spec", None) else {}
    given = {f.name: _convert(f.name, getattr(args, f"sp_{f.name}")) for f in dataclasses.fields(params.StatePoint)
             if getattr(args, f"sp_{f.name}") is not None}
    return base, given


def cmd_calibrate(args) -> int:
    """``lmpgran calibrate``: find the contact parameter whose ensemble T_f matches the target; the exit status."""
    from lmpgran.analysis.calibration import bed_label
    from lmpgran.driver import calibrate
    from lmpgran.io.runfolder import CALIBRATION

    if not 0.0 < args.tolerance < 1.0:
        raise params.ParameterError("tolerance", args.tolerance, "must lie between 0 and 1 (a fraction of T_f)")
    if not 0.0 < args.level < 1.0:
        raise params.ParameterError("level", args.level, "must lie between 0 and 1 (e.g. 0.95)")
    base, given = bed_options(args)
    target = calibrate.make_target(args.target, base, given)
    plan = calibrate.plan(target, args.parameter, args.bounds, base, given, args.replicas, args.root)
    par = plan.parameter
    print(f"calibrate {par.name} in [{plan.bounds[0]:g}, {plan.bounds[1]:g}] against {target.source}: "
          f"{len(target.points)} points on {len(target.beds)} bed(s) × {plan.replicas} replicas per value "
          f"→ {plan.folder}")
    result = calibrate.calibrate(plan, workers=args.workers, progress=not args.quiet, tolerance=args.tolerance,
                                  level=args.level)
    low, high = result.interval
    shown = (f"[{low:.4g}, {high:.4g}]" if math.isfinite(low) and math.isfinite(high)
             else "not determined (the response is flat there)")
    print(f"\n{par.name} = {result.value:.4g} {par.unit}, {result.level:.0%} interval {shown} "
          f"(the ensembles' errors, {result.errors.describe()}, and the target's, propagated through the response's "
          f"slope); "
          f"{len(result.evaluations)} values evaluated")
    print(f"\n{'bed':24s} {'Gamma':>5s} {'T_f [cm]':>18s} {'target [cm]':>18s} {'ratio':>6s}")
    for row, point in zip(result.residual_rows(), target.points):
        print(f"{bed_label(point.bed):24s} {row['Gamma']:5g} {row['T_f_cm']:10.4g} ± {row['T_f_err_cm']:<6.2g}"
              f"{row['target_T_f_cm']:10.4g} ± {row['target_T_f_err_cm']:<6.2g}{row['ratio']:6.3f}")
    for bed in result.beds:
        print(f"{bed_label(bed.bed)}: mean T_f/target − 1 = {math.expm1(bed.mean):+.1%} ± {bed.error:.1%} "
              f"({'meets' if bed.meets else 'does not meet'} the target)")
    print(f"\n{result.verdict}")
    print(f"wrote {plan.folder / CALIBRATION}")
    return 0
