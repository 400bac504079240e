"""Real-coded genetic algorithm with the same constraint handling, seed and result as the PSO.

Like the swarm it works in normalised coordinates ``u = (x - lower) / (upper - lower)`` in
[0, 1]^d. One generation:

1. keep the ``n_elites`` best members (by the constraint handling's ranking);
2. fill the rest with children: parents by binary (``tournament_size``) tournaments,
   crossover with probability ``crossover_probability`` (``"sbx"``: simulated binary, Deb &
   Agrawal 1995, distribution index ``eta_crossover``; ``"blend"``: BLX-alpha), then
   mutation of each gene with probability ``mutation_probability`` (default 1/d)
   (``"polynomial"``: Deb's bounded polynomial mutation, index ``eta_mutation``;
   ``"gaussian"``: ``N(0, mutation_sigma)`` in normalised units), clipped to the bounds;
3. evaluate the children (elites keep their values).

A run of G generations with population P costs ``P + G (P - n_elites)`` evaluations.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import param

from .optimizer import MAX_ITERATIONS, MAX_POPULATION, Optimizer
from .problem import Evaluation
from .run import RunRecorder, ranking_keys

__all__ = [
    "GeneticAlgorithm",
    "blend_crossover",
    "gaussian_mutation",
    "polynomial_mutation",
    "sbx_crossover",
]


def sbx_crossover(
    parents_a: np.ndarray, parents_b: np.ndarray, eta: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Simulated binary crossover of paired parents (m, d); two children per pair.

    The spread factor beta has the polynomial density of index ``eta``; each gene's two
    children are swapped with probability 1/2 so neither child copies one parent's genes.
    """
    u = rng.random(parents_a.shape)
    exponent = 1.0 / (eta + 1.0)
    beta = np.where(u <= 0.5, (2.0 * u) ** exponent, (1.0 / (2.0 * (1.0 - u))) ** exponent)
    mean = 0.5 * (parents_a + parents_b)
    half_difference = 0.5 * beta * (parents_a - parents_b)
    child_a, child_b = mean + half_difference, mean - half_difference
    swap = rng.random(parents_a.shape) < 0.5
    return np.where(swap, child_b, child_a), np.where(swap, child_a, child_b)


