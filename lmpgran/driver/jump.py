"""Single-ball MD: one disc on the vibrating floor, its jump heights h̄0(Γ) for eq. 1b.

The ball is the bed of the same StatePoint with N = Ω = 1 (the same contact model, floor
motion and walls), sampled every 10 steps (about 400 samples per cycle) so that each flight's
apex is resolved.  A flight is a run of samples in which the ball's lowest point is above the
floor surface; its apex is measured above the floor's mean position (the reference of the
closed form ``H0 = (Γ² + 1)/2`` of a sine plate) and above the height it left the floor at.

Two h̄0 are reported: the largest apex of the run (the paper's maximum, ``h0 max above mean [cm]``), which grows
with the run's length on a chaotic bouncing ball, and the mean over the run's stationary cycles (after the
transient) of each cycle's highest apex (``h0 mean cycle apex above mean [cm]``), with its error between cycles by
blocking (:func:`lmpgran.analysis.observables.blocking`), which does not.

``python -m lmpgran jump`` runs a grid of Γ for sine and triangle floors as a sweep (resumable,
in parallel, like any sweep) and writes ``jump_heights.csv`` beside it, with the closed forms
and the integrated jump of a completely inelastic ball (:mod:`lmpgran.model.theory`) for comparison.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lmpgran.analysis import observables, profiles
from lmpgran.driver import sweep
from lmpgran.model import theory

#: The single-ball StatePoint: one disc in one column, finely sampled.
JUMP_BASE = {"n_particles": 1, "columns": 1, "sample_every": 10, "cycles": 200, "transient_cycles": 20,
             "block_cycles": 20}
#: Default grid: the paper's Γ range.
DEFAULT_GAMMAS = (1.2, 1.6, 2.0, 2.4, 2.8, 3.2, 3.6, 4.0)
#: The two h̄0 of the table: the run's largest apex (the paper's), and the mean of each cycle's highest apex.
H0_MAX = "h0 max above mean [cm]"
H0_CYCLE_MEAN = "h0 mean cycle apex above mean [cm]"
H0_CYCLE_MEAN_ERR = "h0 mean cycle apex err [cm]"

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class JumpHeights:
    """Measured flights of one single-ball run.

    Attributes
    ----------
    gamma : float
    waveform : str
    max_above_mean, mean_above_mean : float
        Largest and mean apex of the ball's lowest point above the floor's mean position, cm.
    max_rise, mean_rise : float
        Largest and mean rise of the apex above the take-off height, cm.
    flights : int
        Flights counted.
    flights_per_cycle : float
    cycle_apex_mean, cycle_apex_error : float
        Mean over the stationary cycles of each cycle's highest apex above the floor's mean (cm), and its error
        between cycles by blocking (:func:`cycle_apex_mean`; NaN with fewer than 8 cycles with an apex).
    cycles_with_apex : int
        Stationary cycles in which a complete flight peaked.
    """

    gamma: float
    waveform: str
    max_above_mean: float
    mean_above_mean: float
    max_rise: float
    mean_rise: float
    flights: int
    flights_per_cycle: float
    cycle_apex_mean: float = float("nan")
    cycle_apex_error: float = float("nan")
    cycles_with_apex: int = 0


def jump_spec(gammas=DEFAULT_GAMMAS, waveforms=("sine", "triangle"), base=None, name="jump"):
    """The sweep of single-ball runs: ``JUMP_BASE`` (updated by ``base``) over Γ and waveform."""
    values = {**JUMP_BASE, **(base or {})}
    values.pop("gamma", None)
    values.pop("waveform", None)
    return sweep.SweepSpec(name, values, {"waveform": list(waveforms), "gamma": [float(g) for g in gammas]})


def flights(gap, height, min_samples=3):
    """Apexes of the flights in a sampled series.

    Parameters
    ----------
    gap : ndarray, shape (n,)
        Ball's lowest point above the floor surface (cm); > 0 in flight.
    height : ndarray, shape (n,)
        Ball's lowest point above the reference (cm).
    min_samples : int
        Shorter runs of samples above the floor are contact chatter, not flights.

    Returns
    -------
    (apex, rise) : ndarrays, shape (n_flights,)
        Apex height above the reference and rise above the take-off height, of every
        complete flight (one that begins and ends inside the series).
    """
    starts, ends = _flight_bounds(gap, min_samples)
    apex = np.array([height[a:b].max() for a, b in zip(starts, ends)])
    takeoff = height[starts - 1] if starts.size else np.empty(0)
    return apex, apex - takeoff


def _flight_bounds(gap, min_samples=3):
    """First and one-past-last sample of each complete flight (arrays of int, shape (n_flights,))."""
    flying = np.concatenate([[False], gap > 0.0, [False]])
    edges = np.flatnonzero(np.diff(flying.astype(np.int8)))
    starts, ends = edges[::2], edges[1::2]  # flight k: samples starts[k] … ends[k] − 1
    keep = (ends - starts >= min_samples) & (starts > 0) & (ends < gap.size)
    return starts[keep], ends[keep]


def cycle_apexes(gap, height, steps, steps_per_cycle, min_samples=3) -> np.ndarray:
    """The highest apex in each cycle, of the complete flights whose apex falls in it.

    Parameters
    ----------
    gap, height : ndarray, shape (n,)
        As for :func:`flights` (cm).
    steps : ndarray of int, shape (n,)
        Timestep of each sample.
    steps_per_cycle : int

    Returns
    -------
    ndarray, shape (n_cycles_with_apex,)
        Per cycle in time order (cycles where no flight peaked left out), cm above the reference.
    """
    starts, ends = _flight_bounds(gap, min_samples)
    if starts.size == 0:
        return np.empty(0)
    at = np.array([a + int(np.argmax(height[a:b])) for a, b in zip(starts, ends)])
    cycle = steps[at] // steps_per_cycle
    order = np.lexsort((height[at], cycle))  # by cycle, then apex: the last of each cycle is its highest
    last = np.flatnonzero(np.diff(np.append(cycle[order], np.iinfo(np.int64).max)) != 0)
    return height[at][order][last]


def cycle_apex_mean(apexes) -> tuple[float, float]:
    """Mean of the cycles' highest apexes and its error by blocking (cm).

    Blocking levels need ``MIN_BLOCKS`` blocks where there are ``2·MIN_BLOCKS`` values, else a quarter of the values
    (a long flight of a lively ball spans several cycles, so a short run has few apexes); NaN error below 8 values.
    """
    apexes = np.asarray(apexes, dtype=float)
    if apexes.size == 0:
        return float("nan"), float("nan")
    if apexes.size < 8:
        logger.warning("%d cycles with an apex: too few for a blocking error of their mean", apexes.size)
        return float(apexes.mean()), float("nan")
    estimate = observables.blocking(apexes, min_blocks=min(observables.MIN_BLOCKS, apexes.size // 4))
    return estimate.value, estimate.error


def measure(run_dir):
    """The flights of a finished single-ball run folder (its centre-of-mass samples)."""
    run_dir = Path(run_dir)
    sp = profiles.load_statepoint(run_dir)
    if sp.n_particles != 1:
        raise ValueError(f"{run_dir}: n_particles = {sp.n_particles}: a jump run has one ball")
    com = profiles.load_com(run_dir)  # the ball's centre above the floor's mean, and the floor
    height = com.z - sp.radius
    gap = height + sp.floor_mean - com.floor
    apex, rise = flights(gap, height)
    steps = com.steps
    cycles = (steps[-1] - steps[0]) / sp.steps_per_cycle if steps.size > 1 else 0.0
    if apex.size == 0:
        return JumpHeights(sp.gamma, sp.waveform, 0.0, 0.0, 0.0, 0.0, 0, 0.0)
    per_cycle = cycle_apexes(gap, height, steps, sp.steps_per_cycle)
    mean, error = cycle_apex_mean(per_cycle)
    return JumpHeights(sp.gamma, sp.waveform, float(apex.max()), float(apex.mean()), float(rise.max()),
                       float(rise.mean()), int(apex.size), apex.size / cycles if cycles else 0.0, mean, error,
                       int(per_cycle.size))


def table(run_dirs):
    """Measured jump heights against the closed forms and the integrated inelastic ball, in cm.

    Returns
    -------
    pandas.DataFrame
        One row per run, sorted by waveform and Γ, units in the column names.
    """
    import pandas as pd

    rows = []
    for run_dir in run_dirs:
        m = measure(run_dir)
        sp = profiles.load_statepoint(run_dir)
        unit = sp.gravity / sp.omega**2  # g/ω² in cm
        exact = theory.integrated_jump(m.gamma, m.waveform)
        rows.append({
            "waveform": m.waveform,
            "Gamma": m.gamma,
            H0_MAX: m.max_above_mean,
            H0_CYCLE_MEAN: m.cycle_apex_mean,
            H0_CYCLE_MEAN_ERR: m.cycle_apex_error,
            "cycles with an apex": m.cycles_with_apex,
            "h0 mean above mean [cm]": m.mean_above_mean,
            "rise max [cm]": m.max_rise,
            "rise mean [cm]": m.mean_rise,
            "flights": m.flights,
            "flights/cycle": m.flights_per_cycle,
            "H0 closed plate-mean [cm]": unit * theory.jump_height(m.gamma, "plate_mean", m.waveform),
            "H0 closed takeoff [cm]": unit * theory.jump_height(m.gamma, "takeoff", m.waveform),
            "H0 inelastic max above mean [cm]": unit * exact.max_above_mean,
            "H0 inelastic mean above mean [cm]": unit * exact.mean_above_mean,
            "run_id": sp.run_id,
        })
    return pd.DataFrame(rows).sort_values(["waveform", "Gamma"]).reset_index(drop=True)
