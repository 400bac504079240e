"""The one state object each browser session shares between the dashboard's views."""

from __future__ import annotations

import param

from model.optimise.ga import GeneticAlgorithm
from model.optimise.objectives import available_objectives, default_objectives
from model.optimise.pareto import NSGA2
from model.optimise.pareto_result import ParetoResult
from model.optimise.problem import SuspensionProblem
from model.optimise.pso import ParticleSwarm
from model.optimise.result import OptimizationResult
from model.optimise.sensitivity import SobolIndices
from model.optimise.sweep import SweepResult, Table1Sweep
from model.paper import PaperReading, PaperReport
from model.road import Bump, RandomRoad
from model.vehicle import QuarterCar

REFERENCE_PRESETS = {"Paper GA (Sun 2007)": "sun2007_ga", "Paper PSO": "paper_pso"}

NO_OBJECTIVE = ""
"""The Trade-off's colour objective when the front has two objectives only."""


class TradeoffObjectives(param.Parameterized):
    """Which objectives the Trade-off tab's front trades off: its x and y axes, and the
    colour (a third objective, or :data:`NO_OBJECTIVE` for two)."""

    x = param.Selector(objects=list(available_objectives()), default=default_objectives()[0],
                       doc="First objective (x axis of the front).")
    y = param.Selector(objects=list(available_objectives()), default=default_objectives()[1],
                       doc="Second objective (y axis of the front).")
    colour = param.Selector(objects=[NO_OBJECTIVE, *available_objectives()],
                            default=default_objectives()[2],
                            doc="Third objective (colour), or none.")

    @property
    def names(self) -> tuple[str, ...]:
        """The chosen objectives, in order (two or three)."""
        names = [self.x, self.y]
        if self.colour != NO_OBJECTIVE:
            names.append(self.colour)
        return tuple(names)


class AppState(param.Parameterized):
    """Everything a session's views read and write.

    The sub-objects are created per instance (never shared between sessions) and are
    updated in place (``car.param.update(...)``), so widgets bound to them stay bound. The
    optimisation problem made here optimises what the page shows: its bump and random road
    ARE the state's (one object each), and its masses follow the car's.
    """

    car = param.ClassSelector(class_=QuarterCar, doc="The quarter-car design being inspected.")
    bump = param.ClassSelector(class_=Bump, doc="The bump of the time-domain analysis.")
    road = param.ClassSelector(class_=RandomRoad, doc="The random road of the PSD analysis.")
    problem = param.ClassSelector(
        class_=SuspensionProblem, doc="The optimisation problem (bounds, objective, constraint)."
    )
    algorithm = param.Selector(
        objects=["pso", "ga"], default="pso", doc="Which optimiser Run starts."
    )
    pso = param.ClassSelector(class_=ParticleSwarm, doc="Particle-swarm settings.")
    ga = param.ClassSelector(class_=GeneticAlgorithm, doc="Genetic-algorithm settings.")
    tradeoff = param.ClassSelector(
        class_=TradeoffObjectives, doc="The Trade-off tab's objectives."
    )
    nsga = param.ClassSelector(class_=NSGA2, doc="The Trade-off tab's NSGA-II settings.")
    sweep = param.ClassSelector(class_=Table1Sweep, doc="The Table 1 tab's sweep settings.")
    reading = param.ClassSelector(
        class_=PaperReading, doc="How the Paper check tab reads the paper."
    )
    paper_seeds = param.Integer(
        default=1, bounds=(1, 10),
        doc="The Paper check's swarms (70 particles x 2000 iterations) per reading.",
    )
    result = param.ClassSelector(
        class_=OptimizationResult, allow_None=True, doc="The last finished (or stopped) run."
    )
    paper_report = param.ClassSelector(
        class_=PaperReport, allow_None=True, doc="The last paper check (the Paper check tab)."
    )
    sweep_result = param.ClassSelector(
        class_=SweepResult, allow_None=True,
        doc="The last finished (or stopped) Table 1 sweep (the Table 1 tab).",
    )
    pareto_result = param.ClassSelector(
        class_=ParetoResult, allow_None=True,
        doc="The last finished (or stopped) multi-objective run (the Trade-off tab).",
    )
    sensitivity_result = param.ClassSelector(
        class_=SobolIndices, allow_None=True,
        doc="The last Sobol sensitivity analysis (the Trade-off tab's Sensitivity section).",
    )
    max_evaluations = param.Integer(
        default=2_000_000,
        bounds=(1_000, None),
        doc="Cap on one run's objective evaluations (particles x iterations).",
    )
    message = param.String(default="", doc="A readable status or error message for the page.")

    def __init__(self, **params):
        params.setdefault("car", QuarterCar())
        params.setdefault("bump", Bump())
        params.setdefault("road", RandomRoad())
        own_problem = "problem" not in params
        if own_problem:  # the optimisers work on the sidebar's bump, road and masses
            car = params["car"]
            params["problem"] = SuspensionProblem(bump=params["bump"], road=params["road"],
                                                  mb=car.mb, mw=car.mw)
        params.setdefault("pso", ParticleSwarm())
        params.setdefault("ga", GeneticAlgorithm())
        params.setdefault("tradeoff", TradeoffObjectives())
        params.setdefault("nsga", NSGA2(population_size=60, n_generations=60, seed=None))
        params.setdefault("sweep", Table1Sweep())
        params.setdefault("reading", PaperReading())
        run_service = params.pop("run_service", None)
        super().__init__(**params)
        if own_problem:
            self.car.param.watch(self._masses_to_problem, ["mb", "mw"])
        self.run_service = run_service
        """Where optimiser runs execute: a ``model.optimise.service.RunService``, a callable
        returning one (the served app's cluster, maybe still starting), or None to run on a
        thread of this process (tests, notebooks)."""

    def _masses_to_problem(self, *_events) -> None:
        self.problem.param.update(mb=self.car.mb, mw=self.car.mw)

    @property
    def optimizer(self) -> ParticleSwarm | GeneticAlgorithm:
        """The settings object of the selected algorithm."""
        return self.pso if self.algorithm == "pso" else self.ga

    def reference_designs(self) -> dict[str, QuarterCar]:
        """The paper's GA and PSO designs, and the last optimum once there is one."""
        references = {
            label: QuarterCar.preset(name, mb=self.car.mb, mw=self.car.mw)
            for label, name in REFERENCE_PRESETS.items()
        }
        if self.result is not None:
            references["Last optimum"] = QuarterCar.from_design(
                self.result.x, mb=self.car.mb, mw=self.car.mw
            )
        return references

    def apply_result(self) -> None:
        """Copy the last optimum into the inspected design (every view follows)."""
        if self.result is None:
            self.message = "No optimisation result to apply yet."
            return
        self.car.param.update(**self.result.x)
