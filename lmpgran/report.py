"""Tables (pandas → CSV) and figures (matplotlib → PNG); the only plotting module.

:func:`summarize` turns finished run folders into one row each: the run's parameters,
its Fermi and Boltzmann fits and the eq. 1a prediction, with units in the column
names.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from lmpgran.analysis import confinement, ensemble, fits, observables, profiles
from lmpgran.io.runfolder import RunFolder
from lmpgran.model import theory

#: Columns printed by :func:`format_table` (all are in the CSV).
TABLE_COLUMNS = [
    "Gamma",
    "A/D",
    "R",
    "T_f [cm]",
    "T_f err [cm]",
    "mu [cm]",
    "mu err [cm]",
    "mu/(mu0 D)",
    "rho_c",
    "R2 Fermi",
    "chi2r Fermi",
    "chi2r Boltzmann",
    "T_f eq1a takeoff [cm]",
    "T_f eq1a plate-mean [cm]",
]


@dataclass(frozen=True)
class RunAnalysis:
    """One run folder analysed: its profile and fits.

    Attributes
    ----------
    run_dir : Path
    statepoint : lmpgran.model.params.StatePoint
    profile : lmpgran.analysis.profiles.Profile
    fermi, boltzmann : lmpgran.analysis.fits.FitResult or None
        None when the fit failed (``fit_error`` says why).
    fit_error : str
    observables : lmpgran.analysis.observables.RunObservables or None
        Centre of mass, Δz, ⟨(Δz)²⟩ with their within-run errors (None when the fits failed).
    fermi_mu0 : lmpgran.analysis.fits.FitResult or None
        The Fermi fit with μ held at μ0·D, as the paper fits (two parameters, like Boltzmann).
    ceiling : lmpgran.analysis.confinement.CeilingCheck or None
        Whether the box's ceiling shapes the profile.
    """

    run_dir: Path
    statepoint: object
    profile: profiles.Profile
    fermi: fits.FitResult | None
    boltzmann: fits.FitResult | None
    fit_error: str = ""
    observables: observables.RunObservables | None = None
    fermi_mu0: fits.FitResult | None = None
    ceiling: confinement.CeilingCheck | None = None


def analyse_run(run_dir, reference="mean"):
    """Profile and fits of one finished run folder."""
    run_dir = Path(run_dir)
    sp = profiles.load_statepoint(run_dir)
    prof = profiles.load_run(run_dir, reference)
    fermi, boltz, error = fit_both(prof)
    obs = None
    if fermi is not None and boltz is not None and prof.n_blocks >= 3:
        try:
            obs = observables.run_observables(run_dir, reference, prof, fits_done=(fermi, boltz))
        except (fits.FitError, ValueError):
            obs = None
    fermi_mu0 = None
    if fermi is not None:
        try:
            fermi_mu0 = fits.fit_fermi(prof, mu=sp.mu0 * sp.diameter)
        except fits.FitError:
            fermi_mu0 = None
    mean_profile = prof if reference == "mean" else profiles.load_run(run_dir, "mean")
    ceiling = confinement.check_ceiling(mean_profile, sp)
    return RunAnalysis(run_dir, sp, prof, fermi, boltz, error, obs, fermi_mu0, ceiling)


def fit_both(prof):
    """(Fermi fit, Boltzmann fit, error text) of a profile; a fit that fails is None and the text says why."""
    fermi = None
    try:
        fermi = fits.fit_fermi(prof)
        return fermi, fits.fit_boltzmann(prof), ""
    except fits.FitError as err:
        return fermi, None, str(err)


def table_row(analysis: RunAnalysis):
    """One results-table row (dict) for an analysed run."""
    sp = analysis.statepoint
    row = {
        "Gamma": sp.gamma,
        "engine": sp.engine,
        "waveform": sp.waveform,
        "N": sp.n_particles,
        "Omega": sp.columns,
        "f [Hz]": sp.frequency,
        "g [cm/s2]": sp.gravity,
        "D [cm]": sp.diameter,
        "m [g]": sp.mass,
        "K [dyn/cm1.5]": sp.stiffness,
        "gamma_n [1/s]": sp.damping,
        "A [cm]": sp.amplitude,
        "A/D": sp.amplitude / sp.diameter,
        "R": theory.fermi_criterion(sp.mu0, sp.diameter, sp.gamma, sp.amplitude),
        "mu0 D [cm]": sp.mu0 * sp.diameter,
        "cycles": sp.cycles,
        "blocks": analysis.profile.n_blocks,
        "reference": analysis.profile.reference,
        "T_f eq1a takeoff [cm]": float(theory.fermi_temperature_eq1a(sp.gamma, sp.diameter, sp.frequency, sp.gravity,
                                                                     "takeoff", waveform=sp.waveform)),
        "T_f eq1a plate-mean [cm]": float(
            theory.fermi_temperature_eq1a(sp.gamma, sp.diameter, sp.frequency, sp.gravity, "plate_mean",
                                          waveform=sp.waveform)
        ),
        "run_id": sp.run_id,
        "point_id": sp.point_id,
        "replica": sp.replica,
        "seed": sp.run_seed,
        "fit_error": analysis.fit_error,
    }
    row.update(confinement.table_columns(analysis.ceiling))
    row.update(_convergence_columns(analysis.run_dir))
    f, b = analysis.fermi, analysis.boltzmann
    if f is not None:
        row.update(
            {
                "T_f [cm]": f.params["T_f"],
                "T_f err [cm]": f.errors["T_f"],
                "mu [cm]": f.params["mu"],
                "mu err [cm]": f.errors["mu"],
                "mu/(mu0 D)": f.params["mu"] / (sp.mu0 * sp.diameter),
                "rho_c": f.params["rho_c"],
                "rho_c err": f.errors["rho_c"],
                "R2 Fermi": f.r_squared,
                "chi2r Fermi": f.chi2_reduced,
            }
        )
    if b is not None:
        row.update({"T_f Boltzmann [cm]": b.params["T_f"], "R2 Boltzmann": b.r_squared, "chi2r Boltzmann": b.chi2_reduced})
    if analysis.fermi_mu0 is not None:
        row.update({"T_f Fermi mu0 [cm]": analysis.fermi_mu0.params["T_f"],
                    "chi2r Fermi mu0": analysis.fermi_mu0.chi2_reduced})
    o = analysis.observables
    if o is not None:
        row.update({
            "z [cm]": o.z_mean.value,
            "z err [cm]": o.z_mean.error,
            "z inefficiency": o.z_mean.inefficiency,
            "z(0) [cm]": o.z_rest,
            "dz [cm]": o.delta_z.value,
            "dz err [cm]": o.delta_z.error,
            "dz2 [cm2]": o.delta_z2.value,
            "dz2 err [cm2]": o.delta_z2.error,
            "dz eq2a [cm]": o.delta_z_eq2a,
            "dz2 eq2b [cm2]": o.delta_z2_eq2b,
            "better fit": o.better_fit,
        })
    return row


def _convergence_columns(run_dir):
    """A run that converges: its target, the cycles it ran, and whether it stopped at max_cycles first."""
    manifest = RunFolder(run_dir).read_manifest() or {}
    done = manifest.get("convergence")
    cycles_run = (manifest.get("vibration") or {}).get("cycles")
    row = {"cycles run": float(cycles_run)} if cycles_run is not None else {}
    if done:
        row.update({"target error": done["target_error"], "T_f relative err": done["relative_error"],
                    "not converged": not done["converged"]})
    return row


def summarize_rows(analyses):
    """The per-run table of analyses already made (in their order)."""
    return pd.DataFrame([table_row(a) for a in analyses])


def summarize(run_dirs, reference="mean"):
    """Analyse run folders and return (table, analyses), the table sorted by waveform and Γ.

    Returns
    -------
    table : pandas.DataFrame
        One row per run (see :func:`table_row`).
    analyses : list of RunAnalysis
        In the table's order.
    """
    analyses = [analyse_run(d, reference) for d in run_dirs]
    analyses.sort(key=lambda a: (a.statepoint.waveform, a.statepoint.n_particles, a.statepoint.columns, a.statepoint.gamma))
    table = summarize_rows(analyses)
    for col in TABLE_COLUMNS:
        if col not in table:
            table[col] = np.nan
    return table, analyses


def summarize_ensemble(run_dirs, reference="mean"):
    """Analyse run folders and aggregate their replicas: (ensemble table, replica table, analyses).

    The ensemble table has one row per state point (:func:`lmpgran.analysis.ensemble.aggregate`: means,
    between-replica errors, within-run errors and their ratio, ``replicas``); the replica table is
    :func:`summarize`'s, one row per run.
    """
    replicas, analyses = summarize(run_dirs, reference)
    return ensemble.aggregate(replicas), replicas, analyses


#: Columns :func:`format_table` adds when some point has more than one replica.
ENSEMBLE_COLUMNS = ["replicas", "T_f err within [cm]", "T_f err ratio"]


def error_legend(table: pd.DataFrame) -> str:
    """One line saying what the table's error bars are and how many realizations stand behind them."""
    k = table["replicas"] if "replicas" in table else pd.Series([1] * len(table))
    if (k > 1).any():
        return (f"errors: T_f err = standard error of the mean between {_count_range(k)} replicas per point; "
                "T_f err within = mean within-run error (fit over each run's blocks); "
                "T_f err ratio = between-replica standard deviation / within-run error")
    blocks = table["blocks"] if "blocks" in table else pd.Series(dtype=float)
    return (f"errors: within one run per point (fit over its {_count_range(blocks)} blocks); "
            "run with --replicas K for errors between independent realizations")


