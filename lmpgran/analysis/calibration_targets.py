"""Calibration targets: T_f(Γ) with its error on one or more beds — the paper's eq. 1a, or a user's table."""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lmpgran.errors import InputError
from lmpgran.model import theory
from lmpgran.model.params import StatePoint

log = logging.getLogger(__name__)

#: Columns a target table must have.
GAMMA, T_F, T_F_ERR = "Gamma", "T_f [cm]", "T_f err [cm]"
#: StatePoint fields a target table's bed columns may not name (Γ is the table's own axis; run controls and the
#: replica index are not the bed).
_NOT_BED = {"gamma", "replica", "target_error", "max_cycles"}
#: The beds of the paper's Fig. 3 (sine floor, Ω = 4) and the Γ of the default target.
PAPER_BEDS = ({"n_particles": 100}, {"n_particles": 200})
PAPER_GAMMAS = (2.0, 2.5, 3.0, 3.5, 4.0)
PAPER_BASE = {"columns": 4, "waveform": "sine"}


@dataclass(frozen=True)
class TargetPoint:
    """One target value.

    Attributes
    ----------
    bed : tuple of (str, object)
        The StatePoint fields naming the bed, sorted by name (empty: the base bed).
    gamma : float
        Γ.
    t_f, t_f_err : float
        Target T_f and its one-sigma error in cm (0: exact, a theory).
    """

    bed: tuple
    gamma: float
    t_f: float
    t_f_err: float


@dataclass(frozen=True)
class Target:
    """What the calibration matches: T_f at each Γ of one or more beds.

    Attributes
    ----------
    name : str
        ``"eq1a"`` or the table's file name without its suffix (names the calibration's folder).
    source : str
        Where the values come from, for the record.
    points : tuple of TargetPoint
    """

    name: str
    source: str
    points: tuple

    @property
    def beds(self) -> list[tuple]:
        """The beds in the order they first appear."""
        return list(dict.fromkeys(p.bed for p in self.points))

    @property
    def weighted(self) -> bool:
        """Whether the least squares are weighted by the target's errors (every point has one > 0)."""
        return all(p.t_f_err > 0 for p in self.points)

    def weights(self) -> np.ndarray:
        """w_i, shape (n,): 1/(relative target error)², or ones when some point has no error."""
        if not self.weighted:
            return np.ones(len(self.points))
        return np.array([(p.t_f / p.t_f_err) ** 2 for p in self.points])

    def to_dict(self) -> dict:
        return {"name": self.name, "source": self.source, "weighted": self.weighted,
                "points": [{"bed": dict(p.bed), "Gamma": p.gamma, "T_f_cm": p.t_f, "T_f_err_cm": p.t_f_err}
                           for p in self.points]}


def bed_label(bed: tuple) -> str:
    """``"n_particles=200"`` (``"base bed"`` for an empty one)."""
    return ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in bed) or "base bed"


def eq1a_target(base: Mapping, beds: Sequence[Mapping] = PAPER_BEDS, gammas: Sequence[float] = PAPER_GAMMAS,
                alpha: float = 1.0) -> Target:
    """The paper's eq. 1a (H0 above the take-off point) at each Γ of each bed.

    Parameters
    ----------
    base : mapping
        StatePoint parameters shared by the beds (D, f, g and the waveform set eq. 1a).
    beds : sequence of mapping
        The fields that tell each bed apart.
    gammas : sequence of float
    alpha : float
        Eq. 1a's α (the paper's best fit: 1).
    """
    points = []
    for bed in beds:
        sp = StatePoint.from_dict({**base, **bed})
        for gamma in gammas:
            t_f = float(theory.fermi_temperature_eq1a(gamma, sp.diameter, sp.frequency, sp.gravity, "takeoff",
                                                      alpha, sp.waveform))
            points.append(TargetPoint(tuple(sorted(bed.items())), float(gamma), t_f, 0.0))
    return Target("eq1a", f"eq. 1a, alpha = {alpha:g}, H0 above the take-off point", tuple(points))


def read_target_table(path: str | Path) -> Target:
    """A target from a CSV table: ``Gamma``, ``T_f [cm]``, ``T_f err [cm]`` and optional bed columns.

    Bed columns are named as StatePoint fields (``n_particles``, ``columns``, ``waveform`` …); other columns
    are ignored.

    Raises
    ------
    InputError
        The file cannot be read, lacks a column, holds a value that is not a positive number, or has fewer
        than two values of Γ.
    """
    import pandas as pd

    path = Path(path)
    try:
        table = pd.read_csv(path)
    except (OSError, ValueError) as err:
        raise InputError(path, f"cannot be read as a CSV table ({' '.join(str(err).split())})") from None
    if missing := [c for c in (GAMMA, T_F, T_F_ERR) if c not in table.columns]:
        raise InputError(path, f"has no column {missing[0]!r}; a target table needs {GAMMA!r}, {T_F!r} and {T_F_ERR!r}")
    fields = {f.name for f in dataclasses.fields(StatePoint)} - _NOT_BED
    bed_columns = sorted(c for c in table.columns if c in fields)
    if ignored := [c for c in table.columns if c not in fields and c not in (GAMMA, T_F, T_F_ERR)]:
        log.info("target %s: columns %s are not StatePoint fields; ignored", path, ", ".join(map(str, ignored)))
    values = table[[GAMMA, T_F, T_F_ERR]].apply(pd.to_numeric, errors="coerce")
    bad = ~np.isfinite(values.to_numpy(dtype=float)).all(axis=1) | (values[GAMMA] <= 0) | (values[T_F] <= 0) | (
        values[T_F_ERR] < 0)
    if bad.any():
        row = int(np.flatnonzero(bad.to_numpy())[0])
        raise InputError(path, f"row {row + 1}: Γ and T_f must be positive numbers and the error ≥ 0")
    if values[GAMMA].nunique() < 2:
        raise InputError(path, f"has {values[GAMMA].nunique()} value of Γ; a calibration needs at least two")
    keys = [(tuple(table[c].iloc[i] for c in bed_columns), values[GAMMA].iloc[i]) for i in range(len(table))]
    if len(set(keys)) < len(keys):
        row = next(i for i, k in enumerate(keys) if k in keys[:i])
        raise InputError(path, f"row {row + 1}: the bed and Γ of an earlier row again (one row per bed and Γ)")
    points = tuple(TargetPoint(tuple(sorted((c, _plain(table[c].iloc[i])) for c in bed_columns)),
                               float(values[GAMMA].iloc[i]), float(values[T_F].iloc[i]), float(values[T_F_ERR].iloc[i]))
                   for i in range(len(table)))
    return Target(path.stem, str(path), points)


def _plain(value):
    """A table cell as a plain Python value (numpy scalars → int/float/str)."""
    return value.item() if hasattr(value, "item") else value
