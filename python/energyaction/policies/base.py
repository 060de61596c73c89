"""Shared machinery of the denoising policies: configs, the PyTorch module, export to C++.

A policy is a denoising network ``f(x, t, cond)`` built from the ``energyaction.nn`` layer spec
(so the identical network runs in the C++ runtime) plus the rule that turns it into a field in
the common frame of docs/design.md §2 — velocity for flow matching, noise for DDPM/DDIM. Three roles use
the same classes: the unimanual conditional arm policy (dim 10, cond = one arm's condition), the
bimanual unconditional prior (dim 20, no cond) and the joint bimanual conditional policy
(dim 20, cond = ``[c_L; c_R]``).

Condition dropout (classifier-free guidance training): with probability ``cond_dropout`` a row's
condition is replaced by the zero vector, exactly what the C++ fields feed the network when the
condition is dropped (``use_condition=False``).
"""
from __future__ import annotations

import abc
import dataclasses
from dataclasses import asdict, dataclass, field
from typing import Any, Dict, Mapping, Optional, Tuple

import numpy as np
import torch


def _nn():
    """``energyaction.nn`` (imported on first use)."""
    from .. import nn
    return nn


#: Sampler names understood by :func:`energyaction.policies.sampling.sample_field`.
SAMPLERS = ("flow", "ddim", "ddpm")
_ACTIVATIONS = ("relu", "silu", "gelu", "mish")


@dataclass
class NetworkConfig:
    """Denoiser trunk (``energyaction.nn.make_denoiser_spec``): FiLM residual blocks by default.

    hidden: trunk width; depth: residual blocks; time_embed_dim: sinusoidal embedding width;
    cond_embed_dim: FiLM embedding width (0 = hidden); activation: relu|silu|gelu|mish."""

    hidden: int = 256
    depth: int = 4
    time_embed_dim: int = 64
    cond_embed_dim: int = 0
    activation: str = "mish"
    film: bool = True

    def __post_init__(self):
        for name in ("hidden", "depth"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name}: expected >= 1, got {getattr(self, name)}")
        if self.time_embed_dim < 2 or self.time_embed_dim % 2:
            raise ValueError(f"time_embed_dim: expected an even number >= 2, got {self.time_embed_dim}")
        if self.cond_embed_dim < 0:
            raise ValueError(f"cond_embed_dim: expected >= 0 (0 = hidden), got {self.cond_embed_dim}")
        if self.activation not in _ACTIVATIONS:
            raise ValueError(f"activation: expected one of {_ACTIVATIONS}, got {self.activation!r}")


@dataclass
class PolicyConfig:
    """Fields every kind shares. dim: 10 (one arm) or 20 (bimanual); cond_dim: condition width
    (0 = unconditional); cond_dropout: probability of dropping the condition in training;
    sampler_steps: default number of sampling steps; init_seed: weight initialisation seed."""

    dim: int = 10
    cond_dim: int = 0
    network: NetworkConfig = field(default_factory=NetworkConfig)
    cond_dropout: float = 0.1
    sampler_steps: int = 5
    init_seed: int = 0

    kind = "base"  # class attribute, overridden per kind (not a dataclass field)

    def __post_init__(self):
        if isinstance(self.network, Mapping):
            self.network = NetworkConfig(**self.network)
        if not isinstance(self.network, NetworkConfig):
            raise ValueError(f"network: expected a NetworkConfig or dict, got {type(self.network).__name__}")
        if int(self.dim) < 1:
            raise ValueError(f"dim: expected >= 1, got {self.dim}")
        if int(self.cond_dim) < 0:
            raise ValueError(f"cond_dim: expected >= 0, got {self.cond_dim}")
        if not 0.0 <= float(self.cond_dropout) < 1.0:
            raise ValueError(f"cond_dropout: expected in [0, 1), got {self.cond_dropout}")
        if self.cond_dim == 0 and self.cond_dropout != 0.0:
            self.cond_dropout = 0.0  # nothing to drop
        if int(self.sampler_steps) < 1:
            raise ValueError(f"sampler_steps: expected >= 1, got {self.sampler_steps}")

    def to_dict(self) -> Dict[str, Any]:
        """JSON-able dict including ``kind``; inverse of :func:`energyaction.policies.config_from_dict`."""
        return {"kind": self.kind, **asdict(self)}

    def replace(self, **changes) -> "PolicyConfig":
        return dataclasses.replace(self, **changes)


