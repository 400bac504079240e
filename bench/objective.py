"""Benchmark of the compiled objective ``model.max_abs_dtl`` against a per-design ODE reference,
and of the random-road objective against the former 2000-point Simpson grid.

    python bench/objective.py [--designs 140000] [--reference 60] [--seed 0] [--random-only]

Prints, in one run on the same machine:
* first-call cost in a fresh subprocess with a cold numba cache (compilation) and a warm one
  (cache load), import excluded;
* evaluations per second of ``max_abs_dtl`` on ``--designs`` random designs uniform over the
  swapped bounds (1.5e6 <= kt <= 2e6, 1e5 <= ks <= 3e6, 1e4 <= cs <= 3e5), once as one batch and
  once as a paper-scale swarm (70 particles x 2000 iterations, one call per iteration);
* evaluations per second of the way one would do it with scipy: one ``solve_ivp`` (RK45,
  rtol 1e-6, atol 1e-9, t_eval every 1 ms over 0..5 s) per design, max |DTL| over the samples,
  on a sample of ``--reference`` of the same designs, with its error against the exact value;
* the ratio of the two rates;
* random-road objective ``SuspensionProblem(objective="rms_dtl_random")`` evaluations per
  second (exact band integrals, ``model.spectral``), as swarm calls of 70 and as one batch,
  beside the former evaluation (a 2000-point Simpson rule in ln f, kept here as
  ``simpson_rms_dtl``) timed in the same process, and the former rule's error against the
  exact values on the same designs (``--random-only`` runs just this part).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.integrate import simpson, solve_ivp

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numba  # noqa: E402

from model.objective import max_abs_dtl  # noqa: E402
from model.optimise.problem import (  # noqa: E402
    Evaluation,
    SuspensionProblem,
    unsprung_natural_frequency,
)
from model.road import Bump, RandomRoad  # noqa: E402

MB, MW = 4450.0, 550.0
SWAPPED_BOUNDS = np.array([[1.5e6, 2e6], [1e5, 3e6], [1e4, 3e5]])  # kt, ks, cs rows
SWARM_PARTICLES, SWARM_ITERATIONS = 70, 2000

FIRST_CALL_SCRIPT = """
import json, sys, time
sys.path.insert(0, {root!r})
t0 = time.perf_counter()
import numpy as np
from model.objective import max_abs_dtl
from model.road import Bump
t1 = time.perf_counter()
max_abs_dtl(np.array([[1997216.0, 123807.0, 21053.0]]), Bump())
t2 = time.perf_counter()
print(json.dumps({{"import": t1 - t0, "first_call": t2 - t1}}))
"""


def first_call_cost(cache_dir: str) -> dict:
    """Import and first-call time (s) in a fresh interpreter using ``cache_dir`` for numba."""
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    out = subprocess.run([sys.executable, "-c", FIRST_CALL_SCRIPT.format(root=str(ROOT))],
                         env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def random_designs(rng: np.random.Generator, n: int) -> np.ndarray:
    return rng.uniform(SWAPPED_BOUNDS[:, 0], SWAPPED_BOUNDS[:, 1], size=(n, 3))


def ode_max_abs_dtl(design, bump) -> float:
    """The ordinary scipy way: one RK45 solve over 0..5 s sampled every 1 ms."""
    kt, ks, cs = design
    a, t0, duration = bump.half_height, bump.start, bump.length / bump.speed
    omega = 2.0 * np.pi / duration
    a_mat = np.array([
        [0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
        [-ks / MB, ks / MB, -cs / MB, cs / MB],
        [ks / MW, -(ks + kt) / MW, cs / MW, -cs / MW],
    ])

    def road(t):
        return np.where((t >= t0) & (t <= t0 + duration), a * (1.0 - np.cos(omega * (t - t0))),
                        0.0)

    def rhs(t, x):
        dx = a_mat @ x
        dx[3] += kt / MW * road(t)
        return dx

    t_eval = np.arange(0.0, 5.0 + 5e-4, 1e-3)
    sol = solve_ivp(rhs, (0.0, 5.0), np.zeros(4), method="RK45", t_eval=t_eval,
                    rtol=1e-6, atol=1e-9)
    return float(np.max(np.abs(kt * (sol.y[1] - road(sol.t)))))


def best_time(func, repeats: int = 3) -> tuple[float, float]:
    """(wall s, process CPU s) of the fastest of ``repeats`` runs."""
    times = []
    for _ in range(repeats):
        start, start_cpu = time.perf_counter(), time.process_time()
        func()
        times.append((time.perf_counter() - start, time.process_time() - start_cpu))
    return min(times)


def report(label: str, wall: float, cpu: float, n: int) -> None:
    print(f"{label:<48} {wall:8.3f} s {n / wall:12,.1f} designs/s "
          f"({n / cpu:,.1f} per CPU-second)")


REFERENCE_CHUNK = 5000
"""Designs per Simpson evaluation in the error comparison (about 160 MB per temporary)."""


def simpson_rms_dtl(designs: np.ndarray, road: RandomRoad, n_freq: int = 2000) -> np.ndarray:
    """The former random-road objective: RMS DTL (N) by Simpson's rule in ln f on n_freq
    log-spaced frequencies (a copy of the old ``RandomRoadGrid``, for reference only)."""
    f = np.geomspace(road.f_min, road.f_max, n_freq)
    log_f, weight, s = np.log(f), road.psd(f) * f, 2j * np.pi * f
    kt, ks, cs = (designs[:, i : i + 1] for i in range(3))
    s2 = s * s
    p = cs * s + ks
    m_b = MB * s2 + p
    delta = (MW * s2 + p + kt) * m_b - p * p
    dtl = -kt * s2 * (MW * m_b + MB * p) / delta
    return np.sqrt(simpson((dtl.real**2 + dtl.imag**2) * weight, x=log_f, axis=-1))


def random_road_section(designs: np.ndarray) -> None:
    """Random-road objective throughput, exact integral beside the former Simpson grid."""
    road = RandomRoad()
    problem = SuspensionProblem(objective="rms_dtl_random", road=road, mb=MB, mw=MW)
    evaluate = problem.batch_evaluator()
    n = (designs.shape[0] // SWARM_PARTICLES) * SWARM_PARTICLES
    designs = designs[:n]
    swarm = designs.reshape(-1, SWARM_PARTICLES, 3)
    print(f"random road (rms_dtl_random, paper road, {n} designs over the swapped bounds):")
    f_lo, f_hi = problem.f_lo, problem.f_hi

    def former(X: np.ndarray) -> Evaluation:
        """Today's evaluator before the change: the same constraint, the Simpson objective."""
        frequency = unsprung_natural_frequency(X[:, 1], X[:, 0], MW)
        violation = np.maximum(f_lo - frequency, 0.0) + np.maximum(frequency - f_hi, 0.0)
        return Evaluation.from_values(simpson_rms_dtl(X, road), violation)

    rates = {}
    for key, label, func in (("exact", "exact (model.spectral)", evaluate),
                             ("former", "former Simpson, 2000 points", former)):
        def run_swarm(func=func):
            for positions in swarm:
                func(positions)

        wall, cpu = best_time(run_swarm)
        report(f"  {label}, {swarm.shape[0]} calls of {SWARM_PARTICLES}", wall, cpu, n)
        rates[key] = n / wall
        batch = designs[: min(n, 14000)]
        wall, cpu = best_time(lambda func=func, batch=batch: func(batch))
        report(f"  {label}, one batch of {batch.shape[0]}", wall, cpu, batch.shape[0])
    # in chunks: the Simpson grid of all designs at once is 2000 complex frequencies per
    # design (4.5 GB per temporary at 140,000 designs; the whole took over 21 GB)
    chunks = [designs[i : i + REFERENCE_CHUNK] for i in range(0, n, REFERENCE_CHUNK)]
    exact = np.concatenate([evaluate(chunk).objective for chunk in chunks])
    previous = np.concatenate([former(chunk).objective for chunk in chunks])
    error = np.abs(previous / exact - 1.0)
    print(f"  swarm-call rate, exact / former: {rates['exact'] / rates['former']:.2f}x")
    print(f"  former Simpson RMS DTL vs exact: median {np.median(error):.1e}, "
          f"max {error.max():.1e} relative")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--designs", type=int, default=SWARM_PARTICLES * SWARM_ITERATIONS)
    parser.add_argument("--reference", type=int, default=60, help="designs for the ODE reference")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--random-only", action="store_true",
                        help="run only the random-road objective section")
    args = parser.parse_args()

    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    print(f"machine: {os.cpu_count()} cores, load average {load} (other work shares the cores), "
          f"numba {numba.__version__}")
    if args.random_only:
        random_road_section(random_designs(np.random.default_rng(args.seed), args.designs))
        return
    with tempfile.TemporaryDirectory() as cache_dir:
        cold = first_call_cost(cache_dir)
        warm = first_call_cost(cache_dir)
    print(f"first call, cold numba cache (JIT compile): {cold['first_call']:8.2f} s"
          f"   (import {cold['import']:.2f} s)")
    print(f"first call, warm numba cache (cache load):  {warm['first_call']:8.2f} s"
          f"   (import {warm['import']:.2f} s)")

    bump = Bump()
    rng = np.random.default_rng(args.seed)
    designs = random_designs(rng, args.designs)
    max_abs_dtl(designs[:100], bump)  # load the cache / compile in this process

    batch_time, batch_cpu = best_time(lambda: max_abs_dtl(designs, bump))
    batch_rate = args.designs / batch_time
    report(f"max_abs_dtl, one batch of {args.designs} ({numba.get_num_threads()} threads)",
           batch_time, batch_cpu, args.designs)

    swarm = designs[:SWARM_PARTICLES * SWARM_ITERATIONS].reshape(-1, SWARM_PARTICLES, 3)

    def run_swarm():
        for positions in swarm:
            max_abs_dtl(positions, bump)

    swarm_time, swarm_cpu = best_time(run_swarm)
    n_swarm = swarm.shape[0] * SWARM_PARTICLES
    swarm_rate = n_swarm / swarm_time
    report(f"max_abs_dtl, {swarm.shape[0]} calls of {SWARM_PARTICLES} (swarm)", swarm_time,
           swarm_cpu, n_swarm)

    numba.set_num_threads(1)
    single_time, single_cpu = best_time(lambda: max_abs_dtl(designs, bump))
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    report("max_abs_dtl, one batch, 1 thread", single_time, single_cpu, args.designs)

    sample = designs[:args.reference]
    start, start_cpu = time.perf_counter(), time.process_time()
    reference = np.array([ode_max_abs_dtl(row, bump) for row in sample])
    reference_time = time.perf_counter() - start
    reference_cpu = time.process_time() - start_cpu
    reference_rate = len(sample) / reference_time
    exact = max_abs_dtl(sample, bump)
    error = np.abs(reference / exact - 1.0)
    print("reference: one solve_ivp per design (RK45, rtol 1e-6, atol 1e-9, t_eval 1 ms, 0..5 s)")
    report(f"solve_ivp, {len(sample)} designs", reference_time, reference_cpu, len(sample))
    print(f"  its max |DTL| vs the exact one: median {np.median(error):.1e}, "
          f"max {error.max():.1e} relative")
    print(f"speed-up, one batch: {batch_rate / reference_rate:10,.0f}x   "
          f"swarm calls: {swarm_rate / reference_rate:10,.0f}x")

    def verdict(rate):
        return "met" if rate >= 1e5 and rate / reference_rate >= 1500 else "MISSED"

    print(f"targets (>= 100,000 designs/s and >= 1,500x): batch {verdict(batch_rate)}, "
          f"swarm calls {verdict(swarm_rate)}")

    random_road_section(designs)


