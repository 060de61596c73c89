"""A trained policy as stored on disk: the network, the condition encoder it was trained with, its
role, and the loader of its checkpoint (used by training, the model set and evaluation alike)."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional

from ..checkpoint import load_checkpoint
from .base import DenoisingPolicy
from .features import ConditionEncoder

#: ``kind`` of a policy checkpoint (:func:`energyaction.checkpoint.save_checkpoint`).
POLICY_KIND = "policy"


@dataclass
class TrainedPolicy:
    """A policy with the condition encoder it was trained with (None for the prior). ``result``:
    the ``energyaction.train.loop.TrainResult`` when it was trained in this process, else None."""

    policy: DenoisingPolicy
    encoder: Optional[ConditionEncoder]
    role: str
    result: Optional[Any] = None
    path: Optional[Path] = None

    def export(self):
        return self.policy.export()


def load_policy(path) -> TrainedPolicy:
    """Rebuild a :class:`TrainedPolicy` from its checkpoint (raises ``CheckpointError`` if unusable)."""
    from . import config_from_dict, policy_from_config   # the package's kind registry (policies/__init__)
    ck = load_checkpoint(path, kind=POLICY_KIND)
    policy = policy_from_config(config_from_dict(ck["config"]["policy"]))
    policy.load_state_dict(ck["model"])
    policy.eval()
    norm = (ck.get("normalization") or {}).get("condition")
    encoder = ConditionEncoder.from_state_dict(norm) if norm else None
    return TrainedPolicy(policy, encoder, ck["config"].get("role", "?"), None, Path(path))