def blend_crossover(
    parents_a: np.ndarray, parents_b: np.ndarray, alpha: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """BLX-alpha: each child gene uniform in [min - alpha I, max + alpha I], I = |a - b|."""
    low = np.minimum(parents_a, parents_b)
    spread = np.abs(parents_a - parents_b)
    start, width = low - alpha * spread, (1.0 + 2.0 * alpha) * spread
    return (
        start + width * rng.random(parents_a.shape),
        start + width * rng.random(parents_a.shape),
    )


def polynomial_mutation(
    genes: np.ndarray, probability: float, eta: float, rng: np.random.Generator
) -> np.ndarray:
    """Deb's bounded polynomial mutation in [0, 1]: each gene mutates with ``probability``."""
    mutate = rng.random(genes.shape) < probability
    u = rng.random(genes.shape)
    x = np.clip(genes, 0.0, 1.0)
    exponent = 1.0 / (eta + 1.0)
    left = 2.0 * u + (1.0 - 2.0 * u) * (1.0 - x) ** (eta + 1.0)
    right = 2.0 * (1.0 - u) + 2.0 * (u - 0.5) * x ** (eta + 1.0)
    with np.errstate(invalid="ignore"):
        delta = np.where(
            u < 0.5,
            np.maximum(left, 0.0) ** exponent - 1.0,
            1.0 - np.maximum(right, 0.0) ** exponent,
        )
    return np.where(mutate, x + delta, genes)


def gaussian_mutation(
    genes: np.ndarray, probability: float, sigma: float, rng: np.random.Generator
) -> np.ndarray:
    """Each gene mutates with ``probability`` by a N(0, sigma) step (normalised units)."""
    mutate = rng.random(genes.shape) < probability
    return np.where(mutate, genes + sigma * rng.standard_normal(genes.shape), genes)


class GeneticAlgorithm(Optimizer):
    """Real-coded GA: tournaments, SBX or blend crossover, polynomial or Gaussian mutation."""

    algorithm = "ga"

    population_size = param.Integer(
        default=70,
        bounds=(2, MAX_POPULATION),
        softbounds=(10, 300),
        doc=f"Members per generation, 2..{MAX_POPULATION:,}: every member is drawn on the "
        "page and kept in the run's snapshots.",
    )
    n_generations = param.Integer(
        default=2000,
        bounds=(1, MAX_ITERATIONS),
        softbounds=(10, 3000),
        doc="Generations (iterations).",
    )
    n_elites = param.Integer(
        default=2,
        bounds=(0, None),
        softbounds=(0, 10),
        doc="Best members copied unchanged into the next generation, at most half the "
        "population: more elites leave too few children to search, while every generation "
        "still sorts the whole population (a cost the evaluation count does not show).",
    )
    tournament_size = param.Integer(
        default=2, bounds=(1, None), softbounds=(1, 8), doc="Members per selection tournament."
    )
    crossover = param.Selector(
        objects=["sbx", "blend"], default="sbx", doc="Simulated binary or BLX-alpha crossover."
    )
    crossover_probability = param.Number(
        default=0.9, bounds=(0.0, 1.0), doc="Probability that a pair of parents is crossed."
    )
    eta_crossover = param.Number(
        default=15.0, bounds=(0.0, 1000.0), softbounds=(1.0, 50.0),
        doc="SBX distribution index (at most 1000: children then equal their parents to "
        "0.1 %, so more is a typing error).",
    )
    blend_alpha = param.Number(
        default=0.5, bounds=(0.0, 10.0), softbounds=(0.0, 1.0),
        doc="BLX-alpha extension (at most 10 times the parents' spread).",
    )
    mutation = param.Selector(
        objects=["polynomial", "gaussian"],
        default="polynomial",
        doc="Deb's polynomial mutation or a Gaussian step.",
    )
    mutation_probability = param.Number(
        default=None,
        allow_None=True,
        bounds=(0.0, 1.0),
        doc="Per-gene mutation probability (None: 1 / number of variables).",
    )
    eta_mutation = param.Number(
        default=20.0,
        bounds=(0.0, 1000.0),
        softbounds=(1.0, 100.0),
        doc="Polynomial-mutation distribution index (at most 1000, as SBX's).",
    )
    mutation_sigma = param.Number(
        default=0.1,
        bounds=(0.0, 10.0),
        softbounds=(0.0, 0.5),
        doc="Gaussian-mutation standard deviation, as a fraction of each variable's range "
        "(at most 10 ranges: every step is then clipped to the bounds).",
    )

    def iteration_budget(self) -> int:
        return self.n_generations

    def check_settings(self, problem: Any) -> None:
        if self.n_elites > self.population_size // 2:
            raise ValueError(
                f"n_elites = {self.n_elites} is more than half of population_size "
                f"({self.population_size}): at most {self.population_size // 2} elites"
            )

    def _children(
        self, parents_a: np.ndarray, parents_b: np.ndarray, rng, settings: dict[str, Any]
    ) -> np.ndarray:
        m, d = parents_a.shape
        if settings["crossover"] == "sbx":
            child_a, child_b = sbx_crossover(parents_a, parents_b, settings["eta_crossover"], rng)
        else:
            child_a, child_b = blend_crossover(parents_a, parents_b, settings["blend_alpha"], rng)
        crossed = (rng.random(m) < settings["crossover_probability"])[:, None]
        children = np.concatenate(
            [np.where(crossed, child_a, parents_a), np.where(crossed, child_b, parents_b)]
        )
        probability = settings["mutation_probability"]
        probability = 1.0 / d if probability is None else probability
        if settings["mutation"] == "polynomial":
            children = polynomial_mutation(children, probability, settings["eta_mutation"], rng)
        else:
            children = gaussian_mutation(children, probability, settings["mutation_sigma"], rng)
        return np.maximum(np.minimum(children, 1.0), 0.0)

    def _search(self, problem: Any, rng: np.random.Generator, recorder: RunRecorder):
        settings = self.param.values()  # read once: a run keeps the settings it started with
        handling, penalty_factor = settings["constraint_handling"], settings["penalty_factor"]
        n_elites, tournament_size = settings["n_elites"], settings["tournament_size"]
        lower = np.asarray(problem.lower, dtype=float)
        span = np.asarray(problem.upper, dtype=float) - lower
        size, d = settings["population_size"], lower.shape[0]
        n_children = size - n_elites
        n_pairs = (n_children + 1) // 2

        def to_si(u: np.ndarray) -> np.ndarray:
            return lower + u * span

        population = rng.random((size, d))
        X = to_si(population)
        evaluation = recorder.evaluate(X)
        recorder.start(X, evaluation)
        for _generation in range(settings["n_generations"]):
            primary, secondary = ranking_keys(evaluation, handling, penalty_factor)
            order = np.lexsort((secondary, primary))
            rank = np.empty(size, dtype=int)
            rank[order] = np.arange(size)
            contenders = rng.integers(0, size, (2 * n_pairs, tournament_size))
            winners = contenders[np.arange(2 * n_pairs), np.argmin(rank[contenders], axis=1)]
            parents = population[winners]
            children = self._children(parents[:n_pairs], parents[n_pairs:], rng, settings)
            children = children[:n_children]
            child_evaluation = recorder.evaluate(to_si(children))
            elites = order[:n_elites]
            population = np.concatenate([population[elites], children])
            evaluation = Evaluation.from_values(
                np.concatenate([evaluation.objective[elites], child_evaluation.objective]),
                np.concatenate([evaluation.violation[elites], child_evaluation.violation]),
            )
            recorder.end_iteration(to_si(population), evaluation)
            yield
