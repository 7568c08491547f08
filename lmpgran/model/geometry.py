"""The shape of a bed: its dimension and its lateral boundaries, as data the engines render.

Two variants, each a small frozen object looked up by the StatePoint's value (never an ``if``
spread over modules):

* a :class:`Space` per ``dimension``: 2 (discs in the x–y plane, height along LAMMPS's y, a thin
  periodic z) or 3 (spheres, height along LAMMPS's z, lateral x and y);
* a :class:`Lateral` per ``lateral``: ``"walls"`` (flat granular walls at both ends of each lateral
  axis, like the paper's bed) or ``"periodic"`` (periodic lateral boundaries, no side walls).

:func:`geometry` combines them with the StatePoint's sizes into a :class:`BedGeometry`: the box,
the sites of the starting lattice, the degeneracy Ω (sites per layer: ``columns`` in 2D,
``columns · columns_y`` in 3D), the axis names of the LAMMPS/LIGGGHTS input and of the analysis
(which calls the vertical *z* whatever the engine's axis).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: LAMMPS's axes, in order.
AXES = ("x", "y", "z")


@dataclass(frozen=True)
class Space:
    """What the dimension of a bed decides.

    Attributes
    ----------
    dimension : int
        2 or 3.
    vertical : str
        The engine's axis of height (gravity points down along it).
    lateral_axes : tuple of str
        The engine's axes across the bed (one per factor of Ω).
    particle : str
        ``"discs"`` or ``"spheres"`` (for texts).
    lattice : str
        LAMMPS's lattice style of the starting bed (``sq`` square, ``sc`` simple cubic).
    lattice_name : str
        The lattice in words.
    thin_axis : str or None
        The axis a 2D bed is flat in (periodic, one particle thick); None in 3D.
    """

    dimension: int
    vertical: str
    lateral_axes: tuple[str, ...]
    particle: str
    lattice: str
    lattice_name: str
    thin_axis: str | None

    @property
    def vertical_index(self) -> int:
        """1-based index of the vertical axis (LAMMPS's ``c_com[k]``)."""
        return AXES.index(self.vertical) + 1

    @property
    def moving_axes(self) -> tuple[str, ...]:
        """The engine's axes the particles move along (lateral ones, then the vertical)."""
        return (*self.lateral_axes, self.vertical)

    @property
    def components(self) -> tuple[tuple[str, str], ...]:
        """(analysis name, engine axis) of each velocity component: the vertical is ``z`` in the analysis.

        >>> SPACES[2].components
        (('x', 'x'), ('z', 'y'))
        """
        return (*((axis, axis) for axis in self.lateral_axes), ("z", self.vertical))

    @property
    def position_axes(self) -> tuple[str, ...]:
        """The moving axes in LAMMPS's order (``x y`` in 2D, ``x y z`` in 3D): the dumps' columns."""
        return tuple(axis for axis in AXES if axis in self.moving_axes)

    def along_vertical(self, value: str, other: str = "0") -> str:
        """Three words, ``value`` on the vertical axis and ``other`` on the others, as LAMMPS takes a vector or
        a region's ``move`` arguments.

        >>> SPACES[2].along_vertical("-1")
        '0 -1 0'
        >>> SPACES[3].along_vertical("v_floor", "NULL")
        'NULL NULL v_floor'
        """
        return " ".join(str(value) if axis == self.vertical else other for axis in AXES)


@dataclass(frozen=True)
class Lateral:
    """What the lateral boundaries of a bed decide.

    Attributes
    ----------
    name : str
        ``"walls"`` or ``"periodic"``.
    periodic : bool
        Whether the lateral axes are periodic (then there are no side walls).
    minimum_columns : int
        Fewest sites along a lateral axis: a periodic axis of one site would let a particle touch
        its own image.
    """

    name: str
    periodic: bool
    minimum_columns: int


#: Fewest columns per MPI rank that still pays: a slab's ghost particles (one column from each neighbour)
#: and the contacts across its faces, computed on both ranks, cost about 1/columns each.
MIN_COLUMNS_PER_RANK = 4

#: The spaces, by ``dimension``.
SPACES = {
    2: Space(2, "y", ("x",), "discs", "sq", "square", "z"),
    3: Space(3, "z", ("x", "y"), "spheres", "sc", "simple-cubic", None),
}
#: The lateral boundaries, by ``lateral``.
LATERALS = {
    "walls": Lateral("walls", periodic=False, minimum_columns=1),
    "periodic": Lateral("periodic", periodic=True, minimum_columns=2),
}
DIMENSIONS = tuple(SPACES)
LATERAL_NAMES = tuple(LATERALS)


@dataclass(frozen=True)
class BedGeometry:
    """The box and the starting lattice of one bed (lengths in cm).

    Attributes
    ----------
    space : Space
    lateral : Lateral
    sites : tuple of int
        Sites of a layer along each lateral axis (``columns``, then ``columns_y`` in 3D).
    diameter : float
        D in cm (the lattice spacing).
    """

    space: Space
    lateral: Lateral
    sites: tuple[int, ...]
    diameter: float

    @property
    def degeneracy(self) -> int:
        """Ω, the sites of one layer (the product of :attr:`sites`)."""
        return math.prod(self.sites)

    @property
    def widths(self) -> tuple[float, ...]:
        """The box's length along each lateral axis (sites · D), cm."""
        return tuple(n * self.diameter for n in self.sites)

    @property
    def lateral_extents(self) -> tuple[tuple[str, float], ...]:
        """(axis, width) of each lateral axis."""
        return tuple(zip(self.space.lateral_axes, self.widths, strict=True))

    def boundary(self) -> str:
        """LAMMPS's ``boundary`` setting.

        The vertical fixed, lateral axes per :attr:`lateral`, a 2D bed's thin axis periodic.
        """
        lateral = "p" if self.lateral.periodic else "f"
        kinds = {axis: lateral for axis in self.space.lateral_axes}
        kinds[self.space.vertical] = "f"
        if self.space.thin_axis:
            kinds[self.space.thin_axis] = "p"
        return " ".join(kinds[axis] for axis in AXES)

    def processors(self) -> str:
        """LAMMPS's ``processors`` grid.

        Ranks only across the bed (``*`` on the lateral axes), one along the height and the thin axis.

        A vibrated bed is homogeneous across its width on average but not up its height (dense at the
        floor, a dilute gas above, breathing with every cycle), so cuts across the width share the
        particles evenly at every phase, where LAMMPS's default (the fewest cut faces) cuts a tall box
        across its height.

        >>> geometry(2, "walls", 40, None, 0.2).processors()
        '* 1 1'
        >>> geometry(3, "walls", 4, 4, 0.2).processors()
        '* * 1'
        """
        return " ".join("*" if axis in self.space.lateral_axes else "1" for axis in AXES)

    def columns_per_rank(self, ranks: int) -> float:
        """The width, in columns across a cut, of the narrowest slab :meth:`processors` gives each of ``ranks``
        MPI ranks (the best split of the ranks over the lateral axes; inf on one rank).

        >>> geometry(2, "walls", 40, None, 0.2).columns_per_rank(2)
        20.0
        >>> geometry(3, "walls", 10, 10, 0.2).columns_per_rank(4)
        5.0
        """
        if len(self.sites) == 1:
            return self.sites[0] / ranks
        splits = [(p, ranks // p) for p in range(1, ranks + 1) if ranks % p == 0]
        return max(min(n / p if p > 1 else math.inf for n, p in zip(self.sites, split, strict=True))
                   for split in splits)

    def side_walls(self) -> tuple[tuple[str, float], ...]:
        """(axis, width) of each pair of flat side walls (at 0 and at the width); none when periodic."""
        return () if self.lateral.periodic else self.lateral_extents

    def block(self, vertical: tuple[float, float], thin: tuple[float, float]) -> str:
        """A ``region … block`` extent.

        The lateral widths, ``vertical`` (lo, hi), and ``thin`` (lo, hi) on a 2D bed's thin axis, as ``"xlo xhi ylo yhi
        zlo zhi"``.
        """
        span = {axis: (0.0, width) for axis, width in self.lateral_extents}
        span[self.space.vertical] = vertical
        if self.space.thin_axis:
            span[self.space.thin_axis] = thin
        return " ".join(f"{_number(lo)} {_number(hi)}" for lo, hi in (span[axis] for axis in AXES))

    def layer_sites(self, count: int, layer: int) -> list[tuple[float, float, float]]:
        """Lab positions (x, y, z) of the first ``count`` sites of lattice layer ``layer`` (0 = the lowest),
        filled along the first lateral axis first; a 2D bed's thin coordinate is 0.
        """
        if count > self.degeneracy:
            raise ValueError(f"count = {count}: a layer has {self.degeneracy} sites")
        out = []
        for j in range(count):
            index, position = j, {self.space.vertical: (layer + 0.5) * self.diameter}
            for axis, n in zip(self.space.lateral_axes, self.sites, strict=True):
                index, k = divmod(index, n)
                position[axis] = (k + 0.5) * self.diameter
            out.append(tuple(position.get(axis, 0.0) for axis in AXES))
        return out


def geometry(dimension: int, lateral: str, columns: int, columns_y: int | None, diameter: float) -> BedGeometry:
    """The :class:`BedGeometry` of a bed (``columns_y`` is used in 3D only; None there means ``columns``)."""
    space = SPACES[dimension]
    sites = (columns,) if dimension == 2 else (columns, columns if columns_y is None else columns_y)
    return BedGeometry(space, LATERALS[lateral], sites, float(diameter))


def _number(value: float) -> str:
    """A length as the input writes it: integers without a point, else Python's shortest repr."""
    value = float(value)
    return str(int(value)) if value.is_integer() else repr(value)
