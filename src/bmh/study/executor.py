"""The one executor interface for many-run work.

Every study (calibration, sensitivity, design sweeps) submits independent runs through a
:class:`concurrent.futures.Executor`: local worker processes by default, or the executor
of a Dask cluster the user already has (``kind="dask"``, ``address="tcp://..."``). No job
system of our own: the standard library's process pool and Dask's
``Client.get_executor()`` both implement the same ``submit``/``map`` protocol.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
from collections.abc import Iterator
from concurrent.futures import Executor, Future, ProcessPoolExecutor

from bmh.errors import InputError

KINDS = ("process", "serial", "dask")


class SerialExecutor(Executor):
    """Runs each call at submit time in this process (debugging, tests, one core)."""

    def submit(self, fn, /, *args, **kwargs):  # type: ignore[override]
        fut: Future = Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # noqa: BLE001 - delivered through the future
            fut.set_exception(exc)
        return fut


@contextlib.contextmanager
def make_executor(kind: str = "process", workers: int | None = None, *, address: str | None = None) -> Iterator[Executor]:
    """Context manager yielding an executor.

    Parameters
    ----------
    kind : {"process", "serial", "dask"}
        ``process``: a local pool of ``workers`` processes (default: the number of CPUs);
        ``serial``: this process; ``dask``: the executor of the Dask cluster at
        ``address`` (``dask.distributed`` must be installed: ``pip install 'bmh[dask]'``).
    """
    if kind not in KINDS:
        raise InputError(f"executor {kind!r}: expected one of {list(KINDS)}")
    if workers is not None and workers < 1:
        raise InputError(f"workers {workers!r}: expected >= 1")
    if kind == "serial":
        yield SerialExecutor()
        return
    if kind == "process":
        n = workers or os.cpu_count() or 1
        # spawn: workers start clean (no inherited Numba/threads state); each loads the
        # Numba cache once
        with ProcessPoolExecutor(max_workers=n, mp_context=multiprocessing.get_context("spawn")) as ex:
            yield ex
        return
    try:
        from distributed import Client
    except ImportError:
        raise InputError("executor 'dask' needs dask.distributed: pip install 'bmh[dask]'") from None
    if not address:
        raise InputError("executor 'dask' needs --address of a running Dask scheduler (tcp://host:port)")
    client = Client(address)
    try:
        yield client.get_executor()
    finally:
        client.close()
