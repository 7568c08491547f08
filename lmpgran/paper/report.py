"""The paper's report: figures 1–12 (PNG), ``report.md`` (prose in ``report.md.j2``) and a CSV per sweep.

:func:`report_context` turns the paper's tables (:func:`lmpgran.paper.tables.paper_tables`) into
the template's values, each table of the report as rows of formatted cells; the prose, the
headers and the layout are the template's.
"""

from __future__ import annotations

from pathlib import Path

import jinja2
import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from lmpgran.analysis import pooled
from lmpgran.analysis.ensemble import count_range
from lmpgran.driver.jump import H0_CYCLE_MEAN
from lmpgran.errors import InputError
from lmpgran.io.runfolder import SweepFolder, write_atomic
from lmpgran.model import theory
from lmpgran.paper import collapse, frames, kinetic
from lmpgran.paper.study import (
    BEYOND_3D,
    BEYOND_DAMPING,
    COLLAPSE_FIGURE,
    FIG1,
    FIG2,
    FIGURES,
    GAMMA_SETS,
    KINETIC_SETS,
    PAPER_C,
    PRESETS,
    SCALING_SETS,
    SNAPSHOT,
    SNAPSHOT_FIGURE,
    STIFFNESS_SETS,
)
from lmpgran.paper.tables import Tables, com_fits, jump_h0, paper_tables, scaling_fits, stiffness_fits
from lmpgran.plot import kinetic_figures, paper_figures, profiles_figure, save_figure
from lmpgran.report import bed

#: The template of ``report.md`` (package data of :mod:`lmpgran.paper`).
TEMPLATE = "report.md.j2"
#: The collapse's section of ``report.md`` (included by :data:`TEMPLATE`) and its figure.
COLLAPSE_TEMPLATE = "collapse.md.j2"


def _fmt_fit(fit, digits=3):
    return "–" if fit is None else f"{fit.slope:.{digits}g} [{fit.low:.{digits}g}, {fit.high:.{digits}g}]"


def _replica_counts(t: pd.DataFrame) -> pd.Series:
    return t["replicas"] if "replicas" in t else pd.Series([1] * len(t))


def _error_context(tables: Tables) -> dict:
    """How many runs and points stand behind the report, and whether its errors are between replicas."""
    k = pd.concat([_replica_counts(t) for t, _a in tables.values()]) if tables else pd.Series([1])
    return {"runs": int(k.sum()), "points": sum(len(t) for t, _a in tables.values()), "sweeps": len(tables),
            "replicated": bool((k > 1).any()), "replica_range": count_range(k)}


#: Columns a sweep may vary, and how a point is named by them.
_SWEPT = (("Gamma", "Γ"), ("f [Hz]", "f"), ("g [cm/s2]", "g"), ("D [cm]", "D"), ("N", "N"), ("m [g]", "m"),
          ("K [dyn/cm1.5]", "K"), ("gamma_n [1/s]", "γ_n"))


def _length_context(tables: Tables) -> dict:
    """How long the runs ran.

    Their cycles (per point, the replicas' mean), and for runs that stop when converged the range of their targets and
    the points where a replica stopped at ``max_cycles`` instead, and the points where a replica drifts
    (:mod:`lmpgran.analysis.stationarity`).
    """
    cycles: list[float] = []
    target_errors: list[float] = []
    not_converged: list[str] = []
    drifting: list[str] = []
    for stem, (t, _a) in tables.items():
        ran = t["cycles run"].fillna(t["cycles"]) if "cycles run" in t else t["cycles"]
        cycles.extend(ran.round())
        if "target error" in t:
            target_errors.extend(t["target error"].dropna())
        if "not converged" in t:
            swept = [(column, label) for column, label in _SWEPT if column in t and t[column].nunique() > 1]
            for _, row in t[t["not converged"].fillna(False).astype(bool)].iterrows():
                not_converged.append(f"{stem} " + ", ".join(f"{label} = {row[column]:g}" for column, label in swept))
        if "drifting" in t:
            swept = [(column, label) for column, label in _SWEPT if column in t and t[column].nunique() > 1]
            for _, row in t[t["drifting"].fillna(False).astype(bool)].iterrows():
                drifting.append(f"{stem} " + ", ".join(f"{label} = {row[column]:g}" for column, label in swept))
    targets = pd.Series(target_errors, dtype=float)
    if targets.empty:
        target_range = None
    elif targets.nunique() == 1:
        target_range = f"{100 * targets.min():.2g} %"
    else:
        target_range = f"{100 * targets.min():.2g}–{100 * targets.max():.2g} %"
    minimum = count_range(pd.concat([t["cycles"] for t, _a in tables.values()])) if tables else "?"
    return {"cycles_range": count_range(cycles), "minimum_range": minimum, "target_range": target_range,
            "not_converged": not_converged, "drifting": drifting}


