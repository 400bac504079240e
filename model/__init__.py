"""Exact quarter-car model, road inputs, metrics and optimisers (no dashboard imports)."""

from .objective import max_abs_dtl
from .response import FrequencyResponse, TimeMetrics, TimeResponse
from .road import ISO8608_CLASSES, Bump, RandomRoad, RoadProfile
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
]
