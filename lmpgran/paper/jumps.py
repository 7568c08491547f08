"""The single-ball jump table of the docs, drawn from the ``jump_heights.csv`` the report's eq. 1b uses.

The jumps run at :data:`lmpgran.paper.study.JUMP_SETTINGS`; their table (:func:`lmpgran.driver.jump.table`) is
written beside the report, and :func:`jump_markdown` turns it into the Markdown table of ``docs/paper.md``.
"""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

from lmpgran.driver.jump import H0_CYCLE_MEAN, H0_CYCLE_MEAN_ERR, H0_MAX

#: The rows of the docs' table per waveform: label → how a cell is written from a row of the jump table.
_ROWS = (
    ("largest apex (the paper's h̄0)", lambda r: f"{r[H0_MAX]:.3g}"),
    ("mean of each cycle's highest apex", lambda r: f"{r[H0_CYCLE_MEAN]:.3g}" + _error(r)),
    ("inelastic ball", lambda r: f"{r['H0 inelastic max above mean [cm]']:.3g}"),
)


def _error(row) -> str:
    """`` ± error`` of the mean cycle apex.

    ``(periodic)`` where every cycle's apex is the same (an error at rounding level); nothing where there were too few
    cycles.
    """
    error, value = row[H0_CYCLE_MEAN_ERR], row[H0_CYCLE_MEAN]
    if math.isnan(error):
        return ""
    return " (periodic)" if error <= 1e-9 * abs(value) else f" ± {error:.1g}"


def jump_markdown(table: pd.DataFrame) -> str:
    """The jump heights (cm above the floor's mean) as a Markdown table: a column per Γ, three rows per waveform.

    Parameters
    ----------
    table : pandas.DataFrame
        :func:`lmpgran.driver.jump.table` (or its CSV read back), one row per (waveform, Γ).
    """
    gammas = sorted(table["Gamma"].unique())
    lines = ["| Γ | " + " | ".join(f"{g:g}" for g in gammas) + " |", "|---|" + "---|" * len(gammas)]
    for waveform, rows in table.groupby("waveform", sort=True):
        by_gamma = {g: r for _, r in rows.iterrows() for g in [r["Gamma"]]}
        for label, cell in _ROWS:
            cells = [cell(by_gamma[g]) if g in by_gamma else "–" for g in gammas]
            lines.append(f"| {waveform}, {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def read_jump_markdown(csv: str | Path) -> str:
    """:func:`jump_markdown` of a committed ``jump_heights.csv``."""
    return jump_markdown(pd.read_csv(csv))
