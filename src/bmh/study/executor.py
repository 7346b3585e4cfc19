"""The one executor interface for many-run work.

Every study (calibration, sensitivity, design sweeps) submits independent tasks through a
:class:`concurrent.futures.Executor`: local worker processes by default, or the executor
of a Dask cluster the user already has (``kind="dask"``, ``address="tcp://..."``). No job
system of our own: the standard library's process pool and Dask's
``Client.get_executor()`` both implement the same ``submit``/``map`` protocol.

Local worker processes die with their parent: each worker asks the Linux kernel for a
SIGKILL when its parent dies (``prctl(PR_SET_PDEATHSIG)``) and, on every platform, polls
its parent's pid in a daemon thread, so a ``kill -9`` of ``bmh study``/``bmh calibrate``
leaves no worker behind (and with the workers gone, multiprocessing's resource tracker
sees its pipe close and exits too).
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from typing import ParamSpec, TypeVar

from bmh.errors import InputError

_P = ParamSpec("_P")
_T = TypeVar("_T")

KINDS = ("process", "serial", "dask")
#: seconds between two checks of the parent pid in a worker
PARENT_POLL_S = 0.5
#: seconds to wait for a Dask scheduler before giving up
DASK_CONNECT_TIMEOUT_S = 10.0


class SerialExecutor(Executor):
    """Runs each call at submit time in this process (debugging, tests, one core)."""

    def submit(self, fn: Callable[_P, _T], /, *args: _P.args, **kwargs: _P.kwargs) -> Future[_T]:
        fut: Future[_T] = Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except BaseException as exc:
            if isinstance(exc, KeyboardInterrupt):
                raise
            fut.set_exception(exc)
        return fut


def _die_with_parent(parent_pid: int) -> None:
    """Worker initializer: end this process when ``parent_pid`` is gone."""
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            PR_SET_PDEATHSIG = 1
            libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):  # pragma: no cover - exotic libc: the thread below suffices
            pass
    # the parent may have died before prctl (or we are not on Linux): poll
    if os.getppid() != parent_pid:
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(PARENT_POLL_S)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, name="bmh-parent-watch", daemon=True).start()
    # Ctrl-C goes to the whole process group: the parent handles it, workers just stop
    # when the parent shuts the pool down
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def process_pool(workers: int | None = None) -> ProcessPoolExecutor:
    """A local pool of spawned worker processes that die with this process."""
    n = workers or os.cpu_count() or 1
    # spawn: workers start clean (no inherited Numba/threads state); each loads the
    # Numba cache once
    return ProcessPoolExecutor(max_workers=n, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_die_with_parent, initargs=(os.getpid(),))


def dask_client(address: str, *, timeout_s: float | None = None):
    """A ``distributed.Client`` connected to the scheduler at ``address``; an unreachable
    scheduler is one :class:`InputError` line."""
    try:
        from distributed import Client
    except ImportError:
        raise InputError("executor 'dask' needs dask.distributed: pip install 'bmh[dask]'") from None
    if not address:
        raise InputError("executor 'dask' needs the address of a running Dask scheduler (tcp://host:port)")
    try:
        return Client(address, timeout=DASK_CONNECT_TIMEOUT_S if timeout_s is None else timeout_s,
                      set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        why = " ".join(str(exc).split()) or type(exc).__name__
        raise InputError(f"cannot reach the Dask scheduler at {address}: {why}") from None


@contextlib.contextmanager
def make_executor(kind: str = "process", workers: int | None = None, *, address: str | None = None) -> Iterator[Executor]:
    """Context manager yielding an executor.

    Parameters
    ----------
    kind : {"process", "serial", "dask"}
        ``process``: a local pool of ``workers`` processes (default: the number of CPUs);
        ``serial``: this process; ``dask``: the executor of the Dask cluster at
        ``address`` (``dask.distributed`` must be installed: ``pip install 'bmh[dask]'``).
        The connection is made here, before any run: an unreachable scheduler raises
        :class:`~bmh.errors.InputError` ("cannot reach the Dask scheduler at ...").
    workers : int, optional
        Worker processes of the local pool (ignored by ``serial`` and ``dask``).
    address : str, optional
        ``tcp://host:port`` of a running Dask scheduler (``kind="dask"``).
    """
    if kind not in KINDS:
        raise InputError(f"executor {kind!r}: expected one of {list(KINDS)}")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise InputError(f"workers {workers!r}: expected an integer >= 1")
    if kind == "serial":
        yield SerialExecutor()
        return
    if kind == "process":
        ex = process_pool(workers)
        try:
            yield ex
        except BaseException:
            # interrupted or failed: do not wait for queued tasks
            ex.shutdown(wait=True, cancel_futures=True)
            raise
        ex.shutdown(wait=True)
        return
    client = dask_client(address or "")
    try:
        yield client.get_executor()
    finally:
        client.close()


def worker_count(executor: Executor) -> int:
    """How many tasks the executor runs at once (for chunking work)."""
    if isinstance(executor, SerialExecutor):
        return 1
    n = getattr(executor, "_max_workers", None)
    if isinstance(n, int):
        return n
    client = getattr(executor, "_client", None)
    if client is not None:
        try:
            return max(1, sum(client.nthreads().values()))
        except Exception:
            return 2
    return os.cpu_count() or 1