def _count_range(values):
    values = pd.Series(values).dropna().astype(int)
    if values.empty:
        return "?"
    lo, hi = values.min(), values.max()
    return f"{lo}" if lo == hi else f"{lo}–{hi}"


def format_table(table: pd.DataFrame):
    """The headline columns as text for a terminal (with the engine when not all are LAMMPS, and the
    replica columns when a point has several)."""
    columns = list(TABLE_COLUMNS)
    if "replicas" in table and (table["replicas"] > 1).any():
        at = columns.index("T_f err [cm]") + 1
        columns[at:at] = ENSEMBLE_COLUMNS
    if "engine" in table and set(table["engine"].dropna()) - {"lammps"}:
        columns.insert(1, "engine")
    return table[columns].to_string(index=False, float_format=lambda v: f"{v:.4g}")


def write_fit_json(analysis: RunAnalysis, path):
    """Write a run's fits as JSON."""
    payload = {
        "run_id": analysis.statepoint.run_id,
        "reference": analysis.profile.reference,
        "fermi": analysis.fermi.to_dict() if analysis.fermi else None,
        "boltzmann": analysis.boltzmann.to_dict() if analysis.boltzmann else None,
        "fit_error": analysis.fit_error,
    }
    Path(path).write_text(json.dumps(payload, indent=2) + "\n")


def plot_profiles(analyses, path, title=None, table=None):
    """PNG: occupancy against z/D for each run with its Fermi fit, and T_f against Γ.

    Parameters
    ----------
    analyses : list of RunAnalysis
    path : str or Path
        Output PNG.
    title : str or None
    table : pandas.DataFrame or None
        The per-point table of :func:`summarize_ensemble`: then one profile per point (its first
        replica) and T_f with the between-replica errors.
    """
    if table is not None and "replicas" in table and (table["replicas"] > 1).any():
        table, analyses = per_point(summarize_rows(analyses), analyses)
        ensemble_tf = (table["Gamma"].to_numpy(), table["T_f [cm]"].to_numpy(), table["T_f err [cm]"].to_numpy())
    else:
        ensemble_tf = None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, ax_t) = plt.subplots(1, 2, figsize=(12, 5), gridspec_kw={"width_ratios": [3, 2]})
    colours = plt.cm.viridis(np.linspace(0.0, 0.9, max(len(analyses), 1)))
    engines = sorted({a.statepoint.engine for a in analyses})
    mixed = len(engines) > 1
    for colour, a in zip(colours, analyses):
        p, sp = a.profile, a.statepoint
        shown = p.occupancy > 0
        ax.errorbar(p.z[shown] / p.diameter, p.occupancy[shown], yerr=p.error[shown], fmt="o", ms=3, color=colour,
                    label=f"Γ = {sp.gamma:g}" + (f", {sp.engine}" if mixed else ""))
        if a.fermi is not None:
            zz = np.linspace(a.fermi.z_range[0], a.fermi.z_range[1] + 2 * p.diameter, 300)
            ax.plot(zz / p.diameter, a.fermi.predict(zz), "-", color=colour, lw=1)
    ax.set_xlabel("height above the floor's mean, z/D")
    ax.set_ylabel("occupancy ρ(z) (particles per layer / Ω)")
    ax.set_title("density profiles; lines: Fermi fits")
    ax.legend(fontsize=8)

    gam = np.array([a.statepoint.gamma for a in analyses])
    tf = np.array([a.fermi.params["T_f"] if a.fermi else np.nan for a in analyses])
    tf_err = np.array([a.fermi.errors["T_f"] if a.fermi else np.nan for a in analyses])
    measured = "measured (Fermi fit, error within the run)"
    if ensemble_tf is not None:
        gam, tf, tf_err = ensemble_tf
        measured = f"measured: mean of {_count_range(table['replicas'])} replicas ± between-replica error"
    d = analyses[0].statepoint.diameter if analyses else 1.0
    for engine, marker in zip(engines, "osD^"):
        mine = np.array([a.statepoint.engine == engine for a in analyses], dtype=bool)
        ax_t.errorbar(gam[mine], tf[mine] / d, yerr=tf_err[mine] / d, fmt=marker, color="k", mfc="none" if marker != "o" else "k",
                      label=measured + (f", {engine}" if mixed else ""))
    if analyses:
        sp0 = analyses[0].statepoint
        gg = np.linspace(max(1.0, gam.min() * 0.9), gam.max() * 1.05, 200)
        for ref, style in (("takeoff", "--"), ("plate_mean", ":")):
            pred = theory.fermi_temperature_eq1a(gg, sp0.diameter, sp0.frequency, sp0.gravity, ref, waveform=sp0.waveform)
            ax_t.plot(gg, pred / d, style, label=f"eq. 1a, H0 above {ref.replace('_', ' ')}")
    ax_t.set_xlabel("Γ = Aω²/g")
    ax_t.set_ylabel("T_f / D")
    ax_t.set_title("Fermi temperature")
    ax_t.legend(fontsize=8)
    if title:
        fig.suptitle(title)
    _save_figure(plt, fig, path)


