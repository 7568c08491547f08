"""Reports of runs and dumps: typed results, tables (pandas → CSV) and their text for a terminal.

``runs``     finished run folders → :class:`RunAnalysis` (profile, fits) with a typed
             :class:`RunSummary` each → the results tables (:func:`summarize`, :func:`summarize_ensemble`)
``summary``  :class:`RunSummary` and its groups, the one place that spells a per-run column name
``dumps``    a trajectory → :class:`DumpAnalysis` (:func:`analyse_dump`) → ``profile.csv``, ``fit.json``,
             ``profile.png`` (:func:`write_dump_analysis`)
``bed``      a run folder's dump drawn: the snapshot at four phases of a cycle (:func:`bed_snapshot`) and the
             movie (:func:`write_movie`)

Figures are drawn by :mod:`lmpgran.plot`; the paper's study and report are :mod:`lmpgran.paper`.
"""

from lmpgran.report.bed import MovieWritten, bed_snapshot, write_movie
from lmpgran.report.dumps import (
    MDANALYSIS_SUFFIXES,
    DumpAnalysis,
    analyse_dump,
    format_dump_summary,
    write_dump_analysis,
)
from lmpgran.report.runs import (
    ENSEMBLE_COLUMNS,
    TABLE_COLUMNS,
    RunAnalysis,
    analyse_run,
    analyse_runs,
    error_legend,
    fit_both,
    format_table,
    per_point,
    results_table,
    summarize,
    summarize_ensemble,
    write_fit_json,
)
from lmpgran.report.summary import (
    BoltzmannSummary,
    CentreOfMassSummary,
    ConvergenceSummary,
    FermiSummary,
    RunSummary,
)

__all__ = [
    "ENSEMBLE_COLUMNS",
    "MDANALYSIS_SUFFIXES",
    "TABLE_COLUMNS",
    "BoltzmannSummary",
    "CentreOfMassSummary",
    "ConvergenceSummary",
    "DumpAnalysis",
    "FermiSummary",
    "MovieWritten",
    "RunAnalysis",
    "RunSummary",
    "analyse_dump",
    "analyse_run",
    "analyse_runs",
    "bed_snapshot",
    "error_legend",
    "fit_both",
    "format_dump_summary",
    "format_table",
    "per_point",
    "results_table",
    "summarize",
    "summarize_ensemble",
    "write_dump_analysis",
    "write_fit_json",
    "write_movie",
]
