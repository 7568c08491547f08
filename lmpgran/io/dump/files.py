"""Finding and opening dump files: paths and glob patterns, decompression, binary or text.

A file is decompressed by its first bytes, not its name: gzip, bzip2, xz and (with the
``zstandard`` package) zstd.  :class:`_Peek` wraps the open stream so that the readers see
damaged compressed data as the end of the file, with the reason kept for their message.
"""

from __future__ import annotations

import bz2
import glob
import gzip
import io
import lzma
import os
import re
import struct
import typing
import zlib

from lmpgran.errors import InputError

_MAGIC = [(b"\x1f\x8b", "gz"), (b"BZh", "bz2"), (b"\xfd7zXZ\x00", "xz"), (b"\x28\xb5\x2f\xfd", "zst")]
_DECOMPRESSION_ERRORS = (OSError, EOFError, ValueError, lzma.LZMAError, zlib.error)


class DumpNotice(UserWarning):
    """Something about a dump that is read as it should be but is worth saying once.

    CRLF line ends, files given out of step order; :func:`~lmpgran.report.analyse_dump` puts these in its
    summary.
    """


class DumpNotFoundError(InputError, FileNotFoundError):
    """A dump path or pattern that names no file (an :class:`~lmpgran.errors.InputError` and a FileNotFoundError)."""


class MissingDecompressorError(InputError, ModuleNotFoundError):  # type: ignore[misc]  # (path: str, not None)
    """A compressed dump whose decompressor is not installed (``.zst`` without the ``zstandard`` package)."""


def _natural_key(path):
    """Sort key that orders embedded numbers by value (dump.100 after dump.20)."""
    return [int(p) if p.isdigit() else p for p in re.split(r"(\d+)", str(path))]


def expand_paths(paths: str | os.PathLike | typing.Iterable[str | os.PathLike]) -> list[str]:
    """The files named by ``paths``: one path, a glob pattern, or a sequence of them.

    Patterns expand in natural order (numbers by value); the order of the arguments is kept.

    Parameters
    ----------
    paths : str, Path, or iterable of them
        Files or glob patterns (``dump.*.txt``).

    Returns
    -------
    list of str
        The files, in order.

    Raises
    ------
    DumpNotFoundError
        A path or pattern that names no file (an InputError and a FileNotFoundError).
    """
    if isinstance(paths, (str, os.PathLike)):
        paths = [paths]
    files = []
    for p in paths:
        p = os.fspath(p)
        if os.path.exists(p):
            files.append(p)
            continue
        matches = sorted(glob.glob(p), key=_natural_key) if glob.has_magic(p) else []
        if not matches:
            raise DumpNotFoundError(p, "no such file" + (" (the pattern matches nothing)" if glob.has_magic(p) else ""))
        files.extend(matches)
    return files


def open_stream(path: str | os.PathLike) -> typing.BinaryIO:
    """Open a dump for binary reading, decompressing by the file's first bytes.

    Parameters
    ----------
    path : str or Path
        A plain, gzip, bzip2, xz or zstd file.

    Returns
    -------
    file object
        Yields the uncompressed bytes.

    Raises
    ------
    MissingDecompressorError
        A zstd file without the ``zstandard`` package (the message says how to install it); an
        InputError and a ModuleNotFoundError.
    """
    with open(path, "rb") as f:
        head = f.read(6)
    kind = next((k for magic, k in _MAGIC if head.startswith(magic)), None)
    if kind == "gz":
        return typing.cast(typing.BinaryIO, gzip.open(path, "rb"))
    if kind == "bz2":
        return typing.cast(typing.BinaryIO, bz2.open(path, "rb"))
    if kind == "xz":
        return typing.cast(typing.BinaryIO, lzma.open(path, "rb"))
    if kind == "zst":
        try:
            import zstandard
        except ModuleNotFoundError:
            raise MissingDecompressorError(path, "a zstd-compressed dump needs the zstandard package: "
                                                 "pip install zstandard") from None
        return zstandard.ZstdDecompressor().stream_reader(open(path, "rb"), closefd=True)
    return open(path, "rb", buffering=0)


def _is_binary(head):
    """Whether the first bytes of an (uncompressed) dump are a LAMMPS binary header.

    A new-style header starts with a negative length and ``DUMP…``; an old-style one with the
    step as a little-endian int64, whose high bytes are zero: text holds no NUL byte.
    """
    if head.startswith(b"ITEM:") or len(head) < 8:
        return False
    (first,) = struct.unpack("<q", head[:8])
    if first < 0:
        return head[8:8 + min(-first, 8)].startswith(b"DUMP")
    return b"\0" in head[:64]


def _first_line(head):
    """The first non-blank line of ``head`` (bytes), shortened, for messages."""
    text = head.lstrip()[:200].split(b"\n", 1)[0].rstrip(b"\r")
    return text[:60].decode("ascii", "replace") + ("…" if len(text) > 60 else "")


class _Peek:
    """A stream with its first bytes already read, whose decompression errors end it.

    A damaged gzip/bz2/xz stream reads as the end of the file, and ``damage`` says why, so
    the readers report it like a truncation (error, or a warning in lenient mode).
    """

    #: Bytes asked of a decompressor at a time: a damaged stream loses at most this much
    #: before the damage (the decompressor drops what it decoded in the call that fails).
    PIECE = 1 << 16

    def __init__(self, stream, data):
        self.stream, self.data, self.damage = stream, data, None
        self.piece = None if isinstance(stream, io.RawIOBase) else self.PIECE

    def read(self, n):
        """Up to ``n`` bytes (fewer only at the end of the stream or at damage)."""
        if self.damage:
            return b""
        out, self.data = self.data, b""
        if len(out) >= n:
            return out
        pieces, wanted = [out], n - len(out)
        try:
            while wanted > 0:
                # read1: a decompression error drops only what the failing call decoded, not the whole request
                piece = self.stream.read1(min(wanted, self.piece)) if self.piece else self.stream.read(wanted)
                if not piece:
                    break
                pieces.append(piece)
                wanted -= len(piece)
        except _DECOMPRESSION_ERRORS as err:
            self.damage = self._damage(err)
        if len(pieces) == 2 and not pieces[0]:
            return pieces[1]  # a plain file's one read: no copy
        return b"".join(pieces)

    def readinto(self, view):
        """Fill ``view`` (a writable byte memoryview) as far as the stream goes; returns the bytes filled.

        Plain files are read straight into ``view``; decompressors in pieces of :attr:`PIECE`.
        """
        got = 0
        if self.data:
            got = min(len(self.data), len(view))
            view[:got], self.data = self.data[:got], self.data[got:]
        try:
            while got < len(view) and not self.damage:
                filled = (self.stream.readinto1(view[got:got + self.piece]) if self.piece
                          else self.stream.readinto(view[got:]))
                if not filled:
                    break
                got += filled
        except _DECOMPRESSION_ERRORS as err:
            self.damage = self._damage(err)
        return got

    def _damage(self, err):
        return f"the compressed data is damaged after {getattr(self.stream, 'tell', lambda: '?')()} bytes: {err}"


def _peek(stream, n):
    """``stream`` as a :class:`_Peek` with its first ``n`` bytes read (in ``.data``)."""
    peek = _Peek(stream, b"")
    peek.data = peek.read(n)
    return peek
