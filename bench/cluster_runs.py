"""Ten default PSO runs on the dashboard's run service alone (no web pages, no clients).

``bench/classroom.py`` measures ten runs through the served page, with ten simulated
students' Bokeh clients on the same cores; this script measures the cluster's own share: a
local ``RunService`` (one worker process per core) gets one run alone (the reference, in this
same process), then ten at once from ten threads, each consuming its progress stream as the
page does. Prints each run's time from submit to result, the worker's own elapsed time, and
the makespan against the ideal ``10 x one run alone / workers``.

Usage: ``.venv/bin/python bench/cluster_runs.py [--runs 10] [--workers N]``
"""

from __future__ import annotations

import argparse
import statistics
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main() -> None:
    from model.optimise.problem import SuspensionProblem
    from model.optimise.pso import ParticleSwarm
    from model.optimise.service import RunService

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--workers", type=int, default=None)
    args = parser.parse_args()
    service = RunService.local(args.workers)
    workers = service.n_workers

    def one(out: dict, key: int) -> None:
        run = service.submit(ParticleSwarm(seed=key), SuspensionProblem())
        started = time.monotonic()
        for _batch in run:
            pass
        result = run.result()
        out[key] = (time.monotonic() - started, result.elapsed)

    try:
        alone: dict = {}
        one(alone, 0)
        reference = alone[0][0]
        times: dict = {}
        threads = [threading.Thread(target=one, args=(times, i + 1)) for i in range(args.runs)]
        began = time.monotonic()
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
        makespan = time.monotonic() - began
    finally:
        service.close()
    ideal = args.runs * reference / workers
    walls = [wall for wall, _elapsed in times.values()]
    elapsed = [worker for _wall, worker in times.values()]
    print(f"bench/cluster_runs.py: {args.runs} default PSO runs (70 x 2000) on {workers} "
          "local worker processes, no pages")
    print(f"one alone       : {reference:.2f} s (worker's own elapsed {alone[0][1]:.2f} s)")
    print(f"{args.runs} at once      : median {statistics.median(walls):.2f} s, last "
          f"{max(walls):.2f} s; worker elapsed median {statistics.median(elapsed):.2f} s")
    print(f"makespan        : {makespan:.2f} s vs ideal {ideal:.2f} s "
          f"({args.runs} x alone / {workers} workers): {makespan / ideal:.2f}x")


if __name__ == "__main__":
    main()