# --------------------------------------------------------------------------- dumps


#: File suffixes read through MDAnalysis rather than lmpgran's dump reader.
MDANALYSIS_SUFFIXES = frozenset({".dcd", ".xtc", ".trr", ".h5md", ".nc", ".ncdf", ".gro", ".pdb", ".xyz", ".trj",
                                 ".gsd", ".tng", ".netcdf"})


@dataclass(frozen=True)
class DumpAnalysis:
    """A trajectory (dump files, or a format MDAnalysis reads) analysed into a profile and fits.

    Attributes
    ----------
    sources : tuple of str
        The files, in reading order.
    settings : dict
        Every setting used and where it came from (``"option"``, ``"statepoint.json"``, ``"dump"``, ``"default"``).
    frames : lmpgran.analysis.profiles.FramesRead
    profile : lmpgran.analysis.profiles.Profile
    fermi, boltzmann : lmpgran.analysis.fits.FitResult or None
    fit_error : str
    length_unit : str
        ``cm`` for lmpgran's own runs, else the dump's own length unit.
    """

    sources: tuple
    settings: dict
    frames: profiles.FramesRead
    profile: profiles.Profile
    fermi: fits.FitResult | None
    boltzmann: fits.FitResult | None
    fit_error: str = ""
    length_unit: str = "length units of the dump"


def _run_folder_defaults(first_file):
    """Defaults from a lmpgran run folder holding the dump (statepoint.json, manifest.json), else {}."""
    folder = Path(first_file).parent
    if not (folder / "statepoint.json").is_file():
        return {}
    sp = profiles.load_statepoint(folder)
    manifest = json.loads((folder / "manifest.json").read_text()) if (folder / "manifest.json").is_file() else {}
    out = {"axis": "y", "layer_width": sp.diameter, "columns": sp.columns, "floor": sp.floor_mean,
           "skip_steps": sp.transient_blocks * sp.block_steps, "floor_top": sp.amplitude, "reference": "mean"}
    if manifest.get("dump_every"):
        out["samples_per_block"] = sp.block_steps // manifest["dump_every"]
    return out


def _first_frame_defaults(frame):
    """Axis and layer width from a dump's first frame: 2D dumps (no z, or every z equal) use y, 3D z; D from
    radius/diameter."""
    flat_z = "z" in frame.axes and frame.n_atoms > 1 and np.ptp(frame.position("z")) == 0  # a 2D run's z = 0
    out = {"axis": "y" if frame.axes == ("x", "y") or flat_z else "z"}
    for name, factor in (("diameter", 1.0), ("radius", 2.0)):
        if name in frame.columns and frame.n_atoms:
            out["layer_width"] = float(np.median(frame[name])) * factor
            break
    return out


def analyse_dump(paths, *, axis=None, layer_width=None, columns=None, floor=None, skip_frames=0, skip_steps=None,
                 samples_per_block=None, blocks=None, strict=True, unwrap=False, topology=None, progress=False):
    """Density profile and fits of a trajectory.

    Parameters
    ----------
    paths : str, Path or sequence of them
        Dump files or glob patterns (one trajectory, read in order), or one trajectory in a
        format MDAnalysis reads (see :data:`MDANALYSIS_SUFFIXES`, or any file with ``topology``).
    axis : {"x", "y", "z"} or None
        Vertical axis; default y for a 2D dump (no z column) or a lmpgran run, else z.
    layer_width : float or None
        D; default the median particle diameter of the first frame (from ``diameter`` or
        ``2·radius``), or the run's diameter.
    columns : int or None
        Ω; default 1 (occupancy = particles per layer) or the run's Ω.
    floor : float, "lowest", FloorSeries or None
        Height reference; default the run's floor mean position, else ``"lowest"``.
    skip_frames : int
        Leading frames left out as transient.
    skip_steps : int or None
        Frames at or before this timestep left out; default the run's transient.
    samples_per_block, blocks : int or None
        Block averaging for the error bars; default the run's block length, else 10 blocks.
    strict : bool
        False: damaged frames are skipped with a warning instead of stopping the analysis.
    unwrap : bool
        Heights from unwrapped positions.
    topology : str or None
        Topology file for MDAnalysis formats that need one.
    progress : bool
        Show a progress bar of the frames read (on stderr, when it is a terminal).

    Returns
    -------
    DumpAnalysis
    """
    from lmpgran.io import dump

    names = [paths] if isinstance(paths, (str, Path)) else list(paths)
    files = dump.expand_paths(names)
    given = {"axis": axis, "layer_width": layer_width, "columns": columns, "floor": floor, "skip_steps": skip_steps,
             "samples_per_block": samples_per_block}
    settings = {k: (v, "option") for k, v in given.items() if v is not None}
    run_defaults = _run_folder_defaults(files[0])
    if "floor" in settings:  # the run's reference and floor reach belong to its own floor only
        run_defaults = {k: v for k, v in run_defaults.items() if k not in ("reference", "floor_top")}
    for key, value in run_defaults.items():
        settings.setdefault(key, (value, "statepoint.json"))
    use_mda = topology is not None or Path(files[0]).suffix.lower() in MDANALYSIS_SUFFIXES
    if use_mda:
        for name, value in (("skip_steps", skip_steps), ("unwrap", unwrap or None)):
            if value is not None:
                raise ValueError(f"{name}: not available for trajectories read through MDAnalysis "
                                 "(use skip_frames; MDAnalysis formats carry no image flags here)")
        settings.pop("skip_steps", None)
        return _analyse_with_mdanalysis(files, topology, settings, skip_frames, blocks)
    first = next((f for f in dump.read(files, strict=strict) if f.n_atoms), None)  # pouring starts empty
    if first is None:
        raise ValueError(f"{files[0]}: no frame with particles in the dump")
    for key, value in _first_frame_defaults(first).items():
        settings.setdefault(key, (value, "dump"))
    if "layer_width" not in settings:
        raise ValueError("layer_width: the dump has no radius or diameter column; give the layer width (--layer-width)")
    settings.setdefault("columns", (1, "default"))
    settings.setdefault("floor", ("lowest", "default"))
    value = {k: v for k, (v, _src) in settings.items()}
    frames = dump.read(files, columns=[value["axis"], "radius", "diameter"], strict=strict)
    if progress:
        from tqdm import tqdm

        frames = tqdm(frames, unit=" frames", desc="reading", disable=None, leave=False)
    counter, read = profiles.count_frames(frames, value["axis"], value["layer_width"], value["floor"], skip_frames,
                                          value.get("skip_steps"), unwrap)
    return _finish(files, settings, counter, read, blocks, run_defaults)


def _analyse_with_mdanalysis(files, topology, settings, skip_frames, blocks):
    import MDAnalysis as mda

    from lmpgran.analysis import mdanalysis

    universe = mda.Universe(topology, *files) if topology else _universe_without_topology(mda, files)
    settings.setdefault("axis", ("z", "default"))
    settings.setdefault("columns", (1, "default"))
    settings.setdefault("floor", ("lowest", "default"))
    if "layer_width" not in settings:
        radii = getattr(universe.atoms, "radii", None)
        if radii is None or not np.any(radii):
            raise ValueError("layer_width: the trajectory has no particle radii; give the layer width (--layer-width)")
        settings["layer_width"] = (float(np.median(radii)) * 2, "topology")
    value = {k: v for k, (v, _src) in settings.items()}
    analysis = mdanalysis.DensityProfile(universe.atoms, value["axis"], value["layer_width"], value["columns"],
                                         value["floor"], value.get("samples_per_block"), blocks,
                                         value.get("floor_top", 0.0))
    analysis.run(start=skip_frames)
    prof = analysis.results.profile
    n_frames = len(universe.trajectory)
    read = profiles.FramesRead(n_frames, analysis.results.frames_used, None, None, universe.atoms.n_atoms,
                               universe.atoms.n_atoms)
    return _fit(files, settings, read, prof, "length units of the trajectory")


