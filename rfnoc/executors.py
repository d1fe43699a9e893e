"""Where sweep chunks run: in this process, local worker processes, or a Dask cluster.

Each executor calls ``on_done(chunk, rows)`` in this process as chunks finish, in any
order; a chunk whose worker raised comes back as error rows, never as a crash.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import sys
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from .sweep import Chunk, error_rows, run_chunk

OnDone = Callable[[Chunk, list[dict[str, Any]]], None]
ATTEMPTS = 3  # a chunk whose worker dies this many times is reported as failed
BLAS_THREADS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def pin_blas_threads() -> None:
    """One BLAS thread per worker: the core works on 3x3 matrices, where threads only cost
    (a pool with threaded BLAS was measured 5x slower than serial). Read at BLAS start-up,
    so it must be set before a worker imports numpy."""
    for name in BLAS_THREADS:
        os.environ[name] = "1"


def _safe_run(chunk: Chunk) -> list[dict[str, Any]]:
    try:
        return run_chunk(chunk)
    except Exception as e:  # a numerical or I/O fault in one chunk must not stop the sweep
        return error_rows(chunk, f"{type(e).__name__}: {e}")


def run_serial(chunks: Sequence[Chunk], on_done: OnDone) -> None:
    for c in chunks:
        on_done(c, _safe_run(c))


def _worker_init() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle


def run_local(chunks: Sequence[Chunk], on_done: OnDone, workers: int) -> None:
    """A process pool; if a worker dies the pool is rebuilt and unfinished chunks resubmitted."""
    pin_blas_threads()
    if sys.platform.startswith("linux"):
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload(["rfnoc.sweep"])  # workers fork from a process that has imported rfnoc
    else:
        ctx = mp.get_context("spawn")
    attempts = {c.key: 0 for c in chunks}
    pending = list(chunks)
    while pending:
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init)
        futures: dict[Future[list[dict[str, Any]]], Chunk] = {}
        try:
            for c in pending:
                attempts[c.key] += 1
                futures[pool.submit(_safe_run, c)] = c
            pending = []
            while futures:
                done, _ = wait(futures, return_when=FIRST_COMPLETED)
                for f in done:
                    c = futures.pop(f)
                    try:
                        on_done(c, f.result())
                    except BrokenProcessPool:
                        if attempts[c.key] >= ATTEMPTS:
                            on_done(c, error_rows(c, f"worker process died {ATTEMPTS} times"))
                        else:
                            pending.append(c)
        finally:
            pool.shutdown(wait=not pending, cancel_futures=True)


def run_dask(chunks: Sequence[Chunk], on_done: OnDone, workers: int, scheduler: str | None) -> None:
    """Dask distributed: the scheduler at ``scheduler``, or a local cluster of ``workers`` processes.

    Tasks are whole chunks (about a second of work: Dask costs milliseconds per task) and are
    retried on a lost worker; results are the same whichever worker runs them.
    """
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise RuntimeError("the dask executor needs the extra: pip install 'rfnoc[dask]'") from None
    pin_blas_threads()
    cluster = None
    if scheduler is None:
        cluster = LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=40
        )
    client = Client(cluster if cluster is not None else scheduler, timeout="30s")
    try:
        by_key = {f"rfnoc-chunk-{c.key}": c for c in chunks}
        futures = [client.submit(_safe_run, c, key=k, retries=ATTEMPTS - 1, pure=False) for k, c in by_key.items()]
        for fut in as_completed(futures):
            c = by_key[fut.key]
            try:
                on_done(c, fut.result())
            except Exception as e:  # retries exhausted: the chunk's workers kept dying
                on_done(c, error_rows(c, f"dask: {type(e).__name__}: {e}"))
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