def _ratio_rows(tables: Tables) -> list:
    """Between-replica scatter over within-run error, per sweep (only where points have replicas).

    Its median and range, the median honest errors give for the sweep's K, the pooled factor φ̂ and whether it is
    consistent with 1.
    """
    rows = []
    for stem, (t, _a) in tables.items():
        if "T_f err ratio" in t and (_replica_counts(t) > 1).any():
            r = t["T_f err ratio"].dropna()
            if not r.empty:
                dispersion = pooled.sweep_dispersion(t)
                test = pooled.honesty(dispersion)
                low, high = dispersion.interval()
                expected = pooled.honest_median(int(np.median(t["replicas"])))
                rows.append([stem, count_range(t["replicas"]), f"{r.median():.2f}", f"{r.min():.2f}–{r.max():.2f}",
                             f"{expected:.2f}",
                             f"{dispersion.factor:.3g} [{low:.3g}, {high:.3g}] (ν = {dispersion.dof})",
                             f"{test.p_value:.2g}", test.verdict])
    return rows


def _ceiling_bound(tables: Tables) -> list:
    """``"<sweep> Γ = <Γ>"`` of every ceiling-bound point."""
    return [f"{stem} Γ = {r['Gamma']:g}" for stem, (t, _a) in tables.items() if "ceiling-bound" in t
            for _, r in t.iterrows() if bool(r["ceiling-bound"])]


def _chi2_rows(tables: Tables) -> list:
    """Fermi (free μ and μ = μ0·D) against Boltzmann, per point of Fig. 1's and the Γ sweeps."""
    rows = []
    for stem in [FIG1, *GAMMA_SETS]:
        if stem not in tables:
            continue
        for _, r in tables[stem][0].iterrows():
            chi_f, chi_b, chi_0 = r["chi2r Fermi"], r["chi2r Boltzmann"], r["chi2r Fermi mu0"]
            better = ("–" if not (np.isfinite(chi_0) and np.isfinite(chi_b))
                      else "Fermi" if chi_0 <= chi_b else "Boltzmann")
            rows.append([stem, f"{r['Gamma']:g}", f"{r['mu [cm]'] / r['T_f [cm]']:.3g}", f"{chi_f:.3g}",
                         f"{chi_0:.3g}", f"{chi_b:.3g}", f"{chi_b / chi_f:.3g}", better])
    return rows


def _eq1_rows(tables: Tables, jump_table: pd.DataFrame | None) -> list:
    """Measured T_f against eq. 1a (both H0, the runs' waveform) and eq.

    1b (MD h̄0: the largest apex, and the mean of each cycle's highest), per point.
    """
    rows = []
    for stem in GAMMA_SETS:
        if stem not in tables:
            continue
        t, analyses = tables[stem]
        sp0 = analyses[0].statepoint
        gammas = t["Gamma"].to_numpy()
        eq1b = theory.fermi_temperature_eq1b(jump_h0(jump_table, sp0.waveform, gammas), sp0.diameter)
        eq1b_mean = theory.fermi_temperature_eq1b(jump_h0(jump_table, sp0.waveform, gammas, H0_CYCLE_MEAN),
                                                  sp0.diameter)
        for (_, r), e1b, e1b_mean in zip(t.iterrows(), eq1b, eq1b_mean):
            a1 = [float(theory.fermi_temperature_eq1a(r["Gamma"], sp0.diameter, sp0.frequency, sp0.gravity, ref,
                                                      waveform=sp0.waveform)) for ref in ("takeoff", "plate_mean")]
            rows.append([stem, f"{r['Gamma']:g}", f"{r['T_f [cm]']:.3g} ± {float(r['T_f err [cm]']):.2g}",
                         f"{a1[0]:.3g}", f"{a1[1]:.3g}", f"{e1b:.3g}", f"{e1b_mean:.3g}"])
    return rows


