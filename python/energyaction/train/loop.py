"""One resumable, seeded training loop shared by every model this package trains.

Loss curves: with a checkpoint ``<name>.pt``, every save also writes ``<name>.losses.csv``
(atomically, next to it; columns ``step,loss,lr``, one row per optimiser step, earlier segments of
a resumed run kept) and, when the optional ``tensorboard`` package is installed
(``pip install ".[tensorboard]"``), TensorBoard event files in ``<name>.tb/`` (scalars
``loss/<desc>`` and ``lr/<desc>``; ``tensorboard --logdir <folder>``). ``TrainConfig.log``
= False writes neither.
"""
from __future__ import annotations

import csv
import io
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable, Dict, List, Mapping, Optional

import numpy as np
import torch
from tqdm.auto import tqdm

from ..checkpoint import load_checkpoint, rng_state, save_checkpoint, set_rng_state


def default_device() -> str:
    """``"cuda"`` when a GPU is visible, else ``"cpu"``."""
    return "cuda" if torch.cuda.is_available() else "cpu"


@dataclass
class TrainConfig:
    """Optimisation settings (AdamW, linear warm-up then cosine decay to ``lr * final_lr_ratio``).

    steps: total optimiser steps; batch_size: rows per step (sampled with replacement from the
    data by a seeded generator); checkpoint_every: steps between checkpoints (0: only at the end);
    device: "auto" (default: CUDA when available, else CPU), "cpu" or "cuda"; threads: PyTorch CPU threads during
    training (default 1: these MLPs are small, and extra threads only spin on a shared machine;
    0 keeps PyTorch's setting)."""

    steps: int = 2000
    batch_size: int = 256
    lr: float = 1e-3
    weight_decay: float = 1e-4
    warmup: int = 100
    final_lr_ratio: float = 0.05
    grad_clip: float = 1.0
    seed: int = 0
    device: str = "auto"
    checkpoint_every: int = 500
    threads: int = 1
    progress: bool = True
    desc: str = "train"
    #: loss curves next to the checkpoint: CSV always, TensorBoard when installed (module doc)
    log: bool = True

    def __post_init__(self):
        for name in ("steps", "batch_size"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name}: expected >= 1, got {getattr(self, name)}")
        for name in ("warmup", "checkpoint_every", "threads"):
            if int(getattr(self, name)) < 0:
                raise ValueError(f"{name}: expected >= 0, got {getattr(self, name)}")
        if not (self.lr > 0 and math.isfinite(self.lr)):
            raise ValueError(f"lr: expected a positive finite learning rate, got {self.lr}")
        if self.weight_decay < 0:
            raise ValueError(f"weight_decay: expected >= 0, got {self.weight_decay}")
        if not 0 <= self.final_lr_ratio <= 1:
            raise ValueError(f"final_lr_ratio: expected in [0, 1], got {self.final_lr_ratio}")
        if self.grad_clip < 0:
            raise ValueError(f"grad_clip: expected >= 0 (0 disables), got {self.grad_clip}")
        if self.device == "auto":
            self.device = default_device()
        if self.device not in ("cpu", "cuda") and not str(self.device).startswith("cuda:"):
            raise ValueError(f"device: expected 'cpu', 'cuda' or 'auto', got {self.device!r}")
        if str(self.device).startswith("cuda") and not torch.cuda.is_available():
            raise ValueError(f"device: {self.device!r} requested but CUDA is not available")

    def lr_at(self, step: int) -> float:
        if step < self.warmup:
            return self.lr * (step + 1) / self.warmup
        span = max(1, self.steps - self.warmup)
        frac = min(1.0, (step - self.warmup) / span)
        return self.lr * (self.final_lr_ratio + (1 - self.final_lr_ratio) * 0.5 * (1 + math.cos(math.pi * frac)))


