"""Ensembles of replicas: one row per state point from the rows of its independent runs.

Replicas of a state point are runs that differ only in their ``replica`` index (hence in their
random seeds): independent realizations of the same physics.  For every observable Q with a
within-run error (``T_f``, ``mu``, ``rho_c``, ``z``, ``dz``, ``dz2``) the ensemble row holds

``Q``                the mean over the K replicas;
``Q err``            the standard error of that mean *between replicas*, s_K/√K (s_K the
                     standard deviation of the K values, ddof = 1) when K ≥ 2; with K = 1 the
                     run's own (within-run) error;
``Q err within``     the mean of the replicas' within-run errors;
``Q err ratio``      s_K / (mean within-run error): ≈ 1 where one run's error bar is honest,
                     above 1 where it understates the seed-to-seed scatter (NaN for K = 1);

and ``replicas`` = K.  Other numeric columns (fit quality, parameters) are averaged; text
columns are the first replica's; a flag (``ceiling-bound``, ``drifting``) is set when any replica's is, and a
fit's flags (``Fermi flags``) are those of any replica.  With K = 1 the rows are the runs' rows, plus these columns.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

#: Observables aggregated over replicas: (value column, within-run error column).
OBSERVABLES = (
    ("T_f [cm]", "T_f err [cm]"),
    ("mu [cm]", "mu err [cm]"),
    ("rho_c", "rho_c err"),
    ("z [cm]", "z err [cm]"),
    ("dz [cm]", "dz err [cm]"),
    ("dz2 [cm2]", "dz2 err [cm2]"),
    ("dz lowest [cm]", "dz lowest err [cm]"),
    ("dz2 lowest [cm2]", "dz2 lowest err [cm2]"),
    ("dz strobe [cm]", "dz strobe err [cm]"),
    ("dz2 strobe [cm2]", "dz2 strobe err [cm2]"),
    ("T_kin x [cm]", "T_kin x err [cm]"),
    ("T_kin y [cm]", "T_kin y err [cm]"),
    ("T_kin z [cm]", "T_kin z err [cm]"),
    ("T_kin z/x", "T_kin z/x err"),
)
#: Column naming the state point a replica belongs to.
POINT = "point_id"
#: Per-run columns that mean nothing for a whole ensemble (they stay in the per-replica table).
PER_RUN = ("replica", "seed")


def count_range(values) -> str:
    """``"4"`` or ``"3–5"``: the range of a column of counts such as ``replicas`` (``"?"`` if it is empty)."""
    values = pd.Series(values).dropna().astype(int)
    if values.empty:
        return "?"
    lo, hi = values.min(), values.max()
    return f"{lo}" if lo == hi else f"{lo}–{hi}"


def within_column(error_column: str) -> str:
    """``"T_f err [cm]"`` → ``"T_f err within [cm]"``; ``"rho_c err"`` → ``"rho_c err within"``."""
    name, _, unit = error_column.partition(" [")
    return f"{name} within [{unit}" if unit else f"{name} within"


def ratio_column(error_column: str) -> str:
    """``"T_f err [cm]"`` → ``"T_f err ratio"`` (a pure number)."""
    return f"{error_column.partition(' [')[0]} ratio"


def between_replicas(values, within_errors):
    """Mean, between-replica standard error, mean within-run error and their ratio of K values.

    Parameters
    ----------
    values : array_like, shape (K,)
        One value per replica (NaN where a replica has none: left out).
    within_errors : array_like, shape (K,)
        Each replica's within-run error.

    Returns
    -------
    dict
        ``mean``, ``error`` (s_K/√K for K ≥ 2, else the within-run error), ``within``, ``ratio``
        (s_K over the mean within-run error, NaN for K < 2) and ``n`` (K used).
    """
    v, e = np.asarray(values, dtype=float), np.asarray(within_errors, dtype=float)
    ok = np.isfinite(v)
    v, e = v[ok], e[ok]
    n = int(v.size)
    if n == 0:
        return {"mean": np.nan, "error": np.nan, "within": np.nan, "ratio": np.nan, "n": 0}
    within = float(np.nanmean(e)) if np.isfinite(e).any() else np.nan
    if n == 1:
        return {"mean": float(v[0]), "error": within, "within": within, "ratio": np.nan, "n": 1}
    spread = float(v.std(ddof=1))
    ratio = spread / within if within and np.isfinite(within) and within > 0 else np.nan
    return {"mean": float(v.mean()), "error": spread / np.sqrt(n), "within": within, "ratio": ratio, "n": n}


def aggregate(replica_rows: pd.DataFrame) -> pd.DataFrame:
    """One row per state point (column :data:`POINT`) from per-replica rows; see the module docstring.

    Parameters
    ----------
    replica_rows : pandas.DataFrame
        One row per run, with a :data:`POINT` column (rows without one are their own point).

    Returns
    -------
    pandas.DataFrame
        In the order the points first appear.
    """
    if replica_rows.empty:
        return replica_rows.copy()
    rows = replica_rows.copy()
    if POINT not in rows:
        rows[POINT] = rows.get("run_id", pd.Series(range(len(rows)), index=rows.index)).astype(str)
    out = []
    for _point, group in rows.groupby(POINT, sort=False):
        out.append(_ensemble_row(group))
    return pd.DataFrame(out)


def _ensemble_row(group: pd.DataFrame) -> dict:
    first = group.iloc[0]
    row = {}
    for column in group.columns:
        values = group[column]
        if column in PER_RUN and len(group) > 1:
            continue
        if pd.api.types.is_bool_dtype(values):
            row[column] = bool(values.any())  # a flag of any replica flags the point
        elif pd.api.types.is_numeric_dtype(values):
            row[column] = float(values.mean()) if values.notna().any() else np.nan
        elif column.endswith(" flags"):  # a fit's flags: those of any replica
            row[column] = "; ".join(dict.fromkeys(f for v in values.dropna() for f in str(v).split("; ") if f))
        else:
            row[column] = first[column]
    fitted = group["T_f [cm]"].notna().sum() if "T_f [cm]" in group else 0
    row["replicas"] = int(fitted) if fitted else len(group)
    for value_col, error_col in OBSERVABLES:
        if value_col not in group:
            continue
        errors = group[error_col] if error_col in group else pd.Series(np.nan, index=group.index)
        stats = between_replicas(group[value_col].to_numpy(), errors.to_numpy())
        row[value_col] = stats["mean"]
        row[error_col] = stats["error"]
        row[within_column(error_col)] = stats["within"]
        row[ratio_column(error_col)] = stats["ratio"]
    if len(group) > 1 and "run_id" in group:
        row["run_id"] = " ".join(group["run_id"].astype(str))
    return row
