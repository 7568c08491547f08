"""Where a sweep runs.

A local pool of worker processes (:class:`LocalPool`) or a Dask cluster (:class:`DaskCluster`), each a frozen value that
opens a :class:`concurrent.futures.Executor`.

>>> LocalPool(workers=2).width(runs=5), LocalPool(workers=8).width(runs=3)
(2, 3)
>>> DaskCluster("tls://scheduler:8786").shows_run_bars
False
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Protocol

from lmpgran.driver import signals
from lmpgran.driver.pool import WorkerPool
from lmpgran.errors import ParameterError


class Executor(Protocol):
    """Where a sweep's runs execute (:class:`LocalPool`, :class:`DaskCluster`)."""

    #: Whether per-run progress bars can be shown (the workers write to this terminal).
    shows_run_bars: ClassVar[bool]

    def width(self, runs: int) -> int:
        """Runs at a time, for ``runs`` runs to do."""
        ...

    def open(self, runs: int, initializer: Callable[[int], None] | None = None) -> contextlib.AbstractContextManager:
        """A context manager yielding the :class:`concurrent.futures.Executor` of ``runs`` runs."""
        ...


def _width(workers: int | None, runs: int) -> int:
    """``workers`` (default one per core), at most one per run to do, at least one."""
    return max(1, min(workers or os.cpu_count() or 1, runs or 1))


@dataclass(frozen=True)
class LocalPool:
    """Worker processes on this machine (:class:`~lmpgran.driver.pool.WorkerPool`: one engine per
    process, ``OMP_NUM_THREADS=1``; a worker that dies fails only its run, which the sweep retries once).

    Attributes
    ----------
    workers : int or None
        Worker processes (default one per core, at most one per run to do).
    """

    workers: int | None = None
    shows_run_bars: ClassVar[bool] = True

    def width(self, runs: int) -> int:
        """Worker processes for ``runs`` runs to do."""
        return _width(self.workers, runs)

    @contextlib.contextmanager
    def open(self, runs: int, initializer: Callable[[int], None] | None = None) -> Iterator[WorkerPool]:
        """The pool of :meth:`width` workers, each started with ``initializer(slot)``.

        Shut down on exit (at once, its queue dropped, when a stop was asked).
        """
        pool = WorkerPool(self.width(runs), initializer=initializer)
        try:
            yield pool
        finally:
            pool.shutdown(wait=not signals.requested(), cancel_futures=True)


@dataclass(frozen=True)
class DaskTLS:
    """Certificates for a ``tls://`` Dask scheduler (paths to PEM files).

    Attributes
    ----------
    ca_file : str
        The certificate authority that signed the scheduler's and workers' certificates.
    cert, key : str
        This client's certificate and its private key.
    """

    ca_file: str
    cert: str
    key: str

    def security(self) -> Any:
        """The ``distributed.Security`` of these certificates (encryption required)."""
        import distributed

        for name, path in (("tls-ca-file", self.ca_file), ("tls-cert", self.cert), ("tls-key", self.key)):
            if not Path(path).is_file():
                raise ParameterError(name, path, "no such file")
        return distributed.Security(tls_ca_file=self.ca_file, tls_client_cert=self.cert, tls_client_key=self.key,
                                    require_encryption=True)


@dataclass(frozen=True)
class DaskCluster:
    """A Dask cluster whose workers have lmpgran installed.

    Attributes
    ----------
    address : str
        ``"local"``: start a ``distributed.LocalCluster`` (TCP on 127.0.0.1, one thread per worker);
        otherwise the address of a running scheduler: ``tls://host:port`` (with ``tls``, or the
        certificates of the Dask config), or ``tcp://host:port`` on a trusted network only (no
        authentication: whoever reaches the port can run code on the workers).
    workers : int or None
        The LocalCluster's workers, and at most how many runs are given to the cluster at a time
        (default one per core of this machine, at most one per run to do).
    tls : DaskTLS or None
        Certificates for a ``tls://`` scheduler.
    """

    address: str = "local"
    workers: int | None = None
    tls: DaskTLS | None = None
    shows_run_bars: ClassVar[bool] = False

    def width(self, runs: int) -> int:
        """Runs given to the cluster at a time, for ``runs`` runs to do."""
        return _width(self.workers, runs)

    def _client(self, distributed: Any) -> Any:
        """A Client of a running scheduler; one line naming the address when it cannot be reached."""
        if self.address.startswith("tls://"):
            security = self.tls.security() if self.tls else distributed.Security()  # else: the Dask config's
        elif self.tls is not None:
            raise ParameterError("dask", self.address, "certificates were given: the address must be tls://HOST:PORT")
        else:
            security = None  # plain tcp:// has no authentication: for trusted networks only
        try:
            return distributed.Client(self.address, security=security, timeout="15s")
        except (OSError, TimeoutError, ValueError, TypeError) as err:
            raise ParameterError("dask", self.address, f"cannot connect: {' '.join(str(err).split())[:300]}") from None

    @contextlib.contextmanager
    def open(self, runs: int, initializer: Callable[[int], None] | None = None) -> Iterator[cf.Executor]:
        """The cluster's executor (``initializer`` is not used: Dask starts its own workers)."""
        try:
            import distributed
        except ImportError:
            raise ParameterError("dask", self.address, "needs dask.distributed: pip install 'lmpgran[dask]'") from None
        with contextlib.ExitStack() as stack:
            if self.address == "local":
                cluster = stack.enter_context(distributed.LocalCluster(
                    n_workers=self.width(runs), threads_per_worker=1, processes=True, protocol="tcp",
                    host="127.0.0.1", dashboard_address=":0", env={"OMP_NUM_THREADS": "1"}))
                client = stack.enter_context(distributed.Client(cluster))
            else:
                client = stack.enter_context(self._client(distributed))
            yield client.get_executor(pure=False)


def executor_of(workers: int | None = None, dask: str | None = None, tls: DaskTLS | None = None) -> Executor:
    """The executor the command line's ``--workers``, ``--dask`` and ``--tls-*`` name."""
    if dask is None:
        if tls is not None:
            raise ParameterError("tls-ca-file", tls.ca_file, "certificates are for a Dask scheduler: give --dask")
        return LocalPool(workers)
    return DaskCluster(dask, workers, tls)
