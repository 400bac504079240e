"""Optimiser runs on a Dask cluster, streamed back to the caller: off the web process, fair,
stoppable.

The dashboard must not run optimisers in its own process: their threads and Bokeh's event
loop fight over one GIL, and twenty students pressing Run starve every page. A
:class:`RunService` sends each run to a Dask (``distributed``) cluster as one task:

* by default a ``LocalCluster`` started in the background with one single-threaded worker
  *process* per core (:meth:`RunService.local`), nothing to install beyond the package;
* or an existing scheduler (:meth:`RunService.connect`, or the ``DASK_SCHEDULER`` setting,
  e.g. ``DASK_SCHEDULER=tcp://cluster.example.org:8786``), so a department can point the
  app at its cluster. Its workers need this package installed (``pip install .``).

Streaming: the task (:func:`execute_run`) runs the optimiser's steppable ``run()`` and, at
most every ``publish_period`` seconds (0.1 s), puts one :class:`ProgressBatch` into a Dask
``Queue`` named for the run (pickled by the worker itself: Dask's queue would otherwise
warn of its pickle fallback on every message): the new iterations' best and mean values
(thinned for long runs, see :func:`keep_iteration`) and the newest
:class:`~model.optimise.result.Progress` (its population subsampled to
``MAX_SHOWN_MEMBERS``). :class:`RemoteRun` iterates those batches
on the caller's side and gives the task's ``OptimizationResult`` at the end.

Stop: :meth:`RemoteRun.stop` sets a Dask ``Event``; a watcher thread in the task looks at it
every 50 ms and stops the run, which ends within one evaluation chunk (milliseconds, see
``model.optimise.run.EVALUATION_CHUNK``). A run not yet started is cancelled.

Fairness: tasks carry a falling priority, so runs start in the order they were submitted
(first come, first served) as workers free up; :meth:`RunService.position` says where a
waiting run stands ("3rd in line"). The page lets a session have one run at a time, so
thirty students pressing Run get their results in about (total work / workers).

The CLI and the notebook API do not need any of this: ``optimizer.optimize(problem)`` runs
in the calling process.
"""

from __future__ import annotations

import dataclasses
import itertools
import logging
import math
import os
import pickle
import threading
import time
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

__all__ = [
    "CallCancelled",
    "DASK_SCHEDULER_ENV",
    "MAX_SHOWN_MEMBERS",
    "ProgressBatch",
    "RemoteRun",
    "RunService",
    "end_worker_processes",
    "execute_run",
    "keep_iteration",
]

DASK_SCHEDULER_ENV = "DASK_SCHEDULER"
"""Environment variable naming an existing Dask scheduler (``tcp://host:8786``)."""

PUBLISH_PERIOD = 0.1
"""Seconds between two progress messages of one run (at most ~10 per second)."""

WAITING_POLL_PERIOD = 0.25
"""Seconds between two looks at a waiting run's queue (its "started" message starts it)."""

STOP_POLL_PERIOD = 0.05
"""Seconds between two looks of a running task at its stop event."""

MAX_SHOWN_MEMBERS = 5000
"""Population members sent with a progress message (an evenly strided subsample above)."""

DENSE_ITERATIONS = 2000
"""Iterations sent one by one; beyond, one every 0.1 % growth of the iteration number."""


def keep_iteration(iteration: int, last_kept: int) -> bool:
    """Whether a long run's convergence point ``iteration`` is sent to the page.

    Every iteration up to ``DENSE_ITERATIONS``; after that one whenever the iteration number
    has grown by 0.1 % since the last kept one (log-uniform, about 2,300 points per decade,
    which is what a log-scaled convergence plot can show). A run of 2,000,000 iterations
    then sends about 9,000 points instead of 2,000,000.
    """
    return iteration <= DENSE_ITERATIONS or iteration >= last_kept * 1.001


@dataclass(frozen=True)
class ProgressBatch:
    """What one message of a remote run carries.

    ``iterations``, ``best`` and ``mean_feasible``: the kept iterations since the previous
    message with their best and mean feasible objective (objective unit; NaN where no member
    was feasible). ``latest``: the newest ``Progress`` (population subsampled to
    ``MAX_SHOWN_MEMBERS``), or None. ``population``: the true population size.
    """

    iterations: tuple[int, ...]
    best: tuple[float, ...]
    mean_feasible: tuple[float, ...]
    latest: Any
    population: int = 0

    @property
    def iteration(self) -> int:
        return self.latest.iteration if self.latest is not None else 0


