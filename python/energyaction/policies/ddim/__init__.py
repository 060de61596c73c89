"""DDIM policy: epsilon prediction, deterministic DDIM sampling (default 50 steps, eta = 0)."""
from .policy import DDIMConfig, DDIMPolicy

__all__ = ["DDIMConfig", "DDIMPolicy"]
