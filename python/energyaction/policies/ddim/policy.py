"""DDIM (Song et al. 2021): same epsilon network as DDPM, strided sampler, 50 steps by default."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

from ..diffusion import DiffusionConfig, EpsilonPolicy


@dataclass
class DDIMConfig(DiffusionConfig):
    """DDIM: sampler_steps strided levels (paper: 50), eta: 0 deterministic, > 0 stochastic."""

    sampler_steps: int = 50
    eta: float = 0.0

    kind = "ddim"

    def __post_init__(self):
        super().__post_init__()
        if not self.eta >= 0:
            raise ValueError(f"eta: expected >= 0, got {self.eta}")


class DDIMPolicy(EpsilonPolicy):
    config: DDIMConfig

    def __init__(self, config: Optional[DDIMConfig] = None):
        super().__init__(config if config is not None else DDIMConfig())

    def default_sampler(self):
        return "ddim", int(self.config.sampler_steps)