def _com_context(tables: Tables) -> dict:
    """The centre-of-mass tables: slopes and exponents, the intercept fits, and the μ-sensitivity of C."""
    com, intercept, mu = [], [], []
    for stem, row in com_fits(tables).items():
        sp0 = row["statepoint"]
        c_theory = np.pi**2 / (6 * sp0.mu0 * sp0.diameter)
        k_theory = np.pi**2 / (3 * sp0.mu0**2 * sp0.diameter)
        com.append([stem, _fmt_fit(row["C"]), f"{PAPER_C[sp0.waveform]:g}", f"{c_theory:.3g}", _fmt_fit(row["K"]),
                    f"{k_theory:.3g}", _fmt_fit(row["dz exponent"]), _fmt_fit(row["dz2 exponent"])])
        fit = row["C free z0"]
        intercept.append([stem, _fmt_fit(fit), "–" if fit is None else f"{fit.intercept:.3g}"])
        lo, hi = row["mu range [cm]"]
        mu.append([stem, f"{lo:.3f} … {hi:.3f}", _fmt_fit(row["C const mu"]), _fmt_fit(row["C fitted mu"]),
                   _fmt_fit(row["C"])])
    return {"com_rows": com, "intercept_rows": intercept, "mu_rows": mu}


def _stiffness_sections(tables: Tables) -> list:
    """Per stiffness sweep with observables: its rows per mass and the exponent of T_f in K per mass."""
    out = []
    for stem, how in STIFFNESS_SETS.items():
        fits_k = stiffness_fits(tables, stem)
        if not fits_k:
            continue
        rows = [[f"{mass:.4g}", f"{r['K [dyn/cm1.5]']:.3g}", f"{r['gamma_n [1/s]']:.4g}",
                 f"{r['T_f [cm]']:.3g} ± {r['T_f err [cm]']:.2g}", f"{r['mu/(mu0 D)']:.3f}",
                 f"{r['dz [cm]']:.3g} ± {r['dz err [cm]']:.2g}", f"{r['C run [1/cm]']:.3g}"]
                for mass, (t, _fit) in fits_k.items() for _, r in t.iterrows()]
        exponents = [[f"{mass:.4g}", _fmt_fit(fit)] for mass, (_rows, fit) in fits_k.items()]
        out.append({"stem": stem, "how": how, "rows": rows, "exponents": exponents})
    return out


def _damping_rows(tables: Tables) -> list | None:
    """T_f against eq. 1a over the contact damping (None without that sweep)."""
    if BEYOND_DAMPING not in tables:
        return None
    t = tables[BEYOND_DAMPING][0]
    rows = t.assign(damping=t["gamma_n [1/s]"]).sort_values(["N", "damping", "Gamma"])
    return [[f"{r['N']:g}", f"{r['damping']:g}", f"{r['Gamma']:g}", f"{r['T_f [cm]']:.3g} ± {r['T_f err [cm]']:.2g}",
             f"{r['T_f eq1a takeoff [cm]']:.3g}", f"{r['T_f [cm]'] / r['T_f eq1a takeoff [cm]']:.2f}",
             f"{r['mu/(mu0 D)']:.3f}", f"{r['chi2r Fermi']:.3g}"] for _, r in rows.iterrows()]


def snapshot_of(root: str | Path, suffix: str = "") -> tuple[Figure | None, dict]:
    """The bed drawn from the first finished run of the study that wrote a dump (the snapshot sweep first).

    Returns
    -------
    (Figure or None, dict)
        The figure (None when no run has a readable dump) and the template's ``snapshot`` values: where it
        came from, or the commands that make one.
    """
    command = f"python -m lmpgran sweep {SNAPSHOT}{suffix} --root {root}"
    redraw = f"python -m lmpgran report --no-run --root {root}" + ("" if suffix else " --full")
    problems = []
    for stem in [SNAPSHOT, *PRESETS]:
        for run in SweepFolder(Path(root) / f"{stem}{suffix}").finished_runs():
            try:
                sp, _path = bed.run_dump(run.path)
                figure = bed.bed_snapshot(run.path)
            except InputError as err:  # no dump (the usual case in a sweep), or a damaged one: said, not fatal
                if "wrote no dump" not in str(err):
                    problems.append(str(err))
                continue
            return figure, {"figure": SNAPSHOT_FIGURE, "sweep": f"{stem}{suffix}", "run_id": run.name,
                            "bed": bed.describe(sp), "command": command, "redraw": redraw, "problems": problems}
    return None, {"figure": None, "command": command, "redraw": redraw, "problems": problems}