def _shown(progress, limit: int = MAX_SHOWN_MEMBERS):
    """``progress`` with at most ``limit`` members (evenly strided), for display."""
    size = len(progress.values)
    if size <= limit:
        return progress
    keep = slice(None, None, math.ceil(size / limit))
    return dataclasses.replace(
        progress,
        positions=progress.positions[keep],
        values=progress.values[keep],
        feasible=progress.feasible[keep],
        violations=progress.violations[keep] if len(progress.violations) else progress.violations,
    )


def _last(history: dict, key: str) -> float:
    """The newest ``history[key]`` entry; NaN for a run that keeps no such list (a
    multi-objective run has no single best: its batches carry the latest ``ParetoProgress``,
    front and hypervolume, in ``latest``)."""
    values = history.get(key)
    return values[-1] if values else math.nan


def merge_batches(batches: list[ProgressBatch]) -> ProgressBatch:
    """One batch for several in a row: their iterations in order, the newest population."""
    latest = next((b.latest for b in reversed(batches) if b.latest is not None), None)
    population = next((b.population for b in reversed(batches) if b.latest is not None), 0)
    return ProgressBatch(
        tuple(i for b in batches for i in b.iterations),
        tuple(v for b in batches for v in b.best),
        tuple(v for b in batches for v in b.mean_feasible),
        latest, population,
    )


class BatchSender:
    """Puts a run's progress batches into its Dask queue from a thread of its own.

    ``queue.put`` is a round trip to the scheduler, which a local cluster runs in the web
    process: when that process is busy (a class's pages), the round trip waits, and a run
    that published on its own thread waited with it. Measured with ten runs queued on two
    workers: each worker computed only 40 % of the time, every run took 2.9 s instead of
    1.0 s. Here the run hands a batch over and goes on; batches that pile up while one is
    being sent go out merged (:func:`merge_batches`) in the next message, so nothing is
    lost and the page still gets at most one message per send. :meth:`close` sends what is
    left and waits for it (the last batch before the task's result).
    """

    def __init__(self, queue):
        self._queue = queue
        self._lock = threading.Lock()
        self._pending: list[ProgressBatch] = []
        self._wake = threading.Event()
        self._closing = False
        self.error: BaseException | None = None
        self._thread = threading.Thread(target=self._loop, name="run-progress-sender",
                                        daemon=True)
        self._thread.start()

    def send(self, batch: ProgressBatch) -> None:
        with self._lock:
            self._pending.append(batch)
        self._wake.set()

    def close(self) -> None:
        with self._lock:
            self._closing = True
        self._wake.set()
        self._thread.join()

    def _loop(self) -> None:
        while True:
            self._wake.wait()
            self._wake.clear()
            with self._lock:
                batches, self._pending = self._pending, []
                closing = self._closing
            if batches and self.error is None:
                try:
                    self._queue.put(pickle.dumps(merge_batches(batches),
                                                 protocol=pickle.HIGHEST_PROTOCOL))
                except Exception as error:  # the scheduler is gone: nobody listens
                    self.error = error
            if closing:
                with self._lock:
                    if not self._pending:
                        return


STARTED = {"kind": "started"}
"""What a run's or a call's task puts into its progress queue first: it has begun (a run or
call stopped before this is cancelled unstarted)."""


