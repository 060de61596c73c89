"""Contrastive training of the coordination-weight network (docs/design.md §4).

The C++ coordination energy weighs its six raw terms with ``w = softmax(MLP(f) / T)``,
``f = [a_L(8); a_R(8); v_L(3); v_R(3)]`` (external, world frame, v_i = p_t − p_{t−1}), and
``E_coord = lam · Σ_k w_k E_k``. We fit the MLP so that demonstrated bimanual keyposes get lower
coordination energy than uncoordinated alternatives with the same history (InfoNCE):

* positive: the demo keypose ``a_t`` with its history;
* negatives (same history and joints): *independent* — the right arm's half replaced by the right
  half of another sample of the same task (arms sampled independently, no coordination);
  *timing-shifted* — the right arm's keypose taken from step t ± 1 of the same demo;
  *noise-perturbed* — both arms' positions perturbed by N(0, noise_std²) per axis.

Loss per positive: ``−log softmax(−E_coord(candidates) / tau)[positive]``; ``tau`` (a training
temperature only, not used at inference) defaults to the median uniform-weight E_coord of the
candidates, which puts the logits on an O(1) scale whatever the terms' units. The raw terms do
not depend on the MLP, so they are computed once with the C++ energy (including the IK joint
term) and the MLP is trained in PyTorch on them. The input standardisation used in training is
folded into the first linear layer on export, so the C++ network takes raw ``f``.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Dict, Mapping, Optional, Tuple

import numpy as np
import torch


from ..energy import TERM_NAMES, WEIGHT_INPUT_DIM
from ..policies.weights import COORD_KIND, TrainedWeights, WeightNetwork, weight_features
from .loop import TrainConfig, train_model


@dataclass
class CoordinationTrainConfig:
    """hidden/depth: MLP size (depth linear layers: 22-64-64-6 by default); negatives per kind (independent, shifted, noise); noise_std (m);
    tau: InfoNCE temperature (None: median uniform-weight E_coord); seed; train: optimiser."""

    hidden: int = 64
    depth: int = 3
    independent: int = 2
    shifted: int = 2
    noise: int = 2
    noise_std: float = 0.03
    tau: Optional[float] = None
    seed: int = 0
    steps: int = 600
    batch_size: int = 128
    lr: float = 3e-3

    def __post_init__(self):
        if self.hidden < 1 or self.depth < 1:
            raise ValueError(f"hidden, depth: expected >= 1, got {self.hidden}, {self.depth}")
        for name in ("independent", "shifted", "noise"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name}: expected >= 0 negatives, got {getattr(self, name)}")
        if self.independent + self.shifted + self.noise < 1:
            raise ValueError("independent, shifted, noise: need at least one negative per positive")
        if not self.noise_std > 0:
            raise ValueError(f"noise_std: expected > 0 m, got {self.noise_std}")
        if self.tau is not None and not self.tau > 0:
            raise ValueError(f"tau: expected > 0 or None, got {self.tau}")


def make_candidates(samples: Mapping[str, np.ndarray], cfg: CoordinationTrainConfig) -> Tuple[np.ndarray, np.ndarray]:
    """(N, 1+K, 16) candidates (index 0 = the demo keypose) and (N, 1+K) negative-kind labels
    (0 positive, 1 independent, 2 shifted, 3 noise)."""
    rng = np.random.default_rng(cfg.seed)
    target = np.asarray(samples["target"], dtype=np.float64)
    n = len(target)
    demo = np.asarray(samples["demo"] if "demo" in samples else samples["episode"])
    step = np.asarray(samples["step"])
    task = np.asarray(samples["obs/task_id"]).reshape(-1)
    index = {(int(d), int(s)): i for i, (d, s) in enumerate(zip(demo, step))}
    cands = [target[:, None, :]]
    labels = [np.zeros((n, 1), dtype=np.int64)]
    for _ in range(cfg.independent):
        c = target.copy()
        for i in range(n):
            pool = np.flatnonzero((task == task[i]) & ~((demo == demo[i]) & (step == step[i])))
            j = rng.choice(pool) if len(pool) else rng.integers(n)
            c[i, 8:] = target[j, 8:]
        cands.append(c[:, None])
        labels.append(np.full((n, 1), 1))
    for _ in range(cfg.shifted):
        c = target.copy()
        for i in range(n):
            shifts = [d for d in (-1, 1, -2, 2) if (int(demo[i]), int(step[i]) + d) in index]
            if shifts:
                j = index[(int(demo[i]), int(step[i]) + int(rng.choice(shifts[:2] if len(shifts) > 1 else shifts)))]
            else:  # one-keyframe demo: fall back to another sample's right arm
                pool = np.flatnonzero(task == task[i])
                j = rng.choice(pool)
            c[i, 8:] = target[j, 8:]
        cands.append(c[:, None])
        labels.append(np.full((n, 1), 2))
    for _ in range(cfg.noise):
        c = target.copy()
        c[:, 0:3] += rng.normal(0.0, cfg.noise_std, (n, 3))
        c[:, 8:11] += rng.normal(0.0, cfg.noise_std, (n, 3))
        cands.append(c[:, None])
        labels.append(np.full((n, 1), 3))
    return np.concatenate(cands, axis=1), np.concatenate(labels, axis=1)


def _infonce(model: WeightNetwork, batch: Mapping[str, torch.Tensor], tau: float, lam: float, temperature: float):
    f, terms = batch["features"], batch["terms"]          # (B, 1+K, 22), (B, 1+K, 6)
    b, m, _ = f.shape
    w = torch.softmax(model(f.reshape(b * m, -1)) / temperature, dim=-1).reshape(b, m, -1)
    energy = lam * (w * terms).sum(-1)                    # (B, 1+K)
    return torch.nn.functional.cross_entropy(-energy / tau, torch.zeros(b, dtype=torch.long, device=f.device))


def ranking_metrics(energy: np.ndarray, labels: np.ndarray) -> Dict[str, float]:
    """energy (N, 1+K): fraction of positives with the lowest energy, and per negative kind the
    fraction of (positive, negative) pairs ordered correctly."""
    out = {"top1": float(np.mean(np.argmin(energy, axis=1) == 0))}
    for kind, name in ((1, "independent"), (2, "shifted"), (3, "noise")):
        cols = labels[0] == kind
        if cols.any():
            out[f"pairwise_{name}"] = float(np.mean(energy[:, cols] > energy[:, :1]))
    return out


def train_coordination_weights(candidates: np.ndarray, labels: np.ndarray, history: np.ndarray, terms: np.ndarray,
                               cfg: CoordinationTrainConfig, lam: float = 1.0, temperature: float = 1.0,
                               checkpoint: Optional[Path] = None, resume: bool = True, progress: bool = True,
                               device: str = "auto") -> TrainedWeights:
    """Fit the weight MLP on precomputed raw terms.

    candidates (N, 1+K, 16), labels (N, 1+K), history (N, 3, 16), terms (N, 1+K, 6) (raw E_k of
    every candidate, from the C++ coordination energy)."""
    n, m, _ = candidates.shape
    if terms.shape != (n, m, len(TERM_NAMES)):
        raise ValueError(f"terms: expected shape ({n}, {m}, 6), got {terms.shape}")
    if not np.all(np.isfinite(terms)):
        raise ValueError("terms: expected finite coordination terms (found NaN or Inf)")
    feats = weight_features(candidates, np.repeat(np.asarray(history)[:, None], m, axis=1))
    flat = feats.reshape(-1, WEIGHT_INPUT_DIM)
    mean, std = flat.mean(0), np.maximum(flat.std(0), 1e-3)
    uniform = lam * terms.mean(-1)
    tau = float(cfg.tau) if cfg.tau is not None else float(max(np.median(uniform), 1e-6))
    model = WeightNetwork(cfg.hidden, cfg.depth, mean, std, seed=cfg.seed)
    train = TrainConfig(steps=cfg.steps, batch_size=min(cfg.batch_size, n), lr=cfg.lr, warmup=min(50, cfg.steps // 10),
                        seed=cfg.seed, device=device, progress=progress, desc="coord weights",
                        checkpoint_every=0, weight_decay=1e-4)
    model_config = {"coordination": asdict(cfg), "tau": tau, "lam": lam, "temperature": temperature}
    data = {"features": feats.astype(np.float32), "terms": terms.astype(np.float32)}
    before = ranking_metrics(uniform, labels)
    train_model(model, data, lambda mdl, batch, gen: _infonce(mdl, batch, tau, lam, temperature), train,
                kind=COORD_KIND, model_config=model_config, checkpoint=checkpoint, resume=resume,
                normalization={"mean": mean.tolist(), "std": std.tolist()})
    with torch.no_grad():
        logits = model(torch.as_tensor(flat, dtype=torch.float32)).reshape(n, m, -1)
        w = torch.softmax(logits / temperature, dim=-1).numpy()
    after = ranking_metrics(lam * (w * terms).sum(-1), labels)
    metrics = {**{f"uniform_{k}": v for k, v in before.items()}, **{f"learned_{k}": v for k, v in after.items()},
               "mean_weights": w[:, 0].mean(0).tolist(), "tau": tau}
    return TrainedWeights(model, tau, metrics, Path(checkpoint) if checkpoint else None)
