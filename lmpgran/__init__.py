"""lmpgran: a LAMMPS (and LIGGGHTS) driver and post-processor for vertically vibrated granular beds.

The public API, imported lazily (``import lmpgran`` loads neither LAMMPS nor pandas)::

    import lmpgran
    sp = lmpgran.StatePoint(gamma=3.0)                  # one bed, cgs units
    manifest = lmpgran.run(sp, "runs/single/" + sp.run_id, lmpgran.RunOptions(dump_every=100), progress=False)
    spec = lmpgran.load_spec("paper_fig1_quick")        # a sweep spec (TOML) or a preset's name
    outcomes = lmpgran.run_sweep(spec, "runs", executor=lmpgran.LocalPool(workers=2))
    profile = lmpgran.load_profile("runs/single/" + sp.run_id)
    fit = lmpgran.fit_fermi(profile)                    # μ and T_f with their errors
    frames = lmpgran.read_dump("dump.lammpstrj")        # any LAMMPS/LIGGGHTS dump
    lmpgran.write_movie("runs/single/" + sp.run_id, "bed.gif")  # a run's dump (RunOptions(dump_every=N)) as a movie

The library logs through :mod:`logging` (loggers under ``"lmpgran"``) and prints nothing; progress bars
follow ``progress`` (a bool or a :class:`~lmpgran.progress.Progress`).  The data flow and what each package may import: ``docs/architecture.md``.
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

#: Public name → (module, attribute).
_PUBLIC = {
    "StatePoint": ("lmpgran.model.params", "StatePoint"),
    "LmpgranError": ("lmpgran.errors", "LmpgranError"),
    "ParameterError": ("lmpgran.errors", "ParameterError"),
    "InputError": ("lmpgran.errors", "InputError"),
    "run": ("lmpgran.driver.runner", "run"),
    "run_sweep": ("lmpgran.driver.sweep", "run_sweep"),
    "RunOptions": ("lmpgran.driver.options", "RunOptions"),
    "Progress": ("lmpgran.progress", "Progress"),
    "LocalPool": ("lmpgran.driver.executors", "LocalPool"),
    "DaskCluster": ("lmpgran.driver.executors", "DaskCluster"),
    "DaskTLS": ("lmpgran.driver.executors", "DaskTLS"),
    "Outcome": ("lmpgran.driver.sweep", "Outcome"),
    "RunOutcome": ("lmpgran.driver.sweep", "RunOutcome"),
    "load_spec": ("lmpgran.driver.sweep", "find_spec"),
    "SweepSpec": ("lmpgran.driver.sweep", "SweepSpec"),
    "RunFolder": ("lmpgran.io.runfolder", "RunFolder"),
    "SweepFolder": ("lmpgran.io.runfolder", "SweepFolder"),
    "Manifest": ("lmpgran.io.manifest", "Manifest"),
    "RunState": ("lmpgran.io.manifest", "RunState"),
    "read_dump": ("lmpgran.io.dump", "read"),
    "Profile": ("lmpgran.analysis.profiles", "Profile"),
    "load_profile": ("lmpgran.analysis.profiles", "load_run"),
    "count_heights": ("lmpgran.analysis.profiles", "count_heights"),
    "fit_fermi": ("lmpgran.analysis.fits", "fit_fermi"),
    "fit_boltzmann": ("lmpgran.analysis.fits", "fit_boltzmann"),
    "FitResult": ("lmpgran.analysis.fits", "FitResult"),
    "summarize": ("lmpgran.report.runs", "summarize"),
    "RunSummary": ("lmpgran.report.summary", "RunSummary"),
    "analyse_dump": ("lmpgran.report.dumps", "analyse_dump"),
    "bed_snapshot": ("lmpgran.report.bed", "bed_snapshot"),
    "write_movie": ("lmpgran.report.bed", "write_movie"),
    "write_paper_report": ("lmpgran.paper.report", "write_paper_report"),
}

__all__ = [
    "DaskCluster",
    "DaskTLS",
    "FitResult",
    "InputError",
    "LmpgranError",
    "LocalPool",
    "Manifest",
    "Outcome",
    "ParameterError",
    "Profile",
    "Progress",
    "RunFolder",
    "RunOptions",
    "RunOutcome",
    "RunState",
    "RunSummary",
    "StatePoint",
    "SweepFolder",
    "SweepSpec",
    "__version__",
    "analyse_dump",
    "bed_snapshot",
    "count_heights",
    "fit_boltzmann",
    "fit_fermi",
    "load_profile",
    "load_spec",
    "read_dump",
    "run",
    "run_sweep",
    "summarize",
    "write_movie",
    "write_paper_report",
]


def __getattr__(name):
    try:
        module, attribute = _PUBLIC[name]
    except KeyError:
        raise AttributeError(f"module 'lmpgran' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module), attribute)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