def _universe_without_topology(mda, files):
    """A Universe from trajectory files alone: formats that need no topology, else bare atoms."""
    try:
        return mda.Universe(*files)
    except (ValueError, TypeError, OSError):
        reader = mda.coordinates.core.get_reader_for(files[0])(files[0])
        n_atoms = reader.n_atoms
        reader.close()
        universe = mda.Universe.empty(n_atoms, trajectory=False)
        universe.load_new(files if len(files) > 1 else files[0])
        return universe


def _finish(files, settings, counter, read, blocks, run_defaults):
    value = {k: v for k, (v, _src) in settings.items()}
    floor = value["floor"]
    reference = value.get("reference") or (floor if isinstance(floor, str) else "floor")
    prof = counter.profile(value["columns"], value.get("samples_per_block"), blocks, reference,
                           value.get("floor_top", 0.0))
    return _fit(files, settings, read, prof, "cm" if run_defaults else "length units of the dump")


def _fit(files, settings, read, prof, unit):
    return DumpAnalysis(tuple(map(str, files)), settings, read, prof, *fit_both(prof), unit)


def _jsonable(value):
    if isinstance(value, profiles.FloorSeries):
        return f"series of {value.steps.size} points"
    return value


def write_dump_analysis(analysis: DumpAnalysis, out_dir):
    """Write ``profile.csv``, ``fit.json`` and ``profile.png`` into ``out_dir``.

    Each file is written under a temporary name and renamed, so none looks finished half-way.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    frame = analysis.profile.to_frame().rename(columns=lambda c: c.replace("[cm]", f"[{_unit_tag(analysis)}]"))
    tmp = out / ".profile.csv.tmp"
    frame.to_csv(tmp, index=False)
    tmp.replace(out / "profile.csv")
    payload = {
        "sources": list(analysis.sources),
        "settings": {k: {"value": _jsonable(v), "from": s} for k, (v, s) in analysis.settings.items()},
        "frames": {"read": analysis.frames.frames_read, "used": analysis.frames.frames_used,
                   "first_step": analysis.frames.first_step, "last_step": analysis.frames.last_step,
                   "atoms_min": analysis.frames.atoms_min, "atoms_max": analysis.frames.atoms_max},
        "length_unit": analysis.length_unit,
        "fermi": analysis.fermi.to_dict() if analysis.fermi else None,
        "boltzmann": analysis.boltzmann.to_dict() if analysis.boltzmann else None,
        "fit_error": analysis.fit_error,
    }
    tmp = out / ".fit.json.tmp"
    tmp.write_text(json.dumps(payload, indent=2) + "\n")
    tmp.replace(out / "fit.json")
    tmp = out / ".profile.png.tmp"
    plot_dump_profile(analysis, tmp)
    tmp.replace(out / "profile.png")


def _unit_tag(analysis):
    return "cm" if analysis.length_unit == "cm" else "L"


def plot_dump_profile(analysis: DumpAnalysis, path):
    """PNG: occupancy against z/D with error bars, the Fermi and Boltzmann fits drawn."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    p = analysis.profile
    fig, ax = plt.subplots(figsize=(7, 5))
    shown = p.occupancy > 0
    ax.errorbar(p.z[shown] / p.diameter, p.occupancy[shown], yerr=p.error[shown], fmt="o", ms=3, color="k",
                label=f"{analysis.frames.frames_used} frames")
    _draw_fits(ax, (analysis.fermi, analysis.boltzmann), p.diameter,
               lambda f: f"{f.model}: T_f = {f.params['T_f'] / p.diameter:.3g} D, χ²ν = {f.chi2_reduced:.3g}")
    ax.set_xlabel(f"height above the floor ({p.reference}), z/D   (D = {p.diameter:.4g} {_unit_tag(analysis)})")
    ax.set_ylabel(f"occupancy ρ(z) (particles per layer / Ω, Ω = {p.columns})")
    ax.set_title(Path(analysis.sources[0]).name + (f" … ({len(analysis.sources)} files)" if len(analysis.sources) > 1
                                                   else ""))
    ax.legend(fontsize=8)
    _save_figure(plt, fig, path)


def format_dump_summary(analysis: DumpAnalysis):
    """A few lines for the terminal: what was read, with which settings, and the fits."""
    f, p = analysis.frames, analysis.profile
    unit = _unit_tag(analysis)
    lines = [f"{len(analysis.sources)} file(s), {f.frames_read} frames read, {f.frames_used} counted"
             + (f" (steps {f.first_step}…{f.last_step})" if f.first_step is not None else "")
             + f", {f.atoms_min}–{f.atoms_max} particles per frame"]
    lines.append("settings: " + ", ".join(f"{k} = {_jsonable(v)!s} ({s})" for k, (v, s) in analysis.settings.items()))
    lines.append(f"profile: {p.layer.size} layers of D = {p.diameter:.4g} {unit}, {p.n_blocks} blocks of "
                 f"{p.samples_per_block} frames, {p.particles:.4g} particles counted per frame")
    if analysis.fermi is not None:
        fe, bo = analysis.fermi, analysis.boltzmann
        lines.append(f"Fermi: T_f = {fe.params['T_f']:.4g} ± {fe.errors['T_f']:.2g} {unit}, "
                     f"μ = {fe.params['mu']:.4g} ± {fe.errors['mu']:.2g} {unit}, ρ_c = {fe.params['rho_c']:.3g}, "
                     f"χ²ν = {fe.chi2_reduced:.3g}, R² = {fe.r_squared:.4f}")
        lines.append(f"Boltzmann: T_f = {bo.params['T_f']:.4g} ± {bo.errors['T_f']:.2g} {unit}, "
                     f"χ²ν = {bo.chi2_reduced:.3g} → {'Fermi' if fe.chi2_reduced < bo.chi2_reduced else 'Boltzmann'}"
                     " fits better")
        lines.append(f"errors: within this one trajectory ({fe.error_method}; Poisson-likelihood fit); "
                     "independent realizations give the scatter between them")
    else:
        lines.append(f"fits: {analysis.fit_error}")
    return "\n".join(lines)


# --------------------------------------------------------------------------- the paper's report

