"""Where sweep chunks run: in this process, local worker processes, or a Dask cluster.

Each executor calls ``on_done(chunk, lines)`` in this process as chunks finish, in any
order; a chunk whose worker raised comes back as error rows, never as a crash, except a
full disk (:class:`DiskFull`), which ends the sweep. Local workers import the same rfnoc
as this process, and die with it: nothing keeps running after the sweep is killed.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import select
import signal
import site
import sys
import threading
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # imported where used, so that the command line can start the workers before it loads them
    from .sweeps import Chunk

OnDone = Callable[["Chunk", str], None]  # a chunk and its results.csv lines
ATTEMPTS = 3  # a chunk whose worker dies this many times is reported as failed
AHEAD = 2  # chunks submitted per worker: one running, one waiting, so that no worker waits for the next
BLAS_THREADS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def pin_blas_threads() -> None:
    """One BLAS thread per worker: the core works on 3x3 matrices, where threads only cost
    (a pool with threaded BLAS was measured 5x slower than serial). Read at BLAS start-up,
    so it must be set before a worker imports numpy (Dask's workers inherit it from here)."""
    for name in BLAS_THREADS:
        os.environ[name] = "1"


def _safe_run(chunk: Chunk) -> str:
    from .sweeps import error_rows, raise_if_disk_full, run_chunk

    try:
        return run_chunk(chunk)
    except OSError as e:
        raise_if_disk_full(e, chunk.log_dir or "the sweep's logs")  # nothing more can be written: end the sweep
        return error_rows(chunk, f"{type(e).__name__}: {e}")
    except Exception as e:  # a numerical or I/O fault in one chunk must not stop the sweep
        return error_rows(chunk, f"{type(e).__name__}: {e}")


def run_serial(chunks: Iterable[Chunk], on_done: OnDone) -> None:
    for c in chunks:
        on_done(c, _safe_run(c))


def _worker_init(parent: int) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    threading.Thread(target=_die_with, args=(parent,), daemon=True, name="rfnoc-parent-watch").start()


def _die_with(pid: int) -> None:
    """Kill this worker the moment process ``pid`` (the sweep) ends, however it ends (SIGKILL too).

    A worker's parent is the forkserver, not the sweep, so a parent-death signal would not
    do; a pidfd becomes readable when the process it refers to exits."""
    try:
        fd = os.pidfd_open(pid)
    except (AttributeError, OSError):  # no pidfd (old kernel): poll
        while True:
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                break
            threading.Event().wait(0.2)
    else:
        select.select([fd], [], [])
    os.kill(os.getpid(), signal.SIGKILL)


PACKAGE = Path(__file__).resolve().parent  # the rfnoc this process imported

# Run in a worker before any chunk: says where it imports rfnoc from, or raises the real reason it cannot.
_PROBE = (
    "import os, rfnoc.sweeps, rfnoc.executors\n"
    "if os.path.realpath(rfnoc.__file__) != {expected!r}:\n"
    "    raise ImportError(f'workers import rfnoc from {{rfnoc.__file__}}, not {expected}')"
)


@contextlib.contextmanager
def _worker_environment() -> Iterator[None]:
    """Start the forkserver with one BLAS thread, importing the rfnoc this process imported:
    Python 3.11's forkserver ignores the parent's sys.path and puts the working directory first,
    so a folder named rfnoc there, or a checkout beside an installed copy, would be imported
    instead. No working directory on the path, and the directory holding this process's rfnoc
    first. This process's environment is restored afterwards."""
    names = (*BLAS_THREADS, "PYTHONSAFEPATH", "PYTHONPATH")
    saved = {n: os.environ.get(n) for n in names}
    here = str(PACKAGE.parent)
    installed = {os.path.realpath(d) for d in [*site.getsitepackages(), site.getusersitepackages()]}
    first = [] if here in installed else [here]  # an installed copy is found there anyway, after the stdlib
    path = os.pathsep.join([*first, *([saved["PYTHONPATH"]] if saved["PYTHONPATH"] else [])])
    os.environ.update({**dict.fromkeys(BLAS_THREADS, "1"), "PYTHONSAFEPATH": "1", "PYTHONPATH": path})
    if not path:
        del os.environ["PYTHONPATH"]  # an empty one could put the working directory back on the path
    try:
        if sys.platform.startswith("linux"):
            from multiprocessing import forkserver

            forkserver.ensure_running()
        yield
    finally:
        for n, v in saved.items():
            if v is None:
                os.environ.pop(n, None)
            else:
                os.environ[n] = v


def _death(pool: ProcessPoolExecutor) -> str:
    """How the pool's dead workers ended (exit code or signal), for the error rows."""
    codes = [p.exitcode for p in getattr(pool, "_processes", {}).values() if p.exitcode not in (None, 0)]
    if not codes:
        return "worker process died"
    code = codes[0]
    if code < 0:
        name = signal.Signals(-code).name
        return f"worker process killed by {name}" + (" (out of memory?)" if name == "SIGKILL" else "")
    return f"worker process exited with code {code}"


def _context() -> Any:
    if not sys.platform.startswith("linux"):
        return mp.get_context("spawn")
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(["rfnoc.sweeps", "rfnoc.engine.preload"])  # workers fork from a process ready to run
    return ctx


def start_local_workers() -> None:
    """Start the forkserver now, so that its imports and kernel load overlap the sweep's planning."""
    if sys.platform.startswith("linux"):
        _context()
        with _worker_environment():
            pass  # _worker_environment starts the forkserver


def run_local(chunks: Iterable[Chunk], on_done: OnDone, workers: int) -> None:
    """A process pool, kept a few chunks ahead of its workers (a streamed grid makes its chunks as they are
    taken); if a worker dies the pool is rebuilt and its unfinished chunks resubmitted."""
    from .sweeps import error_rows

    ctx = _context()
    source = iter(chunks)
    attempts: dict[str, int] = {}
    again: list[Chunk] = []  # chunks of a pool that broke
    probed = False
    while True:
        futures: dict[Future[str], Chunk] = {}
        with _deferred_signals():  # a Ctrl-C while workers start takes effect once they have started
            with _worker_environment():
                pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init,
                                           initargs=(os.getpid(),))  # fmt: skip
            try:
                if not probed:
                    _probe(pool)
                    probed = True
            except BaseException:
                pool.shutdown(wait=True, cancel_futures=True)
                raise
        broken = False
        try:
            while True:
                while not broken and len(futures) < AHEAD * workers:
                    c = again.pop() if again else next(source, None)
                    if c is None:
                        break
                    attempts[c.key] = attempts.get(c.key, 0) + 1
                    futures[pool.submit(_safe_run, c)] = c
                if not futures:
                    break
                done, _ = wait(futures, return_when=FIRST_COMPLETED)
                for f in done:
                    c = futures.pop(f)
                    try:
                        rows = f.result()
                    except BrokenProcessPool:
                        broken = True
                        if attempts[c.key] >= ATTEMPTS:
                            on_done(c, error_rows(c, f"{_death(pool)}, {ATTEMPTS} times"))
                        else:
                            again.append(c)
                        continue
                    on_done(c, rows)
        finally:
            pool.shutdown(wait=not broken, cancel_futures=True)
        if not broken:
            return


