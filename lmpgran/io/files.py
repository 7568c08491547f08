"""Writing and reading lmpgran's own files.

Folders and files writable by their owner only, atomic writes, and the one way a JSON record is read (what is wrong with
it said in one line, naming the file).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from lmpgran.errors import InputError

#: Permissions of what lmpgran writes: nobody but the owner may change it (whatever the umask).
FILE_MODE, FOLDER_MODE = 0o644, 0o755


def make_folder(path: str | os.PathLike) -> Path:
    """Create a folder (and its parents) writable by its owner only; return its path."""
    path = Path(path)
    if not path.is_dir():
        path.mkdir(parents=True, exist_ok=True)
        os.chmod(path, FOLDER_MODE)
    return path


def write_atomic(path: str | os.PathLike, text: str) -> None:
    """Write text to ``path`` through a temporary file, fsync and a rename (owner-writable only)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w") as handle:
        os.fchmod(handle.fileno(), FILE_MODE)
        handle.write(text)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(tmp, path)


def read_json_object(path: str | os.PathLike) -> dict:
    """A JSON file that holds an object, as a dict.

    Raises
    ------
    InputError
        Naming the file and what is wrong with it, in one line: ``not there``, ``not text``,
        ``unreadable (<why>)``, ``not JSON (<where>)`` or ``not a JSON object``.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(path, "not there") from None
    except UnicodeDecodeError:
        raise InputError(path, "not text") from None
    except OSError as err:
        raise InputError(path, f"unreadable ({err.strerror})") from None
    except ValueError as err:
        raise InputError(path, f"not JSON ({err})") from None
    if not isinstance(data, dict):
        raise InputError(path, "not a JSON object")
    return data
