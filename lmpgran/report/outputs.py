"""What a sweep or an analysis of run folders leaves on disk: tables, figures, per-run profiles and fits.

The command line prints; these write.  Every table goes through a temporary file and a
rename, so a file that is there is complete.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from lmpgran import plot
from lmpgran.io import runfolder
from lmpgran.io.runfolder import Manifest, RunFolder, SweepFolder
from lmpgran.report.runs import RunAnalysis, summarize_ensemble, write_fit_json

#: Files a sweep's results are written to, in its folder.
RESULTS, REPLICAS, PROFILES = SweepFolder.RESULTS, SweepFolder.REPLICAS, SweepFolder.PROFILES


@dataclass(frozen=True)
class Results:
    """The tables of finished runs and where they were written.

    Attributes
    ----------
    table : pandas.DataFrame
        One row per state point (replicas aggregated).
    replicas : pandas.DataFrame
        One row per run.
    analyses : list of RunAnalysis
        Per run, in the order of ``replicas``.
    written : list of Path
        The files written.
    """

    table: pd.DataFrame
    replicas: pd.DataFrame
    analyses: list[RunAnalysis]
    written: list[Path]

    @property
    def ceiling_bound(self) -> list[RunAnalysis]:
        """The runs whose profile is shaped by the box's ceiling."""
        return [a for a in self.analyses if a.ceiling is not None and a.ceiling.bound]

    @property
    def drifting(self) -> list[RunAnalysis]:
        """The runs whose blocks fail the drift test (not stationary)."""
        return [a for a in self.analyses if a.stationarity is not None and a.stationarity.drifting]


def write_table(table: pd.DataFrame, path: str | Path) -> Path:
    """Write a table as CSV under a temporary name, then rename (never half-written)."""
    runfolder.write_atomic(path, table.to_csv(index=False))
    return Path(path)


def record_checks(analysis: RunAnalysis) -> None:
    """Add the ceiling check and the drift test to a finished run's manifest.

    They go in as ``ceiling``, ``stationarity`` and the flags ``ceiling-bound`` and ``drifting``, under the folder's
    lock (the manifest is left as it is while another process holds it: that one is running the point again).
    """
    ceiling = analysis.ceiling.to_dict() if analysis.ceiling is not None else None
    stationarity = analysis.stationarity
    test = stationarity.to_dict() if stationarity is not None and stationarity.tested else None

    def add_checks(manifest: Manifest) -> Manifest | None:
        if not manifest.is_finished:
            return None
        flags = set(manifest.flags)
        changes: dict = {}
        if ceiling is not None and manifest.ceiling != ceiling:
            changes["ceiling"] = ceiling
            if ceiling["bound"]:
                flags.add("ceiling-bound")
        if test is not None:
            if manifest.stationarity != test:
                changes["stationarity"] = test
            flags = flags | {"drifting"} if test["drifting"] else flags - {"drifting"}
        if tuple(sorted(flags)) != tuple(manifest.flags):
            changes["flags"] = tuple(sorted(flags))
        return manifest.replace(**changes) if changes else None

    RunFolder(analysis.run_dir).update_manifest(add_checks)


def write_sweep_results(run_dirs: Sequence[str | Path], sweep_dir: str | Path, title: str | None = None) -> Results:
    """A sweep's finished runs → ``results.csv``, ``replicas.csv``, ``profiles.png`` in its folder.

    And in each run folder its ``profile.csv``, ``kinetic.csv`` (T_kin per layer, when it recorded velocities) and
    ``fit.json`` (and the ceiling check in its manifest).
    """
    sweep_dir = Path(sweep_dir)
    table, replicas, analyses = summarize_ensemble(run_dirs)
    written = [write_table(table, sweep_dir / RESULTS), write_table(replicas, sweep_dir / REPLICAS),
               plot.save_figure(plot.profiles_figure(analyses, title=title, table=table), sweep_dir / PROFILES)]
    for a in analyses:
        folder = RunFolder(a.run_dir)
        write_table(a.profile.to_frame(), folder.file(RunFolder.PROFILE))
        if a.kinetic is not None:
            write_table(a.kinetic.to_frame(), folder.file(RunFolder.KINETIC))
        write_fit_json(a, folder.file(RunFolder.FIT))
        record_checks(a)
    return Results(table, replicas, analyses, written)


def write_run_analysis(run_dirs: Sequence[str | Path], out_dir: str | Path | None, reference: str = "mean") -> Results:
    """Finished run folders analysed anew (for one height reference).

    Written to ``out_dir`` if given: ``results.csv``, ``replicas.csv``, ``profiles.png`` and
    ``profile_<run-id>.csv``, ``fit_<run-id>.json``.
    """
    table, replicas, analyses = summarize_ensemble(run_dirs, reference=reference)
    written = []
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        written = [write_table(table, out / RESULTS), write_table(replicas, out / REPLICAS),
                   plot.save_figure(plot.profiles_figure(analyses, table=table), out / PROFILES)]
        for a in analyses:
            written.append(write_table(a.profile.to_frame(), out / f"profile_{a.statepoint.run_id}.csv"))
            if a.kinetic is not None:
                written.append(write_table(a.kinetic.to_frame(), out / f"kinetic_{a.statepoint.run_id}.csv"))
            write_fit_json(a, out / f"fit_{a.statepoint.run_id}.json")
    return Results(table, replicas, analyses, written)
