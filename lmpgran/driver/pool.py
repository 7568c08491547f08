"""A local pool of worker processes that survives a worker's death and stops on request.

Like :class:`concurrent.futures.ProcessPoolExecutor` (spawned processes, one task at a time
each, reused from task to task), but a worker that dies — a segfault, ``kill -9``, the OOM
killer — fails only the task it was running, with :class:`lmpgran.errors.WorkerDied` naming
the signal, and is replaced; the other workers and tasks go on.  :meth:`WorkerPool.stop`
forwards a stop to every worker (SIGTERM, which a worker turns into a stop at its run's next
chunk, see :mod:`lmpgran.driver.signals`) and, after a grace period, kills those still busy.

A worker's log records go back through its pipe and are handled by the parent's loggers (at the
levels the parent's had when the pool started), so the parent's handlers decide where they go.  A
worker holds no multiprocessing primitive of its own: its progress bars share a thread lock
(:func:`lmpgran.progress.use_thread_lock`), since a semaphore of a worker that is killed is never released
and the resource tracker reports it leaked when the parent exits.
"""

from __future__ import annotations

import concurrent.futures as cf
import ctypes
import logging
import logging.handlers
import multiprocessing
import os
import queue
import signal
import threading
import time

from lmpgran import progress
from lmpgran.errors import WorkerDied

#: Messages from a worker: a log record, or the end of a task.
_LOG, _DONE = "log", "done"


def _die_with_parent():
    """Be killed when the parent dies (Linux), so no orphan keeps writing a run folder."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        pass


class _Outbox:
    """The queue a worker's :class:`logging.handlers.QueueHandler` puts its records in: the pipe to the parent."""

    def __init__(self, conn):
        self.conn, self.lock = conn, threading.Lock()

    def send(self, message):
        with self.lock:  # records may come from any thread of the worker
            self.conn.send(message)

    def put_nowait(self, record):
        self.send((_LOG, record))


def _log_to(outbox, levels):
    """Send this worker's log records to the parent, at the parent's levels (``{logger name: level}``)."""
    root = logging.getLogger()
    for handler in list(root.handlers):
        root.removeHandler(handler)
    root.addHandler(logging.handlers.QueueHandler(outbox))
    for name, level in levels.items():
        logging.getLogger(name or None).setLevel(level)


def _serve(conn, slot, initializer, initargs, levels):
    """Worker process ``slot``: run (function, args) tasks from the pipe until it closes."""
    from lmpgran.driver import signals

    _die_with_parent()
    outbox = _Outbox(conn)
    _log_to(outbox, levels)
    progress.use_thread_lock()
    signals.install_worker_handlers()
    if initializer is not None:
        initializer(slot, *initargs)
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return
        if task is None:
            return
        function, args = task
        try:
            outbox.send((_DONE, True, function(*args)))
        except BaseException as err:  # noqa: BLE001 - handed back to the caller
            outbox.send((_DONE, False, err))


class _Worker:
    """One worker process and the thread in the parent that feeds it."""

    def __init__(self, pool, slot):
        self.pool, self.slot, self.process, self.conn = pool, slot, None, None

    def start(self):
        parent, child = self.pool.context.Pipe()
        self.process = self.pool.context.Process(target=_serve, args=(child, self.slot, self.pool.initializer,
                                                                      self.pool.initargs, self.pool.levels),
                                                 daemon=True)
        self.process.start()
        child.close()
        self.conn = parent

    def run(self, future, function, args):
        if self.process is None or not self.process.is_alive():
            self.start()
        pid = self.process.pid
        self.pool.busy[pid] = self
        try:
            self.conn.send((function, args))
            ok, value = self._answer()
        except (EOFError, OSError):  # the process died while it ran the task
            self.process.join(5)
            future.set_exception(WorkerDied(self.process.exitcode))
            self.pool.deaths += 1
            self.process = None
            return
        finally:
            self.pool.busy.pop(pid, None)
        if ok:
            future.set_result(value)
        else:
            future.set_exception(value)

    def _answer(self):
        """The task's (ok, value), handling the log records the worker sends before it."""
        while (message := self.conn.recv())[0] == _LOG:
            record = message[1]
            logging.getLogger(record.name).handle(record)
        return message[1:]

    def close(self):
        if self.process is not None and self.process.is_alive():
            try:
                self.conn.send(None)
            except OSError:
                pass
            self.process.join(5)
            if self.process.is_alive():
                self.process.kill()
                self.process.join()


class WorkerPool(cf.Executor):
    """A :class:`concurrent.futures.Executor` of ``workers`` spawned processes (see the module docstring).

    Parameters
    ----------
    workers : int
    initializer : callable or None
        ``initializer(slot, *initargs)`` runs in each worker process when it starts, and in its
        replacement (``slot``: 0 … workers − 1, the same for a replacement).
    initargs : tuple
    """

    def __init__(self, workers: int, initializer=None, initargs=()):
        self.context = multiprocessing.get_context("spawn")
        #: The levels a worker's loggers take: the parent's, as the pool starts.
        self.levels = {name: logging.getLogger(name or None).getEffectiveLevel() for name in ("", "lmpgran")}
        self.initializer, self.initargs = initializer, initargs
        self.tasks: queue.Queue = queue.Queue()
        self.busy: dict[int, _Worker] = {}
        self.deaths = 0
        self.workers = [_Worker(self, slot) for slot in range(workers)]
        self.threads = [threading.Thread(target=self._feed, args=(w,), daemon=True) for w in self.workers]
        for thread in self.threads:
            thread.start()

    def _feed(self, worker):
        while (item := self.tasks.get()) is not None:
            future, function, args = item
            if future.set_running_or_notify_cancel():
                worker.run(future, function, args)
        worker.close()

    def submit(self, fn, /, *args, **kwargs):
        """Queue ``fn(*args)`` (positional arguments only, picklable) for the next free worker."""
        if kwargs:
            raise TypeError("WorkerPool.submit takes positional arguments only")
        future = cf.Future()
        self.tasks.put((future, fn, args))
        return future

    def stop(self, signum: int = signal.SIGTERM) -> None:
        """Ask every busy worker to stop its task (it ends at its run's next chunk)."""
        for pid in list(self.busy):
            try:
                os.kill(pid, signal.SIGTERM if signum != signal.SIGINT else signal.SIGINT)
            except ProcessLookupError:
                pass

    def kill_busy(self) -> None:
        """Kill every worker still running a task (their points keep their last checkpoints)."""
        for pid in list(self.busy):
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        """Stop the workers once their tasks are done (``cancel_futures``: drop the queued ones)."""
        if cancel_futures:
            while True:
                try:
                    item = self.tasks.get_nowait()
                except queue.Empty:
                    break
                if item is not None:
                    item[0].cancel()
        for _ in self.threads:
            self.tasks.put(None)
        if wait:
            deadline = time.monotonic() + 30
            for thread in self.threads:
                thread.join(max(0.0, deadline - time.monotonic()))