def report_context(tables: Tables, jump_table: pd.DataFrame | None, figures: list[str],
                   snapshot: dict | None = None) -> dict:
    """The values of ``report.md.j2``: counts, and each table of the report as rows of formatted cells.

    Parameters
    ----------
    tables : dict
        :func:`lmpgran.paper.tables.paper_tables`.
    jump_table : pandas.DataFrame or None
        The single-ball jumps (:func:`lmpgran.driver.jump.table`) for eq. 1b.
    figures : list of str
        File names of the figures written, linked at the end.
    snapshot : dict or None
        :func:`snapshot_of`'s values (None: no run with a dump, and no command given).
    """
    scaling = [[label, _fmt_fit(fit), f"{SCALING_SETS[stem][1]:.3g}", f"{SCALING_SETS[stem][2]:+.2g}"]
               for stem, (fit, _t) in scaling_fits(tables).items() for label in [SCALING_SETS[stem][3]]]
    return {**_error_context(tables), "length": _length_context(tables), "ratio_rows": _ratio_rows(tables),
            "ceiling_bound": _ceiling_bound(tables),
            "chi2_rows": _chi2_rows(tables), "eq1_rows": _eq1_rows(tables, jump_table), "scaling_rows": scaling,
            **_com_context(tables), "stiffness": _stiffness_sections(tables), "damping_rows": _damping_rows(tables),
            **kinetic.kinetic_context(tables), **_collapse_context(tables), **frames.frames_context(tables),
            "figures": [f for f in figures if f != SNAPSHOT_FIGURE],
            "snapshot": snapshot or {"figure": None, "command": f"python -m lmpgran sweep {SNAPSHOT}_quick",
                                     "redraw": "python -m lmpgran report --no-run", "problems": []}}


def _collapse_context(tables: Tables) -> dict:
    return collapse.collapse_context({stem: t for stem, (t, _a) in tables.items()})


def collapse_markdown(tables: dict[str, pd.DataFrame]) -> str:
    """The collapse's section of the report alone, from per-point tables ({stem: table}, e.g. a report's CSVs)."""
    return _environment().get_template(COLLAPSE_TEMPLATE).render(**collapse.collapse_context(tables))


def write_collapse(report_dir: str | Path, suffix: str = "") -> list[Path]:
    """The collapse's figure and section (``collapse.md``) from the CSVs a report wrote in ``report_dir``.

    Nothing is rerun.

    Returns
    -------
    list of Path
        The files written (none without the scaling sweeps' CSVs).
    """
    out = Path(report_dir)
    tables = collapse.read_report_tables(out, suffix)
    figure = collapse.collapse_figure_of(tables)
    if figure is None:
        return []
    written = [save_figure(figure, out / COLLAPSE_FIGURE)]
    write_atomic(out / "collapse.md", collapse_markdown(tables))
    return [*written, out / "collapse.md"]


def _environment() -> jinja2.Environment:
    return jinja2.Environment(loader=jinja2.PackageLoader("lmpgran.paper", "."), undefined=jinja2.StrictUndefined,
                              trim_blocks=True, lstrip_blocks=True, keep_trailing_newline=True, autoescape=False)


def paper_markdown(tables: Tables, jump_table: pd.DataFrame | None, figures: list[str],
                   snapshot: dict | None = None) -> str:
    """The report as Markdown: what was run, the bed itself, every claim of the paper as a row, and the figures."""
    return _environment().get_template(TEMPLATE).render(**report_context(tables, jump_table, figures, snapshot))