@dataclass
class TrainResult:
    """What a run did: steps reached, loss per step (this call only), resumed-from step, seconds."""

    step: int
    losses: List[float] = field(default_factory=list)
    resumed_from: int = 0
    seconds: float = 0.0

    @property
    def final_loss(self) -> float:
        tail = self.losses[-50:]
        return float(np.mean(tail)) if tail else float("nan")


def loss_log_path(checkpoint) -> Path:
    """``<name>.losses.csv`` next to the checkpoint ``<name>.pt``."""
    c = Path(checkpoint)
    return c.with_name(c.stem + ".losses.csv")


def tensorboard_dir(checkpoint) -> Path:
    """``<name>.tb/`` next to the checkpoint ``<name>.pt`` (TensorBoard event files)."""
    c = Path(checkpoint)
    return c.with_name(c.stem + ".tb")


def read_loss_log(path) -> List[Dict[str, float]]:
    """Rows ``{"step", "loss", "lr"}`` of a loss CSV (OSError naming the path when unreadable)."""
    path = Path(path)
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
        return [{"step": int(r["step"]), "loss": float(r["loss"]), "lr": float(r["lr"])} for r in rows]
    except (KeyError, ValueError) as e:
        raise OSError(f"{path}: not a loss log (columns step,loss,lr): {e}") from None


class _LossLog:
    """CSV (and optional TensorBoard) loss curve of one checkpoint; rows of a resumed run's earlier
    segments are kept, rows past the resume step (written after the last checkpoint) dropped."""

    def __init__(self, checkpoint: Optional[Path], desc: str, start: int, enabled: bool):
        self.path = loss_log_path(checkpoint) if (checkpoint is not None and enabled) else None
        self.rows: List[tuple] = []
        self.writer = None
        self.tag = desc.replace(" ", "_") or "train"
        if self.path is None:
            return
        if start > 0 and self.path.exists():
            self.rows = [(r["step"], r["loss"], r["lr"]) for r in read_loss_log(self.path) if r["step"] <= start]
        try:
            from torch.utils.tensorboard import SummaryWriter
        except ImportError:  # optional extra not installed
            SummaryWriter = None
        if SummaryWriter is not None:
            self.writer = SummaryWriter(log_dir=str(tensorboard_dir(checkpoint)), purge_step=start + 1 if start else None)

    def add(self, step: int, loss: float, lr: float) -> None:
        if self.path is None:
            return
        self.rows.append((step, loss, lr))
        if self.writer is not None:
            self.writer.add_scalar(f"loss/{self.tag}", loss, step)
            self.writer.add_scalar(f"lr/{self.tag}", lr, step)

    def flush(self) -> None:
        if self.path is None:
            return
        from ..data import atomic_write
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["step", "loss", "lr"])
        w.writerows((int(s), repr(float(l)), repr(float(r))) for s, l, r in self.rows)
        atomic_write(self.path, buf.getvalue())
        if self.writer is not None:
            self.writer.flush()

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()


LossFn = Callable[[torch.nn.Module, Dict[str, torch.Tensor], torch.Generator], torch.Tensor]


def train_model(model: torch.nn.Module, data: Mapping[str, np.ndarray], loss_fn: LossFn, cfg: TrainConfig, *,
                kind: str, model_config: Mapping, checkpoint: Optional[Path] = None, resume: bool = True,
                normalization: Optional[Mapping] = None, extra: Optional[Mapping] = None) -> TrainResult:
    """Train ``model`` in place for ``cfg.steps`` steps on ``data`` (arrays with equal first dim).

    Each step draws ``cfg.batch_size`` row indices with a generator seeded from ``cfg.seed`` and
    calls ``loss_fn(model, batch, generator)`` (the generator also draws noise and times, so a run is
    reproducible). With ``checkpoint`` set, the state is saved atomically every
    ``cfg.checkpoint_every`` steps and at the end; ``resume=True`` continues an existing checkpoint
    from its saved step (same optimiser, schedule position and RNG state), so an interrupted run
    ends with the same weights as an uninterrupted one. A checkpoint whose step is already
    ``cfg.steps`` just loads."""
    sizes = {k: len(v) for k, v in data.items()}
    if not sizes or len(set(sizes.values())) != 1 or next(iter(sizes.values())) == 0:
        raise ValueError(f"data: expected non-empty arrays with equal first dimension, got {sizes}")
    n = next(iter(sizes.values()))
    previous_threads = torch.get_num_threads()
    if cfg.threads > 0:
        torch.set_num_threads(cfg.threads)
    try:
        return _train(model, data, loss_fn, cfg, n, kind=kind, model_config=model_config, checkpoint=checkpoint,
                      resume=resume, normalization=normalization, extra=extra)
    finally:
        torch.set_num_threads(previous_threads)


