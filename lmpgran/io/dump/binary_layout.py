"""Where the parts of a LAMMPS binary dump frame lie, and the box its header describes.

A binary frame record is: [magic string, endian flag, revision], step, atoms, triclinic flag,
boundary codes, box numbers, values per atom, [units, time, column names], then the atoms'
values (doubles) in one chunk per MPI rank.  :class:`_BinaryLayout` records the byte offsets
of one record so that the reader can cut the columns of many like it out of its buffer at once.
"""

from __future__ import annotations

import functools
import typing

import numpy as np

from .frame import Box

_BOUNDARY_CODES = {0: "p", 1: "f", 2: "s", 3: "m"}


class _BinaryLayout(typing.NamedTuple):
    """Where the parts of one binary frame record lie, in bytes from its start."""

    size: int
    step_at: int
    time_at: int | None
    box_at: int
    box_len: int  # doubles
    triclinic: int
    boundary_codes: tuple
    segments: tuple  # (offset of the doubles, atoms) per processor chunk
    names: tuple
    size_one: int
    n_atoms: int

    def fixed_bytes(self, template):
        """(byte offsets, their values) of the record that must repeat exactly: all but step, time, box, values."""
        where = _fixed_offsets(self)
        return where, template[where]

    def field(self, buf, offset, count, at, dtype, n=1):
        """One 8-byte field (or ``n`` of them) of the ``count`` records at ``buf[offset:]``: (count,) or (count, n)."""
        if n == 1:
            return np.ndarray((count,), dtype, buf, offset + at, (self.size,))
        return np.ndarray((count, n), dtype, buf, offset + at, (self.size, 8))

    def values(self, buf, offset, count):
        """The per-atom doubles of the ``count`` records at ``buf[offset:]``.

        A view of shape (count, n_atoms, size_one).
        """
        parts = [np.ndarray((count, atoms, self.size_one), "<f8", buf, offset + at, (self.size, 8 * self.size_one, 8))
                 for at, atoms in self.segments]
        return parts[0] if len(parts) == 1 else np.concatenate(parts, axis=1)


@functools.lru_cache(maxsize=64)
def _fixed_offsets(layout):
    """Byte offsets of a record of ``layout`` that are neither step, time, box nor per-atom values."""
    varying = np.zeros(layout.size, dtype=bool)
    for at, length in ((layout.step_at, 8), (layout.time_at, 8), (layout.box_at, 8 * layout.box_len)):
        if at is not None:
            varying[at:at + length] = True
    for at, atoms in layout.segments:
        varying[at:at + 8 * atoms * layout.size_one] = True
    where = np.flatnonzero(~varying)
    where.flags.writeable = False
    return where


def _implausible_box(numbers, triclinic):
    """What is wrong with the box numbers of a binary header (a reason), or None when they are plausible.

    Every number finite; each lo below its hi (orthogonal and restricted triclinic); the edge
    vectors of a general-triclinic box spanning a volume.
    """
    values = np.asarray(numbers, dtype=float)
    if not np.isfinite(values).all():
        return "box numbers that are not finite (nan or inf)"
    if triclinic == 2:
        if not abs(np.linalg.det(values[:9].reshape(3, 3))) > 0:
            return "box edge vectors a, b, c that span no volume"
        return None
    lo, hi = values[0:6:2], values[1:6:2]
    if not (lo < hi).all():
        axis = "xyz"[int(np.argmin(lo < hi))]
        return f"box bounds {axis}lo = {lo['xyz'.index(axis)]:g} not below {axis}hi = {hi['xyz'.index(axis)]:g}"
    return None


def _batch_boxes_plausible(numbers, triclinic):
    """How many leading rows of box numbers (shape (count, box_len)) are plausible (see :func:`_implausible_box`)."""
    fine = np.isfinite(numbers).all(axis=1)
    if triclinic != 2:
        fine &= (numbers[:, 0:6:2] < numbers[:, 1:6:2]).all(axis=1)
    else:
        fine &= np.abs(np.linalg.det(numbers[:, :9].reshape(-1, 3, 3))) > 0
    return len(numbers) if fine.all() else int(np.argmin(fine))


def _binary_box(boundary_codes, numbers, triclinic):
    """Box of a binary header: 6 bounds (orthogonal), + 3 tilts (triclinic), or a, b, c, origin (general)."""
    boundary = tuple(_BOUNDARY_CODES.get(a, "?") + _BOUNDARY_CODES.get(b, "?")
                     for a, b in zip(boundary_codes[::2], boundary_codes[1::2]))
    if triclinic == 2:
        m = np.array(numbers).reshape(4, 3)
        vectors, origin = m[:3].copy(), m[3].copy()
        corners = origin + np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)]) @ vectors
        bounds = np.stack([corners.min(axis=0), corners.max(axis=0)], axis=1)
        return Box(bounds, np.zeros(3), boundary, True, vectors, origin)
    bounds = np.array(numbers[:6]).reshape(3, 2)
    return Box(bounds, np.array(numbers[6:9]) if triclinic else np.zeros(3), boundary, bool(triclinic))
