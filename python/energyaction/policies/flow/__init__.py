"""Flow-matching (velocity-prediction) policy: network f(x_s, s, cond) = v, sampled with flow Euler."""
from .policy import FlowMatchingConfig, FlowMatchingPolicy

__all__ = ["FlowMatchingConfig", "FlowMatchingPolicy"]
