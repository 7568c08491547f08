"""The density-profile analysis on an MDAnalysis ``AtomGroup``, for any trajectory it reads.

:class:`DensityProfile` follows MDAnalysis's ``AnalysisBase`` conventions: parameters in
``__init__``, ``run(start, stop, step)`` returns the object, results in ``results``.  Heights
are measured along ``axis`` in MDAnalysis's coordinates: for LAMMPS dumps those are shifted
by the box origin (MDAnalysis subtracts ``xlo`` …), so a floor position must be given in the
same shifted frame; ``floor="lowest"`` needs no care.  Positions are MDAnalysis's float32.

Example
-------
>>> import MDAnalysis as mda
>>> u = mda.Universe("bed.data", "bed.dcd")
>>> dp = DensityProfile(u.atoms, axis="y", layer_width=0.2, columns=4, floor="lowest").run(start=100)
>>> dp.results.profile.occupancy
"""

from __future__ import annotations

import numpy as np
from MDAnalysis.analysis.base import AnalysisBase

from lmpgran.analysis import profiles

_AXIS_INDEX = {"x": 0, "y": 1, "z": 2}


class DensityProfile(AnalysisBase):
    """Occupancy per layer of an AtomGroup over a trajectory.

    Parameters
    ----------
    atomgroup : MDAnalysis.AtomGroup
        The particles (e.g. ``u.atoms``); the group may be an updating selection.
    axis : {"x", "y", "z"}
        The vertical axis.
    layer_width : float
        D, in MDAnalysis length units (Å for most formats; LAMMPS dumps keep theirs).
    columns : int
        Ω (occupancy = count / Ω).
    floor : float, "lowest" or lmpgran.analysis.profiles.FloorSeries
        Height reference (see :func:`lmpgran.analysis.profiles.heights_above`); a series is looked up
        by the timestep MDAnalysis reports (``ts.data["step"]``), else by the frame index.
    samples_per_block, blocks : int or None
        Block averaging (see :meth:`lmpgran.analysis.profiles.LayerCounter.profile`).
    floor_top : float
        Highest floor position above the reference (fits leave lower layers out).

    Attributes
    ----------
    results.profile : lmpgran.analysis.profiles.Profile
    results.frames_used : int
    """

    def __init__(self, atomgroup, axis="z", layer_width=1.0, columns=1, floor="lowest", samples_per_block=None,
                 blocks=None, floor_top=0.0, **kwargs):
        super().__init__(atomgroup.universe.trajectory, **kwargs)
        if axis not in _AXIS_INDEX:
            raise ValueError(f"axis = {axis!r}: must be x, y or z")
        self._ag = atomgroup
        self._axis = _AXIS_INDEX[axis]
        self._layer_width = float(layer_width)
        self._columns = int(columns)
        self._floor = floor
        self._samples_per_block, self._blocks, self._floor_top = samples_per_block, blocks, float(floor_top)

    def _prepare(self):
        self._counter = profiles.LayerCounter(self._layer_width)

    def _single_frame(self):
        z = self._ag.positions[:, self._axis].astype(np.float64)
        if not np.isfinite(z).all():  # before the floor: one nan would make every height nan
            raise ValueError(f"frame {self._ts.frame}: {np.count_nonzero(~np.isfinite(z))} of {z.size} particles have "
                             f"a {'xyz'[self._axis]} position that is not finite (nan or inf)")
        step = self._ts.data.get("step", self._ts.frame)
        self._counter.add(profiles.heights_above(z, self._floor, self._layer_width, step))

    def _conclude(self):
        reference = self._floor if isinstance(self._floor, str) else "floor"
        self.results.profile = self._counter.profile(self._columns, self._samples_per_block, self._blocks,
                                                     reference, self._floor_top)
        self.results.frames_used = self._counter.n_samples
