"""The only module that imports ``lammps``.

The ``lammps`` wheel's ``liblammps.so`` links against ``libmpi.so.12``, which the
``mpich`` wheel installs into the environment's ``lib/``; the dynamic loader does not
look there on its own, so it is loaded first with ``RTLD_GLOBAL``.
"""

from __future__ import annotations

import ctypes
import functools
import importlib.metadata
import os
import shutil
import sys
from contextlib import contextmanager
from pathlib import Path

from lmpgran.errors import EngineUnavailableError

REQUIRED_PACKAGES = ("GRANULAR",)


@functools.cache
def _preload_mpi():
    """Load MPICH's libmpi.so.12 from the ``mpich`` wheel, if it is installed."""
    try:
        files = importlib.metadata.files("mpich") or []
    except importlib.metadata.PackageNotFoundError:
        return None
    for entry in files:
        if entry.name == "libmpi.so.12":
            path = Path(entry.locate()).resolve()
            if path.exists():
                ctypes.CDLL(str(path), mode=ctypes.RTLD_GLOBAL)
                return path
    return None


@functools.cache
def lammps_module():
    """The imported ``lammps`` Python module (MPI library loaded first)."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    _preload_mpi()
    try:
        import lammps
    except ImportError as err:  # pragma: no cover - depends on the installation
        raise EngineUnavailableError(
            f"cannot import the LAMMPS Python module ({err}); install it with: pip install 'lammps[mpi]'"
        ) from err
    return lammps


@contextmanager
def open_lammps(log_path=None, screen=False, extra_args=()):
    """A LAMMPS instance that is closed on exit.

    Parameters
    ----------
    log_path : str or Path or None
        Where LAMMPS writes its log; None writes none.
    screen : bool
        Whether LAMMPS writes to the screen.
    extra_args : sequence of str
        Further command-line arguments.

    Yields
    ------
    lammps.lammps
    """
    module = lammps_module()
    args = ["-nocite", "-log", str(log_path) if log_path else "none"]
    if not screen:
        args += ["-screen", "none"]
    args += list(extra_args)
    lmp = module.lammps(cmdargs=args)
    try:
        missing = [p for p in REQUIRED_PACKAGES if not lmp.has_package(p)]
        if missing:
            raise EngineUnavailableError(f"this LAMMPS lacks package(s) {', '.join(missing)}")
        yield lmp
    finally:
        lmp.close()


#: Environment variables in which MPI launchers give a process its rank.
_RANK_VARIABLES = ("PMI_RANK", "PMIX_RANK", "OMPI_COMM_WORLD_RANK", "MV2_COMM_WORLD_RANK")


def launcher_rank():
    """This process's MPI rank as the launcher (``mpiexec``) set it, 0 when not launched by one.

    Read from the environment, so it is known before LAMMPS (and MPI) start.
    """
    for name in _RANK_VARIABLES:
        value = os.environ.get(name)
        if value is not None and value.strip().isdigit():
            return int(value)
    return 0


def under_launcher():
    """Whether this process was started by an MPI launcher (``mpiexec``), whatever its rank."""
    return any(os.environ.get(name, "").strip().isdigit() for name in _RANK_VARIABLES)


def instance_info(lmp):
    """Version, packages and MPI layout of an open LAMMPS instance (for manifests).

    Returns
    -------
    dict
        ``version`` (int, e.g. 20250722), ``packages`` (list of str), ``mpi`` (bool),
        ``processes`` (int, MPI ranks of this run), ``wheel`` (the ``lammps``
        distribution version or None).
    """
    info = {
        "version": lmp.version(),
        "packages": list(lmp.installed_packages),
        "mpi": bool(lmp.has_mpi_support),
        "processes": int(lmp.extract_setting("world_size")),
    }
    try:
        info["wheel"] = importlib.metadata.version("lammps")
    except importlib.metadata.PackageNotFoundError:
        info["wheel"] = None
    return info


def lmp_executable():
    """Path of the ``lmp`` command that comes with the wheel, or None.

    Looked for beside the running interpreter first (a virtual environment used without
    activating it), then on the PATH.
    """
    return _beside_python("lmp")


def mpiexec_executable():
    """Path of the ``mpiexec`` that comes with the ``mpich`` wheel (beside the interpreter, then on the PATH), or None."""
    return _beside_python("mpiexec")


def _beside_python(name):
    beside = Path(sys.executable).parent / name
    if beside.is_file() and os.access(beside, os.X_OK):
        return str(beside)
    return shutil.which(name)


#: MPICH's handle of MPI_COMM_WORLD (mpi.h: ``#define MPI_COMM_WORLD ((MPI_Comm)0x44000000)``).
_MPICH_COMM_WORLD = 0x44000000


def abort_world(code: int) -> None:
    """MPI_Abort every rank of this ``mpiexec`` launch (MPICH from the ``mpich`` wheel), so that none waits
    for a rank that failed; does nothing when MPI cannot be reached.
    """
    path = _preload_mpi()
    if path is None:
        return
    lib = ctypes.CDLL(str(path), mode=ctypes.RTLD_GLOBAL)
    initialized = ctypes.c_int(0)
    lib.MPI_Initialized(ctypes.byref(initialized))
    if not initialized.value:
        lib.MPI_Init(None, None)
    lib.MPI_Abort(ctypes.c_int(_MPICH_COMM_WORLD), ctypes.c_int(code))