#: The paper's Γ sweeps: preset stem → label.
GAMMA_SETS = {
    "paper_sine_n100_w4": "sine, N = 100, Ω = 4",
    "paper_sine_n200_w4": "sine, N = 200, Ω = 4",
    "paper_sine_n200_w8": "sine, N = 200, Ω = 8",
    "paper_triangle_n100_w4": "triangle, N = 100, Ω = 4",
    "paper_triangle_n200_w4": "triangle, N = 200, Ω = 4",
}
#: Scaling sweeps: preset stem → (swept column, |exponent| the paper measured, exponent of T_f by eq. 1a, label).
#: The paper quotes magnitudes (its signs for g and D disagree with its own eq. 1a, T_f ∝ ω⁻¹ g^½ D^½).
SCALING_SETS = {
    "paper_frequency": ("f [Hz]", 1.167, -1.0, "frequency f (Hz)"),
    "paper_gravity": ("g [cm/s2]", 0.48, 0.5, "gravity g (cm/s²)"),
    "paper_diameter": ("D [cm]", 0.528, 0.5, "diameter D (cm)"),
}
PAPER_C = {"sine": 3.0, "triangle": 5.6}
#: Beyond the paper: T_f and C against the contact stiffness K, for several masses.
BEYOND_STIFFNESS = "beyond_stiffness"
#: Beyond the paper: the same stiffness sweep with γ_n chosen per (K, m) to keep e = 0.863, the paper contact's.
BEYOND_STIFFNESS_E = "beyond_stiffness_restitution"
#: The two stiffness sweeps and how each holds the dissipation.
STIFFNESS_SETS = {BEYOND_STIFFNESS: "at fixed damping γ_n", BEYOND_STIFFNESS_E: "at fixed restitution e = 0.863"}
#: Beyond the paper: T_f against the contact damping γ_n, for two bed depths.
BEYOND_DAMPING = "beyond_damping"


def finished_runs(sweep_dir):
    """Run folders of a sweep whose manifest says finished, in name order.

    Only the points of the sweep's spec as it last ran (the run ids in its ``sweep.json``)
    count: folders left from an earlier version of the spec (other parameters, so other run
    ids) stay on disk but are not mixed into its tables.
    """
    sweep_dir = Path(sweep_dir)
    try:
        listed = set(json.loads((sweep_dir / "sweep.json").read_text())["run_ids"])
    except (OSError, ValueError, KeyError, TypeError):
        listed = None  # not a sweep folder lmpgran wrote: every finished run in it
    out = []
    for manifest in sorted(sweep_dir.glob("*/manifest.json")):
        if listed is not None and manifest.parent.name not in listed:
            continue
        try:
            if json.loads(manifest.read_text()).get("status") == "finished":
                out.append(manifest.parent)
        except (OSError, json.JSONDecodeError):
            continue
    return out


def paper_tables(root, suffix=""):
    """results tables of the paper's sweeps found under ``root`` (``suffix`` "_quick" for the quick ones).

    Returns
    -------
    dict of str to (pandas.DataFrame, list of RunAnalysis)
        Keyed by preset stem; sweeps with no finished run are absent.
    """
    out = {}
    for stem in ["paper_fig1", *GAMMA_SETS, *SCALING_SETS, *STIFFNESS_SETS, BEYOND_DAMPING]:
        runs = finished_runs(Path(root) / f"{stem}{suffix}")
        if runs:
            out[stem] = per_point(*summarize(runs))
    return out


def per_point(table, analyses):
    """A per-run table and its analyses as one row per state point (replicas aggregated) and the first
    analysis of each point, in the same order."""
    seen, first = set(), []
    for a in analyses:
        if a.statepoint.point_id not in seen:
            seen.add(a.statepoint.point_id)
            first.append(a)
    return ensemble.aggregate(table), first


def _jump_h0(jump_table, waveform, gammas):
    """Measured largest single-ball apex h̄0 (cm) at ``gammas``, interpolated in Γ; NaN without a table."""
    if jump_table is None:
        return np.full(len(gammas), np.nan)
    t = jump_table[jump_table["waveform"] == waveform].sort_values("Gamma")
    if t.empty:
        return np.full(len(gammas), np.nan)
    return np.interp(gammas, t["Gamma"], t["h0 max above mean [cm]"], left=np.nan, right=np.nan)


def _tf_error(t):
    """T_f error bars of a results table (cm): between replicas where there are several, else within the run."""
    return t["T_f err [cm]"]


def _save_figure(plt, fig, path):
    """Lay out, write as PNG at 120 dpi, and close."""
    fig.tight_layout()
    fig.savefig(path, dpi=120, format="png")
    plt.close(fig)


