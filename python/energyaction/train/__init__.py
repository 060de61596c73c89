"""Training: normalisation, the two EnergyAction stages, coordination weights, checkpoints."""
from ..checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from .loop import TrainConfig, TrainResult, default_device, train_model

__all__ = ["CheckpointError", "load_checkpoint", "save_checkpoint", "TrainConfig", "TrainResult",
           "default_device", "train_model"]
