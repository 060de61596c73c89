"""Epsilon-prediction (VP) policies shared by DDPM and DDIM (they differ only in the sampler).

Training (Ho et al. 2020): k ~ U{0..K-1}, x_k = sqrt(ab_k) x1 + sqrt(1-ab_k) eps, loss
|f(x_k, k, cond) - eps|^2. The network's time input is the (continuous) train level k, which is
what the C++ ``DiffusionPolicy`` feeds it when it evaluates the policy in the common frame at the
level whose SNR matches the FM time s (docs/design.md §2).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Tuple

import torch

from .base import DenoisingPolicy, PolicyConfig

_BETA_SCHEDULES = ("linear", "squaredcos_cap_v2")


@dataclass
class DiffusionConfig(PolicyConfig):
    """VP schedule: num_train_steps K, beta_schedule "linear" (beta_start..beta_end) or
    "squaredcos_cap_v2"; sampler_steps: default sampling steps (DDPM 100, DDIM 50)."""

    num_train_steps: int = 100
    beta_schedule: str = "squaredcos_cap_v2"
    beta_start: float = 1e-4
    beta_end: float = 0.02
    sampler_steps: int = 100

    kind = "diffusion"

    def __post_init__(self):
        super().__post_init__()
        if int(self.num_train_steps) < 2:
            raise ValueError(f"num_train_steps: expected >= 2, got {self.num_train_steps}")
        if self.beta_schedule not in _BETA_SCHEDULES:
            raise ValueError(f"beta_schedule: expected one of {_BETA_SCHEDULES}, got {self.beta_schedule!r}")
        if not 0 < self.beta_start <= self.beta_end < 1:
            raise ValueError(f"beta_start: expected 0 < beta_start <= beta_end < 1, got {self.beta_start}, {self.beta_end}")
        if self.sampler_steps > self.num_train_steps:
            raise ValueError(f"sampler_steps: expected <= num_train_steps ({self.num_train_steps}), got {self.sampler_steps}")

    def schedule(self):
        """The C++ ``energyaction.denoise.DiffusionSchedule`` of this config."""
        from .. import denoise
        return denoise.DiffusionSchedule(num_train_steps=int(self.num_train_steps), beta_schedule=self.beta_schedule,
                                         beta_start=float(self.beta_start), beta_end=float(self.beta_end))


class EpsilonPolicy(DenoisingPolicy):
    """Noise-prediction network eps = f(x_k, k, cond) on a VP schedule."""

    config: DiffusionConfig

    def __init__(self, config: DiffusionConfig):
        super().__init__(config)
        self.schedule = config.schedule()
        ab = torch.tensor(list(self.schedule.alpha_bars), dtype=torch.float64)
        self.register_buffer("alpha_bars", ab.to(torch.float32), persistent=False)

    def time_scale(self) -> float:
        return 1000.0 / self.config.num_train_steps

    def loss(self, x1, cond, generator):
        b, device = x1.shape[0], x1.device
        k = torch.randint(0, self.config.num_train_steps, (b,), generator=generator).to(device)
        eps = torch.randn(x1.shape, generator=generator).to(device)
        cond = self.drop_condition(cond, b, generator, device)
        ab = self.alpha_bars.to(device)[k][:, None]
        x_k = ab.sqrt() * x1 + (1 - ab).sqrt() * eps
        pred = self.network(x_k, k.to(x1.dtype), cond)
        return torch.mean((pred - eps) ** 2)

    def predict_epsilon(self, x_k: torch.Tensor, level: float, cond: Optional[torch.Tensor] = None) -> torch.Tensor:
        """Noise estimate at (continuous) train level ``level`` on VP-frame input x_k."""
        t = torch.full((x_k.shape[0],), float(level), dtype=x_k.dtype, device=x_k.device)
        return self.forward(x_k, t, cond)

    def field(self, x, s, cond=None) -> Tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Common frame, computed as the C++ epsilon field does (same branches, same level)."""
        level, ab, _ = self.schedule.level_for_time(float(s))
        level, ab = float(level), float(ab)
        sa, sn = math.sqrt(ab), math.sqrt(1 - ab)
        if s < 0.5:
            x_k = x * (sn / (1 - s))
            eps = self.predict_epsilon(x_k, level, cond)
            x1_hat = (x_k - sn * eps) / sa
            v = (x1_hat - x) / (1 - s)
        else:
            x_k = x * (sa / s)
            eps = self.predict_epsilon(x_k, level, cond)
            v = (x - eps) / s
        return x + (1 - s) * v, x - s * v, v

    def export(self):
        from .. import denoise
        return denoise.DiffusionPolicy(self.export_network(), self.config.schedule())
