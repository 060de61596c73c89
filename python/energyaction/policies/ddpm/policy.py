"""DDPM (Ho et al. 2020): epsilon network, ancestral "fixed_small" sampler, 100 steps by default."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

from ..diffusion import DiffusionConfig, EpsilonPolicy


@dataclass
class DDPMConfig(DiffusionConfig):
    """DDPM: sampler_steps = num_train_steps runs the full ancestral chain (paper: 100)."""

    sampler_steps: int = 100

    kind = "ddpm"


class DDPMPolicy(EpsilonPolicy):
    config: DDPMConfig

    def __init__(self, config: Optional[DDPMConfig] = None):
        super().__init__(config if config is not None else DDPMConfig())

    def default_sampler(self):
        return "ddpm", int(self.config.sampler_steps)
