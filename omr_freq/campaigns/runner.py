"""Chunks of independent work on any executor, surviving lost workers and interrupts.

The campaigns of :mod:`omr_freq.montecarlo` (and through them the sweeps of
:mod:`omr_freq.sensitivity`) hand :func:`execute` a task ``task(start, stop)`` and the chunks of
run indices still to do. Each chunk's result depends only on its run indices, so a chunk tried
again gives the same numbers, and :func:`execute` can:

* **retry a lost chunk**: a worker that died (a broken process pool: the OOM killer, a
  pre-empted node), a lost Dask worker, or an unexpected exception in the chunk. The chunk runs
  again, on a fresh process pool where the old one broke (a pool the caller passed is replaced
  by one of the runner's own with as many workers), up to ``retries`` times; then a
  :class:`~omr_freq.errors.CampaignError` names the chunk, its runs and the cause. An
  :class:`~omr_freq.errors.OmrFreqError` raised by the task is the toolkit refusing bad input:
  it is not retried.
* **stop on SIGINT or SIGTERM**: the pending chunks are cancelled, the runner's own worker
  processes terminated, and :class:`~omr_freq.errors.CampaignInterrupted` raised. ``on_done``
  (which writes the checkpoint) runs with the signals held back, so a signal never cuts a
  checkpoint record short.
* show **progress** on stderr (tqdm): runs done, runs/s, the expected finish, retries so far.

Executors: ``"serial"`` (in this process), ``None`` (the shared local pool,
:func:`default_executor`), an ``int`` (a process pool of that many workers for this call), or
any :class:`concurrent.futures.Executor` (threads, processes, a Dask ``client.get_executor()``).
"""

from __future__ import annotations

import atexit
import contextlib
import multiprocessing
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import (
    FIRST_COMPLETED,
    BrokenExecutor,
    CancelledError,
    Executor,
    Future,
    ProcessPoolExecutor,
    wait,
)
from dataclasses import dataclass
from typing import Any, Literal

from omr_freq.errors import CampaignError, CampaignInterrupted, OmrFreqError, ParameterError
from omr_freq.threads import limit_blas_threads

__all__ = [
    "RETRIES",
    "Chunk",
    "ExecutorLike",
    "abandon",
    "chunk_bounds",
    "default_executor",
    "execute",
    "plan_chunks",
    "worker_count",
]

#: Attempts after the first that a lost or failing chunk gets (``retries`` of :func:`execute`).
RETRIES = 3
#: How often (s) the runner wakes up to notice a signal while it waits for chunks.
_POLL_S = 0.2

ExecutorLike = Executor | Literal["serial"] | int | None


@dataclass(frozen=True)
class Chunk:
    """Runs ``start`` .. ``stop - 1``, the ``index``-th chunk of a call to :func:`execute`."""

    index: int
    start: int
    stop: int

    @property
    def runs(self) -> int:
        """Number of runs."""
        return self.stop - self.start

    def __str__(self) -> str:
        return f"chunk {self.index} (runs {self.start}..{self.stop - 1})"


# --- chunking ----------------------------------------------------------------------------------