def _probe(pool: ProcessPoolExecutor) -> None:
    try:
        pool.submit(exec, _PROBE.format(expected=str(PACKAGE / "__init__.py"))).result()
    except BrokenProcessPool:
        raise RuntimeError(f"the worker processes cannot start: {_death(pool)}") from None
    except Exception as e:
        raise RuntimeError(f"the worker processes cannot run rfnoc: {type(e).__name__}: {e}") from None


@contextlib.contextmanager
def _deferred_signals() -> Iterator[None]:
    """Hold SIGINT and SIGTERM back for the duration, then deliver them (outside the main thread: no-op)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    saved = {sig: signal.signal(sig, lambda s, _: caught.append(s)) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, handler in saved.items():
            signal.signal(sig, handler)
        if caught:
            signal.raise_signal(caught[0])


def run_dask(chunks: Iterable[Chunk], on_done: OnDone, workers: int, scheduler: str | None) -> None:
    """Dask distributed: the scheduler at ``scheduler``, or a local cluster of ``workers`` processes.

    Tasks are whole chunks (about a second of work: Dask costs milliseconds per task), kept a few per
    worker thread ahead (a streamed grid makes its chunks as they are taken), and are retried on a
    lost worker; results are the same whichever worker runs them.
    """
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise RuntimeError("the dask executor needs the extra: pip install 'rfnoc[dask]'") from None
    from .sweeps import error_rows

    pin_blas_threads()
    cluster = None
    if scheduler is None:
        cluster = LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=40
        )
    client = Client(cluster if cluster is not None else scheduler, timeout="30s")
    try:
        source, by_key, running = iter(chunks), {}, as_completed()
        ahead = AHEAD * max(workers, sum(client.nthreads().values()))

        def submit() -> bool:
            c = next(source, None)
            if c is None:
                return False
            by_key[key := f"rfnoc-chunk-{c.key}"] = c
            running.add(client.submit(_safe_run, c, key=key, retries=ATTEMPTS - 1, pure=False))
            return True

        while len(by_key) < ahead and submit():
            pass
        for fut in running:
            c = by_key.pop(fut.key)
            submit()
            try:
                on_done(c, fut.result())
            except Exception as e:  # retries exhausted: the chunk's workers kept dying
                on_done(c, error_rows(c, f"dask: {type(e).__name__}: {e}"))
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
