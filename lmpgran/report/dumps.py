"""Dump analysis: a trajectory (LAMMPS/LIGGGHTS dumps, or a format MDAnalysis reads) → profile and fits.

:func:`analyse_dump` reads the files and fits the profile, taking each setting from the
caller, else from the lmpgran run folder that holds the dump (through
:class:`~lmpgran.io.runfolder.RunFolder`), else from the dump's first frame, else a default,
and records where each came from; :func:`write_dump_analysis` writes ``profile.csv``,
``fit.json`` and ``profile.png``; :func:`format_dump_summary` prints it.
"""

from __future__ import annotations

import gc
import json
import math
import os
import sys
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from lmpgran.analysis import fits, profiles
from lmpgran.errors import InputError, LmpgranError, ParameterError
from lmpgran.io.runfolder import RunFolder, write_atomic
from lmpgran.progress import Progress, bar
from lmpgran.report.runs import fit_both

if TYPE_CHECKING:
    from lmpgran.io.dump import Frame

#: File suffixes read through MDAnalysis rather than lmpgran's dump reader.
MDANALYSIS_SUFFIXES = frozenset({".dcd", ".xtc", ".trr", ".h5md", ".nc", ".ncdf", ".gro", ".pdb", ".xyz", ".trj",
                                 ".gsd", ".tng", ".netcdf"})
#: The files :func:`write_dump_analysis` writes.
PROFILE_CSV, FIT_JSON, PROFILE_PNG = RunFolder.PROFILE, RunFolder.FIT, RunFolder.PROFILE_FIGURE


@dataclass(frozen=True)
class DumpAnalysis:
    """A trajectory analysed into a profile and fits.

    Attributes
    ----------
    sources : tuple of str
        The files, in reading order.
    settings : dict of str to (value, str)
        Every setting used and where it came from (``"option"``, the run folder's StatePoint file, ``"dump"``,
        ``"topology"``, ``"default"``).
    frames : lmpgran.analysis.profiles.FramesRead
    profile : lmpgran.analysis.profiles.Profile
    fermi, boltzmann : lmpgran.analysis.fits.FitResult or None
    fit_error : str
    length_unit : str
        ``cm`` for lmpgran's own runs, else the dump's own length unit.
    warnings : tuple of str
        What the reader warned about (damaged frames skipped, steps that repeat or go back,
        empty files), each once.
    notes : tuple of str
        What is worth saying about dumps read as they should be (CRLF line ends, files given
        out of step order), each once; the summary prints them.
    """

    sources: tuple
    settings: dict
    frames: profiles.FramesRead
    profile: profiles.Profile
    fermi: fits.FitResult | None
    boltzmann: fits.FitResult | None
    fit_error: str = ""
    length_unit: str = "length units of the dump"
    warnings: tuple = ()
    notes: tuple = ()

    @property
    def unit_tag(self) -> str:
        """``cm`` or ``L`` (the dump's length unit), for column names and labels."""
        return "cm" if self.length_unit == "cm" else "L"


def _run_folder_defaults(first_file: str | os.PathLike) -> dict:
    """Defaults from the lmpgran run folder holding the dump (its StatePoint and manifest), else {}."""
    folder = RunFolder(Path(first_file).parent)
    if not folder.is_run():
        return {}
    sp = folder.statepoint()
    manifest = folder.manifest()
    out = {"axis": sp.geometry.space.vertical, "layer_width": sp.diameter, "columns": sp.degeneracy,
           "floor": sp.floor_mean,
           "skip_steps": sp.transient_blocks * sp.block_steps, "floor_top": sp.amplitude, "reference": "mean"}
    dump_every = manifest.dump_every if manifest is not None else None
    if dump_every:
        out["samples_per_block"] = sp.block_steps // dump_every
    return out


def _first_frame_defaults(frame: Frame) -> dict:
    """Axis and layer width from a dump's first frame.

    2D dumps (no z, or every z equal) use y, 3D z; D comes from radius or diameter.
    """
    flat_z = "z" in frame.axes and frame.n_atoms > 1 and np.ptp(frame.position("z")) == 0  # a 2D run's z = 0
    out: dict[str, str | float] = {"axis": "y" if frame.axes == ("x", "y") or flat_z else "z"}
    for name, factor in (("diameter", 1.0), ("radius", 2.0)):
        if name in frame.columns and frame.n_atoms:
            out["layer_width"] = float(np.median(frame[name])) * factor
            break
    return out