def execute_run(optimizer, problem, channel: str, stop_name: str,
                publish_period: float = PUBLISH_PERIOD):
    """Run ``optimizer`` on ``problem`` inside a Dask task, publishing progress (worker side).

    Puts :data:`STARTED` and then :class:`ProgressBatch` objects into the Dask
    ``Queue`` ``channel``; stops when the Dask ``Event`` ``stop_name`` is set. Returns the
    ``OptimizationResult`` (None when stopped before it began).
    """
    from distributed import Event, Queue

    queue, stop = Queue(channel), Event(stop_name)
    if stop.is_set():
        return None
    queue.put(STARTED)
    run = optimizer.run(problem)
    finished = threading.Event()

    def watch() -> None:
        while not finished.wait(STOP_POLL_PERIOD):
            try:
                if stop.is_set():
                    run.stop()
                    return
            except Exception:  # the scheduler is gone: nobody is listening any more
                run.stop()
                return

    watcher = threading.Thread(target=watch, name="run-stop-watcher", daemon=True)
    watcher.start()
    history = run.history
    iterations: list[int] = []
    best: list[float] = []
    mean: list[float] = []
    last_kept = 0
    last_sent = time.monotonic()

    sender = BatchSender(queue)

    def publish() -> None:
        progress = run.progress
        latest = None if progress is None else _shown(progress)
        population = 0 if progress is None else len(progress.values)
        sender.send(ProgressBatch(tuple(iterations), tuple(best), tuple(mean), latest,
                                  population))
        iterations.clear()
        best.clear()
        mean.clear()

    try:
        while run.advance():
            iteration = history["iteration"][-1]
            if keep_iteration(iteration, last_kept):
                last_kept = iteration
                iterations.append(iteration)
                best.append(_last(history, "best"))
                mean.append(_last(history, "mean_feasible"))
            now = time.monotonic()
            if now - last_sent >= publish_period:
                publish()
                last_sent = now
        if history["iteration"] and last_kept != history["iteration"][-1]:
            iterations.append(history["iteration"][-1])  # the last one is always shown
            best.append(_last(history, "best"))
            mean.append(_last(history, "mean_feasible"))
        publish()
        sender.close()  # the last batch is in the queue before the result is
        return run.result()
    finally:
        finished.set()
        sender.close()


CALL_STOPPED = "stopped by its caller"
"""What a call's task returns when its function raised after its stop Event was set (the
function's way of ending early): the task ends without an error, so a worker logs no
"Compute Failed" traceback for an ordinary Stop."""


class CallCancelled(Exception):
    """A :meth:`RunService.call` stopped by its ``should_stop``: cancelled while it waited for
    a worker, or ended early by its function on the worker."""


def _asked_to_stop(should_stop, period: float = PUBLISH_PERIOD, step: float = 0.01) -> bool:
    """Whether ``should_stop()`` turns True within ``period`` s (asked every ``step`` s): a
    call's caller waits between two looks at its progress queue and notices Stop at once."""
    deadline = time.monotonic() + period
    while not should_stop():
        if time.monotonic() >= deadline:
            return False
        time.sleep(step)
    return True


def _call_with_progress(function, channel: str, args: tuple, kwargs: dict,
                        stop_name: str | None = None):
    """Worker side of :meth:`RunService.call`: progress into the Dask ``Queue`` ``channel``;
    with ``stop_name``, ``should_stop`` answers whether that Dask ``Event`` is set (asked of
    the scheduler at most every ``STOP_POLL_PERIOD``)."""
    from distributed import Event, Queue

    queue = Queue(channel)
    queue.put(STARTED)
    if stop_name is None:
        return function(*args, progress=lambda *values: queue.put(values), **kwargs)
    stop = Event(stop_name)
    kwargs = {**kwargs, "should_stop": throttled(stop.is_set)}
    try:
        return function(*args, progress=lambda *values: queue.put(values), **kwargs)
    except Exception:
        if stop.is_set():
            return CALL_STOPPED
        raise


def throttled(check, period: float = STOP_POLL_PERIOD):
    """``check()`` asked at most once every ``period`` seconds (the last answer in between):
    a stop flag on the scheduler costs a round trip, an iteration a few microseconds."""
    last = {"time": -math.inf, "answer": False}

    def should_stop() -> bool:
        now = time.monotonic()
        if now - last["time"] >= period:
            last["time"], last["answer"] = now, bool(check())
        return last["answer"]

    return should_stop


def end_worker_processes() -> None:
    """Kill this process's Dask worker children (a LocalCluster's spawned processes)."""
    import psutil

    for child in psutil.Process().children(recursive=True):
        try:
            if any("spawn_main" in part for part in child.cmdline()):
                child.kill()
        except psutil.Error:  # already gone
            pass


def _warm_worker() -> bool:
    """Compile (or load from numba's cache) the objective kernel in a worker process."""
    import numpy as np

    from model.objective import max_abs_dtl
    from model.road import Bump

    max_abs_dtl(np.array([[2.0e6, 1.2e5, 2.1e4]]), Bump())
    return True


