"""The coordination-weight network (docs/design.md §4): ``w = softmax(MLP(f) / T)`` over the six
coordination terms, ``f = [a_L(8); a_R(8); v_L(3); v_R(3)]`` (external, world frame,
v_i = p_t − p_{t−1}). The PyTorch module, its export to the C++ ``energyaction.nn.Network``
(standardisation folded into the first linear layer, so the C++ network takes raw ``f``), the
term mask of the ablations and the checkpoint loader. Training: :mod:`energyaction.train.coordination`.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Dict, Mapping, Optional, Sequence, Tuple

import numpy as np
import torch

from .. import nn
from ..checkpoint import load_checkpoint
from ..energy import TERM_NAMES, WEIGHT_INPUT_DIM

#: ``kind`` of a weight-network checkpoint.
COORD_KIND = "coord_weights"
_MASKED_LOGIT = -1.0e4  # exp(-1e4) == 0 in float32: a masked term gets weight exactly 0


def weight_features(action: np.ndarray, history: np.ndarray) -> np.ndarray:
    """``f = [a_L; a_R; v_L; v_R]``: action (..., 16), history (..., 3, 16) → (..., 22)."""
    action = np.asarray(action, dtype=np.float64)
    prev = np.asarray(history, dtype=np.float64)[..., -1, :]
    v_l = action[..., 0:3] - prev[..., 0:3]
    v_r = action[..., 8:11] - prev[..., 8:11]
    return np.concatenate([action, v_l, v_r], axis=-1)


class WeightNetwork(torch.nn.Module):
    """MLP 22 → 6 logits (``energyaction.nn`` spec, no time, no cond) on standardised inputs."""

    def __init__(self, hidden: int = 64, depth: int = 3, mean=None, std=None, seed: int = 0):
        super().__init__()
        spec = nn.make_denoiser_spec(input_dim=WEIGHT_INPUT_DIM, cond_dim=0, output_dim=len(TERM_NAMES),
                                     hidden=hidden, depth=depth, time_embed_dim=0, activation="silu")
        self.network = nn.TorchNetwork(spec, nn.init_weights(spec, seed=seed))
        self.register_buffer("mean", torch.zeros(WEIGHT_INPUT_DIM) if mean is None else torch.as_tensor(mean, dtype=torch.float32))
        self.register_buffer("std", torch.ones(WEIGHT_INPUT_DIM) if std is None else torch.as_tensor(std, dtype=torch.float32))

    def forward(self, f: torch.Tensor) -> torch.Tensor:
        return self.network((f - self.mean) / self.std)

    def export(self) -> Tuple[list, Dict[str, np.ndarray]]:
        """(spec, weights) of a network on RAW features: standardisation folded into the first linear."""
        spec, weights = self.network.export()
        weights = {k: np.array(v, dtype=np.float32, copy=True) for k, v in weights.items()}
        first = next(layer for layer in spec if layer.get("type") == "linear")
        w = weights[f"{first['name']}.weight"].astype(np.float64)
        mean, std = self.mean.double().numpy(), self.std.double().numpy()
        b = weights[f"{first['name']}.bias"].astype(np.float64).reshape(-1)
        weights[f"{first['name']}.weight"] = (w / std[None, :]).astype(np.float32)
        weights[f"{first['name']}.bias"] = (b - (w / std[None, :]) @ mean).astype(np.float32).reshape(
            weights[f"{first['name']}.bias"].shape)
        return spec, weights


def masked_weight_network(spec_weights: Optional[Tuple[list, Mapping[str, np.ndarray]]],
                          active: Sequence[int]) -> nn.Network:
    """C++ weight network restricted to ``active`` terms (indices into ``energy.TERM_NAMES``;
    the others get weight exactly 0).

    spec_weights None: uniform over the active terms (a constant network); otherwise the trained
    network with the masked terms' output logits pushed to −1e4 (softmax renormalises the rest)."""
    active = sorted({int(k) for k in active})
    if not active or active[0] < 0 or active[-1] >= len(TERM_NAMES):
        raise ValueError(f"active: expected a non-empty subset of 0..{len(TERM_NAMES) - 1}, got {active}")
    mask = np.full(len(TERM_NAMES), _MASKED_LOGIT, dtype=np.float32)
    mask[active] = 0.0
    if spec_weights is None:
        spec = [{"type": "input", "output": "x", "dim": WEIGHT_INPUT_DIM},
                {"type": "linear", "name": "logits", "inputs": ["x"], "output": "logits",
                 "in_features": WEIGHT_INPUT_DIM, "out_features": len(TERM_NAMES)}]
        weights = {"logits.weight": np.zeros((len(TERM_NAMES), WEIGHT_INPUT_DIM), np.float32),
                   "logits.bias": mask}
        return nn.Network(spec, weights)
    spec, weights = spec_weights
    weights = {k: np.array(v, dtype=np.float32, copy=True) for k, v in weights.items()}
    last = [layer for layer in spec if layer.get("type") == "linear"][-1]
    key = f"{last['name']}.bias"
    weights[key] = (weights[key].reshape(-1) + mask).astype(np.float32).reshape(weights[key].shape)
    return nn.Network(spec, weights)


@dataclass
class TrainedWeights:
    """A trained weight network with its InfoNCE temperature and training metrics."""

    model: WeightNetwork
    tau: float
    metrics: Dict[str, float]
    path: Optional[Path] = None

    def export(self):
        return self.model.export()

    def network(self):
        """The C++ ``energyaction.nn.Network`` (raw 22-D input, 6 logits)."""
        spec, weights = self.export()
        return nn.Network(spec, weights)


def load_coordination_weights(path) -> TrainedWeights:
    """Rebuild :class:`TrainedWeights` from its checkpoint (raises ``CheckpointError`` if unusable)."""
    ck = load_checkpoint(path, kind=COORD_KIND)
    arch = ck["config"]["coordination"]     # the CoordinationTrainConfig it was trained with
    norm = ck["normalization"]
    model = WeightNetwork(int(arch["hidden"]), int(arch["depth"]), norm["mean"], norm["std"], seed=int(arch["seed"]))
    model.load_state_dict(ck["model"])
    model.eval()
    return TrainedWeights(model, float(ck["config"]["tau"]), dict(ck.get("extra") or {}), Path(path))
