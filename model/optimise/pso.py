"""Global-best particle swarm, the paper's Eq. (5), with constraints, stall stop and a seed.

Normalised coordinates
----------------------
The swarm works in normalised coordinates ``u = (x - lower) / (upper - lower)`` in [0, 1]^d
and maps to SI only to evaluate. Eq. (5) (with r1, r2 per particle and per dimension),
the velocity clamp (a fraction of each variable's range) and the boundary rules are all
invariant under this per-variable affine map, so the swarm's path is the same as in SI
coordinates; normalising only keeps the numbers well scaled (k_t ~ 1e6 next to c_s ~ 1e4).

One iteration (j = 1 .. n_iterations), in the order the Generator is drawn:

1. ``r1 = rng.random((n, d))``, ``r2 = rng.random((n, d))``;
2. ``v <- W_j v + c1 r1 (pbest - u) + c2 r2 (gbest - u)``, clamped to +-velocity_clamp;
3. ``u <- u + v``, then the boundary rule (``"random"`` draws ``rng.random`` for the
   re-seeded coordinates);
4. evaluate the n new positions; update each personal best and the global best.

Initialisation draws ``u = rng.random((n, d))`` then
``v = rng.uniform(-velocity_clamp, velocity_clamp, (n, d))`` and evaluates the n positions.
A run of n_iterations therefore costs exactly ``n_particles * (n_iterations + 1)``
evaluations.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import param

from .optimizer import MAX_ITERATIONS, MAX_POPULATION, Optimizer
from .run import RunRecorder, best_index, is_better, ranking_keys

__all__ = ["ParticleSwarm", "apply_boundary", "inertia_weight", "velocity_position_update"]


def velocity_position_update(
    positions: np.ndarray,
    velocities: np.ndarray,
    personal_best: np.ndarray,
    global_best: np.ndarray,
    r1: np.ndarray,
    r2: np.ndarray,
    inertia: float,
    c1: float,
    c2: float,
    velocity_clamp: float | None,
) -> tuple[np.ndarray, np.ndarray]:
    """The paper's Eq. (5): returns (new positions, new velocities).

    ``v' = W v + c1 r1 (b - y) + c2 r2 (g - y)``, clamped elementwise to
    ``[-velocity_clamp, velocity_clamp]`` (None: no clamp), then ``y' = y + v'``.
    ``global_best`` (d,) broadcasts over the particles.
    """
    velocities = (
        inertia * velocities
        + c1 * r1 * (personal_best - positions)
        + c2 * r2 * (global_best - positions)
    )
    if velocity_clamp is not None:  # np.minimum/maximum: np.clip's overhead is ~10x
        np.minimum(velocities, velocity_clamp, out=velocities)
        np.maximum(velocities, -velocity_clamp, out=velocities)
    return positions + velocities, velocities


def apply_boundary(
    positions: np.ndarray, velocities: np.ndarray, mode: str, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Bring normalised positions back into [0, 1]^d.

    ``"clip"``: absorbing wall, the coordinate is set on the wall and its velocity to 0.
    ``"reflect"``: mirrored at the walls (as often as needed), velocity sign flipped.
    ``"random"``: the coordinates outside are re-seeded uniformly in [0, 1].
    """
    outside = (positions < 0.0) | (positions > 1.0)
    if not outside.any():
        return positions, velocities
    if mode == "clip":
        positions = np.maximum(np.minimum(positions, 1.0), 0.0)
        velocities = np.where(outside, 0.0, velocities)
    elif mode == "reflect":
        folded = np.mod(positions, 2.0)
        positions = np.where(outside, 1.0 - np.abs(1.0 - folded), positions)
        velocities = np.where(outside, -velocities, velocities)
    elif mode == "random":
        positions = positions.copy()
        positions[outside] = rng.random(int(outside.sum()))
    else:
        raise ValueError(f"unknown boundary handling {mode!r}")
    return positions, velocities


def inertia_weight(
    iteration: int, n_iterations: int, mode: str, W: float, W_start: float, W_end: float
) -> float:
    """W at iteration j (1-based): constant W, or linear from W_start (j=1) to W_end (j=n)."""
    if mode == "constant":
        return W
    if n_iterations <= 1:
        return W_start
    return W_start + (W_end - W_start) * (iteration - 1) / (n_iterations - 1)


MAX_INERTIA = 2.0
"""Largest inertia weight W accepted: a swarm with W > 1 accelerates without bound (only the
velocity clamp holds it); 2 is already far past any use, so more is a typing error."""

MAX_ACCELERATION = 4.0
"""Largest c1 or c2 accepted: the usual values are 1.5-2 (Clerc and Kennedy's constriction
equivalent: 1.49618); a particle pulled with 4 or more overshoots its attractor by more than
its distance at every step (Kennedy and Eberhart's 'explosion')."""


