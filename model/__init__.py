"""Exact quarter-car model, road inputs, metrics and optimisers (no dashboard imports)."""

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
]
