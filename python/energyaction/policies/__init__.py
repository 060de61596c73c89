"""PyTorch denoising policies that export to the C++ fields (flow matching, DDPM, DDIM).

>>> from energyaction import policies
>>> pol = policies.make_policy("flow", dim=10, cond_dim=64)   # unimanual conditional arm policy
>>> field = pol.export()                                       # energyaction.denoise.FlowPolicy

Kinds: ``flow`` (velocity; flow Euler, 5 steps), ``ddpm`` (epsilon; ancestral, 100 steps),
``ddim`` (epsilon; DDIM eta = 0, 50 steps). Roles: :func:`unimanual_policy` (10-D, conditioned on
one arm's condition in its base frame), :func:`bimanual_prior` (20-D unconditional),
:func:`joint_policy` (20-D conditioned on ``[c_L; c_R]``, the no-composition baseline).
"""
from __future__ import annotations

from typing import Any, Dict, Mapping, Type

from .base import DenoisingPolicy, NetworkConfig, PolicyConfig
from .ddim import DDIMConfig, DDIMPolicy
from .ddpm import DDPMConfig, DDPMPolicy
from .diffusion import DiffusionConfig, EpsilonPolicy
from .features import ARM_BASES, ARMS, ConditionEncoder, ObservationLayout
from .flow import FlowMatchingConfig, FlowMatchingPolicy

#: kind → (config class, policy class)
REGISTRY: Dict[str, tuple] = {
    "flow": (FlowMatchingConfig, FlowMatchingPolicy),
    "ddpm": (DDPMConfig, DDPMPolicy),
    "ddim": (DDIMConfig, DDIMPolicy),
}
KINDS = tuple(REGISTRY)
#: Per-arm internal dimension and bimanual dimension (docs/design.md §2).
ARM_DIM = 10
BIMANUAL_DIM = 20


def _check_kind(kind: str) -> str:
    if kind not in REGISTRY:
        raise ValueError(f"kind: expected one of {KINDS}, got {kind!r}")
    return kind


def make_config(kind: str, **fields) -> PolicyConfig:
    """Config of ``kind`` with the given fields (validated)."""
    cls = REGISTRY[_check_kind(kind)][0]
    try:
        return cls(**fields)
    except TypeError as e:
        raise ValueError(f"{kind} config: {e}") from None


def config_from_dict(d: Mapping[str, Any]) -> PolicyConfig:
    """Inverse of ``PolicyConfig.to_dict()``."""
    d = dict(d)
    if "kind" not in d:
        raise ValueError("config: missing 'kind'")
    return make_config(d.pop("kind"), **d)


def policy_from_config(config: PolicyConfig) -> DenoisingPolicy:
    return REGISTRY[_check_kind(config.kind)][1](config)


def make_policy(kind: str, **fields) -> DenoisingPolicy:
    """Factory: ``make_policy("flow"|"ddpm"|"ddim", dim=..., cond_dim=..., network=..., ...)``."""
    return policy_from_config(make_config(kind, **fields))


def unimanual_policy(kind: str, cond_dim: int, **fields) -> DenoisingPolicy:
    """One arm's conditional policy (10-D, condition dropout 0.1 by default)."""
    return make_policy(kind, dim=ARM_DIM, cond_dim=cond_dim, **fields)


def bimanual_prior(kind: str = "flow", **fields) -> DenoisingPolicy:
    """Unconditional prior over the 20-D bimanual vector."""
    return make_policy(kind, dim=BIMANUAL_DIM, cond_dim=0, cond_dropout=0.0, **fields)


def joint_policy(kind: str, cond_dim: int, **fields) -> DenoisingPolicy:
    """Joint bimanual conditional policy (20-D, condition ``[c_L; c_R]`` of width 2C)."""
    return make_policy(kind, dim=BIMANUAL_DIM, cond_dim=cond_dim, **fields)


__all__ = [
    "DenoisingPolicy", "PolicyConfig", "NetworkConfig", "DiffusionConfig", "EpsilonPolicy",
    "FlowMatchingConfig", "FlowMatchingPolicy", "DDPMConfig", "DDPMPolicy", "DDIMConfig", "DDIMPolicy",
    "ConditionEncoder", "ObservationLayout", "ARMS", "ARM_BASES", "REGISTRY", "KINDS", "ARM_DIM", "BIMANUAL_DIM",
    "make_config", "config_from_dict", "policy_from_config", "make_policy", "unimanual_policy",
    "bimanual_prior", "joint_policy",
]