class ParticleSwarm(Optimizer):
    """Global-best PSO (paper Eq. (5)) with feasibility rules or a penalty for constraints.

    Defaults are the paper's budget (70 particles x 2000 iterations) with Clerc's
    constriction-equivalent constants (W = 0.7298, c1 = c2 = 1.49618) and a velocity clamp
    of one variable range per iteration.
    """

    algorithm = "pso"

    n_particles = param.Integer(
        default=70,
        bounds=(1, MAX_POPULATION),
        softbounds=(5, 300),
        doc=f"Swarm size (particles), 1..{MAX_POPULATION:,}: every member is drawn on the "
        "page and kept in the run's snapshots.",
    )
    n_iterations = param.Integer(
        default=2000,
        bounds=(1, MAX_ITERATIONS),
        softbounds=(10, 3000),
        doc="Iterations (each moves and evaluates every particle once).",
    )
    inertia = param.Selector(
        objects=["constant", "linear"],
        default="constant",
        doc="Inertia weight: 'constant' W, or 'linear' from W_start to W_end.",
    )
    W = param.Number(
        default=0.7298, bounds=(0.0, MAX_INERTIA), softbounds=(0.0, 1.2),
        doc="Constant inertia weight (at most 2: above 1 the velocities grow at every step, "
        "held only by the velocity clamp)."
    )
    W_start = param.Number(
        default=0.9, bounds=(0.0, MAX_INERTIA), softbounds=(0.0, 1.2),
        doc="Linear inertia: first W (at most 2, as W)."
    )
    W_end = param.Number(
        default=0.4, bounds=(0.0, MAX_INERTIA), softbounds=(0.0, 1.2),
        doc="Linear inertia: last W (at most 2, as W)."
    )
    c1 = param.Number(
        default=1.49618,
        bounds=(0.0, MAX_ACCELERATION),
        softbounds=(0.0, 3.0),
        doc="Cognitive acceleration coefficient (pull to the personal best; at most 4: "
        "beyond, the particles overshoot their bests further at every step).",
    )
    c2 = param.Number(
        default=1.49618,
        bounds=(0.0, MAX_ACCELERATION),
        softbounds=(0.0, 3.0),
        doc="Social acceleration coefficient (pull to the global best; at most 4, as c1).",
    )
    velocity_clamp = param.Number(
        default=1.0,
        bounds=(0.0, 1.0),
        inclusive_bounds=(False, True),
        doc="Largest speed per iteration, as a fraction of each variable's range (1.0: at "
        "most the whole range per step). The often-used 0.2 let the swarm settle in the "
        "worse of the printed reading's two basins (18.8 vs 10.2 kN) in 9 of 20 seeds at "
        "70 x 2000 (1.0: 1 of 20); on the swapped reading both find the same optimum.",
    )
    boundary = param.Selector(
        objects=["clip", "reflect", "random"],
        default="clip",
        doc="What a particle leaving the bounds does: 'clip' (absorbing wall, velocity "
        "zeroed), 'reflect' (mirrored, velocity reversed) or 'random' (re-seeded).",
    )

    def iteration_budget(self) -> int:
        return self.n_iterations

    def _search(self, problem: Any, rng: np.random.Generator, recorder: RunRecorder):
        # Settings are read once: a run keeps the settings it started with.
        settings = self.param.values()
        n_iterations, v_max = settings["n_iterations"], settings["velocity_clamp"]
        c1, c2, boundary = settings["c1"], settings["c2"], settings["boundary"]
        handling, penalty_factor = settings["constraint_handling"], settings["penalty_factor"]
        weights = [
            inertia_weight(
                j, n_iterations, settings["inertia"], settings["W"],
                settings["W_start"], settings["W_end"],
            )
            for j in range(1, n_iterations + 1)
        ]  # fmt: skip
        lower = np.asarray(problem.lower, dtype=float)
        span = np.asarray(problem.upper, dtype=float) - lower
        n, d = settings["n_particles"], lower.shape[0]

        def to_si(u: np.ndarray) -> np.ndarray:
            return lower + u * span

        positions = rng.random((n, d))
        velocities = rng.uniform(-v_max, v_max, (n, d))
        X = to_si(positions)
        evaluation = recorder.evaluate(X)
        recorder.start(X, evaluation)
        pbest = positions.copy()
        pbest_primary, pbest_secondary = (
            np.array(key) for key in ranking_keys(evaluation, handling, penalty_factor)
        )
        g = best_index(pbest_primary, pbest_secondary)
        for W in weights:
            r1 = rng.random((n, d))
            r2 = rng.random((n, d))
            positions, velocities = velocity_position_update(
                positions, velocities, pbest, pbest[g], r1, r2, W, c1, c2, v_max
            )
            positions, velocities = apply_boundary(positions, velocities, boundary, rng)
            X = to_si(positions)
            evaluation = recorder.evaluate(X)
            primary, secondary = ranking_keys(evaluation, handling, penalty_factor)
            improved = is_better(primary, secondary, pbest_primary, pbest_secondary)
            pbest[improved] = positions[improved]
            pbest_primary[improved] = primary[improved]
            pbest_secondary[improved] = secondary[improved]
            g = best_index(pbest_primary, pbest_secondary)
            recorder.end_iteration(X, evaluation)
            yield
