"""Exact quarter-car model, road inputs, metrics and optimisers (no dashboard imports)."""

from .de import DifferentialEvolution
from .ga import GeneticAlgorithm
from .objective import max_abs_dtl
from .paper import PaperReading, check_paper
from .problem import Evaluation, FunctionProblem, SuspensionProblem
from .pso import ParticleSwarm
from .response import FrequencyResponse, TimeMetrics, TimeResponse
from .result import OptimizationResult, Progress
from .road import ISO8608_CLASSES, Bump, RandomRoad, RoadProfile
from .sweep import SweepResult, Table1Sweep
from .vehicle import GRAVITY, QuarterCar, StateSpace

__all__ = [
    "GRAVITY",
    "QuarterCar",
    "StateSpace",
    "Bump",
    "RandomRoad",
    "RoadProfile",
    "ISO8608_CLASSES",
    "TimeResponse",
    "TimeMetrics",
    "FrequencyResponse",
    "max_abs_dtl",
    "SuspensionProblem",
    "FunctionProblem",
    "Evaluation",
    "Progress",
    "OptimizationResult",
    "ParticleSwarm",
    "GeneticAlgorithm",
    "DifferentialEvolution",
    "Table1Sweep",
    "SweepResult",
    "PaperReading",
    "check_paper",
]
