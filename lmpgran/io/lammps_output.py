"""Readers for the small text files LAMMPS's averaging fixes write (numpy only).

``fix ave/chunk … file`` writes, per output step, a header line
``STEP NCHUNK TOTALCOUNT`` followed by NCHUNK rows ``CHUNK NCOUNT VALUE…``;
``fix ave/time … file`` writes one row ``STEP VALUE…`` per output.  Both are read
whole: they hold one row per block or per sample, never per atom.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lmpgran.errors import OutputFormatError


@dataclass(frozen=True)
class ChunkBlocks:
    """The blocks a ``fix ave/chunk`` file holds.

    Attributes
    ----------
    steps : ndarray of int64, shape (n_blocks,)
        Timestep at the end of each block.
    total_count : ndarray of float64, shape (n_blocks,)
        Mean number of atoms assigned to any chunk, per block.
    counts : ndarray of float64, shape (n_blocks, n_chunks)
        Mean count per sample in each chunk.
    values : ndarray of float64, shape (n_blocks, n_chunks, n_values)
        The averaged per-atom values, per chunk.
    """

    steps: np.ndarray
    total_count: np.ndarray
    counts: np.ndarray
    values: np.ndarray


def read_ave_chunk(path: str | os.PathLike) -> ChunkBlocks:
    """Read a ``fix ave/chunk`` output file written with ``compress no``.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    ChunkBlocks

    Raises
    ------
    OutputFormatError
        If a block header or row is malformed or the last block is incomplete.
    """
    path = Path(path)
    lines = [ln for ln in path.read_text().splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    steps: list[int] = []
    totals: list[float] = []
    blocks: list[np.ndarray] = []
    i = 0
    while i < len(lines):
        head = lines[i].split()
        if len(head) != 3:
            raise OutputFormatError(f"{path}: line {i + 1} of data: expected 'STEP NCHUNK TOTAL', got {lines[i]!r}")
        n_chunks = int(head[1])
        rows = lines[i + 1 : i + 1 + n_chunks]
        if len(rows) < n_chunks:
            raise OutputFormatError(
                f"{path}: block at step {head[0]} has {len(rows)} of {n_chunks} rows "
                f"({len(blocks)} complete blocks before it)"
            )
        try:
            table = np.array([r.split() for r in rows], dtype=float)
        except ValueError as err:
            raise OutputFormatError(f"{path}: bad row in block at step {head[0]}: {err}") from None
        steps.append(int(head[0]))
        totals.append(float(head[2]))
        blocks.append(table)
        i += 1 + n_chunks
    if not blocks:
        return ChunkBlocks(np.zeros(0, np.int64), np.zeros(0), np.zeros((0, 0)), np.zeros((0, 0, 0)))
    data = np.stack(blocks)
    return ChunkBlocks(np.array(steps, np.int64), np.array(totals), data[:, :, 1].copy(), data[:, :, 2:].copy())


@dataclass(frozen=True)
class HistogramBlocks:
    """The histograms a ``fix ave/histo … mode vector … file`` wrote, one per output step.

    Attributes
    ----------
    steps : ndarray of int64, shape (n_blocks,)
    total : ndarray of float64, shape (n_blocks,)
        Values inside the range, per block.
    missing : ndarray of float64, shape (n_blocks,)
        Values outside it (with ``beyond ignore``), per block.
    counts : ndarray of float64, shape (n_blocks, n_bins)
        Values per bin, summed over the block's samples.
    """

    steps: np.ndarray
    total: np.ndarray
    missing: np.ndarray
    counts: np.ndarray


def read_ave_histo(path: str | os.PathLike) -> HistogramBlocks:
    """Read a ``fix ave/histo`` output file (``#`` lines anywhere: a resumed run appends its header again).

    LAMMPS prints counts with ``%g``: exact below 10⁶ per bin and block.

    Raises
    ------
    OutputFormatError
        If a block header or row is malformed or the last block is incomplete.
    """
    path = Path(path)
    lines = [ln.split() for ln in path.read_text().splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    steps, total, missing, blocks = [], [], [], []
    i = 0
    while i < len(lines):
        head = lines[i]
        if len(head) != 6:
            raise OutputFormatError(f"{path}: expected 'STEP NBINS TOTAL MISSING MIN MAX', got {' '.join(head)!r}")
        n_bins = int(head[1])
        rows = lines[i + 1:i + 1 + n_bins]
        if len(rows) < n_bins or any(len(r) != 4 for r in rows):
            raise OutputFormatError(f"{path}: block at step {head[0]} has {len(rows)} of {n_bins} rows")
        steps.append(int(head[0]))
        total.append(float(head[2]))
        missing.append(float(head[3]))
        blocks.append([float(r[2]) for r in rows])
        i += 1 + n_bins
    return HistogramBlocks(np.array(steps, np.int64), np.array(total), np.array(missing),
                           np.array(blocks, dtype=float).reshape(len(blocks), -1))


def read_ave_time(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Read a ``fix ave/time … file`` with scalar values.

    Returns
    -------
    steps : ndarray of int64, shape (n_rows,)
    values : ndarray of float64, shape (n_rows, n_values)
    names : list of str
        Column names from the header (after ``TimeStep``).
    """
    path = Path(path)
    names = []
    with open(path) as handle:
        for line in handle:
            if line.startswith("# TimeStep"):
                names = line.split()[2:]
                break
    data = np.loadtxt(path, comments="#", ndmin=2)
    if data.size == 0:
        return np.zeros(0, np.int64), np.zeros((0, len(names))), names
    return data[:, 0].astype(np.int64), data[:, 1:], names


def read_key_values(path: str | os.PathLike) -> dict[str, float]:
    """Read a line ``key value key value …`` (as the bed template's ``relax.txt``)."""
    words = Path(path).read_text().split()
    if len(words) % 2:
        raise OutputFormatError(f"{path}: expected key/value pairs, got {len(words)} words")
    return {k: float(v) for k, v in zip(words[::2], words[1::2])}
