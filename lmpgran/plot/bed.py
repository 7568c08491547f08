"""Pictures of the bed: particles drawn to scale and coloured by speed, the floor where it is, the side walls.

``BedFrame``         one instant as drawn (plain arrays, cm and cm/s)
``BedScene``         what stays the same over the instants: the bed's geometry, the heights shown, the colour scale
``views``            how a bed is drawn: its plane (2D discs); a side view and a slice through the middle (3D spheres)
``snapshot_figure``  panels at chosen instants (four phases of a cycle), one row per view, and a colourbar
``BedMovie``         a figure of one instant, redrawn in place for the next (the frames of a movie)

Particles are an :class:`~matplotlib.collections.EllipseCollection` in data units (``units="xy"``)
on axes of equal aspect, so a particle of radius R is a circle of radius R cm.  The views come from
the bed's :class:`~lmpgran.model.geometry.BedGeometry` (its lateral axes), not from its dimension.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.cm import ScalarMappable
from matplotlib.collections import EllipseCollection
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from lmpgran.model.geometry import AXES, BedGeometry

#: Colour map of the speeds.
CMAP = "viridis"
#: Colour of the walls, the floor and the ceiling.
WALL = "0.35"
#: Resolution of the movies: a power of two, so that whole pixels stay whole in inches and back.
MOVIE_DPI = 128


@dataclass(frozen=True)
class BedFrame:
    """One instant of a bed, as drawn.

    Attributes
    ----------
    positions : ndarray of float64, shape (n, 3)
        Lab positions x, y, z of the particle centres in cm (a 2D bed's thin coordinate 0).
    speeds : ndarray of float64, shape (n,)
        |v| in cm/s.
    radii : ndarray of float64, shape (n,)
        R in cm.
    floor : float
        The floor's position along the vertical axis in cm (0 = its rest position).
    time : float
        Time since the vibration started in s.
    label : str
        What the panel says about this instant (its phase, its time).
    """

    positions: np.ndarray
    speeds: np.ndarray
    radii: np.ndarray
    floor: float
    time: float
    label: str = ""


@dataclass(frozen=True)
class View:
    """One way of drawing a bed: two of its axes in the plane of the picture, and which particles are shown.

    Attributes
    ----------
    name : str
        ``"bed"`` (a 2D bed's plane), ``"side view"`` (every particle, projected along the depth axis) or
        ``"slice"`` (the particles whose centre lies within ``half_thickness`` of the middle of the depth axis).
    horizontal, vertical : str
        The engine's axes across and up the picture.
    depth : str or None
        The axis the picture is seen along (None for a 2D bed).
    middle, half_thickness : float or None
        A slice's middle along ``depth`` and half its thickness in cm (None: every particle).
    """

    name: str
    horizontal: str
    vertical: str
    depth: str | None = None
    middle: float | None = None
    half_thickness: float | None = None

    def shown(self, positions: np.ndarray) -> np.ndarray:
        """Indices of the particles this view draws, farthest first (the nearest are drawn on top), shape (k,).

        Parameters
        ----------
        positions : ndarray, shape (n, 3)
            Lab positions in cm.
        """
        if self.depth is None:
            return np.arange(len(positions))
        depth = positions[:, AXES.index(self.depth)]
        keep = np.arange(len(positions))
        if self.half_thickness is not None:
            keep = keep[np.abs(depth - self.middle) < self.half_thickness]
        return keep[np.argsort(-depth[keep], kind="stable")]  # seen from depth < 0: larger depth is farther

    @property
    def title(self) -> str:
        """The view in words."""
        if self.depth is None:
            return self.name
        if self.half_thickness is None:
            return f"{self.name} (all, seen along {self.depth})"
        return f"{self.name} |{self.depth} − {self.middle:.3g}| < {self.half_thickness:.3g} cm"


def views(geometry: BedGeometry) -> tuple[View, ...]:
    """The views of a bed.

    Its plane when it has one lateral axis; else a side view along each further lateral axis and a slice one
    diameter thick on either side of the box's middle.

    Parameters
    ----------
    geometry : BedGeometry

    Returns
    -------
    tuple of View
    """
    (horizontal, _), *depths = geometry.lateral_extents
    vertical = geometry.space.vertical
    if not depths:
        return (View("bed", horizontal, vertical),)
    out = []
    for axis, width in depths:
        out.append(View("side view", horizontal, vertical, axis))
        out.append(View("slice", horizontal, vertical, axis, width / 2.0, geometry.diameter))
    return tuple(out)


@dataclass(frozen=True)
class BedScene:
    """What stays the same from one instant to the next.

    Attributes
    ----------
    geometry : BedGeometry
        The bed's box, side walls and axes.
    bottom, top : float
        The lowest and highest heights shown, cm (the floor's rest position is 0).
    ceiling : float
        The box's reflecting ceiling, cm (drawn when it is within view).
    speed_max : float
        The top of the colour scale, cm/s.
    title : str
        The figure's title.
    """

    geometry: BedGeometry
    bottom: float
    top: float
    ceiling: float
    speed_max: float
    title: str = ""

    @property
    def views(self) -> tuple[View, ...]:
        """:func:`views` of the geometry."""
        return views(self.geometry)

    @property
    def norm(self) -> Normalize:
        """The colour scale of the speeds, 0 to :attr:`speed_max` cm/s."""
        return Normalize(0.0, max(self.speed_max, 1e-12))

    def panel_aspect(self) -> float:
        """Width over height of one panel's data (the box's width across, :attr:`bottom` to :attr:`top` up)."""
        return self.geometry.widths[0] / (self.top - self.bottom)


class _Panel:
    """One Axes showing one view; :meth:`show` draws an instant on it."""

    def __init__(self, ax: Axes, scene: BedScene, view: View):
        self.ax, self.view, self.scene = ax, view, scene
        width = scene.geometry.widths[0]
        pad = 0.06 * width + scene.geometry.diameter / 2
        ax.set_xlim(-pad, width + pad)
        ax.set_ylim(scene.bottom, scene.top)
        ax.set_aspect("equal", adjustable="box")
        walls = dict(scene.geometry.side_walls())
        style: dict[str, Any] = {"color": WALL, "lw": 2.0, "solid_capstyle": "butt"} if view.horizontal in walls else \
            {"color": WALL, "lw": 0.8, "ls": "--"}  # a periodic boundary
        for x in (0.0, width):
            ax.plot([x, x], [scene.bottom, scene.top], **style)
        if scene.ceiling <= scene.top:
            ax.axhline(scene.ceiling, color=WALL, lw=2.0)
        ax.axhline(0.0, color=WALL, lw=0.5, ls=":")  # the floor's rest position
        self.floor = Rectangle((-pad, scene.bottom), width + 2 * pad, 0.0, facecolor="0.75", edgecolor=WALL,
                               hatch="///", lw=1.0)
        ax.add_patch(self.floor)
        self.particles = EllipseCollection([], [], 0.0, units="xy", offsets=np.empty((0, 2)),
                                           offset_transform=ax.transData, cmap=colormaps[CMAP], norm=scene.norm,
                                           edgecolors="k", linewidths=0.2)
        self.particles.set_array(np.empty(0))
        ax.add_collection(self.particles)
        ax.set_xlabel(f"{view.horizontal} (cm)")
        ax.set_ylabel(f"{view.vertical} (cm)")

    def show(self, frame: BedFrame) -> list:
        """Draw ``frame``; returns the artists changed."""
        keep = self.view.shown(frame.positions)
        h, v = AXES.index(self.view.horizontal), AXES.index(self.view.vertical)
        diameters = 2.0 * frame.radii[keep]
        self.particles.set_offsets(np.column_stack([frame.positions[keep, h], frame.positions[keep, v]]))
        self.particles.set_widths(diameters)
        self.particles.set_heights(diameters)
        self.particles.set_array(frame.speeds[keep])
        self.floor.set_height(max(frame.floor - self.scene.bottom, 0.0))
        return [self.particles, self.floor]


def _colourbar(fig: Figure, cax: Axes, scene: BedScene) -> None:
    fig.colorbar(ScalarMappable(scene.norm, colormaps[CMAP]), cax=cax, label="speed |v| (cm/s)", extend="max")


def _grid(fig: Figure, rows: int, columns: int) -> tuple[np.ndarray, Axes]:
    """``rows`` × ``columns`` panels and a narrow colourbar column at the right: (panels, colourbar axes)."""
    spec = fig.add_gridspec(rows, columns + 1, width_ratios=[1.0] * columns + [0.08])
    panels = np.array([[fig.add_subplot(spec[r, c]) for c in range(columns)] for r in range(rows)])
    return panels, fig.add_subplot(spec[:, columns])


def _panel_inches(scene: BedScene, height: float) -> float:
    """The width of one panel for panels ``height`` inches tall: the data's aspect plus room for the labels."""
    return max(1.4, height * scene.panel_aspect() + 0.9)


def snapshot_figure(frames: Sequence[BedFrame], scene: BedScene, panel_height: float = 5.0) -> Figure:
    """The bed at a few instants (e.g. four phases of one cycle): one column per instant, one row per view.

    Parameters
    ----------
    frames : sequence of BedFrame
        The instants, left to right; each panel's title is its frame's label.
    scene : BedScene
    panel_height : float
        Height of a row in inches.

    Returns
    -------
    matplotlib.figure.Figure
        The panels (``len(views) × len(frames)`` Axes, row by row) and the colourbar's Axes last.
    """
    rows = scene.views
    height = panel_height * (1.0 if len(rows) == 1 else 0.8)
    fig = Figure(figsize=(len(frames) * _panel_inches(scene, height - 0.8) + 1.2, len(rows) * height + 0.9))
    panels, cax = _grid(fig, len(rows), len(frames))
    for r, view in enumerate(rows):
        for c, frame in enumerate(frames):
            ax = panels[r, c]
            _Panel(ax, scene, view).show(frame)
            ax.set_title(f"{frame.label}" + (f"\n{view.title}" if len(rows) > 1 else ""), fontsize=8)
            if c:
                ax.set_ylabel("")
    _colourbar(fig, cax, scene)
    if scene.title:
        fig.suptitle(scene.title, fontsize=10)
    return fig


def _whole_pixels(inches: float, dpi: int) -> float:
    """``inches`` rounded up to an even number of pixels at ``dpi`` (video encoders want even sizes)."""
    return 2 * math.ceil(inches * dpi / 2) / dpi


class BedMovie:
    """A figure of one instant, one panel per view, that :meth:`show` redraws for the next (a movie's frames).

    Parameters
    ----------
    scene : BedScene
    height : float
        Height of the figure in inches.
    dpi : int
        Pixels per inch of the movie (its frame size is :attr:`size`).
    """

    def __init__(self, scene: BedScene, height: float = 6.0, dpi: int = MOVIE_DPI):
        rows = scene.views
        self.dpi = dpi
        width = len(rows) * _panel_inches(scene, height - 1.6) + 1.2
        self.figure = Figure(figsize=(_whole_pixels(width, dpi), _whole_pixels(height, dpi)), dpi=dpi)
        panels, cax = _grid(self.figure, 1, len(rows))
        self.panels = [_Panel(ax, scene, view) for ax, view in zip(panels[0], rows)]
        for panel in self.panels[1:]:
            panel.ax.set_ylabel("")
        for panel in self.panels:
            panel.ax.set_title(panel.view.title if len(rows) > 1 else "", fontsize=8)
        _colourbar(self.figure, cax, scene)
        self.clock = self.figure.suptitle(scene.title, fontsize=9)
        self.title = scene.title
        self.clock.set_text(f"{scene.title}\n" if scene.title else "")  # room for the label under the title
        self.figure.tight_layout()
        self.figure.set_layout_engine("none")  # laid out once: no layout pass (a second draw) in every frame

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) of a frame in pixels."""
        w, h = self.figure.get_size_inches() * self.dpi
        return round(w), round(h)

    def show(self, frame: BedFrame) -> list:
        """Draw ``frame`` (its label under the title); returns the artists changed."""
        self.clock.set_text(f"{self.title}\n{frame.label}" if self.title else frame.label)
        return [artist for panel in self.panels for artist in panel.show(frame)] + [self.clock]
