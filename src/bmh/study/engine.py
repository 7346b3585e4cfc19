"""Running many independent runs through an executor, in chunks, journaled as they finish.

One loop for studies, calibration and screening: the items are split into chunks (several
runs per task, so that process/Dask overhead is paid once per chunk), at most a few
chunks per worker are in flight, and every finished chunk is handed to ``on_done`` (which
journals it) before the next one is awaited -- so an interruption loses only the chunks in
flight. Results are keyed by the caller's run ids: the order in which chunks finish does
not matter, and a chunk that Dask re-runs after a worker loss cannot duplicate a run.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Executor, Future, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from bmh.errors import BmhError

__all__ = ["WorkerLost", "chunk_size_for", "run_chunks"]

#: chunks in flight per worker
IN_FLIGHT_PER_WORKER = 3
MAX_CHUNK = 32


class WorkerLost(BmhError):
    """A worker process died while it ran part of the work."""


def chunk_size_for(n_items: int, workers: int) -> int:
    """Runs per task: large enough to amortise the per-task overhead (~1-20 ms), small
    enough that every worker gets several tasks and the journal is written often."""
    if n_items <= 0:
        return 1
    return int(max(1, min(MAX_CHUNK, math.ceil(n_items / (max(1, workers) * 8)))))


def _is_killed_worker(exc: BaseException) -> bool:
    return type(exc).__name__ == "KilledWorker"


def run_chunks(
    executor: Executor,
    fn: Callable[..., list[Any]],
    context: Any,
    items: Sequence[Any],
    *,
    chunk_size: int,
    workers: int,
    on_done: Callable[[list[Any], list[Any]], None],
    on_lost: Callable[[list[Any], str], list[Any]] | None = None,
    what: str = "study",
    journaled: bool = True,
) -> None:
    """Run ``fn(context, chunk)`` (a top-level, picklable function returning one result
    per item of ``chunk``) for every chunk of ``items``.

    ``on_done(chunk_items, results)`` is called in this process for each finished chunk.
    A chunk whose Dask worker was lost more often than the scheduler retries
    (``KilledWorker``) gets ``on_lost(chunk_items, message)`` results (recorded as failed
    runs) when ``on_lost`` is given. A local worker that dies (killed, out of memory) breaks
    the process pool: :class:`WorkerLost` is raised after every finished chunk has been
    handed over, with a message saying that rerunning the command resumes.
    """
    chunks = [list(items[i:i + chunk_size]) for i in range(0, len(items), chunk_size)]
    limit = max(1, workers) * IN_FLIGHT_PER_WORKER
    pending: dict[Future, list[Any]] = {}
    nxt = 0
    try:
        while nxt < len(chunks) or pending:
            while nxt < len(chunks) and len(pending) < limit:
                pending[executor.submit(fn, context, chunks[nxt])] = chunks[nxt]
                nxt += 1
            done, _ = wait(list(pending), return_when=FIRST_COMPLETED)
            lost: BaseException | None = None
            for fut in done:
                chunk = pending.pop(fut)
                try:
                    res = fut.result()
                except BrokenProcessPool as exc:
                    lost = exc
                    continue
                except Exception as exc:
                    if _is_killed_worker(exc) and on_lost is not None:
                        res = on_lost(chunk, "a Dask worker died while running this run, more often than the "
                                             f"scheduler retries ({' '.join(str(exc).split())[:200]})")
                    else:
                        raise
                on_done(chunk, res)
            if lost is not None:
                # hand over what else has finished, then stop
                for fut in list(pending):
                    if fut.done() and not fut.cancelled() and fut.exception() is None:
                        on_done(pending.pop(fut), fut.result())
                hint = ("every finished run is kept in the journal: run the same command again to resume"
                        if journaled else "run it again")
                raise WorkerLost(
                    f"a worker process died (killed, or out of memory?) while running part of the {what}; {hint}"
                ) from None
    finally:
        for fut in pending:
            fut.cancel()