def analyse_dump(paths: str | Path | Sequence[str | Path], *, axis: str | None = None,
                 layer_width: float | None = None, columns: int | None = None,
                 floor: float | str | profiles.FloorSeries | None = None, skip_frames: int = 0,
                 skip_steps: int | None = None, samples_per_block: int | None = None, blocks: int | None = None,
                 strict: bool = True, unwrap: bool = False, topology: str | None = None,
                 progress: Progress | bool = False, names: str | Sequence[str] | None = None,
                 dedupe: str | None = "first", notes_as_warnings: bool = True) -> DumpAnalysis:
    """Density profile and fits of a trajectory.

    Parameters
    ----------
    paths : str, Path or sequence of them
        Dump files or glob patterns (one trajectory, read in step order), or one trajectory in a
        format MDAnalysis reads (see :data:`MDANALYSIS_SUFFIXES`, or any file with ``topology``).
    axis : {"x", "y", "z"} or None
        Vertical axis; default y for a 2D dump (no z column) or a lmpgran run, else z.
    layer_width : float or None
        D (length units of the dump); default the median particle diameter of the first frame
        (from ``diameter`` or ``2·radius``), or the run's diameter.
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
    progress : Progress or bool
        Show a progress bar of the frames read (on stderr, when it is a terminal).
    names : str, sequence of str or None
        Column names of an old-style binary dump (LIGGGHTS writes them; they store none), or
        one string of them separated by commas (``"id,type,x,y,z"``).
    dedupe : {"first", "last", None}
        Where steps repeat or go back: keep the first frame of each step, the frames written
        last, or all (see :func:`lmpgran.io.dump.read`).
    notes_as_warnings : bool
        Issue the notes again as warnings (False: they are only in the result's ``notes``, which
        the summary prints).

    Returns
    -------
    DumpAnalysis
        With the reader's warnings and notes, each once; they are issued again, once each, when
        the analysis is done or fails.

    Raises
    ------
    lmpgran.errors.InputError
        A missing or damaged file, one MDAnalysis cannot read, a frame with positions that are
        not finite; ValueError for settings that do not fit the dump.
    """
    from lmpgran.io import dump

    names = _column_names(names)
    caught = []
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            analysis = _analyse(dump, [paths] if isinstance(paths, (str, Path)) else list(paths), axis=axis,
                                layer_width=layer_width, columns=columns, floor=floor, skip_frames=skip_frames,
                                skip_steps=skip_steps, samples_per_block=samples_per_block, blocks=blocks,
                                strict=strict, unwrap=unwrap, topology=topology, progress=progress, names=names,
                                dedupe=dedupe)
    finally:
        said: dict[tuple, warnings.WarningMessage] = {}
        for w in caught:
            said.setdefault((w.category, str(w.message)), w)
        for (category, message) in said:
            if notes_as_warnings or not issubclass(category, dump.DumpNotice):
                warnings.warn(message, category, stacklevel=2)
    notes = tuple(m for (c, m) in said if issubclass(c, dump.DumpNotice))
    others = tuple(m for (c, m) in said if issubclass(c, dump.DumpFormatWarning))
    return replace(analysis, warnings=others, notes=notes)


def _column_names(names):
    """``names`` as a list of column names (a string is split at its commas), or None."""
    if names is None:
        return None
    names = [n.strip() for n in names.split(",")] if isinstance(names, str) else list(names)
    if not names or not all(names):
        raise ParameterError("names", ",".join(names), "must be column names separated by commas, e.g. id,type,x,y,z")
    return names


