"""What the readers return: :class:`Frame` (one snapshot) and its :class:`Box`, and lab positions.

A frame keeps the dump's columns as they were written; :meth:`Frame.positions` turns
whichever coordinates the dump has (``x``, scaled ``xs``, unwrapped ``xu``, ``xsu``, image
flags ``ix``) into lab coordinates.  Lengths are in the dump's own units (``ITEM: UNITS``).
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from .columns import AXES


@dataclass(frozen=True)
class Box:
    """The simulation box of a frame.

    Attributes
    ----------
    bounds : ndarray of float64, shape (3, 2)
        ``lo, hi`` per axis as written in the dump.  For a triclinic box these are the
        bounding box (``xlo_bound`` …); :attr:`lo` and :attr:`hi` give the box itself.
    tilt : ndarray of float64, shape (3,)
        Tilt factors ``xy, xz, yz`` (zeros for an orthogonal box).
    boundary : tuple of str or None
        Boundary flags per axis as written (``"pp"``, ``"fm"`` …), None when the dump has none.
    triclinic : bool
        True for a tilted box (restricted or general).
    vectors : ndarray of float64, shape (3, 3) or None
        Edge vectors **a**, **b**, **c** as rows, for a general-triclinic dump
        (``ITEM: BOX BOUNDS abc origin``); None otherwise.
    origin : ndarray of float64, shape (3,) or None
        Origin of a general-triclinic box.

    All lengths are in the dump's units.  The arrays are made read-only: a box is a frozen
    value, shared by the frames that have it.
    """

    bounds: np.ndarray
    tilt: np.ndarray
    boundary: tuple | None = None
    triclinic: bool = False
    vectors: np.ndarray | None = None
    origin: np.ndarray | None = None

    def __post_init__(self):
        for array in (self.bounds, self.tilt, self.vectors, self.origin):
            if isinstance(array, np.ndarray):
                array.setflags(write=False)

    @property
    def lo(self) -> np.ndarray:
        """Box origin, shape (3,): ``xlo, ylo, zlo`` of the (restricted) box."""
        if self.vectors is not None and self.origin is not None:
            return self.origin
        if not self.triclinic:
            return self.bounds[:, 0]
        xy, xz, yz = self.tilt
        return np.array([self.bounds[0, 0] - min(0.0, xy, xz, xy + xz),
                         self.bounds[1, 0] - min(0.0, yz), self.bounds[2, 0]])

    @property
    def hi(self) -> np.ndarray:
        """``xhi, yhi, zhi`` of the restricted box, shape (3,)."""
        if not self.triclinic:
            return self.bounds[:, 1]
        xy, xz, yz = self.tilt
        return np.array([self.bounds[0, 1] - max(0.0, xy, xz, xy + xz),
                         self.bounds[1, 1] - max(0.0, yz), self.bounds[2, 1]])

    @property
    def matrix(self) -> np.ndarray:
        """Edge vectors **a**, **b**, **c** as rows, shape (3, 3); lab = lo + scaled @ matrix."""
        if self.vectors is not None:
            return self.vectors
        lx, ly, lz = self.hi - self.lo
        xy, xz, yz = self.tilt
        return np.array([[lx, 0.0, 0.0], [xy, ly, 0.0], [xz, yz, lz]])

    @property
    def periodic(self) -> np.ndarray:
        """Whether each axis is periodic, shape (3,) of bool (False when flags are absent)."""
        if self.boundary is None:
            return np.zeros(3, dtype=bool)
        return np.array([flags == "pp" for flags in self.boundary])


@dataclass(frozen=True)
class Frame:
    """One snapshot of a dump.

    Attributes
    ----------
    step : int
        Timestep.
    time : float or None
        Simulated time from ``ITEM: TIME`` (None when the dump has none).
    box : Box
    columns : mapping of str to ndarray, each shape (n_atoms,)
        Per-atom values by the dump's column names, float64 or int64, or str for columns of
        words (``element``, ``typelabel``), read-only (a frame is a frozen value;
        ``np.array(frame["x"])`` gives a copy to change).  When the dump has
        ``x``, ``y`` (and ``z``), those columns are views of :meth:`positions`.  A read-only
        mapping (a ``MappingProxyType``, or for the frames of a text run a mapping that cuts
        each column out of the run's arrays when it is asked for: ``frame["id"]`` is then a
        new view, of the same memory, at each access).
    units : str or None
        LAMMPS unit style from ``ITEM: UNITS`` (it is written once, so later frames of
        the same file carry it too).
    source : str
        File the frame came from.
    index : int
        0-based position of the frame in its file.
    """

    step: int
    time: float | None
    box: Box
    columns: MappingProxyType
    units: str | None = None
    source: str = ""
    index: int = 0
    n_atoms: int = 0
    lab: np.ndarray | None = field(default=None, repr=False, compare=False)  # positions() precomputed, (n, d)

    def __getitem__(self, name):
        return self.columns[name]

    def __contains__(self, name):
        return name in self.columns

    @property
    def names(self) -> tuple:
        """Column names in dump order."""
        return tuple(self.columns)

    @property
    def axes(self) -> tuple:
        """Axes (among x, y, z) for which the frame has a coordinate column."""
        return _axes(tuple(self.columns))

    def positions(self, unwrap: bool = False) -> np.ndarray:
        """Lab coordinates, shape (n_atoms, len(axes)), float64, not shifted by the box origin.

        The array may be the frame's own, read-only (when the dump's columns already hold the
        positions asked for: then ``x``, ``y``, ``z`` are its columns); ``np.array(frame.positions())``
        gives a copy to change.

        Parameters
        ----------
        unwrap : bool
            False: positions inside the periodic box (``x``; else ``xs`` scaled; else
            ``xu``/``xsu`` wrapped back along periodic axes).  True: unwrapped positions
            (``xu``; else ``xsu``; else ``x``/``xs`` plus image flags times the box edges;
            without image flags, ``x`` as it is).

        Raises
        ------
        ValueError
            If the frame has no coordinate column.
        """
        if not unwrap and self.lab is not None:
            return self.lab
        return _lab_positions(self, unwrap)

    def position(self, axis: str, unwrap: bool = False) -> np.ndarray:
        """Lab coordinate along one axis (``"x"``, ``"y"`` or ``"z"``), shape (n_atoms,).

        Returns the dump's own column, without arithmetic, when it already holds what is
        asked for (``x`` for wrapped, ``xu`` for unwrapped positions).
        """
        axes = self.axes
        if axis not in axes:
            raise ValueError(f"axis = {axis!r}: the dump has coordinates for {', '.join(axes) or 'no axis'}")
        plain = _plain_columns(tuple(self.columns), unwrap)
        if plain:
            return self.columns[plain[axes.index(axis)]]
        return self.positions(unwrap)[:, axes.index(axis)]


class _RowColumns(Mapping):
    """The columns of one frame of a run of text frames: row ``index`` of the run's (frames, atoms) arrays.

    A view is cut when a column is asked for, not when the frame is made: a frame of 100 atoms
    costs a tenth of a microsecond here against about one for a dict of its views.  Made by
    :func:`_row_columns`; read-only like the arrays it cuts.
    """

    __slots__ = ("_index", "_rows")
    _rows: Mapping[str, np.ndarray]
    _index: int

    def __getitem__(self, name):
        return self._rows[name][self._index]

    def __contains__(self, name):
        return name in self._rows

    def __iter__(self):
        return iter(self._rows)

    def __len__(self):
        return len(self._rows)

    def __eq__(self, other):
        if isinstance(other, _RowColumns) and other._rows is self._rows:
            return other._index == self._index
        return Mapping.__eq__(self, other)

    __hash__ = None  # type: ignore[assignment]  # (a mapping compared by content is not hashable)

    def __repr__(self):
        return f"<columns {', '.join(self._rows)} of frame {self._index} of a run>"


def _row_columns(rows, index):
    """The :class:`_RowColumns` of row ``index`` of ``rows`` (column name → array of shape (frames, atoms))."""
    columns = object.__new__(_RowColumns)
    columns._rows, columns._index = rows, index
    return columns


def _new_frame(step, time, box, columns, units, source, index, n_atoms, lab):
    """``Frame(...)`` without the frozen dataclass's one ``object.__setattr__`` per field.

    The readers make one Frame per dump frame; for 100-atom frames its construction is a
    tenth of the reading time, and this halves it.  A test checks that it sets exactly the
    dataclass's fields.
    """
    frame = object.__new__(Frame)
    frame.__dict__.update(step=step, time=time, box=box, columns=columns, units=units, source=source, index=index,
                          n_atoms=n_atoms, lab=lab)
    return frame


# --------------------------------------------------------------------------- coordinates


@functools.lru_cache(maxsize=64)
def _axes(names):
    return tuple(a for a in AXES if any(k in names for k in (a, a + "s", a + "u", a + "su")))


@functools.lru_cache(maxsize=256)
def _plain_columns(names, unwrap):
    """The columns that already hold the positions asked for, or None when arithmetic is needed."""
    axes = _axes(names)
    if unwrap and all(a + "u" in names for a in axes):
        return tuple(a + "u" for a in axes)
    if all(a in names for a in axes) and (not unwrap or not any(f"i{a}" in names for a in AXES)):
        return axes
    return None


def _lab_positions(frame, unwrap):
    """Lab coordinates of a frame (see :meth:`Frame.positions`), shape (n_atoms, len(axes))."""
    cols, box = frame.columns, frame.box
    plain = _plain_columns(tuple(cols), unwrap)
    if plain:
        return np.column_stack([cols[c] for c in plain])  # the dump's own lab columns
    axes = frame.axes
    if not axes:
        raise ValueError(f"{frame.source}: frame at step {frame.step} has no x, xs, xu or xsu column")
    order = ("u", "su", "", "s") if unwrap else ("", "s", "u", "su")
    kinds = [next(k for k in order if a + k in cols) for a in axes]
    scaled = ["s" in k for k in kinds]
    if box.triclinic and any(scaled) and not all(scaled):
        raise ValueError(f"{frame.source}: step {frame.step}: a triclinic frame mixes scaled and lab coordinates")
    index = [AXES.index(a) for a in axes]
    parts = list(zip(axes, kinds, index))  # (axis, suffix of its column, its index in x, y, z)
    values = np.empty((frame.n_atoms, 3))
    values[:, :] = 0.0
    for a, k, i in parts:
        values[:, i] = cols[a + k]
    if any(scaled):
        values = _lab_from_scaled(values, parts, cols, box, unwrap)
    else:
        values = _lab_with_images(values, parts, cols, box, unwrap)
    return values[:, index]


def _lab_from_scaled(values, parts, cols, box, unwrap):
    """Scaled coordinates (columns of ``values``, shape (n_atoms, 3), the others lab) as lab coordinates.

    ``parts`` pairs each axis with the suffix of its column (``"s"``, ``"su"`` …) and its
    index; unwrapping adds the image flags, wrapping folds ``xsu`` back along periodic axes.
    """
    sub = np.zeros(3, dtype=bool)
    sub[[i for _, _, i in parts]] = ["s" in k for _, k, _ in parts]
    if unwrap:  # scaled + image flags
        for a, k, i in parts:
            if k == "s" and f"i{a}" in cols:
                values[:, i] += cols[f"i{a}"]
    elif any(k == "su" for _, k, _ in parts):  # wrap scaled unwrapped coordinates along periodic axes
        for _, k, i in parts:
            if k == "su" and box.periodic[i]:
                values[:, i] -= np.floor(values[:, i])
    lab = box.lo + values @ box.matrix
    return np.where(sub, lab, values)


def _lab_with_images(values, parts, cols, box, unwrap):
    """Lab coordinates ``values`` (shape (n_atoms, 3)) unwrapped by image flags or wrapped along periodic axes."""
    matrix = box.matrix
    images = np.zeros((len(values), 3))
    if unwrap:
        for a, k, i in parts:
            if k == "" and f"i{a}" in cols:
                images[:, i] = cols[f"i{a}"]
    elif any(k == "u" for _, k, _ in parts):  # wrap unwrapped lab coordinates along periodic axes
        fractional = (values - box.lo) @ np.linalg.inv(matrix)
        for _, k, i in parts:
            if k == "u" and box.periodic[i]:
                images[:, i] = -np.floor(fractional[:, i])
    if images.any():
        values = values + images @ matrix
    return values
