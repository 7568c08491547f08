"""The header of a text dump frame: ``ITEM: TIMESTEP`` … ``ITEM: ATOMS`` → :class:`_Header`.

The usual layout (LAMMPS and LIGGGHTS write the items in one order) is matched by one
regular expression; any other order, and every damaged header, goes item by item
(:func:`_parse_header_slow`), which names what is wrong.
"""

from __future__ import annotations

import functools
import re
import typing

import numpy as np

from .binary_layout import _implausible_box
from .columns import _unique_names
from .diagnose import _Bad
from .frame import Box


class _Header(typing.NamedTuple):
    step: int
    time: float | None
    units: str | None
    n_atoms: int
    box: Box
    names: tuple
    end: int  # offset of the first atom line in the buffer
    lines: int = 0  # header lines (0: not known, count them)


_FAST_HEADER = re.compile(
    rb"(?:ITEM: UNITS[ \t]*\n(?P<units>[^\n]*)\n)?"
    rb"(?:ITEM: TIME[ \t]*\n(?P<time>[^\n]*)\n)?"
    rb"ITEM: TIMESTEP[ \t]*\n(?P<step>[^\n]*)\n"
    rb"ITEM: NUMBER OF ATOMS[ \t]*\n(?P<natoms>[^\n]*)\n"
    rb"ITEM: BOX BOUNDS(?P<box>[^\n]*\n[^\n]*\n[^\n]*\n[^\n]*)\n"
    rb"ITEM: ATOMS(?P<names>[^\n]*)\n"
)

#: Lines after each header item's own line.
_ITEM_LINES = {"UNITS": 1, "TIME": 1, "TIMESTEP": 1, "NUMBER OF ATOMS": 1, "BOX BOUNDS": 3}


def _int(text, what, pos):
    try:
        value = int(text)
    except ValueError:
        raise _Bad(f"{what}: expected an integer, got {text.strip()[:40]!r}", pos) from None
    return value


def _float(text, what, pos):
    try:
        return float(text)
    except ValueError:
        raise _Bad(f"{what}: expected a number, got {text.strip()[:40]!r}", pos) from None


def _parse_box(text, pos):
    """Box from the ``ITEM: BOX BOUNDS`` line remainder and its three lines (bytes); ``pos``: the item's line."""
    lines = text.split(b"\n")
    flags = lines[0].decode("ascii", "replace").split()
    rows = []
    for k, line in enumerate(lines[1:4]):
        try:
            rows.append([float(v) for v in line.split()])
        except ValueError:
            raise _Bad(f"box bounds: expected numbers, got {line.strip()[:60]!r}", pos + k + 1) from None
    if flags[:2] == ["abc", "origin"]:
        return _general_box(rows, flags, pos)
    triclinic = flags[:3] == ["xy", "xz", "yz"]
    width = 3 if triclinic else 2
    if any(len(r) != width for r in rows):
        bad = next(k for k, r in enumerate(rows) if len(r) != width)
        raise _Bad(f"box bounds: expected {width} numbers per line, got {len(rows[bad])}", pos + bad + 1)
    m = np.array(rows)
    problem = _implausible_box([*m[:, :2].ravel(), *m[:, 2:].ravel()], int(triclinic))
    if problem is not None:
        raise _Bad(f"box bounds: {problem.removeprefix('box ')}", pos + 1)
    boundary = tuple(flags[3:6] if triclinic else flags[:3]) or None
    if boundary is not None and (len(boundary) != 3 or any(len(b) != 2 or set(b) - set("pfsm") for b in boundary)):
        raise _Bad(f"box bounds: boundary flags {' '.join(flags)!r} are not three of pp/ff/ss/mm…", pos)
    tilt = m[:, 2].copy() if triclinic else np.zeros(3)
    return Box(m[:, :2].copy(), tilt, boundary, triclinic)


def _general_box(rows, flags, pos):
    """Box of ``ITEM: BOX BOUNDS abc origin``: rows of a, b, c with the origin's coordinate as a fourth number."""
    if any(len(r) != 4 for r in rows):
        raise _Bad("box bounds abc origin: expected 4 numbers per line", pos + 1)
    m = np.array(rows)
    problem = _implausible_box([*m[:, :3].ravel(), *m[:, 3]], 2)
    if problem is not None:
        raise _Bad(f"box bounds abc origin: {problem.removeprefix('box ')}", pos + 1)
    boundary = tuple(flags[2:5]) if len(flags) >= 5 else None
    vectors, origin = m[:, :3].copy(), m[:, 3].copy()
    lo = origin
    hi = origin + vectors.sum(axis=0)
    return Box(np.stack([np.minimum(lo, hi), np.maximum(lo, hi)], axis=1), np.zeros(3), boundary, True, vectors, origin)


