"""Flow-matching policy (docs/design.md §2): x_s = (1-s) eps + s x1, target v* = x1 - eps, s = 0 noise."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Tuple

import torch

from ..base import DenoisingPolicy, PolicyConfig

_TIME_SAMPLING = ("uniform", "logit_normal")


@dataclass
class FlowMatchingConfig(PolicyConfig):
    """Flow matching. time_sampling: training distribution of s ("uniform" on [0, 1] or
    "logit_normal", sigmoid of N(0, 1)); sampler_steps: flow Euler steps (paper: 5)."""

    sampler_steps: int = 5
    time_sampling: str = "uniform"

    kind = "flow"

    def __post_init__(self):
        super().__post_init__()
        if self.time_sampling not in _TIME_SAMPLING:
            raise ValueError(f"time_sampling: expected one of {_TIME_SAMPLING}, got {self.time_sampling!r}")


class FlowMatchingPolicy(DenoisingPolicy):
    """Velocity network v = f(x_s, s, cond) with s ∈ [0, 1] fed as the time input."""

    config: FlowMatchingConfig

    def __init__(self, config: Optional[FlowMatchingConfig] = None):
        super().__init__(config if config is not None else FlowMatchingConfig())

    def time_scale(self) -> float:
        return 1000.0

    def sample_times(self, batch: int, generator: torch.Generator) -> torch.Tensor:
        if self.config.time_sampling == "uniform":
            return torch.rand(batch, generator=generator)
        return torch.sigmoid(torch.randn(batch, generator=generator))

    def loss(self, x1, cond, generator):
        b, device = x1.shape[0], x1.device
        eps = torch.randn(x1.shape, generator=generator).to(device)
        s = self.sample_times(b, generator).to(device)
        cond = self.drop_condition(cond, b, generator, device)
        x_s = (1 - s[:, None]) * eps + s[:, None] * x1
        v = self.network(x_s, s, cond)
        return torch.mean((v - (x1 - eps)) ** 2)

    def field(self, x, s, cond=None) -> Tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        t = torch.full((x.shape[0],), float(s), dtype=x.dtype, device=x.device)
        v = self.forward(x, t, cond)
        return x + (1 - s) * v, x - s * v, v

    def export(self):
        from ... import denoise
        return denoise.FlowPolicy(self.export_network())

    def default_sampler(self):
        return "flow", int(self.config.sampler_steps)
