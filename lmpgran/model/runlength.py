"""How long a run goes.

Its fixed length, or for a run that converges, the length it may reach and whether a finished run already gives what a
StatePoint asks for (run layer; no analysis here).
"""

from __future__ import annotations

from lmpgran.model.params import StatePoint
from lmpgran.model.validation import is_integer


def rendered_length(sp: StatePoint) -> StatePoint:
    """The StatePoint whose input a run executes.

    Itself, or for a run that converges, the same run at ``max_cycles`` (executed up to the block where it converges).
    """
    return sp.at_length(sp.max_cycles) if sp.converges else sp


def satisfies(manifest, sp) -> bool:
    """Whether a finished run's manifest (a :class:`lmpgran.io.manifest.Manifest`, or None) is all ``sp`` asks for.

    its length, or for a run that converges, an error at or below the target or ``max_cycles`` reached.
    """
    if manifest is None or not sp.converges:
        return True
    done = manifest.convergence
    if not done:
        return False  # a fixed-length run, asked now to converge: run it (again) as one
    return done["relative_error"] <= sp.target_error or done["cycles_run"] >= sp.max_cycles


def sampling_blocks(sp, manifest=None) -> int:
    """Blocks averaged by a run: ``sp.n_blocks``, or for a run that converges, those it ran (its manifest)."""
    done = getattr(manifest, "convergence", None)
    if sp.converges and done:
        return int(done["blocks"])
    return sp.n_blocks


def finished_blocks(sp, manifest) -> int:
    """Blocks a finished run's outputs hold.

    Those its manifest records (``vibration.blocks``), else :func:`sampling_blocks`.

    What a folder says of itself, for checks made without the StatePoint the run was asked for: the
    StatePoint a folder keeps has no run controls (``target_error``), so a run that converged after
    more blocks than its ``cycles`` would otherwise look as if its outputs held too many.
    """
    vibration = getattr(manifest, "vibration", None)
    recorded = vibration.get("blocks") if isinstance(vibration, dict) else None
    if recorded is None:
        return sampling_blocks(sp, manifest)
    if not is_integer(recorded) or recorded < 0:
        raise ValueError(f"manifest: vibration.blocks = {recorded!r} is not a number of blocks")
    return recorded