if __name__ == "__main__":
    main()


# ----------------------------------------------------------------------------- multi-objective
# The objective vector of model.optimise.objectives (three defaults: max |DTL| over the bump,
# ISO 2631-1 a_w and RMS SWS on the random road) beside the single-objective kernel, on the same
# designs in the same process; then one default NSGA-II run (100 x 200).


def multi_objective_section(n_designs: int = SWARM_PARTICLES * SWARM_ITERATIONS) -> None:
    from model.optimise.objectives import default_objectives
    from model.optimise.pareto import NSGA2
    from model.optimise.problem import SuspensionProblem

    objectives = default_objectives()
    problem = SuspensionProblem(objectives=list(objectives))
    evaluate = problem.objectives_evaluator()
    designs = random_designs(np.random.default_rng(1), n_designs)
    bump = Bump()
    evaluate(designs[:100])  # compile / load the caches
    print(f"\nmulti-objective evaluator: {', '.join(objectives)}")
    vector_time, vector_cpu = best_time(lambda: evaluate(designs))
    report(f"objective vector, one batch of {n_designs}", vector_time, vector_cpu, n_designs)
    chunks = designs.reshape(-1, 100, 3)

    def run_chunks():
        for chunk in chunks:
            evaluate(chunk)

    chunk_time, chunk_cpu = best_time(run_chunks)
    report(f"objective vector, {len(chunks)} calls of 100 (population)", chunk_time, chunk_cpu,
           n_designs)
    single_time, single_cpu = best_time(lambda: max_abs_dtl(designs, bump))
    report("max_abs_dtl alone (single objective), one batch", single_time, single_cpu, n_designs)
    rate = n_designs / vector_time
    print(f"target (>= 50,000 designs/s for the three defaults, one batch): "
          f"{'met' if rate >= 5e4 else 'MISSED'} ({rate:,.0f}/s)")
    result = NSGA2(seed=1).optimize(problem)
    print(f"NSGA-II 100 x 200 (seed 1): {result.n_evaluations} evaluations in "
          f"{result.elapsed:.2f} s, front of {len(result.front)} designs, hypervolume "
          f"{result.hypervolume:.5f}")


if __name__ == "__main__":
    multi_objective_section()