class DenoisingPolicy(torch.nn.Module, abc.ABC):
    """PyTorch policy: ``self.network`` is an ``energyaction.nn.TorchNetwork``.

    Subclasses define the network time input, the training loss, the common-frame field and the
    C++ export. Shapes: x (B, dim) float32, cond (B, cond_dim) float32 or None."""

    config: PolicyConfig

    def __init__(self, config: PolicyConfig):
        super().__init__()
        self.config = config
        spec = _nn().make_denoiser_spec(
            input_dim=config.dim, cond_dim=config.cond_dim, hidden=config.network.hidden,
            depth=config.network.depth, time_embed_dim=config.network.time_embed_dim,
            activation=config.network.activation, film=config.network.film, residual=True,
            cond_embed_dim=config.network.cond_embed_dim or None, time_scale=self.time_scale())
        weights = _nn().init_weights(spec, seed=int(config.init_seed))
        self.network = _nn().TorchNetwork(spec, weights)

    # ------------------------------------------------------------------ per kind
    @property
    def kind(self) -> str:
        return self.config.kind

    @abc.abstractmethod
    def time_scale(self) -> float:
        """``time_scale`` of the network's sinusoidal embedding (maps its time input to ~[0, 1000])."""

    @abc.abstractmethod
    def loss(self, x1: torch.Tensor, cond: Optional[torch.Tensor], generator: torch.Generator) -> torch.Tensor:
        """Training loss on clean targets x1 (B, dim); noise/time/dropout drawn from ``generator``."""

    @abc.abstractmethod
    def field(self, x: torch.Tensor, s: float, cond: Optional[torch.Tensor] = None
              ) -> Tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Common frame at FM time s: ``(x1_hat, eps_hat, v)``; ``cond=None`` drops the condition."""

    @abc.abstractmethod
    def export(self):
        """The C++ field (``energyaction.denoise.FlowPolicy`` or ``DiffusionPolicy``) over
        ``energyaction.nn.Network`` with this policy's current weights."""

    @abc.abstractmethod
    def default_sampler(self) -> Tuple[str, int]:
        """(sampler name, steps) this kind samples with by default."""

    # ------------------------------------------------------------------ shared
    def forward(self, x: torch.Tensor, t: torch.Tensor, cond: Optional[torch.Tensor] = None) -> torch.Tensor:
        """Raw network output f(x, t, cond): x (B, dim), t (B,), cond (B, cond_dim) or None (zeros)."""
        return self.network(x, t, self._cond_or_zeros(cond, x))

    def _cond_or_zeros(self, cond: Optional[torch.Tensor], x: torch.Tensor) -> Optional[torch.Tensor]:
        c = self.config.cond_dim
        if c == 0:
            return None
        if cond is None:
            return torch.zeros(x.shape[0], c, dtype=x.dtype, device=x.device)
        if cond.shape != (x.shape[0], c):
            raise ValueError(f"cond: expected shape ({x.shape[0]}, {c}), got {tuple(cond.shape)}")
        return cond

    def drop_condition(self, cond: Optional[torch.Tensor], batch: int, generator: torch.Generator,
                       device) -> Optional[torch.Tensor]:
        """Zero each row's condition with probability ``cond_dropout`` (CFG training)."""
        if self.config.cond_dim == 0:
            return None
        if cond is None:
            raise ValueError(f"cond: this policy is conditional (cond_dim={self.config.cond_dim}); got None")
        p = self.config.cond_dropout
        if p <= 0:
            return cond
        keep = (torch.rand(batch, 1, generator=generator) >= p).to(device=device, dtype=cond.dtype)
        return cond * keep

    def export_network(self):
        """``energyaction.nn.Network`` (C++) with the current weights."""
        spec, weights = self.network.export()
        return _nn().Network(spec, weights)

    def num_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters())


def as_tensor(a, device=None) -> torch.Tensor:
    return torch.as_tensor(np.asarray(a, dtype=np.float32), device=device)
