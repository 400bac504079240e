"""Runs on a Dask cluster: the same result as in-process, streamed progress, Stop within
0.5 s, first come first served, a waiting run cancelled without computing."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from model.optimise.problem import SuspensionProblem
from model.optimise.pso import ParticleSwarm
from model.optimise.service import (
    DENSE_ITERATIONS,
    MAX_SHOWN_MEMBERS,
    CallCancelled,
    RunService,
    keep_iteration,
)


@pytest.fixture(scope="module")
def service():
    service = RunService.local(n_workers=1)
    yield service
    service.close()


def consume(run) -> list:
    return list(run)


def test_a_remote_run_gives_the_in_process_result_and_streams_every_iteration(service):
    optimizer = ParticleSwarm(n_particles=20, n_iterations=300, seed=4)
    problem = SuspensionProblem()
    local = optimizer.optimize(problem)
    run = service.submit(optimizer, problem)
    batches = consume(run)
    remote = run.result()
    assert remote.x == local.x and remote.fun == local.fun
    assert remote.history["best"] == local.history["best"]
    streamed = [i for batch in batches for i in batch.iterations]
    assert streamed == list(range(1, 301))  # short runs: every iteration, once, in order
    best = [b for batch in batches for b in batch.best]
    np.testing.assert_array_equal(best, local.history["best"])
    assert batches[-1].latest.iteration == 300


def test_stop_ends_a_remote_run_within_half_a_second(service):
    run = service.submit(ParticleSwarm(n_particles=20_000, n_iterations=1000, seed=0),
                         SuspensionProblem())
    iterator = iter(run)
    first = next(iterator)  # running: it has sent progress
    assert first.population == 20_000 and len(first.latest.values) <= MAX_SHOWN_MEMBERS
    asked = time.perf_counter()
    run.stop()
    for _ in iterator:
        pass
    result = run.result()
    assert result.stop_reason == "stopped"
    assert time.perf_counter() - asked < 0.5


def count_until_stopped(progress, should_stop):
    """A call that runs until its ``should_stop()`` says so (on the worker), reporting."""
    asks = 0
    while not should_stop():
        asks += 1
        if asks % 100 == 0:
            progress(asks)
        time.sleep(0.001)
    return asks


def test_stop_reaches_a_running_call_on_its_worker_within_half_a_second(service):
    seen, stop_at = [], {}

    def should_stop() -> bool:  # asked on the calling side; the worker sees the Event
        if len(seen) >= 2 and "t" not in stop_at:
            stop_at["t"] = time.perf_counter()
        return "t" in stop_at

    asks = service.call(count_until_stopped, progress=seen.append, should_stop=should_stop)
    assert time.perf_counter() - stop_at["t"] < 0.5
    assert seen[:2] == [100, 200] and asks >= 200  # it ran, on the worker, until told


def raise_when_stopped(progress, should_stop):
    """A call that ends early the way the paper check does: by raising once told to stop."""
    while not should_stop():
        time.sleep(0.001)
    raise RuntimeError("told to stop")


def fail(progress, should_stop):
    raise RuntimeError("a real fault")


def test_a_call_that_ends_by_raising_when_stopped_says_it_was_stopped(service):
    started = time.perf_counter()
    with pytest.raises(CallCancelled, match="raise_when_stopped was stopped"):
        service.call(raise_when_stopped, should_stop=lambda: time.perf_counter() - started > 1)
    # an error that is not the stop's still reaches the caller as itself
    with pytest.raises(RuntimeError, match="a real fault"):
        service.call(fail, should_stop=lambda: False)


def test_a_call_stopped_while_waiting_for_a_worker_is_cancelled_unstarted(service):
    long = service.submit(ParticleSwarm(n_particles=70, n_iterations=200_000, seed=1),
                          SuspensionProblem())
    consumer = threading.Thread(target=consume, args=(long,))
    consumer.start()
    deadline = time.monotonic() + 60
    while not long.started and time.monotonic() < deadline:
        time.sleep(0.05)
    assert long.started  # the one worker is busy
    progress = []
    with pytest.raises(CallCancelled):
        service.call(count_until_stopped, progress=progress.append, should_stop=lambda: True)
    assert progress == []
    long.stop()
    consumer.join(60)
    assert long.result().stop_reason == "stopped"


def test_runs_start_first_come_first_served_and_a_waiting_run_is_cancelled(service):
    long = service.submit(ParticleSwarm(n_particles=70, n_iterations=200_000, seed=1),
                          SuspensionProblem())
    waiting = [service.submit(ParticleSwarm(n_particles=10, n_iterations=20, seed=i),
                              SuspensionProblem()) for i in range(3)]
    threads = [threading.Thread(target=consume, args=(run,)) for run in (long, *waiting)]
    for thread in threads:
        thread.start()
    deadline = time.monotonic() + 60
    while not long.started and time.monotonic() < deadline:
        time.sleep(0.05)
    assert long.started  # one worker: the others wait, in the order they came
    assert [service.position(run) for run in waiting] == [1, 2, 3]
    waiting[1].stop()  # leaves the line without computing anything
    assert [service.position(run) for run in (waiting[0], waiting[2])] == [1, 2]
    long.stop()
    for thread in threads:
        thread.join(60)
    assert long.result().stop_reason == "stopped"
    assert waiting[1].result() is None
    assert waiting[0].result().iterations == waiting[2].result().iterations == 20


def test_long_runs_send_a_thinned_convergence_history():
    kept, last = [], 0
    for iteration in range(1, 2_000_001):
        if keep_iteration(iteration, last):
            kept.append(iteration)
            last = iteration
    assert kept[:DENSE_ITERATIONS] == list(range(1, DENSE_ITERATIONS + 1))
    assert len(kept) < 10_000
    ratios = np.array(kept[DENSE_ITERATIONS:]) / np.array(kept[DENSE_ITERATIONS - 1:-1])
    # log-uniform: no gap above 0.1 % (plus one iteration of integer rounding)
    assert ratios.max() <= 1.001 + 1.0 / DENSE_ITERATIONS + 1e-12


def test_a_remote_nsga2_run_streams_its_fronts_and_gives_the_in_process_result(service):
    """A multi-objective run keeps no single 'best': its batches carry NaN there and the
    latest ParetoProgress (front, hypervolume); the result equals the in-process run's."""
    from model.optimise.pareto import NSGA2

    optimizer = NSGA2(population_size=12, n_generations=6, seed=3, reference_designs=64)
    problem = SuspensionProblem(objectives=["max_dtl_bump", "rms_sws_random"])
    local = optimizer.optimize(problem)
    run = service.submit(optimizer, problem)
    batches = consume(run)
    remote = run.result()
    streamed = [i for batch in batches for i in batch.iterations]
    assert streamed == list(range(1, 7))  # every generation after the initial population
    assert all(np.isnan(b) for batch in batches for b in batch.best)
    last = batches[-1].latest
    assert last.iteration == 6
    assert last.hypervolume == remote.hypervolume == local.hypervolume
    np.testing.assert_array_equal(last.front.F, local.front.F)
    np.testing.assert_array_equal(remote.front.X, local.front.X)
    assert remote.history["hypervolume"] == local.history["hypervolume"]


