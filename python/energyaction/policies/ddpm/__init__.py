"""DDPM policy: epsilon prediction, ancestral sampling over every train level (default 100 steps)."""
from .policy import DDPMConfig, DDPMPolicy

__all__ = ["DDPMConfig", "DDPMPolicy"]