class RemoteRun:
    """One run on the cluster, seen from the caller: iterate it for :class:`ProgressBatch`
    objects until the task ends; ``stop()`` from any thread; ``result()`` at the end.

    It has the shape of ``optimizer.run(problem)`` (an iterator with ``stop`` and
    ``result``), so the page consumes a local and a remote run alike.
    """

    def __init__(self, service: RunService, optimizer, problem, sequence: int):
        from distributed import Event, Queue

        client = service.client
        self.key = f"run-{uuid.uuid4().hex}"
        self.sequence = sequence
        self.started = False
        self._service = service
        self._queue = Queue(f"{self.key}:progress", client=client)
        self._stop = Event(f"{self.key}:stop", client=client)
        self._stop_requested = False
        self._pending: list = []
        self.future = client.submit(
            execute_run, optimizer, problem, self._queue.name, self._stop.name,
            key=self.key, pure=False, priority=-sequence,
        )

    # -- control ------------------------------------------------------------------------
    def stop(self) -> None:
        """Ask the task to stop (thread-safe): it ends within ~0.1 s; a waiting run is
        cancelled."""
        if self._stop_requested:
            return
        self._stop_requested = True
        try:
            self._stop.set()
            if not self.started:
                self.future.cancel()
        except Exception:  # the cluster is gone: nothing left to stop
            pass
        self._service._forget(self)

    @property
    def done(self) -> bool:
        return self.future.done()

    # -- the iterator -------------------------------------------------------------------
    def __iter__(self) -> Iterator[ProgressBatch]:
        return self

    def __next__(self) -> ProgressBatch:
        while True:
            item = self._next_message()
            if item is None:
                raise StopIteration
            if item == STARTED:
                self.started = True
                self._service._forget(self)
                continue
            return pickle.loads(item)  # a ProgressBatch, pickled by the worker

    def _next_message(self):
        """The next message, or None once the task has ended and its queue is empty.

        Polls the queue (``get(batch=True)`` answers at once, empty or not) every
        ``PUBLISH_PERIOD`` while the run goes and every ``WAITING_POLL_PERIOD`` while it
        waits for a worker: a blocking ``get(timeout=...)`` would log an error on the
        scheduler at every timeout, and each poll is a round trip through the scheduler
        (with a local cluster, CPU of the web process: thirty runs in line polling twenty
        times a second each took a tenth of a core from the pages and the workers)."""
        while True:
            if self._pending:
                return self._pending.pop(0)
            ended = self.future.done()  # read first: messages put before the end are in
            try:
                self._pending.extend(self._queue.get(batch=True))
            except Exception:
                if ended or self.future.done():
                    return None
                raise
            if not self._pending:
                if ended:
                    return None
                time.sleep(PUBLISH_PERIOD if self.started else WAITING_POLL_PERIOD)

    def result(self):
        """The task's ``OptimizationResult`` (None if cancelled before it started)."""
        if self.future.cancelled():
            return None
        try:
            return self.future.result()
        finally:
            self.close()

    def close(self) -> None:
        """Release the run's queue on the scheduler."""
        try:
            self._queue.close()
        except Exception:
            pass
        self._service._forget(self)


