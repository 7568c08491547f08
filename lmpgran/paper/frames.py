"""The centre of mass in the bed's own frames.

C = Δz/T_f² and K = ⟨(Δz)²⟩/T_f³ from each, and the check ⟨(Δz)²⟩·μ0 = T_f²·dΔz/dT_f.

Three frames (:data:`FRAMES`): the floor's mean position (the paper's, and the report's other tables), the bed's
lowest particle, and the floor's mean at phase 0 of each cycle (stroboscopic).  With Δz = C·T_f² and
⟨(Δz)²⟩ = K·T_f³, the check reads μ0·K = 2C (eqs. 2a and 2b satisfy it); :func:`frame_fits` gives μ0·K/(2C) per frame,
and :func:`pointwise_check` the ratio μ0·⟨(Δz)²⟩/(T_f²·dΔz/dT_f) at each point without assuming those laws.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pandas as pd

from lmpgran.analysis import observables
from lmpgran.paper.study import GAMMA_SETS

#: Frame name → (Δz column, ⟨(Δz)²⟩ column), each with its error column beside it (``… err …``).
FRAMES = {
    "floor mean": ("dz [cm]", "dz2 [cm2]"),
    "lowest particle": ("dz lowest [cm]", "dz2 lowest [cm2]"),
    "stroboscopic, phase 0": ("dz strobe [cm]", "dz2 strobe [cm2]"),
}


def _error(column: str) -> str:
    name, _, unit = column.partition(" [")
    return f"{name} err [{unit}"


def frame_fits(table: pd.DataFrame, mu0: float) -> dict[str, dict]:
    """Per frame the table carries.

    ``C`` and ``K`` (LineFits through the origin, 1/cm) and ``check`` (μ0·K/(2C), its error), from a Γ sweep's per-point
    table (lengths in cm).
    """
    out = {}
    for frame, (dz, dz2) in FRAMES.items():
        if not {dz, dz2, "T_f [cm]"} <= set(table) or table[dz].isna().all():
            continue
        t = table.dropna(subset=["T_f [cm]", dz, dz2])
        try:
            c = observables.slope_through_origin(t["T_f [cm]"] ** 2, t[dz], t[_error(dz)])
            k = observables.slope_through_origin(t["T_f [cm]"] ** 3, t[dz2], t[_error(dz2)])
        except ValueError:
            continue
        out[frame] = {"C": c, "K": k, "check": observables.temperature_check(c, k, mu0)}
    return out


def pointwise_check(table: pd.DataFrame, mu0: float, frame: str = "floor mean") -> np.ndarray:
    """μ0·⟨(Δz)²⟩ / (T_f²·dΔz/dT_f) at each point of a Γ sweep, in order of T_f.

    dΔz/dT_f is taken by second-order finite differences over the sweep's points (:func:`numpy.gradient`).
    The array is empty with fewer than 3 points or without such a frame.
    """
    dz, dz2 = FRAMES[frame]
    if not {dz, dz2, "T_f [cm]"} <= set(table):
        return np.empty(0)
    t = table.dropna(subset=["T_f [cm]", dz, dz2]).sort_values("T_f [cm]")
    if len(t) < 3 or t["T_f [cm]"].duplicated().any():
        return np.empty(0)
    t_f = t["T_f [cm]"].to_numpy(dtype=float)
    slope = np.gradient(t[dz].to_numpy(dtype=float), t_f, edge_order=2)
    return mu0 * t[dz2].to_numpy(dtype=float) / (t_f**2 * slope)


def frames_context(tables: Mapping[str, tuple[pd.DataFrame, list]]) -> dict:
    """``frame_rows``.

    Per Γ sweep and frame, C and K [95 %], μ0·K/(2C) ± error, and the pointwise ratio's median (range) (empty without
    the own frames' columns).
    """
    rows = []
    for stem in GAMMA_SETS:
        if stem not in tables:
            continue
        table, analyses = tables[stem]
        mu0 = analyses[0].statepoint.mu0
        for frame, fit in frame_fits(table, mu0).items():
            c, k, (ratio, error) = fit["C"], fit["K"], fit["check"]
            points = pointwise_check(table, mu0, frame)
            pointwise = (f"{np.median(points):.3g} ({points.min():.3g} … {points.max():.3g})" if points.size else "–")
            rows.append([stem, frame, f"{c.slope:.3g} [{c.low:.3g}, {c.high:.3g}]",
                         f"{k.slope:.3g} [{k.low:.3g}, {k.high:.3g}]", f"{ratio:.3g} ± {error:.2g}", pointwise])
    has_own = any(row[1] != "floor mean" for row in rows)
    return {"frame_rows": rows if has_own else []}