def _draw_fits(ax, fits_, diameter, label, **style):
    """The Fermi (solid) and Boltzmann (dashed) fits over their range plus two layers; ``label(fit)`` names each."""
    for fit, line in zip(fits_, ("-", "--")):
        if fit is not None:
            zz = np.linspace(fit.z_range[0], fit.z_range[1] + 2 * diameter, 300)
            ax.plot(zz / diameter, fit.predict(zz), line, label=label(fit), **style)


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def figure1(tables, path):
    """Fig. 1: profiles at Γ = 2 and Γ = 20 (log scale) with the Fermi and Boltzmann fits."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 5))
    for a, marker in zip(tables["paper_fig1"][1], ("o", "s")):
        p = a.profile
        shown = p.occupancy > 0
        ax.errorbar(p.z[shown] / p.diameter, p.occupancy[shown], yerr=p.error[shown], fmt=marker, ms=4, mfc="none",
                    label=f"Γ = {a.statepoint.gamma:g}")
        _draw_fits(ax, (a.fermi, a.boltzmann), p.diameter, lambda f: f"  {f.model} (χ²ν = {f.chi2_reduced:.3g})", lw=1)
    ax.set_yscale("log")
    ax.set_xlabel("height above the floor's mean, z/D")
    ax.set_ylabel("occupancy ρ(z) (particles per layer / Ω)")
    ax.set_title("Fig. 1: N = 100, Ω = 4, sine floor")
    ax.legend(fontsize=8)
    _save_figure(plt, fig, path)


def figure3(tables, jump_table, path):
    """Fig. 3: T_f/D against Γ for the sine (a) and triangle (b) sweeps, with eqs. 1a and 1b."""
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(12, 5), sharey=True)
    for ax, waveform in zip(axes, ("sine", "triangle")):
        sp0 = None
        for stem, label in GAMMA_SETS.items():
            if not stem.startswith(f"paper_{waveform}") or stem not in tables:
                continue
            t = tables[stem][0]
            sp0 = tables[stem][1][0].statepoint
            err = _tf_error(t)
            ax.errorbar(t["Gamma"], t["T_f [cm]"] / sp0.diameter, yerr=err / sp0.diameter, fmt="o", ms=4, capsize=2,
                        label=label)
        if sp0 is not None:
            gg = np.linspace(1.1, 4.1, 200)
            unit = sp0.gravity / sp0.omega**2
            for ref, style in (("takeoff", "--"), ("plate_mean", ":")):
                h0 = unit * theory.jump_height(gg, ref, waveform)
                ax.plot(gg, theory.fermi_temperature_eq1b(h0, sp0.diameter, alpha=1.0) / sp0.diameter, style,
                        label=f"eq. 1a, α = 1, H0 above {ref.replace('_', ' ')}")
            h_md = _jump_h0(jump_table, waveform, gg)
            if np.isfinite(h_md).any():
                ax.plot(gg, theory.fermi_temperature_eq1b(h_md, sp0.diameter) / sp0.diameter, "-",
                        label="eq. 1b, α = 64/5, single-ball MD h̄0")
        ax.set_xlabel("Γ = Aω²/g")
        ax.set_title(f"Fig. 3{'ab'[waveform == 'triangle']}: {waveform} floor")
        ax.legend(fontsize=7)
    axes[0].set_ylabel("T_f / D")
    _save_figure(plt, fig, path)


def scaling_fits(tables):
    """Exponents of T_f against f, g and D with 95 % intervals: {stem: (LineFit, table)}."""
    out = {}
    for stem, (column, _paper, _theory, _label) in SCALING_SETS.items():
        if stem in tables:
            t = tables[stem][0].dropna(subset=["T_f [cm]"])
            err = _tf_error(t)
            try:
                out[stem] = (observables.power_law_fit(t[column], t["T_f [cm]"], err), t)
            except ValueError:
                continue
    return out


def figure4(tables, path):
    """Fig. 4: T_f against f, g and D (log–log) with the fitted power laws."""
    plt = _plt()
    fits_ = scaling_fits(tables)
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.5))
    for ax, (stem, (column, paper, th, label)) in zip(axes, SCALING_SETS.items()):
        if stem in fits_:
            fit, t = fits_[stem]
            err = _tf_error(t)
            ax.errorbar(t[column], t["T_f [cm]"], yerr=err, fmt="o", ms=4, capsize=2, label="measured")
            xx = np.geomspace(t[column].min(), t[column].max(), 100)
            ax.plot(xx, np.exp(fit.intercept) * xx**fit.slope, "-",
                    label=f"T ∝ x^{fit.slope:.2f} [{fit.low:.2f}, {fit.high:.2f}]")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(label)
        ax.set_ylabel("T_f (cm)")
        ax.set_title(f"Fig. 4{'abc'[list(SCALING_SETS).index(stem)]}: paper |m| = {paper:.3g}, eq. 1a {th:+.2g}")
        ax.legend(fontsize=8)
    _save_figure(plt, fig, path)


def com_fits(tables):
    """Per Γ set: slope C of Δz against T_f² and of ⟨(Δz)²⟩ against T_f³, and the log–log exponents."""
    out = {}
    for stem in GAMMA_SETS:
        if stem not in tables:
            continue
        if not {"T_f [cm]", "dz [cm]", "dz2 [cm2]"} <= set(tables[stem][0]):
            continue  # no run of the set has observables (too few blocks, or the fits failed)
        t = tables[stem][0].dropna(subset=["T_f [cm]", "dz [cm]", "dz2 [cm2]"])
        sp0 = tables[stem][1][0].statepoint
        row = {"table": t, "statepoint": sp0}
        for key, fn, args in (
            ("C", observables.slope_through_origin, (t["T_f [cm]"] ** 2, t["dz [cm]"], t["dz err [cm]"])),
            ("C free z0", observables.line_fit, (t["T_f [cm]"] ** 2, t["dz [cm]"], t["dz err [cm]"])),
            ("K", observables.slope_through_origin, (t["T_f [cm]"] ** 3, t["dz2 [cm2]"], t["dz2 err [cm2]"])),
            ("dz exponent", observables.power_law_fit, (t["T_f [cm]"], t["dz [cm]"], t["dz err [cm]"])),
            ("dz2 exponent", observables.power_law_fit, (t["T_f [cm]"], t["dz2 [cm2]"], t["dz2 err [cm2]"])),
        ):
            try:
                row[key] = fn(*args)
            except ValueError:
                row[key] = None
        row.update(mu_sensitivity(t))
        out[stem] = row
    return out


def mu_sensitivity(t):
    """The paper's check of C (section III.3): Δz of the fitted Fermi profiles themselves.

    Centre of mass of ρ(z) = ρ_c/(1 + e^{(z−μ)/T_f}) for each run's T_f, minus that of the step
    at the sweep's mean μ, against T_f²: with the mean μ for every run (``C const mu``, which is
    eq. 2a's π²/(6μ)) and with each run's fitted μ (``C fitted mu``).  The difference is how much
    of the measured C a few per cent of drift in μ explains.
    """
    t = t.dropna(subset=["T_f [cm]", "mu [cm]"])
    if len(t) < 2:
        return {"C const mu": None, "C fitted mu": None, "mu range [cm]": (np.nan, np.nan)}
    mu_bar = float(t["mu [cm]"].mean())
    tf2 = t["T_f [cm]"] ** 2
    const = [theory.fermi_centre_of_mass(mu_bar, tf) - 0.5 * mu_bar for tf in t["T_f [cm]"]]
    fitted = [theory.fermi_centre_of_mass(mu, tf) - 0.5 * mu_bar for mu, tf in zip(t["mu [cm]"], t["T_f [cm]"])]
    return {"C const mu": observables.slope_through_origin(tf2, const),
            "C fitted mu": observables.slope_through_origin(tf2, fitted),
            "mu range [cm]": (float(t["mu [cm]"].min()), float(t["mu [cm]"].max()))}


def figure5_6(tables, path5, path6):
    """Fig. 5: Δz against T_f²; Fig. 6: ⟨(Δz)²⟩ against T_f³, each set with its fitted slope."""
    plt = _plt()
    fits_ = com_fits(tables)
    for path, key, ycol, ecol, power, ylabel, number in (
        (path5, "C", "dz [cm]", "dz err [cm]", 2, "Δz = ⟨z⟩ − z(0) (cm)", 5),
        (path6, "K", "dz2 [cm2]", "dz2 err [cm2]", 3, "⟨(Δz)²⟩ (cm²)", 6),
    ):
        fig, ax = plt.subplots(figsize=(7, 5))
        for stem, row in fits_.items():
            t = row["table"]
            x = t["T_f [cm]"] ** power
            line = ax.errorbar(x, t[ycol], yerr=t[ecol], fmt="o", ms=4, capsize=2, label=GAMMA_SETS[stem])
            fit = row[key]
            if fit is not None:
                xx = np.linspace(0, x.max(), 50)
                ax.plot(xx, fit.slope * xx, "-", color=line[0].get_color(), lw=1,
                        label=f"  slope {fit.slope:.3g} [{fit.low:.3g}, {fit.high:.3g}]")
        ax.set_xlabel(f"T_f^{power} (cm^{power})")
        ax.set_ylabel(ylabel)
        ax.set_title(f"Fig. {number}")
        ax.legend(fontsize=7)
        _save_figure(plt, fig, path)


def stiffness_fits(tables, stem=BEYOND_STIFFNESS):
    """Per mass: a stiffness sweep's rows and the exponent of T_f in K, {mass: (table, LineFit or None)}."""
    if stem not in tables or not {"T_f [cm]", "dz [cm]"} <= set(tables[stem][0]):
        return {}
    t = tables[stem][0].copy()
    t["C run [1/cm]"] = t["dz [cm]"] / t["T_f [cm]"] ** 2
    out = {}
    for mass, rows in t.groupby("m [g]"):
        rows = rows.sort_values("K [dyn/cm1.5]")
        try:
            fit = observables.power_law_fit(rows["K [dyn/cm1.5]"], rows["T_f [cm]"], _tf_error(rows))
        except ValueError:
            fit = None
        out[float(mass)] = (rows, fit)
    return out