class RunService:
    """A Dask client that runs optimisations for many callers, first come first served."""

    def __init__(self, client, cluster=None):
        self.client = client
        self.cluster = cluster
        self._sequence = itertools.count(1)
        self._lock = threading.Lock()
        self._waiting: list[RemoteRun] = []

    # -- construction -------------------------------------------------------------------
    @classmethod
    def local(cls, n_workers: int | None = None) -> RunService:
        """A ``LocalCluster`` of ``n_workers`` single-threaded worker processes (default:
        the machine's cores), without Dask's own web dashboard."""
        from distributed import Client, LocalCluster

        workers = int(n_workers or os.cpu_count() or 1)
        cluster = LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True,
            dashboard_address=None, worker_dashboard_address=None,
            silence_logs=logging.ERROR,
        )
        client = Client(cluster, set_as_default=False)
        service = cls(client, cluster)
        service.warm()
        return service

    @classmethod
    def connect(cls, address: str) -> RunService:
        """A client of the existing scheduler at ``address`` (``tcp://host:8786``)."""
        from distributed import Client

        service = cls(Client(address, set_as_default=False, timeout="10s"))
        service.warm()
        return service

    @classmethod
    def from_environment(cls) -> RunService:
        """``connect(DASK_SCHEDULER)`` when that variable is set, else ``local()``."""
        address = os.environ.get(DASK_SCHEDULER_ENV, "").strip()
        return cls.connect(address) if address else cls.local()

    def warm(self) -> None:
        """Load the compiled objective in every worker now, not at the first Run."""
        self.client.run(_warm_worker)

    @property
    def n_workers(self) -> int:
        return max(1, len(self.client.scheduler_info().get("workers", {})))

    # -- runs ---------------------------------------------------------------------------
    def submit(self, optimizer, problem) -> RemoteRun:
        """Queue a run of ``optimizer`` on ``problem`` (both are sent as they are now)."""
        with self._lock:
            run = RemoteRun(self, optimizer, problem, next(self._sequence))
            self._waiting.append(run)
        return run

    def next_priority(self) -> int:
        """The Dask priority of the next request: falling, so requests run in order."""
        return -next(self._sequence)

    def call(self, function, *args, progress=None, should_stop=None, **kwargs):
        """``function(*args, progress=..., **kwargs)`` on a worker, waiting for its result on
        the calling thread; ``progress(*values)`` calls made on the worker are forwarded
        (through a Dask Queue) to ``progress`` here. With ``should_stop`` (asked here every
        ``PUBLISH_PERIOD``), ``function`` also gets a ``should_stop`` that turns True on the
        worker once this one has (through a Dask Event); the call then raises
        :class:`CallCancelled`, at once if it still waited for a worker, else when the
        function, asked to stop, ends by raising (one that finishes anyway returns its
        result). Used for the paper check."""
        from distributed import Event, Queue

        key = uuid.uuid4().hex
        channel = Queue(f"call-{key}", client=self.client)
        stop = None if should_stop is None else Event(f"call-stop-{key}", client=self.client)
        future = self.client.submit(_call_with_progress, function, channel.name, args, kwargs,
                                    None if stop is None else stop.name,
                                    pure=False, priority=self.next_priority())
        started = stopping = False
        try:
            while True:
                ended = future.done()
                for values in channel.get(batch=True):
                    if values == STARTED:
                        started = True
                    elif progress is not None:
                        progress(*values)
                if ended:
                    result = future.result()
                    if stopping and isinstance(result, str) and result == CALL_STOPPED:
                        raise CallCancelled(f"{function.__name__} was stopped")
                    return result
                if stop is not None and not stopping and _asked_to_stop(should_stop):
                    stopping = True
                    stop.set()  # a running call sees it within STOP_POLL_PERIOD
                    if not started:
                        future.cancel()
                        raise CallCancelled(f"{function.__name__} was stopped before it began")
                elif stopping or stop is None:
                    time.sleep(PUBLISH_PERIOD)
        finally:
            try:
                channel.close()
                if stop is not None and future.done() and not future.cancelled():
                    stop.clear()  # its task has ended: the flag is not needed any more
            except Exception:
                pass

    def position(self, run: RemoteRun) -> int:
        """1 for the next run to start, 2 for the one after, ...; 0 once ``run`` started."""
        with self._lock:
            try:
                return self._waiting.index(run) + 1
            except ValueError:
                return 0

    def _forget(self, run: RemoteRun) -> None:
        with self._lock:
            if run in self._waiting:
                self._waiting.remove(run)

    def close(self) -> None:
        """Stop every waiting and running task, then the client (and the local cluster).

        A local cluster's worker processes are ended at once (they hold no state worth a
        graceful goodbye), so a server's shutdown takes a fraction of a second instead of
        Dask's polite four-second wait per worker."""
        with self._lock:
            waiting, self._waiting = list(self._waiting), []
        for run in waiting:
            run.stop()
        if self.cluster is not None:
            end_worker_processes()
        for closable in (self.client, self.cluster):
            if closable is None:
                continue
            try:
                closable.close(timeout=2)
            except Exception:  # shutting down: a slow worker is killed with its process
                pass