def _analyse(dump, names_given, *, axis, layer_width, columns, floor, skip_frames, skip_steps, samples_per_block,
             blocks, strict, unwrap, topology, progress, names, dedupe):
    """:func:`analyse_dump` without the warnings' bookkeeping."""
    files = dump.expand_paths(names_given)
    given = {"axis": axis, "layer_width": layer_width, "columns": columns, "floor": floor, "skip_steps": skip_steps,
             "samples_per_block": samples_per_block}
    settings = {k: (v, "option") for k, v in given.items() if v is not None}
    run_defaults = _run_folder_defaults(files[0])
    if "floor" in settings:  # the run's reference and floor reach belong to its own floor only
        run_defaults = {k: v for k, v in run_defaults.items() if k not in ("reference", "floor_top")}
    for key, value in run_defaults.items():
        settings.setdefault(key, (value, RunFolder.STATEPOINT))
    use_mda = topology is not None or Path(files[0]).suffix.lower() in MDANALYSIS_SUFFIXES
    if use_mda:
        for name, value in (("skip_steps", skip_steps), ("unwrap", unwrap or None)):
            if value is not None:
                raise ValueError(f"{name}: not available for trajectories read through MDAnalysis "
                                 "(use skip_frames; MDAnalysis formats carry no image flags here)")
        settings.pop("skip_steps", None)
        for path in files:
            if os.path.isfile(path) and os.path.getsize(path) == 0:
                raise InputError(path, "the file is empty")
        return _analyse_with_mdanalysis(files, topology, settings, skip_frames, blocks)
    files = dump.in_step_order(files)
    options = {"strict": strict, "names": names, "dedupe": dedupe}
    frames = dump.read(files, columns=["radius", "diameter"], **options)
    first = next((f for f in frames if f.n_atoms), None)  # pouring starts empty
    frames.close()
    if first is None:
        raise InputError(files[0], "no frame with particles in the dump" + (f" (nor in the {len(files) - 1} other "
                                                                              "files)" if len(files) > 1 else ""))
    for key, value in _first_frame_defaults(first).items():
        settings.setdefault(key, (value, "dump"))
    if "layer_width" not in settings:
        raise ValueError("layer_width: the dump has no radius or diameter column; give the layer width (--layer-width)")
    settings.setdefault("columns", (1, "default"))
    settings.setdefault("floor", ("lowest", "default"))
    value = {k: v for k, (v, _src) in settings.items()}
    frames = _finite(dump.read(files, columns=[value["axis"]], **options), value["axis"], unwrap)
    if Progress.of(progress).bars:
        frames = bar(progress, iterable=frames, unit=" frames", desc="reading", leave=False, when_terminal=True)
    counter, read = profiles.count_heights(frames, value["axis"], value["layer_width"], value["floor"], skip_frames,
                                          value.get("skip_steps"), unwrap)
    floor_value = value["floor"]
    reference = value.get("reference") or (floor_value if isinstance(floor_value, str) else "floor")
    prof = counter.profile(value["columns"], value.get("samples_per_block"), blocks, reference,
                           value.get("floor_top", 0.0))
    return _fit(files, settings, read, prof, "cm" if run_defaults else "length units of the dump")


def _finite(frames, axis, unwrap):
    """``frames``, each checked to have a finite position along ``axis`` for every particle.

    Raises
    ------
    lmpgran.errors.InputError
        Naming the file, the frame and how many particles' positions are nan or inf (or that
        the dump has no coordinate along ``axis``).
    """
    for frame in frames:
        try:
            heights = frame.position(axis, unwrap=unwrap)
        except ValueError as err:
            raise InputError(frame.source, f"frame {frame.index} (step {frame.step}): {err}") from None
        if not np.isfinite(heights).all():
            bad = int(np.count_nonzero(~np.isfinite(heights)))
            raise InputError(frame.source, f"frame {frame.index} (step {frame.step}): {bad} of {frame.n_atoms} "
                                           f"particles have a {axis} position that is not finite (nan or inf)")
        yield frame


def _analyse_with_mdanalysis(files, topology, settings, skip_frames, blocks):
    import MDAnalysis as mda

    from lmpgran.analysis import mdanalysis

    universe = _mda_call(files, topology, "cannot read it",
                         lambda: mda.Universe(topology, *files) if topology else _universe_without_topology(mda, files))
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
    _mda_call(files, topology, "failed reading it", lambda: analysis.run(start=skip_frames))
    prof = analysis.results.profile
    n_frames = len(universe.trajectory)
    read = profiles.FramesRead(n_frames, analysis.results.frames_used, None, None, universe.atoms.n_atoms,
                               universe.atoms.n_atoms)
    return _fit(files, settings, read, prof, "length units of the trajectory")


def _mda_call(files, topology, what, call):
    """``call()``, any error in it an InputError naming the files.

    MDAnalysis raises EOFError, AttributeError … on a bad file.
    """
    failure = None
    try:
        return call()
    except LmpgranError:
        raise
    except Exception as err:  # noqa: BLE001 - whatever MDAnalysis raises for a file it cannot read is bad input
        failure = _mda_failure(files, topology, what, err)
        hook, sys.unraisablehook = sys.unraisablehook, _ignore  # a half-made reader's __del__ fails in turn
    try:  # (out of the except block: the error, its traceback and the half-made readers are gone)
        gc.collect()
    finally:
        sys.unraisablehook = hook
    raise failure


def _ignore(_unraisable):
    """An unraisable-exception hook that says nothing."""


def _mda_failure(files, topology, what, err):
    """The InputError for an error MDAnalysis raised on ``files``."""
    where = ", ".join(map(str, files)) + (f" (topology {topology})" if topology else "")
    reason = " ".join(str(err).split())[:200] or "no message"
    if isinstance(err, ValueError) and "not finite" in reason:
        return InputError(where, reason)
    return InputError(where, f"MDAnalysis {what} as {Path(files[0]).suffix or 'a trajectory'} "
                             f"({type(err).__name__}: {reason})")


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