def figure7(tables, path):
    """Beyond the paper: T_f/D and C = Δz/T_f² against the stiffness K, one line per mass; a row per stiffness sweep."""
    plt = _plt()
    stems = [stem for stem in STIFFNESS_SETS if stiffness_fits(tables, stem)]
    fig, axes = plt.subplots(len(stems), 2, figsize=(12, 4.5 * len(stems)), squeeze=False)
    for (ax_t, ax_c), stem in zip(axes, stems):
        d = tables[stem][1][0].statepoint.diameter
        for mass, (rows, fit) in stiffness_fits(tables, stem).items():
            label = f"m = {mass:.4g} g" + (f", T_f ∝ K^{fit.slope:.2f} [{fit.low:.2f}, {fit.high:.2f}]" if fit else "")
            ax_t.errorbar(rows["K [dyn/cm1.5]"], rows["T_f [cm]"] / d, yerr=_tf_error(rows) / d, fmt="o-", ms=4,
                          capsize=2, label=label)
            ax_c.plot(rows["K [dyn/cm1.5]"], rows["C run [1/cm]"], "o-", ms=4, label=f"m = {mass:.4g} g")
        for ax in (ax_t, ax_c):
            ax.set_xscale("log")
            ax.set_xlabel("Hertz stiffness K (dyn/cm^1.5)")
            ax.legend(fontsize=8)
        ax_t.set_ylabel("T_f / D")
        ax_c.set_ylabel("C = Δz / T_f² (1/cm)")
        ax_t.set_title(f"toward hard spheres {STIFFNESS_SETS[stem]} (Γ = 2.5, N = 100, Ω = 4)", fontsize=10)
        ax_c.set_title(f"centre-of-mass amplitude against K, {STIFFNESS_SETS[stem]}", fontsize=10)
    _save_figure(plt, fig, path)


def _fmt_fit(fit, digits=3):
    return "–" if fit is None else f"{fit.slope:.{digits}g} [{fit.low:.{digits}g}, {fit.high:.{digits}g}]"


def _error_statement(tables):
    """What every interval of the report is, and how many realizations stand behind it."""
    points = sum(len(t) for t, _a in tables.values())
    k = pd.concat([t.get("replicas", pd.Series([1] * len(t))) for t, _a in tables.values()]) if tables else pd.Series([1])
    runs = int(k.sum())
    if (k > 1).any():
        source = (f"standard errors of the mean between {_count_range(k)} independent replicas per state point "
                  "(T_f, μ, ρ_c from the Poisson-likelihood Fermi fit of each replica)")
    else:
        source = ("within one run per state point: the Fermi fit's robust (sandwich) errors over the run's blocks "
                  "for μ and T_f, blocking for the centre of mass — run with replicas for errors between "
                  "realizations (the table below says how far one run's error bar can be trusted)")
    return (f"{runs} runs of {points} state points in {len(tables)} sweeps. Error bars: {source}; "
            "intervals of fitted slopes and exponents are 95 % (Student t).")


def _ratio_section(tables):
    """Between-replica scatter over within-run error, per sweep (only where points have replicas)."""
    rows = []
    for stem, (t, _a) in tables.items():
        if "T_f err ratio" in t and (t.get("replicas", pd.Series([1])) > 1).any():
            r = t["T_f err ratio"].dropna()
            if not r.empty:
                rows.append(f"| {stem} | {_count_range(t['replicas'])} | {r.median():.2f} | {r.min():.2f}–{r.max():.2f} |")
    if not rows:
        return []
    return ["## How far one run's error bar can be trusted", "",
            ("T_f err ratio = standard deviation of T_f between replicas / mean within-run error of T_f: 1 where one "
             "run's error bar is honest, above 1 where it understates the seed-to-seed scatter."), "",
            "| sweep | replicas | median ratio | range |", "|---|---|---|---|", *rows, ""]


def _ceiling_section(tables):
    """The confinement check: which runs' profiles the box's ceiling shapes."""
    bound = [f"{stem} Γ = {r['Gamma']:g}" for stem, (t, _a) in tables.items() if "ceiling-bound" in t
             for _, r in t.iterrows() if bool(r["ceiling-bound"])]
    text = ("Ceiling check (`lmpgran.analysis.confinement`): a run is ceiling-bound when the particles within 2 D below the "
            "box's reflecting ceiling are more than twice their block error above zero. ")
    text += ("Ceiling-bound, so shaped by the box: " + ", ".join(bound) + ".") if bound else "No run is ceiling-bound."
    return ["## Confinement", "", text, ""]