def _train(model, data, loss_fn, cfg: TrainConfig, n: int, *, kind, model_config, checkpoint, resume,
           normalization, extra) -> TrainResult:
    device = torch.device(cfg.device)
    model.to(device)
    tensors = {k: torch.as_tensor(np.ascontiguousarray(v), dtype=torch.float32, device=device) for k, v in data.items()}
    decay, no_decay = [], []
    for name, p in model.named_parameters():
        (no_decay if p.ndim < 2 else decay).append(p)
    opt = torch.optim.AdamW([{"params": decay, "weight_decay": cfg.weight_decay},
                             {"params": no_decay, "weight_decay": 0.0}], lr=cfg.lr)
    gen = torch.Generator(device="cpu")
    gen.manual_seed(int(cfg.seed))
    start = 0
    if checkpoint is not None and resume and Path(checkpoint).exists():
        ck = load_checkpoint(checkpoint, kind=kind)
        model.load_state_dict(ck["model"])
        if ck.get("optimizer") is not None:
            opt.load_state_dict(ck["optimizer"])
        if ck.get("rng") is not None:
            set_rng_state(ck["rng"], generator=gen)
        start = int(ck["step"])
        if start > cfg.steps:
            raise ValueError(f"checkpoint {checkpoint}: saved at step {start}, beyond the requested {cfg.steps} steps")
    result = TrainResult(step=start, resumed_from=start)
    t0 = time.perf_counter()
    log = _LossLog(checkpoint, cfg.desc, start, cfg.log and start < cfg.steps)

    def save(step: int):
        log.flush()
        if checkpoint is not None:
            save_checkpoint(checkpoint, kind=kind, step=step, config={**model_config, "train": asdict(cfg)},
                            model=model.state_dict(), optimizer=opt.state_dict(), rng=rng_state(gen),
                            normalization=normalization, extra={**(extra or {}), "final_loss": result.final_loss})

    model.train()
    bar = tqdm(range(start, cfg.steps), desc=cfg.desc, disable=not cfg.progress, leave=False,
               initial=start, total=cfg.steps, mininterval=1.0)
    for step in bar:
        for g in opt.param_groups:
            g["lr"] = cfg.lr_at(step)
        idx = torch.randint(0, n, (cfg.batch_size,), generator=gen).to(device)
        batch = {k: v[idx] for k, v in tensors.items()}
        loss = loss_fn(model, batch, gen)
        if not torch.isfinite(loss):
            raise FloatingPointError(f"{cfg.desc}: loss became {loss.item()} at step {step}")
        opt.zero_grad(set_to_none=True)
        loss.backward()
        if cfg.grad_clip > 0:
            torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip)
        opt.step()
        result.losses.append(float(loss.detach()))
        result.step = step + 1
        log.add(result.step, result.losses[-1], opt.param_groups[0]["lr"])
        if cfg.progress and step % 50 == 0:
            bar.set_postfix(loss=f"{result.final_loss:.4f}")
        if cfg.checkpoint_every and result.step % cfg.checkpoint_every == 0 and result.step < cfg.steps:
            save(result.step)
    bar.close()
    if result.step > start or checkpoint is not None and not Path(checkpoint).exists():
        save(result.step)
    log.close()
    model.eval()
    model.to("cpu")
    result.seconds = time.perf_counter() - t0
    return result