def paper_figures_of(tables: Tables, jump_table: pd.DataFrame | None) -> dict:
    """The figures the tables allow: {file name: matplotlib Figure} (``fig1.png`` … ``fig11_3d_profiles.png``)."""
    figures = {}
    if FIG1 in tables:
        figures["fig1.png"] = paper_figures.figure1(tables[FIG1][1])
    if FIG2 in tables:
        figures["fig2.png"] = profiles_figure(tables[FIG2][1], title="Fig. 2: N = 100, Ω = 4, sine floor",
                                              table=tables[FIG2][0])
    if any(s in tables for s in GAMMA_SETS):
        sets: dict[str, list] = {}
        for stem, label in GAMMA_SETS.items():
            if stem in tables:
                sp0 = tables[stem][1][0].statepoint
                sets.setdefault(stem.split("_")[1], []).append(paper_figures.GammaSet(label, tables[stem][0], sp0))
        figures["fig3.png"] = paper_figures.figure3(sets, lambda waveform, gg: jump_h0(jump_table, waveform, gg))
        com = [paper_figures.ComSet(GAMMA_SETS[stem], row["table"], row["C"], row["K"])
               for stem, row in com_fits(tables).items()]
        figures["fig5.png"], figures["fig6.png"] = paper_figures.figure5_6(com)
    if any(s in tables for s in SCALING_SETS):
        fits_ = scaling_fits(tables)
        panels = [paper_figures.ScalingPanel(label, column, paper, th, *fits_.get(stem, (None, None)))
                  for stem, (column, paper, th, label) in SCALING_SETS.items()]
        figures["fig4.png"] = paper_figures.figure4(panels)
    stiff = [paper_figures.StiffnessSet(how, tables[stem][1][0].statepoint.diameter, stiffness_fits(tables, stem))
             for stem, how in STIFFNESS_SETS.items() if stiffness_fits(tables, stem)]
    if stiff:
        figures["fig7_stiffness.png"] = paper_figures.figure7(stiff)
    figures.update(kinetic_figures_of(tables))
    collapse_figure = collapse.collapse_figure_of({stem: t for stem, (t, _a) in tables.items()})
    if collapse_figure is not None:
        figures[COLLAPSE_FIGURE] = collapse_figure
    return figures


def kinetic_figures_of(tables: Tables) -> dict:
    """The figures of the kinetic section.

    T_f against T_kin, the T_kin(z) profiles, the velocity distributions, the 3D density profiles.
    """
    present = {label: stem for stem, label in KINETIC_SETS.items()
               if stem in tables and "T_kin x [cm]" in tables[stem][0]}
    figures = {}
    if present:
        factors = {(label, c): f.mean for label, stem in present.items() for c in kinetic.COMPONENTS
                   if (f := kinetic.factor(tables[stem][0], c)) is not None}
        figures["fig8_tkin.png"] = kinetic_figures.tkin_figure(
            {label: tables[stem][0] for label, stem in present.items()}, factors)
        figures["fig9_tkin_profiles.png"] = kinetic_figures.tkin_profiles_figure(
            {label: tables[stem][1] for label, stem in present.items()})
        figures["fig10_velocities.png"] = kinetic_figures.velocity_figure(
            {label: kinetic.velocity_distributions(kinetic.nearest(tables[stem][1]))
             for label, stem in present.items()})
    if BEYOND_3D in tables:
        figures["fig11_3d_profiles.png"] = profiles_figure(tables[BEYOND_3D][1], title=KINETIC_SETS[BEYOND_3D],
                                                           table=tables[BEYOND_3D][0])
    return figures


def write_paper_report(root: str | Path, out_dir: str | Path, suffix: str = "",
                       jump_table: pd.DataFrame | None = None) -> list[Path]:
    """Figures 1–12 (PNG), report.md and a CSV per sweep from the paper's sweeps under ``root``.

    Parameters
    ----------
    root : str or Path
        The results root holding the sweep folders (``paper_fig1<suffix>/`` …).
    out_dir : str or Path
        The report folder (created).
    suffix : str
        ``"_quick"`` for the quick presets.
    jump_table : pandas.DataFrame or None
        The single-ball jumps for eq. 1b.

    Returns
    -------
    list of Path
        The files written (each renamed into place when complete): figures in the order drawn, then report.md.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tables = paper_tables(root, suffix)
    figures = paper_figures_of(tables, jump_table)
    written = [save_figure(figures[name], out / name) for name in FIGURES if name in figures]
    snapshot_figure, snapshot = snapshot_of(root, suffix)
    if snapshot_figure is not None:
        written.append(save_figure(snapshot_figure, out / SNAPSHOT_FIGURE))
    write_atomic(out / "report.md", paper_markdown(tables, jump_table, sorted(p.name for p in written), snapshot))
    written.append(out / "report.md")
    for stem, (t, _a) in tables.items():
        t.to_csv(out / f"{stem}{suffix}.csv", index=False)
    return written