def paper_markdown(tables, jump_table, figures):
    """The report as Markdown: what was run, every claim of the paper as a row, and the figures."""
    lines = ["# lmpgran: Quinn & Hong, Fermi statistics of weakly excited granular materials — reproduced", ""]
    lines += [_error_statement(tables), ""]
    lines += _ratio_section(tables) + _ceiling_section(tables)
    lines += ["## Fermi against Boltzmann (reduced χ²)", "",
              ("The Fermi function contains the Boltzmann one as its limit μ → −∞ (with ρ_c·exp(μ/T_f) fixed), so "
               "with μ fitted its χ² cannot be much worse than Boltzmann's. A profile near the dilute gas shows as a "
               "Fermi fit that is no longer degenerate (μ/T_f of order one) and a Boltzmann χ²ν close to the "
               "Fermi one; a dense bed has μ/T_f ≫ 1 and a Boltzmann χ²ν far above. The paper fits the Fermi "
               "function with μ held at μ0·D: that fit has two parameters, as Boltzmann's has, and is the column "
               "\"Fermi, μ = μ0D\"; \"better\" compares it with Boltzmann."), "",
              ("| sweep | Γ | μ/T_f | χ²ν Fermi | χ²ν Fermi, μ = μ0D | χ²ν Boltzmann | χ²ν Boltzmann / Fermi | "
               "better |"),
              "|---|---|---|---|---|---|---|---|"]
    for stem in ["paper_fig1", *GAMMA_SETS]:
        if stem in tables:
            for _, r in tables[stem][0].iterrows():
                chi_f, chi_b = r.get("chi2r Fermi", np.nan), r.get("chi2r Boltzmann", np.nan)
                chi_0 = r.get("chi2r Fermi mu0", np.nan)
                better = "–" if not (np.isfinite(chi_0) and np.isfinite(chi_b)) else "Fermi" if chi_0 <= chi_b else "Boltzmann"
                lines.append(f"| {stem} | {r['Gamma']:g} | {r.get('mu [cm]', np.nan) / r.get('T_f [cm]', np.nan):.3g} | "
                             f"{chi_f:.3g} | {chi_0:.3g} | {chi_b:.3g} | {chi_b / chi_f:.3g} | {better} |")
    lines += ["", "## T_f against eqs. 1a and 1b", "",
              "| sweep | Γ | T_f (cm) | eq. 1a take-off | eq. 1a plate mean | eq. 1b (α = 64/5, MD h̄0) |",
              "|---|---|---|---|---|---|"]
    for stem in GAMMA_SETS:
        if stem in tables:
            t, analyses = tables[stem]
            sp0 = analyses[0].statepoint
            h0 = _jump_h0(jump_table, sp0.waveform, t["Gamma"].to_numpy())
            eq1b = theory.fermi_temperature_eq1b(h0, sp0.diameter)
            unit = sp0.gravity / sp0.omega**2
            for (_, r), e1b in zip(t.iterrows(), eq1b):
                a1 = [float(theory.fermi_temperature_eq1b(unit * theory.jump_height(r["Gamma"], ref, sp0.waveform),
                                                          sp0.diameter, alpha=1.0)) for ref in ("takeoff", "plate_mean")]
                err = float(r.get("T_f err [cm]", np.nan))
                lines.append(f"| {stem} | {r['Gamma']:g} | {r.get('T_f [cm]', np.nan):.3g} ± {err:.2g} | {a1[0]:.3g} | "
                             f"{a1[1]:.3g} | {e1b:.3g} |")
    lines += ["", "## Scaling of T_f (Fig. 4)", "",
              "| against | measured exponent [95 %] | paper (magnitude) | eq. 1a |", "|---|---|---|---|"]
    for stem, (fit, _t) in scaling_fits(tables).items():
        _column, paper, th, label = SCALING_SETS[stem]
        lines.append(f"| {label} | {_fmt_fit(fit)} | {paper:.3g} | {th:+.2g} |")
    lines += ["", "## Centre of mass (Figs. 5 and 6)", "",
              ("| sweep | C = Δz/T_f² (1/cm) | paper C | theory π²/(6μ0D) | ⟨(Δz)²⟩/T_f³ (1/cm) | theory "
               "π²/(3μ0²D) | exponent of Δz in T_f | exponent of ⟨(Δz)²⟩ in T_f |"), "|---|---|---|---|---|---|---|---|"]
    for stem, row in com_fits(tables).items():
        sp0 = row["statepoint"]
        c_theory = np.pi**2 / (6 * sp0.mu0 * sp0.diameter)
        k_theory = np.pi**2 / (3 * sp0.mu0**2 * sp0.diameter)
        lines.append(f"| {stem} | {_fmt_fit(row['C'])} | {PAPER_C[sp0.waveform]:g} | {c_theory:.3g} | "
                     f"{_fmt_fit(row['K'])} | {k_theory:.3g} | {_fmt_fit(row['dz exponent'])} | "
                     f"{_fmt_fit(row['dz2 exponent'])} |")
    lines += ["", ("C above is the slope through the origin, as eq. 2a has it, with z(0) the still bed the run "
                   "started from. A bed that compacts while it is shaken (the deep beds, from their square lattice) "
                   "has a lower T → 0 state than that; a line with an intercept does not depend on z(0):"), "",
              "| sweep | C, z(0) fitted (1/cm) | fitted z(0) − measured z(0) (cm) |", "|---|---|---|"]
    for stem, row in com_fits(tables).items():
        fit = row["C free z0"]
        lines.append(f"| {stem} | {_fmt_fit(fit)} | {'–' if fit is None else f'{fit.intercept:.3g}'} |")
    lines += ["", "## μ-sensitivity of C (the paper's check of eq. 2a)", "",
              ("Δz of the fitted Fermi profiles themselves, against T_f²: with the sweep's mean μ for every run, "
               "and with each run's fitted μ."), "",
              "| sweep | fitted μ range (cm) | C, constant μ | C, fitted μ | C measured |", "|---|---|---|---|---|"]
    for stem, row in com_fits(tables).items():
        lo, hi = row["mu range [cm]"]
        lines.append(f"| {stem} | {lo:.3f} … {hi:.3f} | {_fmt_fit(row['C const mu'])} | {_fmt_fit(row['C fitted mu'])} | "
                     f"{_fmt_fit(row['C'])} |")
    for stem, how in STIFFNESS_SETS.items():
        fits_k = stiffness_fits(tables, stem)
        if not fits_k:
            continue
        lines += ["", f"## Beyond the paper: stiffness toward hard spheres, and mass, {how} ({stem})", "",
                  "| m (g) | K (dyn/cm^1.5) | γ_n (1/s) | T_f (cm) | μ/(μ0 D) | Δz (cm) | C = Δz/T_f² (1/cm) |",
                  "|---|---|---|---|---|---|---|"]
        for mass, (rows, fit) in fits_k.items():
            for (_, r), err in zip(rows.iterrows(), _tf_error(rows)):
                lines.append(f"| {mass:.4g} | {r['K [dyn/cm1.5]']:.3g} | {r['gamma_n [1/s]']:.4g} | "
                             f"{r['T_f [cm]']:.3g} ± {err:.2g} | {r['mu/(mu0 D)']:.3f} | "
                             f"{r['dz [cm]']:.3g} ± {r['dz err [cm]']:.2g} | {r['C run [1/cm]']:.3g} |")
        lines += ["", "| m (g) | exponent of T_f in K [95 %] |", "|---|---|"]
        lines += [f"| {mass:.4g} | {_fmt_fit(fit)} |" for mass, (_rows, fit) in fits_k.items()]
    if BEYOND_DAMPING in tables:
        t = tables[BEYOND_DAMPING][0]
        lines += ["", "## Beyond the paper: the contact damping", "",
                  "| N | γ_n (1/s) | Γ | T_f (cm) | eq. 1a take-off (cm) | T_f / eq. 1a | μ/(μ0 D) | χ²ν Fermi |",
                  "|---|---|---|---|---|---|---|---|"]
        rows = t.assign(damping=t["gamma_n [1/s]"]).sort_values(["N", "damping", "Gamma"])
        for (_, r), err in zip(rows.iterrows(), _tf_error(rows)):
            ratio = r["T_f [cm]"] / r["T_f eq1a takeoff [cm]"]
            lines.append(f"| {r['N']:g} | {r['damping']:g} | {r['Gamma']:g} | {r['T_f [cm]']:.3g} ± {err:.2g} | "
                         f"{r['T_f eq1a takeoff [cm]']:.3g} | {ratio:.2f} | {r['mu/(mu0 D)']:.3f} | "
                         f"{r['chi2r Fermi']:.3g} |")
    lines += ["", "## Figures", ""] + [f"![{name}]({name})" for name in figures] + [""]
    return "\n".join(lines)


def write_paper_report(root, out_dir, suffix="", jump_table=None):
    """Figures 1–6 (PNG) and report.md from the paper's sweeps under ``root``.

    Returns
    -------
    list of Path
        The files written (each renamed into place when complete).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tables = paper_tables(root, suffix)
    written = []

    def _save(name, draw, *args):
        tmp = out / f".{name}.tmp.png"
        draw(*args, tmp)
        tmp.replace(out / name)
        written.append(out / name)

    if "paper_fig1" in tables:
        _save("fig1.png", figure1, tables)
    if "paper_sine_n100_w4" in tables:
        _save("fig2.png", lambda t, p: plot_profiles(t["paper_sine_n100_w4"][1], p,
                                                     title="Fig. 2: N = 100, Ω = 4, sine floor"), tables)
    if any(s in tables for s in GAMMA_SETS):
        _save("fig3.png", lambda t, p: figure3(t, jump_table, p), tables)
        tmp5, tmp6 = out / ".fig5.tmp.png", out / ".fig6.tmp.png"
        figure5_6(tables, tmp5, tmp6)
        for tmp, name in ((tmp5, "fig5.png"), (tmp6, "fig6.png")):
            tmp.replace(out / name)
            written.append(out / name)
    if any(s in tables for s in SCALING_SETS):
        _save("fig4.png", figure4, tables)
    if any(stiffness_fits(tables, stem) for stem in STIFFNESS_SETS):
        _save("fig7_stiffness.png", figure7, tables)
    text = paper_markdown(tables, jump_table, sorted(p.name for p in written))
    tmp = out / ".report.md.tmp"
    tmp.write_text(text)
    tmp.replace(out / "report.md")
    written.append(out / "report.md")
    for stem, (t, _a) in tables.items():
        t.to_csv(out / f"{stem}{suffix}.csv", index=False)
    return written