def test_a_slow_scheduler_does_not_hold_the_run_and_loses_no_iteration():
    """Each put into a run's queue is a round trip to the scheduler (in the web process with
    a local cluster). With the puts on their own thread, a put that hangs does not hold the
    run: every send returns while the first put is still waiting, the batches that piled up
    go out merged, in order, and close() delivers the last one."""
    import pickle

    from model.optimise.service import BatchSender, ProgressBatch, merge_batches

    class StuckQueue:
        """A queue whose first put waits until the test lets it go."""

        def __init__(self):
            self.items, self.entered, self.release = [], threading.Event(), threading.Event()

        def put(self, item):
            self.entered.set()
            assert self.release.wait(60)
            self.items.append(item)

    queue = StuckQueue()
    sender = BatchSender(queue)
    sender.send(ProgressBatch((1,), (1.0,), (2.0,), latest=None, population=7))
    assert queue.entered.wait(60)  # the first put is on its way, and stuck
    for i in range(2, 21):  # the run goes on: none of these waits for the stuck put
        sender.send(ProgressBatch((i,), (float(i),), (2.0 * i,),
                                  latest=None if i < 20 else "p", population=7))
    assert queue.items == []
    queue.release.set()
    sender.close()
    received = [pickle.loads(item) for item in queue.items]
    assert len(received) == 2  # the first alone, the nineteen that piled up in one message
    merged = merge_batches(received)
    assert merged.iterations == tuple(range(1, 21))
    assert merged.best == tuple(float(i) for i in range(1, 21))
    assert merged.mean_feasible == tuple(2.0 * i for i in range(1, 21))
    assert merged.latest == "p" and merged.population == 7