def _fit(files, settings, read, prof, unit):
    return DumpAnalysis(tuple(map(str, files)), settings, read, prof, *fit_both(prof, " ".join(map(str, files))), unit)


def _jsonable(value):
    if isinstance(value, profiles.FloorSeries):
        return f"series of {value.steps.size} points"
    return value


def fit_payload(analysis: DumpAnalysis) -> dict:
    """What ``fit.json`` holds: sources, settings with their origins, frames, length unit and both fits."""
    f = analysis.frames
    return {
        "sources": list(analysis.sources),
        "warnings": list(analysis.warnings),
        "notes": list(analysis.notes),
        "settings": {k: {"value": _jsonable(v), "from": s} for k, (v, s) in analysis.settings.items()},
        "frames": {"read": f.frames_read, "used": f.frames_used, "first_step": f.first_step,
                   "last_step": f.last_step, "atoms_min": f.atoms_min, "atoms_max": f.atoms_max},
        "length_unit": analysis.length_unit,
        "fermi": analysis.fermi.to_dict() if analysis.fermi else None,
        "boltzmann": analysis.boltzmann.to_dict() if analysis.boltzmann else None,
        "fit_error": analysis.fit_error,
    }


def write_dump_analysis(analysis: DumpAnalysis, out_dir: str | Path) -> list[Path]:
    """Write ``profile.csv``, ``fit.json`` and ``profile.png`` into ``out_dir``; return their paths.

    Each file is written under a temporary name and renamed, so none looks finished half-way.
    """
    from lmpgran.plot import dump_profile_figure, save_figure

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    frame = analysis.profile.to_frame().rename(columns=lambda c: c.replace("[cm]", f"[{analysis.unit_tag}]"))
    write_atomic(out / PROFILE_CSV, frame.to_csv(index=False))
    write_atomic(out / FIT_JSON, json.dumps(fit_payload(analysis), indent=2) + "\n")
    save_figure(dump_profile_figure(analysis), out / PROFILE_PNG)
    return [out / PROFILE_CSV, out / FIT_JSON, out / PROFILE_PNG]


def _pm(fit: fits.FitResult, name: str, unit: str = "") -> str:
    """``"value ± error unit"``, or ``"value unit (not determined)"`` where the fit could not determine it."""
    value, error = fit.params[name], fit.errors[name]
    unit = f" {unit}" if unit else ""
    if name in fit.held:
        return f"{value:.4g}{unit} (held)"
    return f"{value:.4g} ± {error:.2g}{unit}" if math.isfinite(error) else f"{value:.4g}{unit} (not determined)"


def _flagged(fit: fits.FitResult) -> str:
    return f" [flags: {', '.join(fit.flags)}]" if fit.flags else ""


def format_dump_summary(analysis: DumpAnalysis) -> str:
    """A few lines for the terminal: what was read, with which settings, and the fits."""
    f, p = analysis.frames, analysis.profile
    unit = analysis.unit_tag
    lines = [f"{len(analysis.sources)} file(s), {f.frames_read} frames read, {f.frames_used} counted"
             + (f" (steps {f.first_step}…{f.last_step})" if f.first_step is not None else "")
             + f", {f.atoms_min}–{f.atoms_max} particles per frame"]
    lines.append("settings: " + ", ".join(f"{k} = {_jsonable(v)!s} ({s})" for k, (v, s) in analysis.settings.items()))
    lines.append(f"profile: {p.layer.size} layers of D = {p.diameter:.4g} {unit}, {p.n_blocks} blocks of "
                 f"{p.samples_per_block} frames, {p.particles:.4g} particles counted per frame")
    if analysis.fermi is not None and analysis.boltzmann is not None:
        fe, bo = analysis.fermi, analysis.boltzmann
        lines.append(f"Fermi: T_f = {_pm(fe, 'T_f', unit)}, μ = {_pm(fe, 'mu', unit)}, ρ_c = {_pm(fe, 'rho_c')}, "
                     f"χ²ν = {fe.chi2_reduced:.3g}, R² = {fe.r_squared:.4f}" + _flagged(fe))
        lines.append(f"Boltzmann: T_f = {_pm(bo, 'T_f', unit)}, "
                     f"χ²ν = {bo.chi2_reduced:.3g} → {'Fermi' if fe.chi2_reduced < bo.chi2_reduced else 'Boltzmann'}"
                     " fits better" + _flagged(bo))
        lines.append(f"errors: within this one trajectory ({fe.error_method}; Poisson-likelihood fit); "
                     "independent realizations give the scatter between them")
    else:
        lines.append(f"fits: {analysis.fit_error}")
    lines.extend(f"note: {note}" for note in analysis.notes)
    return "\n".join(lines)