@functools.lru_cache(maxsize=64)
def _names(raw):
    """Column names from the bytes after ``ITEM: ATOMS`` (cached: every frame repeats them)."""
    return _unique_names(raw.decode("ascii", "replace").split())


def _parse_header(buf, pos, line, previous_box):
    """Parse a frame header at ``buf[pos:]``.

    Parameters
    ----------
    buf : bytes
    pos : int
        Offset of the header's first line.
    line : int
        File line number at ``pos``.
    previous_box : (bytes, Box) or None
        The last box text and its Box, reused when this header repeats it.

    Returns
    -------
    (_Header, bytes or None) or None
        The header and its box text (None when the slow path did not keep it), or None when
        the buffer ends before the header does.

    Raises
    ------
    _Bad
        The header is damaged; ``pos`` of the exception counts lines from ``line``.
    """
    m = _FAST_HEADER.match(buf, pos)
    if m is not None:
        box_text = m.group("box")
        box = previous_box[1] if previous_box and previous_box[0] == box_text else None
        ln = line + (2 if m.group("units") is not None else 0) + (2 if m.group("time") is not None else 0)
        if box is None:
            box = _parse_box(box_text, ln + 4)
        units = m.group("units")
        time = m.group("time")
        names = _names(bytes(m.group("names")))
        n_atoms = _int(m.group("natoms"), "number of atoms", ln + 3)
        if n_atoms < 0:
            raise _Bad(f"number of atoms: {n_atoms} is negative", ln + 3)
        return _Header(_int(m.group("step"), "timestep", ln + 1),
                       None if time is None else _float(time, "time", ln - 1),
                       None if units is None else units.decode("ascii", "replace").strip(),
                       n_atoms, box, names, m.end(), ln + 9 - line), box_text
    return _parse_header_slow(buf, pos, line)


def _parse_header_slow(buf, pos, line):
    """Item by item, for header layouts the fast pattern does not cover (and for errors)."""
    items: dict[str, typing.Any] = {}
    box_text = None
    start_line = line
    while True:
        eol = buf.find(b"\n", pos)
        if eol < 0:
            return None
        text = buf[pos:eol].rstrip(b"\r \t")
        if not text.startswith(b"ITEM:"):
            if not text.strip() and not items:  # blank lines between frames
                pos, line = eol + 1, line + 1
                continue
            raise _Bad(f"expected an 'ITEM:' line, got {text[:60].decode('ascii', 'replace')!r}", line)
        name = text[5:].strip().decode("ascii", "replace")
        if name.startswith("ATOMS"):
            names = _unique_names(name[5:].split())
            break
        key = _item_key(name, items, line)
        end = eol
        for _ in range(_ITEM_LINES[key]):
            end = buf.find(b"\n", end + 1)
            if end < 0:
                return None
        body = buf[eol + 1:end]
        if key == "BOX BOUNDS":
            box_text = text[len(b"ITEM: BOX BOUNDS"):] + b"\n" + body
            items[key] = _parse_box(box_text, line)
        else:
            items[key] = (body, line + 1)
        line += 1 + _ITEM_LINES[key]
        pos = end + 1
    return _header_from_items(items, names, eol + 1, start_line), box_text


def _item_key(name, items, line):
    """The key in :data:`_ITEM_LINES` of the item ``ITEM: name``, which ``items`` must not hold yet."""
    key = "BOX BOUNDS" if name.startswith("BOX BOUNDS") else name if name in _ITEM_LINES else None
    if key is None:
        hint = " (a dump local or other non-atom dump?)" if name.startswith("ENTRIES") else ""
        raise _Bad(f"unknown header item 'ITEM: {name}'{hint}", line)
    if key in items:
        raise _Bad(f"'ITEM: {key}' twice in one frame header (missing ITEM: ATOMS before it?)", line)
    return key


def _header_from_items(items, names, end, start_line):
    """The header of the items the slow path collected: (body bytes, line) per item, the Box for BOX BOUNDS."""
    for key in ("TIMESTEP", "NUMBER OF ATOMS", "BOX BOUNDS"):
        if key not in items:
            raise _Bad(f"frame header has no 'ITEM: {key}'", start_line)
    step = _int(items["TIMESTEP"][0], "timestep", items["TIMESTEP"][1])
    n_atoms = _int(items["NUMBER OF ATOMS"][0], "number of atoms", items["NUMBER OF ATOMS"][1])
    if n_atoms < 0:
        raise _Bad(f"number of atoms: {n_atoms} is negative", items["NUMBER OF ATOMS"][1])
    time = _float(items["TIME"][0], "time", items["TIME"][1]) if "TIME" in items else None
    units = items["UNITS"][0].decode("ascii", "replace").strip() if "UNITS" in items else None
    return _Header(step, time, units, n_atoms, items["BOX BOUNDS"], names, end)