def chunk_bounds(
    runs: int, workers: int, chunk_size: int | None = None, largest: int | None = None
) -> list[tuple[int, int]]:
    """Task bounds tiling [0, runs): ``chunk_size`` runs each, or by default guided.

    Guided: each task takes half of each worker's share of what is left, down to a few runs, so
    that the workers finish together (on 2 cores that gave 2645 runs/s where fixed chunks of 63
    gave 2405, medians of 7); ``largest`` caps a task, so that a lost worker or an interrupt
    costs at most that many runs per worker and a checkpoint grows steadily.
    """
    if chunk_size is not None:
        return [(a, min(a + int(chunk_size), runs)) for a in range(0, runs, int(chunk_size))]
    smallest = max(1, min(8, runs // (4 * workers)))
    cap = runs if largest is None else max(1, int(largest))
    bounds, a = [], 0
    while a < runs:
        b = min(runs, a + min(cap, max(smallest, (runs - a) // (2 * workers))))
        bounds.append((a, b))
        a = b
    return bounds


def plan_chunks(
    todo: Sequence[tuple[int, int]], workers: int, chunk_size: int | None, largest: int | None
) -> list[Chunk]:
    """Chunks over the intervals ``todo`` ([start, stop) each, in order) still to run."""
    out: list[Chunk] = []
    for a, b in todo:
        for lo, hi in chunk_bounds(b - a, workers, chunk_size, largest):
            out.append(Chunk(len(out), a + lo, a + hi))
    return out


def worker_count(executor: ExecutorLike) -> int:
    """Workers an executor offers (1 for ``"serial"``; the local cores when it does not say)."""
    if executor == "serial":
        return 1
    if isinstance(executor, int):
        return int(executor)
    if executor is None:
        executor = default_executor()
    return max(1, int(getattr(executor, "_max_workers", 0) or os.cpu_count() or 1))


# --- process pools -----------------------------------------------------------------------------

_POOL: dict[str, ProcessPoolExecutor] = {}  # the shared pool, made on first use
_POOL_LOCK = threading.Lock()
# A forked child (a pool worker, a figure-drawing child, a user's fork) has its parent's pool
# object but none of its threads: it must make its own.
os.register_at_fork(after_in_child=_POOL.clear)


def _worker_init() -> None:
    # A Ctrl-C reaches the whole process group; the parent decides what happens to the workers.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    limit_blas_threads()  # the workers' matrices are small (omr_freq.threads)


def _new_pool(workers: int) -> ProcessPoolExecutor:
    """A process pool whose workers ignore SIGINT and use one BLAS thread; forked on Linux when
    this process has one thread (the workers inherit the loaded kernels and start in
    milliseconds), otherwise the platform's default start method."""
    ctx = None
    if (
        "fork" in multiprocessing.get_all_start_methods()
        and threading.active_count() == 1
        and sys.platform == "linux"
    ):
        ctx = multiprocessing.get_context("fork")
    return ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init)


def default_executor() -> ProcessPoolExecutor:
    """The shared process pool (one worker per core, ``os.cpu_count()``), made once and made
    again if it broke."""
    with _POOL_LOCK:
        pool = _POOL.get("pool")
        if pool is None or _is_broken(pool):
            if pool is None:
                atexit.register(_shutdown_pool)
            _POOL["pool"] = _new_pool(max(1, os.cpu_count() or 1))
        return _POOL["pool"]


def abandon(future: Future) -> None:
    """Give up ``future`` of the shared pool (:func:`default_executor`): cancelled if it has not
    started, else the pool's workers are stopped now (the next use makes a new pool), so that a
    caller that fails does not wait at exit for work nobody will read."""
    if future.cancel() or future.done():
        return
    with _POOL_LOCK:
        pool = _POOL.pop("pool", None)
    if pool is not None:
        _terminate(pool)


def _is_broken(pool: ProcessPoolExecutor) -> bool:
    # No public flag before Python 3.14; a broken or shut-down pool refuses work.
    return bool(getattr(pool, "_broken", False) or getattr(pool, "_shutdown_thread", False))


def _shutdown_pool() -> None:
    pool = _POOL.pop("pool", None)
    if pool is not None:
        pool.shutdown(wait=True, cancel_futures=True)


def _terminate(pool: ProcessPoolExecutor) -> None:
    """Stop a pool's workers now (running chunks are abandoned: they are recomputed on resume)."""
    stop = getattr(pool, "terminate_workers", None)  # Python >= 3.14
    if stop is not None:
        stop()
        return
    procs = list((getattr(pool, "_processes", None) or {}).values())
    for p in procs:
        with contextlib.suppress(Exception):
            p.terminate()
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        with contextlib.suppress(Exception):
            p.join(timeout=2.0)


class _Executor:
    """The executor in use, and how to replace it when it broke."""

    def __init__(self, executor: ExecutorLike) -> None:
        self.user = executor if isinstance(executor, Executor) else None
        self.shared = executor is None
        self.workers = worker_count(executor)
        if self.shared:
            self.pool: Executor = default_executor()
        elif isinstance(executor, int):
            self.pool = _new_pool(self.workers)
        else:
            self.pool = executor  # type: ignore[assignment]
        self.owned = not self.shared and self.user is None  # made here: shut down here
        self.generation = 0

    def renew(self) -> None:
        """A fresh process pool in place of a broken one."""
        old = self.pool
        if self.shared:
            with _POOL_LOCK:
                if _POOL.get("pool") is old:
                    _POOL.pop("pool")
            self.pool = default_executor()
        else:
            self.pool = _new_pool(self.workers)
            self.owned = True
        if old is not self.user:
            with contextlib.suppress(Exception):
                old.shutdown(wait=False, cancel_futures=True)
        self.generation += 1

    def terminates(self) -> bool:
        """Whether :meth:`stop` terminates the workers (a pool made here or the shared one)."""
        return isinstance(self.pool, ProcessPoolExecutor) and self.pool is not self.user

    def abandon(self, futures: Iterable[Future]) -> None:
        """What has not started does not start. A pool that :meth:`stop` terminates is left to
        fail its pending futures itself: one cancelled from here makes its manager thread raise
        InvalidStateError when the workers die, and the interpreter then hangs at exit
        (CPython 3.11-3.13, ``terminate_broken``)."""
        if not self.terminates():
            for fut in futures:
                fut.cancel()

    def stop(self) -> None:
        """Stop the workers this runner owns (the shared pool included); leave the caller's."""
        if self.terminates():
            _terminate(self.pool)
            if self.shared:
                with _POOL_LOCK:
                    if _POOL.get("pool") is self.pool:
                        _POOL.pop("pool")

    def close(self) -> None:
        if self.owned:
            self.pool.shutdown(wait=True)


# --- signals -----------------------------------------------------------------------------------


class _Stop(BaseException):
    """Raised by the signal handler inside the runner; becomes CampaignInterrupted."""

    def __init__(self, signum: int) -> None:
        self.signum = signum
        super().__init__(signum)


class _Signals:
    """SIGINT and SIGTERM raise :class:`_Stop`, except inside :meth:`held` (a checkpoint write),
    where they wait for its end."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self.holding = False

    def handler(self, signum: int, frame: object) -> None:
        self.signum = signum
        if not self.holding:
            raise _Stop(signum)

    @contextlib.contextmanager
    def installed(self) -> Iterator[None]:
        if threading.current_thread() is not threading.main_thread():
            yield  # signal handlers can only be set in the main thread
            return
        old = {s: signal.signal(s, self.handler) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            yield
        finally:
            for s, h in old.items():
                signal.signal(s, h)

    @contextlib.contextmanager
    def held(self) -> Iterator[None]:
        self.holding = True
        try:
            yield
        finally:
            self.holding = False
        if self.signum is not None:
            raise _Stop(self.signum)


# --- progress ----------------------------------------------------------------------------------


class _Progress:
    """A tqdm bar on stderr (runs, runs/s, expected finish, retries), or nothing."""

    def __init__(self, show: bool, total: int, done: int, label: str) -> None:
        self.bar = None
        if show:
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=done, unit="run", desc=label, leave=False,
                            file=sys.stderr, dynamic_ncols=True, smoothing=0.1)  # fmt: skip

    def update(self, runs: int) -> None:
        if self.bar is not None:
            self.bar.update(runs)

    def retried(self, count: int) -> None:
        if self.bar is not None:
            self.bar.set_postfix(retries=count)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


# --- the runner --------------------------------------------------------------------------------


@dataclass
class _State:
    done: int
    total: int
    retries: int = 0


def execute(
    task: Callable[[int, int], Any],
    chunks: Sequence[Chunk],
    executor: ExecutorLike,
    on_done: Callable[[Chunk, Any], None],
    *,
    retries: int = RETRIES,
    total: int | None = None,
    done: int = 0,
    progress: bool = False,
    label: str = "",
    checkpoint: str | None = None,
) -> int:
    """Run ``task(chunk.start, chunk.stop)`` for every chunk; ``on_done(chunk, result)`` as each
    finishes (in this process, in completion order).

    Parameters
    ----------
    task
        Picklable for a process pool or a cluster (a module-level function or a partial of one).
    chunks
        The work.
    executor
        ``"serial"``, None (the shared pool), a worker count or an Executor.
    on_done
        Called with the signals held back (a checkpoint append is never cut short).
    retries
        Attempts after the first for a chunk lost with its worker or raising.
    total, done
        Runs of the whole campaign and runs already done (progress and messages).
    progress, label
        Show a tqdm bar with this label.
    checkpoint
        The checkpoint file, for the messages.

    Returns
    -------
    int
        How many chunk attempts were retried.

    Raises
    ------
    CampaignError
        A chunk failed ``1 + retries`` times.
    CampaignInterrupted
        SIGINT or SIGTERM; what ``on_done`` received is kept.
    """
    if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
        raise ParameterError(f"`retries` must be a non-negative integer, got {retries!r}")
    state = _State(done, done + sum(c.runs for c in chunks) if total is None else total)
    bar = _Progress(progress, state.total, done, label)
    signals = _Signals()
    pool = None if executor == "serial" else _Executor(executor)
    try:
        with signals.installed():
            if pool is None:
                _serial(task, chunks, on_done, retries, state, signals, bar, checkpoint)
            else:
                _pooled(task, chunks, on_done, retries, state, signals, bar, pool, checkpoint)
    except _Stop as stop:
        if pool is not None:
            pool.stop()
        raise CampaignInterrupted(stop.signum, state.done, state.total, checkpoint) from None
    except BaseException:
        if pool is not None:
            pool.stop()
        raise
    finally:
        bar.close()
    if pool is not None:
        pool.close()
    return state.retries


def _finished(
    chunk: Chunk, result: Any, on_done: Callable, state: _State, signals: _Signals, bar: _Progress
) -> None:
    with signals.held():
        on_done(chunk, result)
        state.done += chunk.runs
    bar.update(chunk.runs)


def _give_up(chunk: Chunk, attempts: int, exc: BaseException, state: _State, ckpt: str | None):
    kept = (
        f"; they are kept in {ckpt}: run the campaign again with the same checkpoint to resume"
        if ckpt
        else "; pass a checkpoint to keep completed runs next time"
    )
    return CampaignError(
        f"{chunk} failed {attempts} times; the last cause: {type(exc).__name__}: {exc}; "
        f"{state.done} of {state.total} runs were completed{kept}",
        chunk.index, (chunk.start, chunk.stop), attempts, state.done,
    )  # fmt: skip


def _serial(task, chunks, on_done, retries, state, signals, bar, ckpt) -> None:
    for chunk in chunks:
        for attempt in range(1, retries + 2):
            try:
                result = task(chunk.start, chunk.stop)
            except OmrFreqError:
                raise
            except Exception as exc:
                if attempt > retries:
                    raise _give_up(chunk, attempt, exc, state, ckpt) from exc
                state.retries += 1
                bar.retried(state.retries)
                continue
            _finished(chunk, result, on_done, state, signals, bar)
            break


def _pooled(task, chunks, on_done, retries, state, signals, bar, pool, ckpt) -> None:
    pending: dict[Future, tuple[Chunk, int]] = {}
    attempts = {c.index: 0 for c in chunks}

    def submit(chunk: Chunk) -> None:
        attempts[chunk.index] += 1
        for _ in range(retries + 2):
            try:
                pending[pool.pool.submit(task, chunk.start, chunk.stop)] = (chunk, pool.generation)
                return
            except BrokenExecutor:  # broke before it took the chunk: a fresh one
                pool.renew()
        raise CampaignError(f"{chunk}: no working executor after {retries + 2} fresh pools")

    try:
        for chunk in chunks:
            submit(chunk)
        while pending:
            finished, _ = wait(list(pending), timeout=_POLL_S, return_when=FIRST_COMPLETED)
            for fut in finished:
                chunk, generation = pending.pop(fut)
                try:
                    result = fut.result()
                except OmrFreqError:
                    raise
                except (Exception, CancelledError) as exc:
                    if isinstance(exc, BrokenExecutor) and generation == pool.generation:
                        pool.renew()  # every chunk of the broken pool comes back here
                    if attempts[chunk.index] > retries:
                        raise _give_up(chunk, attempts[chunk.index], exc, state, ckpt) from exc
                    state.retries += 1
                    bar.retried(state.retries)
                    submit(chunk)
                    continue
                _finished(chunk, result, on_done, state, signals, bar)
    except BaseException:
        pool.abandon(pending)
        raise
